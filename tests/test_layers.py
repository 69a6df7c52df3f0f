"""The layer contract (pyproject.toml, ``[tool.importlinter]``): no module imports from a layer
above its own, inside ocp/ too (the core below the NLP, its compositions above it), the
optimal-control problem reaches the physics only through the model, the physics knows nothing
of files, settings or solvers; and importing subopt changes no environment variable."""
import os
import shutil
import subprocess
import sys

import pytest

from .conftest import ROOT


def test_the_import_contracts_hold():
    exe = shutil.which("lint-imports") or os.path.join(os.path.dirname(sys.executable),
                                                      "lint-imports")
    if not os.path.exists(exe):
        pytest.fail("lint-imports is not installed (pip install -e '.[test]')")
    r = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    declared = (ROOT / "pyproject.toml").read_text().count("[[tool.importlinter.contracts]]")
    assert declared == 4   # the layers, ocp's own layers, and the two forbidden imports
    assert "BROKEN" not in r.stdout and f"Contracts: {declared} kept, 0 broken." in r.stdout


def test_importing_subopt_changes_no_environment_variable():
    """The MUMPS thread setting is applied where a solver is built (``ocp/threads.py``), not
    on import."""
    code = ("import os; before = dict(os.environ); import subopt, subopt.cli; "
            "print(sorted(set(os.environ.items()) ^ set(before.items())))")
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
