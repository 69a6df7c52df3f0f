"""The key tables of docs/scenario.md, written from the settings' declarations.

    python -m subopt.scenario.reference docs/scenario.md          # rewrite the tables
    python -m subopt.scenario.reference --check docs/scenario.md  # exit 1 if they differ

Each table stands between ``<!-- BEGIN generated: NAME -->`` and ``<!-- END generated -->``
and is made from the ``Key`` declarations of one settings dataclass (``TABLES``); the prose
around the tables is written by hand. ``tests/test_reference.py`` fails when the file and the
declarations differ, so a setting's documentation changes with its declaration.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from ..physics.flooding import Flooding
from .casualties import PlaneJam, PropulsionLoss
from .declare import Key, field_default
from .settings import (ActuatorLimits, CrossflowParams, Disturbance, Environment, Fault, FreeMotion, HydroParams,
                       MpcSettings, Noise, ObjectiveWeights, Recovery, Robust,
                       Optimisation, PropellerParams, VesselParams,
                       SimulationSettings, Smoothing, StopConditions, TankParams, VentDischarge,
                       keys_of)
from .yamlio import REQUIRED

#: Keys that are read by hand (a mapping of their own), documented beside the declared ones:
#: (the key of the row they follow, None for the first row; Key). By name, so that a key
#: declared later does not move them.
HAND_KEYS = {
    "vessel": [
        (None, Key("name", "free text; say where the numbers come from (also `description`)",
                kind="text", default_text="`vessel`")),
        ("hydrodynamics.resistance_coefficient",
         Key("hydrodynamics.coefficient_scale", "multiplies `coefficients` and "
             "`resistance_coefficient` (not the crossflow strips)", default_text="1")),
        ("hydrodynamics.coefficient_scale",
         Key("hydrodynamics.coefficients", "primes by name, e.g. `X_udot`, `Z_w`, `M_ds`, "
             "`K_vw` (the row X Y Z K M N, `_`, the term; `db` is both bow planes together); "
             "those not given are 0", kind="text", default_text="required")),
        ("hydrodynamics.coefficients",
         Key("hydrodynamics.scaled_coefficients", "primes given after scaling (not "
             "multiplied); they replace those of `coefficients`", kind="text",
             default_text="none")),
        ("propeller.handedness",
         Key("tanks", "as `tanks[i]` above; a scenario's own `tanks` replace them",
             kind="text", default_text="none")),
    ],
    "tanks[i]": [
        (None, Key("name", "unique tank name, used in `valves`, in column names (`NAME.blow`) "
                     "and figure titles: letters, digits, `_` and `-`",
                     kind="text", default_text="required")),
    ],
    "optimisation": [
        ("controls", Key("valves", "`TANK: {blow: [lo, hi], vent: [lo, hi]}`: the free valves and "
                       "their bounds in [0, 1]; `fixed` (or leaving a valve out) keeps its "
                       "schedule; at least one free valve", kind="text",
                       default_text="required")),
        ("valves", Key("actuators", "`stern_planes_deg`, `bow_planes_deg`, `rudder_deg` or "
                "`propeller_rpm`: `{bounds: [lo, hi], rate_deg_s: r}` (`rate_rpm_s`): free "
                "actuators, within the vessel's `actuator_limits` (the rate defaults to the "
                "limit) and holding the scheduled value at t = 0; the NLP holds each as a "
                "state whose rate is the control (docs/solving.md, *Free actuators*)",
                kind="text", default_text="none")),
        ("after_intervals", Key("smoothing", "the NLP's widths, keys as in `smoothing` (`exact` is "
                          "refused); wider than the simulation's (docs/solving.md)", kind="text",
                          default_text="flood port 2000 Pa, tanks 2 m³")),
        ("solver.max_wall_time_s", Key("solver.options", "passed to the solver as they are (e.g. "
                               "`mu_init: 0.01`)", kind="text", default_text="none")),
    ],
    "optimisation.robust": [
        (None, Key("cases", "the boats the plan is for, in order: `nominal`; `single_faults` "
                "(every free valve shut, open and stuck from 0 s, or `{single_faults: {at_s: "
                "T or [T, ...]}}` from each time: 8 free valves give 24 cases); or a mapping of "
                "`vessel` and `initial` (the forms of `plant`'s), `faults` (the schema of "
                "`plant.faults[i]`) and a `name`", kind="text", default_text="required")),
        ("combine", Key("weights", "one per case, for `mean`, normalised to sum 1", kind="text",
                default_text="equal")),
    ],
}

#: Table name -> the dataclasses whose declared keys it lists, in order.
TABLES = {
    "environment": [Environment],
    "vessel": [VesselParams, HydroParams, CrossflowParams, PropellerParams, ActuatorLimits],
    "tanks[i]": [TankParams, VentDischarge],
    "motion.initial": [FreeMotion],
    "stop": [StopConditions],
    "simulation": [SimulationSettings],
    "smoothing": [Smoothing],
    "optimisation": [Optimisation, ObjectiveWeights],
    "optimisation.robust": [Robust],
    "plant.faults[i]": [Fault],
    "plant.disturbance[i]": [Disturbance],
    "plant.noise": [Noise],
    "mpc": [MpcSettings],
    "casualty[i].plane_jam": [PlaneJam],
    "casualty[i].propulsion_loss": [PropulsionLoss],
    "casualty[i].flooding": [Flooding],
    "recovery": [Recovery],
}

_BLOCK = re.compile(r"(<!-- BEGIN generated: (?P<name>[\w.\[\]]+) -->\n)(.*?)(<!-- END generated -->)",
                    re.S)


def _default(cls, name: str, k: Key) -> str:
    d = field_default(cls, name, k)
    return "required" if d is REQUIRED and k.default_text is None else k.default_shown(d)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(name: str) -> str:
    """The markdown table of one generated block."""
    rows = ["| key | unit | default | range | meaning |", "|---|---|---|---|---|"]
    entries = [(cls, n, k) for cls in TABLES[name] for n, k in keys_of(cls).items()]
    first = 0
    for after, k in HAND_KEYS.get(name, []):
        if after is None:
            at, first = first, first + 1
        else:
            at = 1 + next((i for i, e in enumerate(entries) if e[2].key == after), None)
        entries.insert(at, (None, None, k))
    for cls, n, k in entries:
        default = k.default_text if cls is None else _default(cls, n, k)
        rng = "—" if cls is None else k.range_shown()
        flags = f" (`{'`, `'.join(k.cli)}`)" if k.cli else ""
        rows.append(f"| `{k.key}` | {k.unit or '—'} | {_cell(default)} | {_cell(rng)} | "
                    f"{_cell(k.doc)}{flags} |")
    return "\n".join(rows) + "\n"


def render(text: str) -> str:
    """``text`` with every generated block rewritten from the declarations."""
    def block(m: re.Match) -> str:
        if m.group("name") not in TABLES:
            raise KeyError(f"no generated table named {m.group('name')!r}")
        return m.group(1) + table(m.group("name")) + m.group(4)
    return _BLOCK.sub(block, text)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    check = "--check" in args
    paths = [a for a in args if a != "--check"] or ["docs/scenario.md"]
    status = 0
    for p in map(Path, paths):
        text = p.read_text()
        new = render(text)
        if new != text:
            if check:
                print(f"{p}: its key tables differ from the declarations; run "
                      f"python -m subopt.scenario.reference {p}")
                status = 1
            else:
                p.write_text(new)
                print(f"{p}: key tables rewritten")
    return status


if __name__ == "__main__":
    sys.exit(main())
