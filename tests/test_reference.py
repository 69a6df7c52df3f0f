"""Each setting is declared once: the loader, the command line and docs/scenario.md's tables
are made from the same declaration, so they cannot disagree."""
import dataclasses
from dataclasses import dataclass

import pytest

from subopt import cli, units
from subopt.scenario import reference
from subopt.scenario.declare import SectionReader, cli_option, setting
from subopt.scenario.settings import OPTIONS_ON_THE_COMMAND_LINE, Optimisation, keys_of
from subopt.scenario.yamlio import Document, Section

from .conftest import ROOT


def test_the_reference_tables_are_the_declarations():
    """docs/scenario.md's key tables are written from the declarations
    (``python -m subopt.scenario.reference docs/scenario.md`` rewrites them)."""
    text = (ROOT / "docs" / "scenario.md").read_text()
    assert text.count("<!-- BEGIN generated:") == len(reference.TABLES)
    assert reference.render(text) == text, "run: python -m subopt.scenario.reference"


def test_every_declared_key_is_in_the_reference():
    text = (ROOT / "docs" / "scenario.md").read_text()
    for classes in reference.TABLES.values():
        for cls in classes:
            for k in keys_of(cls).values():
                assert f"| `{k.key}` |" in text, k.key


def test_the_command_line_takes_its_choices_and_ranges_from_the_declaration():
    """--solver's choices are the key's; -N's and --max-iter's ranges are the key's: the
    command line and the file accept the same values (``--max-iter 0`` as ``max_iterations: 0``)."""
    keys = keys_of(Optimisation)
    for name in OPTIONS_ON_THE_COMMAND_LINE:
        opt = cli_option(Optimisation, name)
        if keys[name].kind == "text":
            assert tuple(opt["choices"]) == keys[name].choices
    sub = next(a for a in cli._parser()._actions if a.dest == "command").choices["solve"]
    solver = next(a for a in sub._actions if a.dest == "solver")
    assert tuple(solver.choices) == keys["solver"].choices
    assert keys["max_iterations"].check(0) is None and keys["max_iterations"].lo == 0
    assert keys["intervals"].check(1) == "at least 2, got 1"


def _section(data: dict) -> Section:
    return Section(Document("s.yaml", data, {(): 1}), (), data)


def test_a_new_option_is_one_field():
    """A dataclass field with its declaration is read, converted to SI and range-checked by
    the generic reader, and has its row in a reference table: nothing else to write."""
    @dataclass(frozen=True)
    class Extra:
        limit: float = setting(units.to_si(10.0, "deg"), key="limits.angle_deg", unit="deg", lo=0.0, hi=90.0,
                               doc="an angle")

    r = SectionReader(_section({"limits": {"angle_deg": 45.0}}))
    got = Extra(**r.read(Extra))
    r.finish()
    assert got.limit == pytest.approx(0.7853981633974483)
    assert Extra(**SectionReader(_section({})).read(Extra)).limit == units.to_si(10.0, "deg")
    with pytest.raises(Exception, match=r"limits\.angle_deg: expected a number in \[0.0, 90.0\]"):
        SectionReader(_section({"limits": {"angle_deg": 120}})).read(Extra)
    reference.TABLES["extra"] = [Extra]
    try:
        assert "| `limits.angle_deg` | deg | 10 | 0 to 90 | an angle |" in reference.table("extra")
    finally:
        del reference.TABLES["extra"]


def test_defaults_are_si_through_units():
    """pitch_max is declared in degrees and held in radians: one conversion, in ``units``."""
    import math
    assert Optimisation().pitch_max == pytest.approx(math.radians(25.0), rel=1e-15)
    assert keys_of(Optimisation)["pitch_max"].default_shown(Optimisation().pitch_max) == "25"
    assert dataclasses.fields(Optimisation)  # a dataclass still
