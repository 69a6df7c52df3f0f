"""Each setting declared once: its YAML key, unit, range, choices and one-line doc.

A field of a settings dataclass is declared with ``setting(...)`` (Dymos's
``options.declare``, on the field itself)::

    horizon: float = setting(30.0, key="horizon_s", unit="s", positive=True,
                             doc="control window")

From that one declaration the loader reads and checks the key (``read_declared``), the
command line builds its option (``cli_option``), and ``docs/scenario.md``'s tables are
written (``reference.py``). The default is in SI; the key, its range and the tables are in the
key's unit, converted through ``units``. Dataclasses of the physics layer (``Environment``,
``Smoothing``), which know nothing of YAML, get their declarations in a table beside the
settings (``settings.DECLARED``), of the same ``Key`` objects.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from .. import units
from .yamlio import REQUIRED, Section

#: The kinds of value a key holds.
KINDS = ("number", "integer", "text", "bool", "vector", "numbers", "names")


@dataclass(frozen=True)
class Key:
    """How one field is written in a scenario file."""

    key: str
    """The YAML key, relative to its section; a dotted key is inside a sub-mapping
    (``solver.max_iterations``)."""
    doc: str
    """One line: what it means (the reference's 'meaning' column)."""
    kind: str = "number"
    unit: str | None = None
    """The key's unit as written in the reference (``s``, ``deg``, ``bar``); the field is in
    SI (``units.to_si``)."""
    lo: float | None = None
    """Lowest value, in the key's unit."""
    hi: float | None = None
    positive: bool = False
    """Above zero (a strict lower bound of 0)."""
    nonnegative: bool = False
    """Zero or more."""
    choices: tuple[str, ...] | None = None
    booleans: tuple[str, str] | None = None
    """For a text key: the choices that ``true`` and ``false`` stand for."""
    optional: bool = False
    """May be absent (its field is then None, the default)."""
    cli: tuple[str, ...] = ()
    """The command-line flags of ``solve`` and ``compare`` that override it."""
    default_text: str | None = None
    """The default as the reference shows it, where it is not the field's value."""
    size: int = 3
    """How many numbers a ``vector`` holds, or at most a list of ``numbers``."""
    default: Any = REQUIRED
    """The default, in SI, of a field whose dataclass has none or another (a physics
    parameter set)."""
    required: bool = False
    """The key must be given, whatever the dataclass's default."""
    plausible: tuple | None = None
    """(lowest, highest) plausible value in the key's unit, either None: a value inside the
    range but outside this is accepted with a warning (``implausible``)."""
    implausible: str = ""
    """The question the warning asks of an implausible value (``degrees, not radians?``)."""

    def __post_init__(self):
        assert self.kind in KINDS, self.kind

    # -- reading ------------------------------------------------------------------------
    def read(self, sec: Section, name: str, default: Any) -> Any:
        """The value of key ``name`` in ``sec`` (the last part of ``key``), in SI."""
        if self.kind == "bool":
            return sec.boolean(name, default)
        if self.kind == "vector":
            return sec.vector(name, self.size, default)
        if self.kind == "numbers":
            values = sec.numbers(name, default)
            if values is not default and len(values) > self.size:
                raise sec.error(name, f"expected at most {self.size} numbers, got {len(values)}")
            return values
        if self.kind == "names":
            return sec.names(name, default, self.choices)
        if self.kind == "text":
            raw = sec.raw(name, default)
            if self.booleans is not None and isinstance(raw, bool):
                return self.booleans[0] if raw else self.booleans[1]
            return sec.string(name, default, self.choices)
        if default is not REQUIRED and sec.raw(name, None) is None:
            return default   # absent (or written empty): the default, already in SI
        value = sec.number(name, positive=self.positive, nonnegative=self.nonnegative,
                           lo=self.lo, hi=self.hi)
        if self.kind == "integer":
            if value != int(value):
                raise sec.error(name, f"expected a whole number, got {value:g}")
            return int(value)
        return units.to_si(value, self.unit)

    def check(self, value: float) -> str | None:
        """Why a number (in the key's unit) is out of range, as ``at least``/``at most``, or
        None: the command line's one-line error."""
        if self.kind == "integer" and value != int(value):
            return f"a whole number, got {value:g}"
        lo = 0.0 if (self.positive or self.nonnegative) and self.lo is None else self.lo
        if lo is not None and (value < lo or (self.positive and value <= 0)):
            return f"{'above' if self.positive and lo == 0 else 'at least'} {lo:g}, got {value:g}"
        if self.hi is not None and value > self.hi:
            return f"at most {self.hi:g}, got {value:g}"
        return None

    def implausibility(self, value: float) -> str | None:
        """The warning for a valid value (in the key's unit) outside ``plausible``, or None."""
        if self.plausible is None or value is None:
            return None
        lo, hi = self.plausible
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            return f"{self.key.rsplit('.', 1)[-1]} {value:g}: {self.implausible}"
        return None

    # -- documenting --------------------------------------------------------------------
    def default_shown(self, default: Any) -> str:
        if self.default_text is not None:
            return self.default_text
        if default is None:
            return "none"
        if self.kind == "bool":
            return "true" if default else "false"
        if self.kind == "text":
            return f"`{default}`"
        if self.kind == "names":
            return "[" + ", ".join(default) + "]" if default else "none"
        if self.kind == "numbers" and not default:
            return "none"
        if self.kind == "vector":
            return "[" + ", ".join(f"{units.from_si(v, self.unit):g}" for v in default) + "]"
        return f"{units.from_si(default, self.unit):g}"

    def range_shown(self) -> str:
        if self.kind == "names":
            return "a list of " + ", ".join(f"`{c}`" for c in self.choices)
        if self.choices is not None:
            return ", ".join(f"`{c}`" for c in self.choices)
        if self.kind == "bool":
            return "true, false"
        if self.kind == "text":
            return "text"
        if self.kind == "vector":
            return "[x, y, z]" if self.size == 3 else f"{self.size} numbers"
        if self.kind == "numbers":
            return f"1 to {self.size} numbers"
        lo = f"{self.lo:g}" if self.lo is not None else (
            "> 0" if self.positive else "0" if self.nonnegative else "")
        hi = f"{self.hi:g}" if self.hi is not None else ""
        if self.positive and self.lo is None:
            return lo if not hi else f"> 0, ≤ {hi}"
        if lo and hi:
            return f"{lo} to {hi}"
        return f"≥ {lo}" if lo else (f"≤ {hi}" if hi else "any")


def setting(default: Any = dataclasses.MISSING, *, key: str, doc: str,
            default_factory: Any = dataclasses.MISSING, **declaration: Any):
    """A dataclass field with its declaration (``Key``) in its metadata."""
    meta = {"setting": Key(key=key, doc=doc, **declaration)}
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def declarations(cls, table: dict[str, Key] | None = None) -> dict[str, Key]:
    """Field name -> Key of a dataclass: from its fields' metadata, or from ``table``."""
    if table is not None:
        return dict(table)
    return {f.name: f.metadata["setting"] for f in dataclasses.fields(cls)
            if "setting" in f.metadata}


def field_default(cls, name: str, key: Key | None = None) -> Any:
    """A field's default in SI: its declaration's (``Key.default``), else its dataclass's."""
    if key is not None and (key.required or key.default is not REQUIRED):
        return key.default
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return key.default if key is not None else REQUIRED


class SectionReader:
    """A section and its sub-sections, read key by key; ``finish`` rejects unknown keys in
    each of them once everything (declared and hand-read) has been read."""

    def __init__(self, sec: Section):
        self.sec = sec
        self._subs: dict[str, Section | None] = {}

    def sub(self, path: str) -> Section | None:
        """The sub-section at a dotted path (None if it is absent)."""
        if not path:
            return self.sec
        if path not in self._subs:
            parent_path, _, name = path.rpartition(".")
            parent = self.sub(parent_path)
            self._subs[path] = None if parent is None else parent.section(name, None)
        return self._subs[path]

    def read(self, cls, table: dict[str, Key] | None = None, defaults: Any = None) -> dict:
        """Every declared field of ``cls`` found in the section: field name -> SI value (a
        field whose key is absent takes its default, from ``defaults`` or the dataclass)."""
        out = {}
        for name, k in declarations(cls, table).items():
            path, _, last = k.key.rpartition(".")
            default = (getattr(defaults, name) if defaults is not None
                       else field_default(cls, name, k))
            sec = self.sub(path)
            if sec is None and default is REQUIRED:
                sec = self.require(path)   # a required key in a missing mapping: say which
            out[name] = default if sec is None else k.read(sec, last, default)
        return out

    def expect(self, path: str, *keys: str) -> None:
        """Keys of the sub-section at ``path`` that are read by hand, after the declared ones:
        known from the start, so that a missing declared key is not taken for one of them
        misspelt."""
        sec = self.sub(path)
        if sec is not None:
            sec.known.update(keys)

    def require(self, path: str) -> Section:
        """The sub-section at ``path``, refusing it missing (one line, at its parent)."""
        if self.sub(path) is not None:
            return self._subs[path]
        parent_path, _, name = path.rpartition(".")
        parent = self.sub(parent_path) if parent_path else self.sec
        if parent is None:
            parent = self.require(parent_path)
        self._subs[path] = parent.section(name)
        return self._subs[path]

    def finish(self) -> None:
        for path in sorted(self._subs, key=lambda p: -p.count(".")):
            if self._subs[path] is not None:
                self._subs[path].finish()
        self.sec.finish()


def read_declared(cls, sec: Section | None, table: dict[str, Key] | None = None, **hand: Any):
    """An instance of ``cls`` from a section of its own: every declared key read, the rest of
    the fields given (``hand``), unknown keys refused. None for the section: the defaults."""
    if sec is None:
        return cls(**hand)
    reader = SectionReader(sec)
    values = reader.read(cls, table)
    reader.finish()
    return cls(**values, **hand)


def cli_option(cls, name: str) -> dict:
    """argparse keyword arguments of the option that overrides field ``name``: its type,
    choices and help from the declaration. Ranges are checked by ``check`` after parsing, so
    the error names the flag and the bound in one line."""
    k = declarations(cls)[name]
    doc = k.doc + (f" [{k.unit}]" if k.unit else "") + f" [default: the scenario's {k.key}]"
    if k.kind == "text":
        return {"choices": k.choices, "help": doc}
    return {"type": int if k.kind == "integer" else float, "help": doc, "metavar": "N"}
