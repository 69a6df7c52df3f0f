"""The problem's states: which of the model's states the NLP carries, and that leaving the
others out changes nothing the NLP sees."""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from subopt.model import build_model
from subopt.ocp.problem import DEPTH, PITCH, ROLL, build_problem, observed_states


def test_observed_states_follow_the_dynamics_backwards():
    """x0' = x1, x1' = -x0, x2' = x0 + x3, x3' = 0: an output of x0 needs x0 and x1; x2 and
    x3 feed nothing it sees."""
    x = ca.SX.sym("x", 4)
    xdot = ca.vertcat(x[1], -x[0], x[0] + x[3], 0)
    assert observed_states(xdot, x[0], x) == [0, 1]
    assert observed_states(xdot, x[2], x) == [0, 1, 2, 3]
    assert observed_states(xdot, ca.SX(1.0), x) == []


def test_the_rise_leaves_out_the_horizontal_position_and_heading(rise):
    """No force depends on x_n, y_n or psi (no current, no walls), and the objective does not
    either: the NLP carries the 21 other states of the four blown tanks' boat."""
    p = build_problem(rise)
    names = p.model.state_names
    dropped = {names[i] for i in range(p.model.n_dynamic)} - set(p.state_names)
    tanks_shut = {f"{t}.{s}" for t in p.quasi_static
                  for s in ("bottle_air_kg", "tank_air_kg", "tank_pressure_pa")}
    assert dropped - tanks_shut == {"eta.x_n", "eta.y_n", "eta.psi"}
    assert p.nx == 21
    assert [p.state_names[p.index(n)] for n in (DEPTH, ROLL, PITCH)] == [
        "eta.z_n", "eta.phi", "eta.theta"]


def test_the_kept_states_move_as_in_the_full_model(rise):
    """With every tank dynamic (no quasi-static shut tanks), at a state away from the start
    and with x_n, y_n and psi far from their initial values, the NLP's right-hand side equals
    the full model's, row for row."""
    p = build_problem(rise, dataclasses.replace(rise.optimisation, quasi_static_shut_tanks=False))
    m = p.model
    assert p.nx == m.n_dynamic - 3
    x_full = np.array(m.x0, dtype=float)
    x_full[:m.n_dynamic] *= 1 + 0.05 * np.random.default_rng(0).standard_normal(m.n_dynamic)
    x_full[[0, 1, 5]] = [120.0, -40.0, 0.7]   # x_n, y_n [m], psi [rad]
    z, uf, w = np.full(p.nz, 0.4), p.fixed_controls(3.0), p.inputs(3.0)
    u = uf.copy()
    for k, c in enumerate(p.free):
        u[c.index] = z[k]
    full = np.array(ca.Function("f", [m.x, m.u, m.w], [m.ode])(x_full, u, w)).ravel()
    kept = [m.index(n) for n in p.state_names]
    mine = np.array(p.f(x_full[kept], z, uf, w)).ravel()
    np.testing.assert_allclose(mine, full[kept], rtol=1e-12, atol=1e-12)


def test_the_model_names_its_states_and_each_tank_has_three(rise):
    m = build_model(rise)
    assert m.index("eta.z_n") == 2 and m.index("eta.phi") == 3
    for t in rise.tanks:
        sl = m.tank_slice(t.name)
        assert m.state_names[sl] == [f"{t.name}.bottle_air_kg", f"{t.name}.tank_air_kg",
                                     f"{t.name}.tank_pressure_pa"]
    assert sl.stop <= m.n_dynamic


def test_a_quasi_static_tank_has_no_states_and_is_the_tank_in_equilibrium(rise):
    """A shut tank modelled quasi-statically (``build_model(quasi_static=...)``) has no states;
    at the start, where every shut tank is in equilibrium with the sea at its flood port, the
    hull and the other tanks move exactly as with it dynamic."""
    full = build_model(rise)
    qs = build_model(rise, quasi_static=("MBT1", "MBT6"))
    assert qs.quasi_static == ("MBT1", "MBT6")
    assert qs.n_dynamic == full.n_dynamic - 6
    for gone in ("MBT1.tank_pressure_pa", "MBT6.bottle_air_kg"):
        assert gone not in qs.state_names
    u, w = np.full(full.u.numel(), 0.3), np.array([-0.35, 0.35, 0.0, 2.5])
    u[[0, 1, 10, 11]] = 0.0   # MBT1 and MBT6 shut
    f_full = np.array(ca.Function("f", [full.x, full.u, full.w], [full.ode])(full.x0, u, w)).ravel()
    f_qs = np.array(ca.Function("f", [qs.x, qs.u, qs.w], [qs.ode])(qs.x0, u, w)).ravel()
    for i, name in enumerate(qs.state_names[:qs.n_dynamic]):
        assert f_qs[i] == pytest.approx(f_full[full.index(name)], rel=1e-9, abs=1e-9), name
