"""Smooth primitives: every non-smooth piece of the model is written once, here.

IPOPT needs twice-differentiable functions, but the tank model has square roots at zero,
sign changes, a choked/subsonic switch and tank-empty / tank-full limits. Each primitive takes
a named ``width`` in the unit of its argument:

* ``width > 0``: a C-infinity approximation whose error is bounded by a multiple of the width
  (stated per function), and whose derivative is finite everywhere, including at 0;
* ``width == 0``: the exact (non-smooth) function, for simulation only. Where the exact function
  has an infinite slope (square roots at 0) a floating-point guard ``EXACT_GUARD`` below any
  physical resolution keeps the Jacobian finite; it is not a modelling approximation.

All functions accept CasADi SX/MX/DM or Python floats.

The positive part and the step have exponential tails (softplus and logistic), so a limit
held for minutes does not leak; the signed square root, the flow law itself, is algebraic.
"""
from __future__ import annotations

import math

import casadi as ca

#: Guard, in the argument's own unit, below which the *exact* square roots are linearised.
#: 1e-9 Pa of pressure difference or 1e-9 of a pressure ratio: far below any physical
#: resolution, only there to keep the Jacobian finite at exactly zero.
EXACT_GUARD = 1e-9


def _sym(x):
    """Plain numbers become DM so that if_else works on them too."""
    return ca.DM(x) if isinstance(x, (int, float)) else x


def pos(x, width: float):
    """Smooth positive part max(x, 0): the softplus ``w log(1 + exp(x / w))``.

    Written in two branches so that exp never overflows (both are the same function).
    Error: w ln 2 at x = 0, decaying as w exp(-|x|/w) (to an exact 0 where exp underflows).
    The exponential tail matters: a limit that is passed for a long time (a bottle below the
    tank pressure, a tank below its minimum air volume) must not leak through it.
    """
    x = _sym(x)
    if width == 0:
        return ca.fmax(x, 0)
    return ca.if_else(x >= 0, x + width * ca.log1p(ca.exp(-x / width)),
                      width * ca.log1p(ca.exp(x / width)))


def step(x, width: float):
    """Smooth Heaviside step H(x), the derivative of ``pos``: the logistic 1/(1 + exp(-x/w)).

    0 for x << 0, 1 for x >> 0, 1/2 at 0. Error: exp(-|x|/w).
    """
    x = _sym(x)
    if width == 0:
        return ca.if_else(x > 0, 1.0, 0.0)
    return 0.5 * (1 + ca.tanh(0.5 * x / width))


def gate(x, width: float):
    """Smooth switch with compact support: exactly 0 for x <= 0, exactly 1 for x >= width.

    The C-infinity transition phi(y) / (phi(y) + phi(1 - y)), y = x / width,
    phi(y) = exp(-1/y) for y > 0 and 0 otherwise. Used for the tank-dry and tank-full limits:
    beyond them nothing leaks at all, however long the limit is held (a tail of any size lets a
    vent drain a tank below its minimum air volume logarithmically in time).
    """
    x = _sym(x)
    if width == 0:
        return ca.if_else(x > 0, 1.0, 0.0)
    y = x / width

    def phi(z):
        zs = ca.if_else(z > 0, z, 1.0)  # a safe argument where the branch is not taken
        return ca.if_else(z > 0, ca.exp(-1.0 / zs), 0.0)

    a, b = phi(y), phi(1.0 - y)
    return a / (a + b)


def smax(a, b, width: float):
    """Smooth max(a, b) = b + pos(a - b). Error at most w ln 2 (at a = b)."""
    return b + pos(a - b, width)


def smin(a, b, width: float):
    """Smooth min(a, b) = a - pos(a - b). Error at most w ln 2 (at a = b)."""
    return a - pos(a - b, width)


def clamp(x, lo: float, hi: float, width: float):
    """Smooth clamp of x into [lo, hi]."""
    return smin(smax(x, lo, width), hi, width)


def piecewise_linear(x, xs, ys, width: float):
    """Linear interpolation in a table (xs increasing), held at the end values, with each
    kink rounded over ``width``: y0 + sum_k slope_k (clamp(x, x_k, x_k+1) - x_k)."""
    out = ys[0]
    for (x0, y0), (x1, y1) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        out = out + (y1 - y0) / (x1 - x0) * (clamp(x, x0, x1, width) - x0)
    return out


def signed_sqrt(x, width: float):
    """Smooth sign(x) * sqrt(|x|), the Bernoulli law through an orifice.

    Smooth form ``x / (x^2 + w^2)^(1/4)``: odd, exact in the limit |x| >> w (relative error
    w^2 / (4 x^2)), slope 1/sqrt(w) at 0 instead of infinity.
    """
    x = _sym(x)
    if width == 0:
        g = EXACT_GUARD
        ax = ca.fabs(x)
        return ca.if_else(ax > g, ca.sign(x) * ca.sqrt(ax), x / ca.sqrt(g))
    return x / (x * x + width * width) ** 0.25


def sqrt_pos(x, width: float):
    """Smooth sqrt(max(x, 0)): zero flow without a positive driving difference.

    Smooth form ``sqrt(pos(x, w))``: at x = 0 it is sqrt(w ln 2); for x << 0 it decays as
    sqrt(w) exp(x / (2w)); relative error exp(-x/w) / 2 for x >> w.
    For x < 0 it is written sqrt(w) e^(y/2) sqrt(log1p(z)/z), y = x/w, z = e^y, so that neither
    the value nor its derivative becomes 0/0 where e^y underflows (a bottle far below the tank
    pressure); log1p(z)/z takes its series below z = 1e-6.
    """
    x = _sym(x)
    if width == 0:
        g = EXACT_GUARD
        return ca.if_else(x > g, ca.sqrt(ca.fmax(x, g)), ca.fmax(x, 0) / ca.sqrt(g))
    y = ca.fmin(x, 0) / width
    z = ca.exp(y)
    zs = ca.if_else(z > 1e-6, z, 1.0)
    h = ca.if_else(z > 1e-6, ca.log1p(zs) / zs, 1 - z / 2 + z * z / 3 - z * z * z / 4)
    neg = math.sqrt(width) * ca.exp(0.5 * y) * ca.sqrt(h)
    return ca.if_else(x >= 0, ca.sqrt(pos(x, width)), neg)


def smooth_abs(x, width: float):
    """Smooth |x| = sqrt(x^2 + w^2): error w at 0, relative w^2 / (2 x^2) for |x| >> w.
    (In a drag law x |x| the product is still exactly 0 at x = 0.)"""
    if width == 0:
        return ca.fabs(x)
    return ca.sqrt(x * x + width * width)


def smooth_norm(a, b, width: float):
    """Smooth sqrt(a^2 + b^2), kept above w: sqrt(a^2 + b^2 + w^2). Used as a denominator
    (crossflow direction), so it must not reach zero."""
    return ca.sqrt(a * a + b * b + width * width)
