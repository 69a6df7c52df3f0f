"""Compiled stage functions: the same numbers and derivatives as CasADi's own, and a cache
keyed by the generated code."""
import shutil

import casadi as ca
import numpy as np
import pytest

from subopt.ocp import codegen

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="no C compiler")


def _fun(a: float = 2.0) -> ca.Function:
    x, z = ca.SX.sym("x", 3), ca.SX.sym("z", 2)
    return ca.Function("tiny", [x, z], [ca.vertcat(ca.sin(x[0]) * x[1] ** 2 + a * z[0],
                                                    x[2] * ca.exp(z[1]) - x[0]),
                                        ca.sumsqr(x) * z[1]])


def test_compiled_function_and_its_derivatives_match(tmp_path, monkeypatch):
    monkeypatch.setenv("SUBOPT_CACHE_DIR", str(tmp_path))
    F = _fun()
    E, info = codegen.compiled(F)
    assert not info["cached"] and info["compile_s"] > 0
    x, z = ca.MX.sym("x", 3), ca.MX.sym("z", 2)
    lam = ca.MX.sym("lam", 2)
    pt = [np.array([0.3, -0.7, 1.2]), np.array([0.4, -0.2]), np.array([0.9, -1.1])]
    outs = []
    for fun in (F, E):
        r, q = fun(x, z)
        L = ca.dot(lam, r) + q
        v = ca.vertcat(x, z)
        H, g = ca.hessian(L, v)
        outs.append(ca.Function("t", [x, z, lam], [r, q, ca.jacobian(r, v), g, H])(*pt))
    for a, b in zip(*outs):
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)


def test_the_cache_is_keyed_by_the_code(tmp_path, monkeypatch):
    monkeypatch.setenv("SUBOPT_CACHE_DIR", str(tmp_path))
    _, first = codegen.compiled(_fun())
    _, again = codegen.compiled(_fun())
    assert again["cached"] and again["library"] == first["library"]
    _, other = codegen.compiled(_fun(a=3.0))   # another model, another library
    assert not other["cached"] and other["library"] != first["library"]
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_no_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("CC", "")
    monkeypatch.setattr(codegen.shutil, "which", lambda name: None)
    with pytest.raises(codegen.CompileError, match="no C compiler"):
        codegen.compiler()


def test_a_compile_is_announced_once_and_a_cached_library_is_not(tmp_path, monkeypatch):
    """The user waiting for gcc is told before it, with the expected time and where the
    library goes; a cached library says nothing."""
    import io

    from subopt.progress import Reporter
    monkeypatch.setenv("SUBOPT_CACHE_DIR", str(tmp_path))
    out = io.StringIO()
    report = Reporter("normal", stream=out)
    codegen.compiled(_fun(a=5.0), report)
    codegen.compiled(_fun(a=5.0), report)
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("compiling the model for these free valves, "
                                                   "once: ")
    assert " s of " in lines[0] and str(tmp_path) in lines[0]


def test_a_solve_s_compile_record_is_the_whole_solve_s():
    """The first NLP that needs the library compiles it; a later one (the fine grid, the
    answer's) finds it cached: the solve's record is not cached, with both times summed."""
    coarse = {"library": "/c/lib.so", "cached": False, "codegen_s": 0.3, "compile_s": 9.0}
    fine = {"library": "/c/lib.so", "cached": True, "codegen_s": 0.0, "compile_s": 0.0}
    merged = codegen.merged_info([coarse, fine])
    assert merged == {"library": "/c/lib.so", "cached": False, "codegen_s": 0.3,
                      "compile_s": 9.0}
    assert codegen.merged_info([fine, fine])["cached"]
    assert codegen.merged_info([{"fallback": "sx (no compiler)"}, {}]) == {
        "fallback": "sx (no compiler)"}


@pytest.mark.slow
def test_the_solve_that_compiled_says_so_in_its_summary(tmp_path, monkeypatch):
    import json

    from subopt import load_scenario, save, solve
    from .conftest import SCENARIOS
    monkeypatch.setenv("SUBOPT_CACHE_DIR", str(tmp_path / "cache"))
    r = solve(load_scenario(SCENARIOS / "emergency_rise.yaml"), quiet=True)
    assert r.status == "converged" and len(r.passes) >= 3   # the coarse grid first
    save(r, tmp_path / "out", plots=False)
    lib = json.loads((tmp_path / "out" / "summary.json").read_text())["solver"]["compiled_library"]
    assert lib["cached"] is False and lib["compile_s"] > 0.5
