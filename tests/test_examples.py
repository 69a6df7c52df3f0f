"""The README's Python example runs as written, and prints what its comments say."""
import contextlib
import io
import os
import re

import pytest

from .conftest import ROOT

pytestmark = pytest.mark.slow


def readme_block(marker: str) -> str:
    """The fenced code block after ``<!-- marker`` in the README."""
    text = (ROOT / "README.md").read_text()
    m = re.search(rf"<!-- {re.escape(marker)}.*?-->\n```python\n(.*?)```", text, re.S)
    assert m, f"no python block after '<!-- {marker}' in README.md"
    return m.group(1)


def test_the_readme_python_example(monkeypatch):
    code = readme_block("api-example")
    monkeypatch.chdir(ROOT)   # its paths are the repository's, as in the quick start
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md (api-example)", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0] == "converged 0.3603"
    assert len(lines[1].strip("[]").split()) == 7          # the roll at seven times
    status, iterations, shape = lines[2].split(" ", 2)
    assert status == "converged" and 1 <= int(iterations) <= 20 and shape == "(30, 8)"
    assert os.getcwd() == str(ROOT)
    saved = ROOT / "results" / "api_example"
    assert (saved / "summary.json").is_file() and (saved / "controls.csv").is_file()
