"""Reading an iterate that cannot be evaluated: reported as NaN, never raised."""
import casadi as ca
import numpy as np

from subopt.ocp.core import _last_iterate


def test_an_expression_that_fails_to_evaluate_reads_as_nan():
    """x^2 + p = 0 has no real root for p = 1: a Newton rootfinder fails, as multiple
    shooting's inner Newton solve can. The variables still read as their values."""
    x, p = ca.SX.sym("x"), ca.SX.sym("p")
    root = ca.rootfinder("root", "newton", {"x": x, "p": p, "g": x ** 2 + p})
    opti = ca.Opti()
    v = opti.variable(2)
    opti.set_initial(v, [0.5, 2.0])
    failing = root(v[0], 1.0) + v[1]
    value = _last_iterate(opti)   # never solved: the initial guess
    np.testing.assert_allclose(np.array(value(v)).ravel(), [0.5, 2.0])
    assert np.isnan(float(value(failing)))
    assert np.all(np.isnan(np.array(value(ca.vertcat(failing, v[0])))))
