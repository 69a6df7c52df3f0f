"""report.html: one self-contained page per run, checked in a real headless browser (Chromium
from the system's packages; CI installs it, elsewhere the browser test is skipped with the
reason)."""
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from .conftest import SCENARIOS

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def browser() -> str:
    found = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("no headless browser in CI: .ci/run installs Chromium")
        pytest.skip("no Chromium installed (apt-get install chromium) for the report's browser test")
    return found


def run(*args):
    r = subprocess.run([sys.executable, "-m", "subopt", *map(str, args)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def rendered(page, tmp_path):
    """What the page says of itself once loaded in the browser (its body's data- attributes),
    the browser's console lines, and a screenshot."""
    exe = browser()
    common = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
              "--virtual-time-budget=10000"]
    dom = subprocess.run(common + ["--enable-logging=stderr", "--v=0", "--dump-dom",
                                   page.as_uri()], capture_output=True, text=True, timeout=120)
    body = re.search(r"<body([^>]*)>", dom.stdout)
    assert body, dom.stderr[-2000:]
    attrs = dict(re.findall(r'data-([\w-]+)="([^"]*)"', body.group(1)))
    shot = tmp_path / "shot.png"
    subprocess.run(common + [f"--screenshot={shot}", "--window-size=1200,1600", page.as_uri()],
                   capture_output=True, timeout=120)
    console = [ln for ln in dom.stderr.splitlines() if ":CONSOLE" in ln]
    return attrs, console, shot


def assert_self_contained(text: str):
    assert "<script src" not in text and "<link" not in text
    assert not re.search(r"(src|href)=[\"']https?:", text)   # nothing from the network


def test_simulate_writes_a_self_contained_report(tmp_path):
    out = tmp_path / "sim"
    run("simulate", SCENARIOS / "blow_test.yaml", "--quiet", "-o", out)
    text = (out / "report.html").read_text()
    assert_self_contained(text)
    assert "COMPLETED: the simulation ran to its duration" in text
    assert text.count("data:image/png;base64,") == 1    # tanks.png, embedded
    assert "Provenance" in text and "water expelled [kg]" in text


def test_the_report_renders_in_a_browser(tmp_path):
    out = tmp_path / "sim"
    run("simulate", SCENARIOS / "emergency_rise.yaml", "--quiet", "-o", out)
    attrs, console, shot = rendered(out / "report.html", tmp_path)
    assert attrs.get("figures") == attrs.get("figures-expected") == "2", attrs   # tanks + motion
    assert int(attrs["tables"]) >= 2 and "errors" not in attrs
    assert console == [], console
    import matplotlib.image
    img = matplotlib.image.imread(shot)
    assert img.shape[0] >= 1000 and np.std(img) > 0.05   # a page, not a blank one


@pytest.mark.slow
def test_a_solve_report_shows_its_status_figures_and_history(tmp_path):
    out = tmp_path / "solve"
    r = subprocess.run([sys.executable, "-m", "subopt", "solve", str(SCENARIOS / "emergency_rise.yaml"),
                        "-N", "10", "--controls", "blow", "--quiet", "--max-iter", "5", "-o", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 4, r.stderr   # the iteration limit: a report that says so
    text = (out / "report.html").read_text()
    assert_self_contained(text)
    assert "LIMIT: stopped at the iteration or time limit" in text and "(exit code 4)" in text
    assert "Diagnosis" in text and "Convergence of the final pass" in text
    attrs, console, _ = rendered(out / "report.html", tmp_path)
    # Figure 1, the blow and vent apertures, the tanks
    assert attrs.get("figures") == attrs.get("figures-expected") == "4" and console == []


@pytest.mark.slow
def test_a_closed_loop_report_shows_the_three_runs_and_the_replans(tmp_path):
    text = (SCENARIOS / "mpc" / "bottle_failure.yaml").read_text().replace(
        "  interval_s: 1.0\n", "  interval_s: 5.0\n")
    scenario = tmp_path / "loop.yaml"
    scenario.write_text(text)
    out = tmp_path / "mpc"
    run("mpc", scenario, "--quiet", "-o", out)
    page = (out / "report.html").read_text()
    assert_self_contained(page)
    assert "CONVERGED" in page and "6 re-plans, 0 fallbacks" in page
    assert all(run in page for run in ("closed loop", "open loop", "standard"))
    attrs, console, _ = rendered(out / "report.html", tmp_path)
    # Figure 1, the delivered blow and vent apertures, the latency
    assert attrs.get("figures") == attrs.get("figures-expected") == "4" and console == []


@pytest.mark.slow
def test_a_robust_report_shows_every_case_beside_the_nominal_optimum(tmp_path):
    text = (SCENARIOS / "robust_rise.yaml").read_text().split("  robust:")[0] + (
        "  robust:\n    cases:\n      - nominal\n"
        "      - {faults: [{tank: MBT3, valve: blow, fails: shut, at_s: 0.0}]}\n")
    scenario = tmp_path / "robust.yaml"
    scenario.write_text(text)
    out = tmp_path / "robust"
    r = run("solve", scenario, "--quiet", "-o", out)
    assert "worst case RMS roll: robust" in r.stdout
    page = (out / "report.html").read_text()
    assert_self_contained(page)
    assert "Cases (mean): the robust plan and the nominal optimum" in page
    assert "MBT3.blow shut at 0 s" in page
    attrs, console, _ = rendered(out / "report.html", tmp_path)
    # the solve's nine figures and the cases overlaid
    # the solve's four, the cases ranked and (few of them) overlaid
    assert attrs.get("figures") == attrs.get("figures-expected") == "6" and console == []
