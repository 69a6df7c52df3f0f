"""The envelope file (docs/envelopes.md): a base scenario with a casualty and its recovery, the
casualty's size left free, two axes, the procedures, and the tolerance of the boundary.

Each axis point's scenario is the base file with the axes' values and a size set, read by the
scenario's own loader (as a sweep's case is), so a value the scenario refuses is refused with
its own message, at the envelope file's line that asks for it.
"""
from __future__ import annotations

import copy
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..scenario.load import SHIPPED, scenario_of, shipped
from ..scenario.settings import PROCEDURES, Scenario
from ..scenario.yamlio import Document, Section, format_path
from ..sweep.spec import read_head, set_key

#: The shipped envelopes' folder (``subopt envelope envelopes/flooding``).
SHIPPED_ENVELOPES = SHIPPED / "envelopes"
_INDEX = re.compile(r"^(?P<key>[^\[\]]+)\[(?P<i>\d+)\]$")


@dataclass(frozen=True)
class Axis:
    """One axis: a scenario key by its dotted path, and its values in the key's unit."""

    key: str
    values: tuple[float, ...]

    @property
    def name(self) -> str:
        """Its column: the key's last name (``depth_m``)."""
        return self.key.rsplit(".", 1)[-1]


@dataclass(frozen=True)
class Envelope:
    name: str
    source: str
    """The envelope file, as the user named it."""
    scenario_path: Path
    size_key: str
    """The casualty's size, by its path (``casualty[0].flooding.breach.area_m2``)."""
    size_range: tuple[float, float]
    """Where the boundary is sought, in the key's unit."""
    tolerance: float
    """The width of the bracket the boundary is found in, in the key's unit."""
    axes: tuple[Axis, Axis]
    """Rows (the first: one task per value, warm-started along the second) and columns."""
    procedures: tuple[str, ...]
    base: Scenario = field(repr=False)
    doc: Document = field(repr=False)
    lines: dict = field(default_factory=dict, repr=False)

    @property
    def size_name(self) -> str:
        return self.size_key.rsplit(".", 1)[-1]

    @property
    def base_size(self) -> float:
        """The size the base file gives (its own casualty), in the key's unit."""
        return float(_get(self.doc.data, parse_path(self.size_key)))

    def error(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, self.source, self.lines.get(key), key)

    def scenario(self, procedure: str, point: tuple[float, float], size: float) -> Scenario:
        """The scenario at an axis point with a casualty of ``size``, recovered by
        ``procedure``."""
        data = copy.deepcopy(self.doc.data)
        for axis, value in zip(self.axes, point):
            set_key(data, parse_path(axis.key), float(value))
        set_key(data, parse_path(self.size_key), float(size))
        data["recovery"] = dict(data["recovery"], procedure=procedure)
        return scenario_of(Document(self.doc.file, data, self.doc.lines), self.scenario_path)

    def tasks(self) -> list[tuple[str, int]]:
        """(procedure, row) of every task: one per procedure and value of the first axis."""
        return [(p, i) for p in self.procedures for i in range(len(self.axes[0].values))]

    def task_key(self, procedure: str, row: int) -> str:
        """A hash of all a task's result depends on: ``--resume`` skips the tasks in the folder."""
        text = json.dumps({"scenario": hashlib.sha256(self.scenario_path.read_bytes()).hexdigest(),
                           "procedure": procedure, "row": [self.axes[0].key,
                                                           self.axes[0].values[row]],
                           "columns": [self.axes[1].key, list(self.axes[1].values)],
                           "size": [self.size_key, list(self.size_range), self.tolerance]},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def resolved(self) -> dict:
        return {"name": self.name, "source": self.source, "scenario": str(self.scenario_path),
                "size": {"key": self.size_key, "range": list(self.size_range),
                         "tolerance": self.tolerance, "base": self.base_size},
                "axes": {a.key: list(a.values) for a in self.axes},
                "procedures": list(self.procedures)}


def describe_envelope(env: Envelope) -> str:
    """What ``subopt envelope --check`` says."""
    a, b = env.axes
    return (f"envelope '{env.name}' of {env.scenario_path.name}: the largest recoverable "
            f"{env.size_name} in [{env.size_range[0]:g}, {env.size_range[1]:g}] to "
            f"{env.tolerance:g}, at {len(a.values)} x {len(b.values)} points ({a.name} x "
            f"{b.name}), procedures {', '.join(env.procedures)}: {len(env.tasks())} tasks")


def parse_path(key: str) -> tuple:
    """``casualty[0].flooding.breach.area_m2`` -> ("casualty", 0, "flooding", ...)."""
    out: list = []
    for part in key.split("."):
        m = _INDEX.match(part)
        out += [m.group("key"), int(m.group("i"))] if m else [part]
    return tuple(out)


def _get(data, path: tuple):
    node = data
    for p in path:
        node = node[p]
    return node


# -- reading the file -------------------------------------------------------------------------

def find_envelope(path: str | Path) -> str | Path:
    """The envelope file: the path, or a shipped envelope by name (``envelopes/flooding``)."""
    if Path(path).exists():
        return path
    found = shipped(str(path).removeprefix("envelopes/"), SHIPPED_ENVELOPES)
    return found if found is not None else path


def load_envelope(path: str | Path) -> Envelope:
    """Read and check an envelope file; every problem is one ``file:line: key`` ScenarioError."""
    path = find_envelope(path)
    top, name, base_path, base_doc, base = read_head(path, "envelope")
    doc = top.doc
    if base.recovery is None:
        raise top.error("scenario", f"{base.source} has no recovery: section: expected a "
                                    "scenario with a casualty and its recovery")
    size = top.section("size")
    size_key = size.string("key")
    rng = size.numbers("range", min_len=2)
    if len(rng) != 2 or rng[1] <= rng[0]:
        raise size.error("range", f"expected [low, high] with low < high, got {list(rng)}")
    lo, hi = rng
    tolerance = size.number("tolerance", positive=True)
    if tolerance >= hi - lo:
        raise size.error("tolerance", f"expected less than the range's width ({hi - lo:g})")
    size.finish()
    axes = _read_axes(top.section("axes"))
    procedures = top.names("procedures", ("standard", "optimal"), choices=PROCEDURES)
    top.finish()
    env = Envelope(name=name, source=doc.file, scenario_path=base_path, size_key=size_key,
                   size_range=(lo, hi), tolerance=tolerance, axes=axes, procedures=procedures,
                   base=base, doc=base_doc, lines={format_path(p): n for p, n in doc.lines.items()})
    _check_keys(env)
    return env


def _read_axes(sec: Section) -> tuple[Axis, Axis]:
    if len(sec.value) != 2:
        raise sec.error(None, f"expected two axes (a scenario key each), got {len(sec.value)}")
    out = []
    for key, value in sec.value.items():
        sec.known.add(key)
        if isinstance(value, list):
            vals = sec.numbers(key, min_len=2)
        else:
            spec = sec.section(key)
            rng = spec.numbers("range", min_len=2)
            if len(rng) != 2 or rng[1] <= rng[0]:
                raise spec.error("range", f"expected [low, high] with low < high, got {list(rng)}")
            lo, hi = rng
            count = spec.number("count", positive=True)
            if count != int(count) or count < 2:
                raise spec.error("count", f"expected a whole number of at least 2, got {count:g}")
            spec.finish()
            vals = tuple(float(v) for v in np.linspace(lo, hi, int(count)))
        if any(b <= a for a, b in zip(vals, vals[1:])):
            raise sec.error(key, "expected increasing values")
        out.append(Axis(key, tuple(vals)))
    return out[0], out[1]


def _check_keys(env: Envelope) -> None:
    """The size's key and every axis value at its ends are ones the scenario takes, for every
    procedure: tried before any work."""
    a, b = env.axes
    probes = [("size.key", (a.values[0], b.values[0]), s) for s in env.size_range]
    probes += [(f"axes.{ax.key}", point, env.size_range[0]) for ax, points in (
        (a, [(a.values[0], b.values[0]), (a.values[-1], b.values[0])]),
        (b, [(a.values[0], b.values[-1])])) for point in points]
    try:
        _get(env.doc.data, parse_path(env.size_key))
    except (KeyError, IndexError, TypeError):
        raise env.error("size.key", f"{env.size_key}: not a key of {env.base.source}: expected "
                        "the casualty's size by its path (casualty[0].flooding.breach.area_m2)")
    for where, point, size in probes:
        for procedure in env.procedures:
            try:
                env.scenario(procedure, point, size)
            except KeyError as exc:
                raise env.error(where, f"{exc.args[0]} is a value, not a section of keys: "
                                "expected the dotted path of a scenario key") from None
            except ScenarioError as exc:
                got = exc.message if not exc.key else f"{exc.key}: {exc.message}"
                raise env.error(where, f"the scenario refuses {a.name}={point[0]:g}, "
                                f"{b.name}={point[1]:g}, {env.size_name}={size:g} "
                                f"({procedure}): {got}") from None
