"""The problem's states: which of the model's states the NLP carries, and that leaving the
others out changes nothing the NLP sees."""
import dataclasses

import casadi as ca
import numpy as np

from subopt.ocp.problem import I_DEPTH, I_PITCH, I_ROLL, build_problem, observed_states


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
    assert [p.state_names[p.at(i)] for i in (I_DEPTH, I_ROLL, I_PITCH)] == [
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
    mine = np.array(p.f(x_full[p.state_index], z, uf, w)).ravel()
    np.testing.assert_allclose(mine, full[p.state_index], rtol=1e-12, atol=1e-12)
