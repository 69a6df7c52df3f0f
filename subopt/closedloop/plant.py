"""The plant of a closed loop: the real boat, which is not the controller's model.

It is the full simulation model (CVODES, the simulation's smoothing, every tank dynamic) of the
scenario with its ``plant`` section applied: another vessel or tanks, another initial state,
external forces (``model.DISTURBANCE_INPUTS``), valves that fail, and noise on what is measured.
It advances one control interval at a time (``simulate.Simulator``) under whatever the
controller commands, through its faults.
"""
from __future__ import annotations

import numpy as np

from ..model import build_model
from ..ocp.problem import DEPTH, PITCH, ROLL
from ..scenario.settings import Scenario
from ..simulate import Faulted, SimulationResult, Simulator, scheduled_controls


def plant_scenario(sc: Scenario) -> Scenario:
    """The scenario of the real boat: the plant's vessel, tanks and initial state in place of
    the scenario's, where it gives them."""
    return sc.with_boat(sc.plant)


class Plant:
    """The real boat, advanced interval by interval (``advance``) and measured (``measure``)."""

    def __init__(self, sc: Scenario):
        self.scenario = plant_scenario(sc)
        self.faults = sc.plant.faults
        self.noise = sc.plant.noise
        self.rng = np.random.default_rng(self.noise.seed)
        model = build_model(self.scenario, disturbances=sc.plant.disturbances)
        self.sim = Simulator(self.scenario, model)
        self.held: dict[str, float] = {}
        """The aperture of each stuck valve when it failed."""

    @property
    def t(self) -> float:
        return self.sim.t

    @property
    def running(self) -> bool:
        return self.sim.running

    def advance(self, commanded, until: float) -> str:
        """Integrate to ``until`` under ``commanded`` (None: the scenario's schedules), as the
        faulted valves deliver it."""
        commanded = commanded or scheduled_controls(self.scenario)
        for f in self.faults:   # a stuck valve holds what it was commanded when it failed
            if f.fails == "stuck" and f.control not in self.held and self.t <= f.at <= until:
                i = self.sim.model.control_names.index(f.control)
                side = "right" if f.at <= self.t else "left"
                self.held[f.control] = float(commanded(f.at, side)[i])
        return self.sim.advance(Faulted(commanded, self.faults, self.sim.model.control_names,
                                        self.held), until)

    def state(self, names: list[str]) -> np.ndarray:
        """The true states ``names`` now (SI)."""
        x, m = self.sim.x, self.sim.model
        return np.array([x[m.index(n)] for n in names])

    def measure(self, names: list[str]) -> np.ndarray:
        """The states ``names`` as the controller reads them: depth, roll and pitch with the
        plant's noise (seeded), the others exact."""
        x = self.state(names)
        n = self.noise
        for name, std in ((DEPTH, n.depth), (ROLL, n.roll), (PITCH, n.pitch)):
            if std > 0 and name in names:
                x[names.index(name)] += std * self.rng.standard_normal()
        return x

    def result(self) -> SimulationResult:
        return self.sim.result()


def describe(sc: Scenario) -> str:
    """What ``subopt check`` says of the closed loop: its scheme and how the plant differs."""
    pl, mpc = sc.plant, sc.mpc
    opt = sc.optimisation
    every = mpc.interval or opt.horizon / opt.intervals
    parts = [p for p, on in (("its own vessel", pl.vessel is not None),
                             ("its own tanks", pl.tanks is not None),
                             ("its own initial state", pl.motion is not None)) if on]
    parts += [f"{f.control} {'stuck' if f.fails == 'stuck' else f.fails} at {f.at:g} s"
              for f in pl.faults]
    if pl.disturbances:
        parts.append(f"{len(pl.disturbances)} disturbance(s)")
    if pl.noise != type(pl.noise)():
        parts.append("measurement noise")
    plant = ", ".join(parts) if parts else "the model itself"
    return f"closed loop: {mpc.scheme} every {every:g} s, {mpc.horizon}; plant: {plant}"


def run_plant(sc: Scenario, commanded=None) -> SimulationResult:
    """The plant of ``sc`` under a fixed time table (an open-loop plan, or the scenario's
    schedules if None), over the whole run."""
    p = Plant(sc)
    p.advance(commanded, sc.simulation.duration)
    return p.result()
