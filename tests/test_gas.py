"""Isentropic nozzle flow: hand formulas, continuity at the critical ratio, no back-flow."""
import math

import casadi as ca
import numpy as np
import pytest

from subopt.physics import gas

G, R = 1.4, 287.05


def psi(r, width=1e-3):
    return float(gas.flow_function(r, width))


def test_constants_by_hand():
    assert gas.CRITICAL_RATIO == pytest.approx(0.52828, abs=1e-5)
    assert 1 / gas.CRITICAL_RATIO == pytest.approx(1.893, abs=1e-3)  # the paper's P_c
    assert gas.PSI_CHOKED == pytest.approx(0.6847, abs=1e-4)


def test_choked_flow_equals_the_hand_formula():
    # 44 mm throat (1.5e-3 m^2), 250 bar, 288 K, into 11 bar: choked.
    A, p0, T0, pt = 1.5e-3, 250e5, 288.0, 11e5
    hand = A * p0 * math.sqrt(G / (R * T0)) * (2 / (G + 1)) ** ((G + 1) / (2 * (G - 1)))
    assert hand == pytest.approx(89.29, abs=0.05)
    # docs/vessel.md writes the same law as m = A p0 / sqrt(T0) * 0.04042 (SI)
    assert hand == pytest.approx(A * p0 / math.sqrt(T0) * 0.04042, rel=1e-3)
    m = float(gas.nozzle_mass_flow(A, p0, T0, pt, 1e-3))
    assert m == pytest.approx(hand, rel=1e-5)  # smooth form: 2.3e-6 (docstring)
    assert float(gas.nozzle_mass_flow(A, p0, T0, pt, 0.0)) == pytest.approx(hand, rel=1e-12)


def test_subsonic_branch_by_hand():
    r = 0.8
    hand = math.sqrt(2 * G / (G - 1) * (r ** (2 / G) - r ** ((G + 1) / G)))
    assert gas.flow_function_exact(r) == pytest.approx(hand, rel=1e-12)
    assert psi(r, 0.0) == pytest.approx(hand, rel=1e-12)
    assert psi(r) == pytest.approx(hand, rel=1e-4)


def test_subsonic_continuous_with_choked_at_the_critical_ratio():
    rc = gas.CRITICAL_RATIO
    sub = math.sqrt(2 * G / (G - 1) * (rc ** (2 / G) - rc ** ((G + 1) / G)))
    assert sub == pytest.approx(gas.PSI_CHOKED, rel=1e-12)
    for eps in (1e-6, 1e-9):
        assert gas.flow_function_exact(rc + eps) == pytest.approx(gas.PSI_CHOKED, rel=1e-5)
    # the smooth form is continuous and smooth through r*: its derivative is finite and small
    x = ca.SX.sym("r")
    d = ca.Function("d", [x], [ca.jacobian(gas.flow_function(x, 1e-3), x)])
    assert abs(float(d(rc))) < 1e-2


def test_no_back_flow():
    assert gas.flow_function_exact(1.0) == 0.0 and gas.flow_function_exact(1.5) == 0.0
    w = 1e-3
    leak = [psi(r, w) for r in (1.0, 1.01, 1.5, 3.0, 100.0)]
    assert leak[0] == pytest.approx(math.sqrt(2 * math.log(2) * w), rel=1e-3)  # documented leak
    assert all(b <= a for a, b in zip(leak, leak[1:])) and leak[-1] >= 0.0 and leak[1] < leak[0]
    assert leak[2] < 1e-3
    for r in (1.0, 1.01, 1.5, 3.0, 100.0):
        assert psi(r, 0.0) == 0.0


def test_smooth_matches_exact_away_from_the_limits():
    rs = np.linspace(0.01, 0.99, 99)
    err = max(abs(psi(r) - gas.flow_function_exact(r)) for r in rs)
    assert err < 5e-3 * gas.PSI_CHOKED
    choked = max(abs(psi(r) - gas.PSI_CHOKED) for r in np.linspace(0.01, 0.5, 50))
    assert choked < 1e-5 * gas.PSI_CHOKED
