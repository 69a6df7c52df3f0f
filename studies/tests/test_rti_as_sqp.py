"""The RTI-as-SQP study (``studies/rti_as_sqp.py``): IPOPT's re-plan, then the steps, each
with its equations' violation and objective."""
from __future__ import annotations

from studies import rti_as_sqp


def test_the_study_prints_ipopts_replan_and_each_step(capsys):
    assert rti_as_sqp.main(["-N", "10", "--steps", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("IPOPT's re-plan: converged")
    steps = [line for line in out if line.startswith("step ")]
    assert len(steps) == 2 and all("equations violated by" in s for s in steps)
