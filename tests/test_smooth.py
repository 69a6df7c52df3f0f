"""The smooth primitives: values against the exact functions, finite derivatives at and near 0."""
import math

import casadi as ca
import numpy as np
import pytest

from subopt.physics import smooth

W = 0.5
XS = [-1e4, -400.0, -10.0, -1.0, -W, -1e-3, -1e-12, 0.0, 1e-12, 1e-3, W, 1.0, 10.0]
EXACT = {
    "pos": lambda x: max(x, 0.0),
    "gate": lambda x: 1.0 if x > 0 else 0.0,
    "step": lambda x: 1.0 if x > 0 else 0.0,
    "signed_sqrt": lambda x: math.copysign(math.sqrt(abs(x)), x),
    "sqrt_pos": lambda x: math.sqrt(max(x, 0.0)),
}


def fn(name, width):
    x = ca.SX.sym("x")
    y = getattr(smooth, name)(x, width)
    return ca.Function(name, [x], [y, ca.jacobian(y, x), ca.hessian(y, x)[0]])


@pytest.mark.parametrize("name", list(EXACT))
@pytest.mark.parametrize("width", [W, 0.0])
def test_derivatives_finite_at_and_near_zero(name, width):
    f = fn(name, width)
    for x in XS:
        y, d, h = (float(v) for v in f(x))
        assert all(map(math.isfinite, (y, d, h))), (name, width, x, y, d, h)


@pytest.mark.parametrize("name", list(EXACT))
def test_derivative_matches_finite_differences(name):
    f = fn(name, W)
    for x in XS:
        h = 1e-6
        fd = (float(f(x + h)[0]) - float(f(x - h)[0])) / (2 * h)
        assert float(f(x)[1]) == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_error_bounds_of_the_smooth_forms():
    for x in XS:
        p = float(smooth.pos(x, W))
        assert 0 <= p - max(x, 0) <= W * math.log(2) + 1e-15  # (underflows to 0 far below)
        s = float(smooth.step(x, W))
        assert 0 <= s <= 1
        assert float(smooth.smax(x, 0.3, W)) >= max(x, 0.3)
        assert float(smooth.smin(x, 0.3, W)) <= min(x, 0.3)
    # far from 0 the smooth forms converge to the exact ones, at the stated rates
    for x in (20.0, -20.0):
        assert float(smooth.pos(x, W)) - max(x, 0) == pytest.approx(W * math.exp(-abs(x) / W), rel=1e-3)
        assert abs(float(smooth.step(x, W)) - EXACT["step"](x)) <= math.exp(-abs(x) / W)
        rel = float(smooth.signed_sqrt(x, W)) / EXACT["signed_sqrt"](x) - 1
        assert abs(rel) <= W * W / (4 * x * x)
    assert float(smooth.signed_sqrt(0.0, W)) == 0.0  # odd: no flow without a pressure difference
    # the slope at 0 is finite and named by the width: 1/sqrt(w)
    assert float(fn("signed_sqrt", W)(0.0)[1]) == pytest.approx(1 / math.sqrt(W))


@pytest.mark.parametrize("name", list(EXACT))
def test_exact_mode_is_the_exact_function(name):
    f = fn(name, 0.0)
    for x in XS:
        if name in ("signed_sqrt", "sqrt_pos") and 0 < abs(x) <= smooth.EXACT_GUARD:
            continue  # the floating-point guard
        assert float(f(x)[0]) == pytest.approx(EXACT[name](x), abs=1e-12)


@pytest.mark.parametrize("name", ["pos", "step", "signed_sqrt", "sqrt_pos"])
def test_monotone(name):
    xs = np.linspace(-5, 5, 2001)
    f = fn(name, W)
    ys = np.array([float(f(x)[0]) for x in xs])
    assert np.all(np.diff(ys) >= -1e-15)


def test_piecewise_linear_table():
    xs, ys = (0.0, 1.0, 3.0), (1.0, 3.0, 2.0)
    f = lambda x, w=1e-3: float(smooth.piecewise_linear(x, xs, ys, w))  # noqa: E731
    assert f(0.5) == pytest.approx(2.0, abs=1e-3) and f(2.0) == pytest.approx(2.5, abs=1e-3)
    assert f(-5.0) == pytest.approx(1.0, abs=1e-3) and f(9.0) == pytest.approx(2.0, abs=1e-3)
    assert f(2.0, 0.0) == 2.5


def test_gate_has_compact_support():
    for x in (-1.0, -1e-9, 0.0):
        assert float(smooth.gate(x, W)) == 0.0
    for x in (W, W + 1e-9, 10.0):
        assert float(smooth.gate(x, W)) == 1.0
    assert float(smooth.gate(W / 2, W)) == pytest.approx(0.5)


def test_smooth_abs_and_norm():
    assert float(smooth.smooth_abs(0.0, 0.01)) == pytest.approx(0.01)
    assert float(smooth.smooth_abs(-3.0, 0.01)) == pytest.approx(3.0, rel=1e-5)
    assert float(smooth.smooth_norm(3.0, 4.0, 0.01)) == pytest.approx(5.0, rel=1e-5)
    assert float(smooth.smooth_norm(0.0, 0.0, 0.01)) == pytest.approx(0.01)
