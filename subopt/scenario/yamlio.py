"""YAML loading that remembers where every key came from, and typed readers of its values.

PyYAML's composer gives every node a ``start_mark`` (line, column). The tree is converted to
plain Python values while a side table records the line of each key path, so that any
validation error can say ``file:line: key.path: expected ..., got ...``.
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import math
import re
from pathlib import Path
from typing import Any, Callable, Iterable

import yaml

from ..errors import ScenarioError

Path_ = tuple  # a key path: ("tanks", 1, "bottle", "pressure_bar")

REQUIRED = object()
_NUMBER_TEXT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def format_path(path: Path_) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


class Document:
    """A parsed YAML file: its plain values and the line of every key path."""

    def __init__(self, file: str, data: Any, lines: dict):
        self.file, self.data, self.lines = file, data, lines

    def line(self, path: Path_) -> int | None:
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), None)

    def error(self, path: Path_, message: str) -> ScenarioError:
        return ScenarioError(message, self.file, self.line(path), format_path(path) or None)


def _convert(node: yaml.Node, path: Path_, lines: dict, doc_file: str) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise ScenarioError("mapping keys must be plain names", doc_file,
                                    knode.start_mark.line + 1, format_path(path) or None)
            key = str(_scalar(knode))
            if key in out:
                raise ScenarioError(f"duplicate key {key!r}", doc_file, knode.start_mark.line + 1,
                                    format_path(path + (key,)))
            out[key] = _convert(vnode, path + (key,), lines, doc_file)
            lines[path + (key,)] = knode.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(v, path + (i,), lines, doc_file) for i, v in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.ScalarNode) -> Any:
    return yaml.SafeLoader("").construct_scalar(node) if node.tag == "tag:yaml.org,2002:str" \
        else yaml.SafeLoader("").construct_object(node)


#: Parsed files by (the name shown, a hash of their bytes): a sweep reads its vessel file once
#: per case (75 ms a parse of the default boat's, 20 us a hash). Keyed by the content, not the
#: modification time (whose clock is coarse: two writes within a few ms share it). Each caller
#: gets its own copy.
_PARSED: dict = {}


def load_document(path: str | Path, shown_as: str | None = None, hint: str = "") -> Document:
    """Read and parse a YAML file; every failure is a one-line ScenarioError (``hint``: what
    else the user could have meant, for a missing file). Unchanged bytes are parsed once."""
    shown = shown_as or str(path)
    try:
        key = (shown, hashlib.sha256(Path(path).read_bytes()).hexdigest())
    except OSError:   # a missing file, a folder: _parse says which
        key = None
    if key in _PARSED:
        data, lines = _PARSED[key]
        return Document(shown, copy.deepcopy(data), dict(lines))
    doc = _parse(path, shown, hint)
    if key is not None:
        _PARSED[key] = (copy.deepcopy(doc.data), dict(doc.lines))
        while len(_PARSED) > 64:   # the oldest out
            _PARSED.pop(next(iter(_PARSED)))
    return doc


def _parse(path: str | Path, shown: str, hint: str) -> Document:
    p = Path(path)
    if p.is_dir():
        raise ScenarioError("is a directory, expected a YAML scenario file", shown)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError("no such file" + hint, shown) from None
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc.strerror or exc}", shown) from None
    if b"\x00" in raw:
        raise ScenarioError("is a binary file, expected YAML text", shown)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"is not UTF-8 text (byte {exc.start})", shown) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise ScenarioError(f"not valid YAML: {exc.problem or exc.context}", shown, line) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"not valid YAML: {exc}", shown) from None
    if node is None:
        raise ScenarioError("is empty, expected a mapping of scenario keys", shown)
    lines: dict = {}
    try:
        data = _convert(node, (), lines, shown)
    except ScenarioError:
        raise
    except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
        raise ScenarioError(f"not valid YAML: {exc}", shown) from None
    if not isinstance(data, dict):
        raise ScenarioError(f"expected a mapping of keys at the top, got {_kind(data)}", shown, 1)
    return Document(shown, data, lines)


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def suggest(key: str, allowed: Iterable[str]) -> str:
    close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


class Section:
    """A mapping inside a Document, read key by key with typed accessors.

    Every accessor records the key as known; ``finish()`` rejects the keys nobody asked for.
    """

    def __init__(self, doc: Document, path: Path_, value: Any, what: str = "a mapping"):
        if not isinstance(value, dict):
            raise doc.error(path, f"expected {what}, got {_kind(value)}")
        self.doc, self.path, self.value = doc, path, value
        self.known: set[str] = set()

    # -- plumbing -------------------------------------------------------------------------
    def error(self, key: str | int | None, message: str) -> ScenarioError:
        return self.doc.error(self.path + ((key,) if key is not None else ()), message)

    def has(self, key: str) -> bool:
        self.known.add(key)
        return key in self.value

    def raw(self, key: str, default: Any = REQUIRED) -> Any:
        self.known.add(key)
        if key not in self.value or self.value[key] is None:
            if default is REQUIRED and key not in self.value:
                # a misspelt required key is better reported where the user wrote it
                strangers = [k for k in self.value if k not in self.known]
                close = difflib.get_close_matches(key, strangers, n=1, cutoff=0.6)
                if close:
                    raise self.error(close[0], f"unknown key (did you mean {key!r}?)")
            if default is REQUIRED:
                raise self.error(None, f"missing required key {key!r}") if key not in self.value \
                    else self.error(key, "expected a value, got nothing")
            return default
        return self.value[key]

    def finish(self) -> None:
        for key in self.value:
            if key not in self.known:
                raise self.error(key, f"unknown key{suggest(key, self.known)}; "
                                      f"expected one of: {', '.join(sorted(self.known))}")

    # -- typed accessors ------------------------------------------------------------------
    def number(self, key: str, default: Any = REQUIRED, *, positive: bool = False,
               nonnegative: bool = False, lo: float | None = None, hi: float | None = None) -> float:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        return check_number(self.doc, self.path + (key,), value, positive=positive,
                            nonnegative=nonnegative, lo=lo, hi=hi)

    def string(self, key: str, default: Any = REQUIRED, choices: Iterable[str] | None = None) -> str:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"expected a text, got {_kind(value)}")
        if choices is not None and value not in choices:
            choices = list(choices)
            raise self.error(key, f"expected one of {', '.join(map(repr, choices))}, got "
                                  f"{value!r}{suggest(value, choices)}")
        return value

    def boolean(self, key: str, default: Any = REQUIRED) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {_kind(value)}")
        return value

    def vector(self, key: str, n: int, default: Any = REQUIRED) -> tuple[float, ...]:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        if not isinstance(value, list) or len(value) != n:
            raise self.error(key, f"expected a list of {n} numbers, got {_kind(value)}")
        return tuple(check_number(self.doc, self.path + (key, i), v) for i, v in enumerate(value))

    def numbers(self, key: str, default: Any = REQUIRED, *, min_len: int = 1,
                **checks: Any) -> tuple[float, ...]:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        if not isinstance(value, list) or len(value) < min_len:
            raise self.error(key, f"expected a list of at least {min_len} number(s), got {_kind(value)}")
        return tuple(check_number(self.doc, self.path + (key, i), v, **checks)
                     for i, v in enumerate(value))

    def names(self, key: str, default: Any = REQUIRED,
              choices: Iterable[str] | None = None) -> tuple[str, ...]:
        """A list of texts, each one of ``choices`` (one text alone stands for a list of it);
        none twice."""
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list):
            raise self.error(key, f"expected a list of texts, got {_kind(value)}")
        out = []
        for i, v in enumerate(items):
            where = Section(self.doc, self.path + (key,), {i: v})
            name = where.string(i, choices=choices)
            if name in out:
                raise where.error(i, f"expected each name once, got {name!r} twice")
            out.append(name)
        return tuple(out)

    def section(self, key: str, default: Any = REQUIRED) -> "Section | None":
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return None if value is None else Section(self.doc, self.path + (key,), value)
        return Section(self.doc, self.path + (key,), value)

    def items(self, key: str, default: Any = REQUIRED) -> list[tuple[Path_, Any]]:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return []
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {_kind(value)}")
        return [(self.path + (key, i), v) for i, v in enumerate(value)]

    def sub(self, path: Path_, value: Any, what: str = "a mapping") -> "Section":
        return Section(self.doc, path, value, what)

    def each(self, key: str, build: Callable[["Section"], Any], default: Any = REQUIRED) -> list:
        return [build(Section(self.doc, p, v)) for p, v in self.items(key, default)]


def check_number(doc: Document, path: Path_, value: Any, *, positive: bool = False,
                 nonnegative: bool = False, lo: float | None = None, hi: float | None = None) -> float:
    adjective = "positive " if positive else "non-negative " if nonnegative else ""
    # YAML 1.1 reads 1e-3 (no dot) as text: accept text that is plainly a decimal number.
    if isinstance(value, str) and _NUMBER_TEXT.match(value.strip()):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise doc.error(path, f"expected a {adjective}number, got {_kind(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise doc.error(path, f"expected a finite {adjective}number, got {value!r}")
    if (positive and x <= 0) or (nonnegative and x < 0):
        raise doc.error(path, f"expected a {adjective}number, got {value!r}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        # the range as the key has it: a positive key's lower end is 0 (excluded), not -inf
        low = lo if lo is not None else 0.0 if (positive or nonnegative) else None
        if low is not None and hi is not None:
            rng = f"in ({low}, {hi}]" if positive and lo is None else f"in [{low}, {hi}]"
        else:
            rng = f"at least {low}" if low is not None else f"at most {hi}"
        raise doc.error(path, f"expected a {adjective}number {rng}, got {value!r}")
    return x
