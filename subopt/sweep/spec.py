"""The sweep file (docs/sweeps.md): a base scenario, a job, and what varies; its cases.

The cases are the random samples (seeded) crossed with the grid of every listed value and with
the faults, in that order: case ``i`` is the same case whatever runs it. A varied key is any
scenario key by its dotted path (``motion.initial.depth_m``); each case's scenario is the base
file with that value set, read by the scenario's own loader, so a value out of the key's range
is refused with the key's own message, at the sweep file's line that varies it.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..model import QUASI_STATIC_AIR
from ..physics.hydrodynamics import FORCE_COEFFICIENTS
from ..scenario.load import SHIPPED, read_fault, resolve, scenario_of, shipped
from ..scenario.settings import Fault, Scenario
from ..scenario.yamlio import (Document, Section, check_number, format_path, load_document,
                               suggest)

#: The jobs a sweep runs on each case.
JOBS = ("simulate", "solve", "evaluate", "compare", "mpc")
#: The distributions of a random value: name -> what its value must be.
DISTRIBUTIONS = {"normal": "{mean: M, std: S}", "uniform": "[low, high]"}
#: Where the vessel's coefficients are varied: ``vessel.scaled_coefficients.K_vw``.
COEFFICIENT_PATH = ("vessel", "scaled_coefficients")
#: The shipped sweeps' folder (``subopt sweep sweeps/uncertainty``).
SHIPPED_SWEEPS = SHIPPED / "sweeps"


@dataclass(frozen=True)
class Variable:
    """One varied key: its dotted path in the scenario, and how it varies."""

    path: tuple[str, ...]
    kind: str
    """``normal``, ``uniform`` (random, one draw per sample), ``grid`` (every value)."""
    values: tuple
    """normal: (mean, std); uniform: (low, high); grid: the values (numbers, or lists of
    numbers for a key whose value is a list: a valve's bounds)."""
    line: int | None = None

    @property
    def name(self) -> str:
        return ".".join(self.path)

    @property
    def random(self) -> bool:
        return self.kind != "grid"


@dataclass(frozen=True)
class Case:
    """One case: its values (by dotted path), its fault, the job run on it, its id and its
    key."""

    id: int
    values: dict[str, float | tuple[float, ...]]
    fault: Fault | None
    job: str
    key: str
    """A hash of everything the case's result depends on: ``--resume`` skips the cases whose
    key is in the results."""

    @property
    def fault_text(self) -> str:
        f = self.fault
        return "none" if f is None else f"{f.control} {f.fails} at {f.at:g} s"


@dataclass(frozen=True)
class Sweep:
    name: str
    source: str
    """The sweep file, as the user named it."""
    scenario_path: Path
    """The base scenario's file."""
    jobs: tuple[str, ...]
    """The jobs run on every case (``job: [evaluate, solve]``: a row of each per case)."""
    plan: str
    """For ``evaluate`` and ``mpc``: ``nominal`` (the base scenario's optimum) or a results
    folder of ``subopt solve``."""
    samples: int
    seed: int
    variables: tuple[Variable, ...]
    faults: tuple[Fault | None, ...]
    base: Scenario = field(repr=False)
    doc: Document = field(repr=False)
    """The base scenario's parsed file: each case changes a copy of its data."""
    lines: dict = field(default_factory=dict, repr=False)

    @property
    def parameters(self) -> tuple[str, ...]:
        """What the model takes as inputs rather than numbers (``model_parameters``): the
        varied force coefficients, and the shut tanks' air (which the initial depth sets), so
        that cases which differ only in them share one build."""
        return tuple(v.path[2] for v in self.variables
                     if v.path[:2] == COEFFICIENT_PATH and len(v.path) == 3
                     and v.path[2] in FORCE_COEFFICIENTS) + (QUASI_STATIC_AIR,)

    @property
    def model_base(self) -> Scenario:
        """The base scenario with the sweep's model inputs (``parameters``): what a worker
        solves and builds once."""
        return dataclasses.replace(self.base, model_parameters=self.parameters)

    def error(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, self.source, self.lines.get(key), key)

    def draws(self) -> dict[str, np.ndarray]:
        """Each random value's draws, one per sample, in the file's order of the values."""
        rng = np.random.default_rng(self.seed)
        return {v.name: _draw(rng, v, self.samples) for v in self.variables if v.random}

    def cases(self) -> list[Case]:
        """Every case, in order: samples x grid x faults x jobs."""
        rand = [v for v in self.variables if v.random]
        grid = [v for v in self.variables if not v.random]
        draws = self.draws()
        n_samples = self.samples if rand else 1
        digest = _file_digest(self.scenario_path)
        out = []
        for s in range(n_samples):
            for point in itertools.product(*[g.values for g in grid]):
                values = {v.name: float(draws[v.name][s]) for v in rand}
                values.update({g.name: x for g, x in zip(grid, point)})
                for fault in self.faults:
                    for job in self.jobs:
                        out.append(Case(len(out), values, fault, job,
                                        _case_key(digest, job, self.plan, values, fault)))
        return out

    def scenario(self, case: Case) -> Scenario:
        """The case's scenario: the base file's data with the case's values (and its fault in
        ``plant.faults``), read by the scenario loader; the varied coefficients as model
        inputs."""
        try:
            sc = self._scenario_with(case.values, case.fault)
        except ScenarioError as exc:
            key = next((n for n in case.values if exc.key and exc.key.startswith(n)), None)
            where = f"vary.{key}" if key else "faults" if case.fault else "scenario"
            raise self.error(where, f"case {case.id} ({describe(case)}): the scenario refuses "
                             f"it: {exc.key + ': ' if exc.key else ''}{exc.message}") from None
        return dataclasses.replace(sc, model_parameters=self.parameters)

    def _scenario_with(self, values: dict, fault: Fault | None) -> Scenario:
        """The base file's data with ``values`` set (and ``fault`` in ``plant.faults``), read
        by the scenario loader; its errors as the loader raises them."""
        data = copy.deepcopy(self.doc.data)
        for name, value in values.items():
            set_key(data, tuple(name.split(".")), value)
        if fault is not None:
            plant = data.setdefault("plant", {})
            plant["faults"] = list(plant.get("faults") or []) + [_fault_data(fault)]
        return scenario_of(Document(self.doc.file, data, self.doc.lines), self.scenario_path)

    def resolved(self) -> dict:
        """The sweep as resolved (sweep.json): every setting, the variables and the faults."""
        return {"name": self.name, "source": self.source, "scenario": str(self.scenario_path),
                "jobs": list(self.jobs), "plan": self.plan, "samples": self.samples, "seed": self.seed,
                "vary": {v.name: {"kind": v.kind, "values": list(v.values)}
                         for v in self.variables},
                "faults": [None if f is None else dataclasses.asdict(f) for f in self.faults],
                "model_parameters": list(self.parameters)}


def describe_sweep(sweep: Sweep) -> str:
    """What ``subopt sweep --check`` says: the cases and how they are made."""
    n = len(sweep.cases())
    grid = 1
    for v in sweep.variables:
        grid *= len(v.values) if not v.random else 1
    parts = [f"{sweep.samples} samples" if any(v.random for v in sweep.variables) else None,
             f"{grid} grid points" if grid > 1 else None,
             f"{len(sweep.faults)} fault entries" if len(sweep.faults) > 1 else None,
             f"{len(sweep.jobs)} jobs" if len(sweep.jobs) > 1 else None]
    made = " x ".join(p for p in parts if p) or "one case"
    inputs = [c for c in sweep.parameters if c != QUASI_STATIC_AIR]
    return (f"sweep '{sweep.name}' of {sweep.scenario_path.name}: {n} cases ({made}); jobs "
            f"{', '.join(sweep.jobs)}; varied: "
            + (", ".join(v.name for v in sweep.variables) or "nothing")
            + (f"; model inputs: {', '.join(inputs)}" if inputs else ""))


def describe(case: Case) -> str:
    """The case in a few words: its values and its fault."""
    parts = [f"{k.rsplit('.', 1)[-1]}={_text(v)}" for k, v in case.values.items()]
    if case.fault is not None:
        parts.append(case.fault_text)
    return ", ".join(parts) or "the base scenario"


def _text(v) -> str:
    return f"[{', '.join(f'{x:.4g}' for x in v)}]" if isinstance(v, tuple) else f"{v:.4g}"


def _draw(rng: np.random.Generator, v: Variable, n: int) -> np.ndarray:
    if v.kind == "normal":
        return rng.normal(v.values[0], v.values[1], n)
    return rng.uniform(v.values[0], v.values[1], n)


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _case_key(digest: str, job: str, plan: str, values: dict, fault: Fault | None) -> str:
    text = json.dumps({"scenario": digest, "job": job, "plan": plan,
                       "values": {k: repr(v) for k, v in sorted(values.items())},
                       "fault": None if fault is None else dataclasses.asdict(fault)},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _fault_data(f: Fault) -> dict:
    return {"tank": f.tank, "valve": f.valve, "fails": f.fails, "at_s": f.at}


def set_key(data: dict, path: tuple, value) -> None:
    """Set a dotted key in the scenario's data (a list-valued key's value given as a tuple),
    making the mappings on the way, through a list by its index (an int in ``path``); a vessel
    given by its file name becomes ``{file: NAME, ...}`` (the loader's form of a changed
    vessel). A path through a value, or past a list's end, is a KeyError naming it."""
    node = data
    for i, key in enumerate(path[:-1]):
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise KeyError(format_path(path[:i + 1]))
            node = node[key]
            continue
        child = node.get(key) if isinstance(node, dict) else None
        if i == 0 and key == "vessel" and isinstance(child, str):
            child = node[key] = {"file": child}
        if child is None:
            child = node[key] = {}
        if not isinstance(child, (dict, list)):
            raise KeyError(format_path(path[:i + 1]))
        node = child
    if isinstance(path[-1], int) or not isinstance(node, dict):
        raise KeyError(format_path(path))
    node[path[-1]] = list(value) if isinstance(value, tuple) else value


# -- reading the file -------------------------------------------------------------------------

def find_sweep(path: str | Path) -> str | Path:
    """The sweep file: the path, or a shipped sweep by name (``sweeps/uncertainty``)."""
    if Path(path).exists():
        return path
    name = str(path).removeprefix("sweeps/")
    found = shipped(name, SHIPPED_SWEEPS)
    return found if found is not None else path


def read_head(path: str | Path, what: str) -> tuple:
    """A sweep's (or an envelope's: ``what``) file and its base scenario: (its top section,
    its name, the base's resolved path, parsed file and scenario). The base is a path relative
    to the file, or a shipped scenario's name."""
    doc = load_document(path)
    top = Section(doc, (), doc.data)
    name = top.string("name", Path(path).stem)
    top.string("description", "")
    ref = top.string("scenario")
    base_path = Path(ref) if Path(ref).is_absolute() else Path(path).parent / ref
    if not base_path.exists():
        base_path = Path(resolve(ref))
    if not base_path.exists():
        raise top.error("scenario", f"no such scenario file {base_path} (a path relative to "
                                    f"the {what} file, or a shipped scenario's name)")
    base_path = base_path.resolve()   # the workers' working folder may be another
    base_doc = load_document(base_path)
    return top, name, base_path, base_doc, scenario_of(base_doc, base_path)


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every problem is one ``file:line: key`` ScenarioError."""
    path = find_sweep(path)
    top, name, base_path, base_doc, base = read_head(path, "sweep")
    doc = top.doc
    jobs = _read_jobs(top)
    plan = top.string("plan", "nominal")
    if top.value.get("plan") is not None and not {"evaluate", "mpc"} & set(jobs):
        raise top.error("plan", "only evaluate and mpc apply a plan: expected no 'plan'")
    if plan != "nominal":
        folder = Path(plan) if Path(plan).is_absolute() else Path(path).parent / plan
        if not (folder / "controls.csv").is_file():
            raise top.error("plan", f"expected 'nominal' or a results folder of subopt solve "
                                    f"(with controls.csv), got {plan!r}")
        plan = str(folder)
    needs = [j for j in jobs if j != "simulate"]
    if needs and not base.optimisation.valves:
        raise top.error("job", f"job {needs[0]!r} needs the scenario's optimisation section "
                               f"({base.source} has none): expected simulate")
    samples = int(top.number("samples", 0, nonnegative=True))
    if samples != top.value.get("samples", 0):
        raise top.error("samples", f"expected a whole number, got {top.value.get('samples')!r}")
    seed = int(top.number("seed", 0, nonnegative=True))
    variables = tuple(_read_vary(top.section("vary", None)))
    if any(v.random for v in variables) and samples < 1:
        raise top.error("samples", "random values (normal, uniform) need a number of samples: "
                                   "expected samples >= 1")
    if samples and not any(v.random for v in variables):
        raise top.error("samples", "no value is random (normal, uniform): expected no "
                                   "'samples', or a random value under vary")
    names = [t.name for t in base.tanks]
    faults = tuple(_read_faults(top, names))
    if "compare" in jobs and any(f is not None for f in faults):
        raise top.error("faults", "compare runs the scenario's own boat, without faults: "
                                  "expected only 'none', or the jobs solve and evaluate")
    opt = base.optimisation
    replans = [j for j in jobs if j in ("solve", "mpc")]
    if replans and opt.robust is not None:
        raise top.error("job", f"job {replans[0]!r} plans each case for its own boat: expected "
                               f"a base scenario without optimisation.robust ({base.source}); "
                               "evaluate applies its robust plan to every case")
    planned = [j for j in jobs if j != "simulate"]
    if planned and opt.actuators:
        raise top.error("job", f"job {planned[0]!r} plans or applies the valves only: expected "
                               f"a base scenario without optimisation.actuators ({base.source})")
    if replans and opt.after_horizon == "constrain":
        raise top.error("job", f"job {replans[0]!r} re-plans the horizon on one NLP: expected "
                               f"after_horizon: simulate in {base.source}")
    if "mpc" in jobs and plan != "nominal":
        raise top.error("plan", "the closed loop starts from the nominal optimum: expected "
                                "plan: nominal with job mpc")
    top.finish()
    sweep = Sweep(name=name, source=doc.file, scenario_path=base_path, jobs=jobs, plan=plan,
                  samples=samples, seed=seed, variables=variables, faults=faults, base=base,
                  doc=base_doc, lines={format_path(p): n for p, n in doc.lines.items()})
    _check_paths(sweep)
    return sweep


def _read_jobs(top: Section) -> tuple[str, ...]:
    raw = top.raw("job")
    items = raw if isinstance(raw, list) else [raw]
    if not items:
        raise top.error("job", f"expected a job or a list of jobs of: {', '.join(JOBS)}")
    out = []
    for i, j in enumerate(items):
        where = ("job", i) if isinstance(raw, list) else ("job",)
        if not isinstance(j, str) or j not in JOBS:
            raise top.doc.error(where, f"expected one of {', '.join(map(repr, JOBS))}, got "
                                       f"{j!r}{suggest(str(j), JOBS)}")
        if j in out:
            raise top.doc.error(where, f"job {j!r} is listed twice")
        out.append(j)
    return tuple(out)


def _read_vary(sec: Section | None) -> list[Variable]:
    if sec is None:
        return []
    out = []
    for key, value in sec.value.items():
        sec.known.add(key)
        path = tuple(key.split("."))
        line = sec.doc.line(sec.path + (key,))
        where = sec.path + (key,)
        if isinstance(value, list):
            if not value:
                raise sec.error(key, "expected a list of at least one value (a grid)")
            vals = tuple(_grid_value(sec, where + (i,), v) for i, v in enumerate(value))
            if len({isinstance(v, tuple) for v in vals}) > 1:
                raise sec.error(key, "expected a grid of numbers or a grid of lists, not both")
            out.append(Variable(path, "grid", vals, line))
        elif isinstance(value, dict):
            if len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
                raise sec.error(key, "expected one distribution, " + " or ".join(
                    f"{{{k}: {v}}}" for k, v in DISTRIBUTIONS.items()) + ", or a list of values")
            kind, spec = next(iter(value.items()))
            out.append(Variable(path, kind, _read_distribution(sec, where + (kind,), kind, spec),
                                line))
        else:
            out.append(Variable(path, "grid", (_number(sec, where, value),), line))
    return out


def _number(sec: Section, path, value) -> float:
    return check_number(sec.doc, path, value)


def _grid_value(sec: Section, path, value):
    """A grid's value: a number, or a list of numbers (a key whose value is a list)."""
    if isinstance(value, list):
        if not value:
            raise sec.doc.error(path, "expected a number or a list of numbers, got an empty list")
        return tuple(_number(sec, path + (i,), x) for i, x in enumerate(value))
    return _number(sec, path, value)


def _read_distribution(sec: Section, path, kind: str, spec) -> tuple[float, float]:
    if kind == "normal":
        s = sec.sub(path, spec, "a mapping {mean: M, std: S}")
        mean, std = s.number("mean"), s.number("std", nonnegative=True)
        s.finish()
        return mean, std
    if not isinstance(spec, list) or len(spec) != 2:
        raise sec.doc.error(path, "expected [low, high]")
    lo, hi = (_number(sec, path + (i,), v) for i, v in enumerate(spec))
    if hi <= lo:
        raise sec.doc.error(path, f"expected low < high, got [{lo:g}, {hi:g}]")
    return lo, hi


def _read_faults(top: Section, names: list[str]) -> list[Fault | None]:
    items = top.items("faults", [])
    if not items:
        return [None]
    out = []
    for p, v in items:
        if v == "none" or v is None:
            out.append(None)
        else:
            out.append(read_fault(top.sub(p, v, "'none' or a fault {tank, valve, fails, at_s}"),
                                  names))
    return out


def _check_paths(sweep: Sweep) -> None:
    """Every varied path is a key of the scenario, and every value of a grid and the smallest
    and largest draw of a random value are ones the key takes (a key's valid values are an
    interval): tried on the scenario before any work."""
    draws = sweep.draws()
    for v in sweep.variables:
        probe = v.values if v.kind == "grid" else (float(draws[v.name].min()),
                                                   float(draws[v.name].max()))
        for x in probe:
            case = Case(-1, {v.name: x}, None, "", "")
            try:
                sweep._scenario_with(case.values, None)
            except KeyError as exc:
                raise sweep.error(f"vary.{v.name}", f"{exc.args[0]} is a value, not a section "
                                  "of keys: expected the dotted path of a scenario key") from None
            except ScenarioError as exc:
                got = exc.message if not exc.key else f"{exc.key}: {exc.message}"
                drawn = "" if v.kind == "grid" else (
                    f" (a draw of {v.kind} {list(v.values)}; narrow it, or fewer samples)")
                raise sweep.error(f"vary.{v.name}", f"the scenario refuses {describe(case)}"
                                  f"{drawn}: {got}") from None
