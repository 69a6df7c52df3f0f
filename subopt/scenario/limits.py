"""The path constraints, from one table: what each limits, in which unit, on which side, how
far inside the NLP holds it, and whether it is soft.

Every reader of a limit reads it here: the NLP (``ocp.problem`` poses them, ``ocp.nlp`` holds
them at every point), the scenario's consistency checks, the metrics' "limit met" verdict,
the sweep's rows and figures, the plots and summary.json. A limit is in SI inside (``lower``,
``upper``: pitch and roll in rad, depth in m); ``shown`` is the one conversion to its unit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import units

#: The hull's states the constraints name (``Model.index``): depth down [m], roll and pitch
#: (Fossen's Euler angles phi, theta) [rad].
DEPTH, ROLL, PITCH = "eta.z_n", "eta.phi", "eta.theta"

#: The names a path constraint can have (``constraints.soft`` takes them).
NAMES = ("pitch", "roll", "depth")

#: How far past its limit a re-simulated value still meets it, in the limit's unit: the NLP
#: holds the limit on its own smoothed model at its points; the re-simulation, between them
#: and on the exact model, may pass it by about this much (docs/solving.md, *Consistency*).
MARGIN = {"deg": 0.05, "m": 0.05}


@dataclass(frozen=True)
class PathLimit:
    """One path constraint: ``lower <= the state <= upper`` at every point of the horizon
    (and of the phase after it, when that is in the NLP)."""

    name: str
    """``pitch``, ``roll`` or ``depth``: its name in messages and in ``constraints.soft``."""
    state: str
    """The NLP state it bounds (``eta.theta``)."""
    unit: str
    """The unit it is shown in (``deg``, ``m``)."""
    lower: float
    """The user's lower limit [SI]; -inf: none."""
    upper: float
    """The user's upper limit [SI]; inf: none."""
    key: str
    """The scenario key that sets it (``optimisation.constraints.pitch_max_deg``)."""
    back_off: float = 0.0
    """How far inside its limits the NLP holds it [SI]."""
    soft: bool = False
    """Held by an exact L1 penalty on a non-negative slack, not as a hard constraint."""

    @property
    def scale(self) -> float:
        """One unit of it in SI: the solver's scale of its rows, and the unit of a violation."""
        return units.to_si(1.0, self.unit)

    @property
    def held(self) -> tuple[float, float]:
        """(lower, upper) as the NLP holds them: ``back_off`` inside the limits."""
        return self.lower + self.back_off, self.upper - self.back_off

    def shown(self, si):
        """An SI value of it in its unit (the one conversion)."""
        return units.from_si(si, self.unit)

    @property
    def limit_shown(self) -> float:
        """The limit a reader is told of, in its unit: the upper one, else the lower."""
        return float(self.shown(self.upper if np.isfinite(self.upper) else self.lower))

    def text(self, upper: bool = True) -> str:
        """``pitch <= 25 deg``: the side ``upper`` (else the lower one) as a reader is told."""
        v = self.upper if upper else self.lower
        return f"{self.name} {'<=' if upper else '>='} {float(self.shown(v)):g} {self.unit}"

    @property
    def margin(self) -> float:
        """``MARGIN`` of its unit, in that unit."""
        return MARGIN[self.unit]

    def met(self, lowest=None, highest=None) -> bool:
        """The one "limit met" verdict: whether a run whose value went from ``lowest`` to
        ``highest`` (in its unit, as the metrics' columns are: ``max_pitch_deg``; None: not
        measured, which meets it) stays within the limits, within ``MARGIN``."""
        m = self.margin
        return ((highest is None or highest <= float(self.shown(self.upper)) + m)
                and (lowest is None or lowest >= float(self.shown(self.lower)) - m))


def path_table(opt) -> tuple[PathLimit, ...]:
    """The path constraints the settings (``Optimisation``) ask for, in the order the NLP holds
    them: pitch <= pitch_max, |roll| <= roll_max, depth_min <= depth <= depth_max."""
    out, b = [], opt.back_off
    soft = set(getattr(opt, "soft", ()) or ())
    key = "optimisation.constraints."
    if opt.pitch_max is not None:
        out.append(PathLimit("pitch", PITCH, "deg", -np.inf, opt.pitch_max, key + "pitch_max_deg",
                             b, "pitch" in soft))
    if opt.roll_max is not None:
        out.append(PathLimit("roll", ROLL, "deg", -opt.roll_max, opt.roll_max,
                             key + "roll_max_deg", b, "roll" in soft))
    depth_max = getattr(opt, "depth_max", None)
    if opt.depth_min is not None or depth_max is not None:
        out.append(PathLimit("depth", DEPTH, "m",
                             -np.inf if opt.depth_min is None else opt.depth_min,
                             np.inf if depth_max is None else depth_max,
                             key + ("depth_min_m" if opt.depth_min is not None else "depth_max_m"),
                             0.0, "depth" in soft))
    return tuple(out)


def limit_of(opt, name: str) -> PathLimit | None:
    """The settings' path constraint ``name`` (``pitch``), None where there is none."""
    return next((p for p in path_table(opt) if p.name == name), None)
