"""Transcriptions of the problem into an NLP, behind one interface.

``Collocation`` (direct collocation, Radau or Legendre points of a chosen degree) and
``MultipleShooting`` (an implicit collocation integrator inside each interval: L-stable with
Radau points, as the stiff flood ports need) both turn one phase of ``Problem`` into Opti
variables and constraints and return a ``Phase``. They know nothing of submarines.

Variables are declared stage by stage on the core (x_k, then the stage's controls and
collocation states, then x_k+1, with the gap-closing constraint first), the order FATROP's
structure detection needs. For IPOPT, Radau collocation shares its last point with the next
node (``Collocation.shared_end``): no separate end state and no gap-closing constraint. Where
FATROP is the solver, the transcription also carries each interval's controls into the next
(``carry_controls``), so that the rate penalty couples one stage only.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .phases import Phase
from .problem import Problem


def collocation_coefficients(degree: int, scheme: str):
    """tau (d), C ((d+1) x d), D (d+1), B (d) of Lagrange collocation on [0, 1].

    C[r, j] = dL_r/dtau at tau_j (state derivative), D[r] = L_r(1) (end value), B[j] = int L_j
    (quadrature). Standard construction (e.g. Biegler, *Nonlinear Programming*, 2010, ch. 10).
    """
    tau = np.append(0.0, ca.collocation_points(degree, scheme))
    d = degree
    C, D, B = np.zeros((d + 1, d)), np.zeros(d + 1), np.zeros(d)
    for r in range(d + 1):
        p = np.poly1d([1.0])
        for s in range(d + 1):
            if s != r:
                p *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        D[r] = p(1.0)
        dp = np.polyder(p)
        for j in range(1, d + 1):
            C[r, j - 1] = dp(tau[j])
        if r > 0:
            B[r - 1] = np.polyint(p)(1.0)
    return tau[1:], C, D, B


def point_function(prob: Problem) -> ca.Function:
    """(x, z, u_fixed, w, on) -> (x_dot, integrands): the model at one point, the unit the
    compiled mode turns into C (``codegen.py``)."""
    nx, nz = prob.nx, prob.nz
    x, z = ca.SX.sym("x", nx), ca.SX.sym("z", nz)
    uf, w = ca.SX.sym("uf", prob.model.u.numel()), ca.SX.sym("w", prob.model.w.numel())
    on = ca.SX.sym("on")
    return ca.Function("subopt_point", [x, z, uf, w, on],
                       [prob.f(x, z, uf, w), prob.stage_cost(x, z, on)])


class _Transcription:
    """The stage loop both transcriptions share; ``_stage`` is what differs."""

    name = ""
    tau = np.zeros(0)
    carry_controls = False
    """Carry the previous interval's free controls as variables of the next stage
    (``Phase.ZP``): FATROP needs every objective term to couple one stage only."""

    @property
    def _functions(self) -> dict:
        """The stage function of each set of equations transcribed, by its right-hand side
        (cases on one model, or on one another's equations, ``problem.problem_on``, share it
        and its compiled library)."""
        if "_stage_functions" not in self.__dict__:
            self._stage_functions = {}
        return self._stage_functions

    def transcribe(self, core, prob: Problem, x_start, t0: float, durations: list,
                   nominal_h: list, controls, tracking_from: float,
                   stage_inputs=None, control_map=None) -> Phase:
        """Declare the phase stage by stage on ``core`` (``core.Core``). ``controls``: ``free``
        (variables of this phase; carried if ``carry_controls``), ``fixed`` (the schedules),
        or the controls of each stage, already declared (shared by the cases of a robust
        plan). ``stage_inputs``: k -> (u_fixed, w, tracking on) of stage k, where they are not
        the schedules at the stage's nominal time (a closed loop's moving window, a robust
        case's faulted valves). ``control_map``: (k, z) -> the apertures the valves deliver
        for the commanded z (a failed valve's)."""
        key = (id(prob.f), id(prob.stage_cost))
        if key not in self._functions:   # the functions are kept with it: their ids stay theirs
            self._functions[key] = (prob.f, prob.stage_cost, self.stage_function(prob))
        F = self._functions[key][2]
        X, Z, ZP, XC, points, defects, costs = [x_start], [], [], [], [], [], []
        scale = ca.DM(prob.x_scale)
        integral, t = 0, t0
        given = not isinstance(controls, str)
        for k, (h, hn) in enumerate(zip(durations, nominal_h)):
            free = given or controls == "free"
            if given:
                z = controls[k]
            else:
                z = core.variable(prob.nz) if free else ca.DM(prob.scheduled_z(t))
            xc = self._collocation_states(core, prob)
            xn = core.variable(prob.nx)
            zp = (core.variable(prob.nz) if free and not given and self.carry_controls
                  and k < len(durations) - 1 else None)
            if stage_inputs is None:
                uf, w = prob.fixed_controls(t), prob.inputs(t)
                on = 1.0 if t >= tracking_from else 0.0
            else:
                uf, w, on = stage_inputs(k)
            delivered = z if control_map is None else control_map(k, z)
            res, x_end, q = self._stage(F, X[-1], xc, xn, delivered, uf, w, h, on)
            if x_end is not None:
                core.constrain(xn == x_end, scale)   # gap closing first
                defects.append((t, (xn - x_end) / scale, "continuity"))
            if zp is not None:
                core.constrain(zp == z)
                ZP.append(zp)
            if res is not None:
                core.constrain(res == 0)
                defects.append((t, res, "collocation"))
            points.append((t, X[-1]))
            if xc is not None:
                points.extend((t + self.tau[j] * hn, xc[:, j]) for j in range(xc.shape[1]))
                XC.append(xc)
            integral += q
            costs.append(q)
            X.append(xn)
            if free:
                Z.append(z)
            t += hn
        points.append((t, X[-1]))
        return Phase(t0, durations, X, Z, XC, self.tau, integral, costs, points, ZP, defects,
                     prob=prob)


class Collocation(_Transcription):
    """Direct collocation: states at the collocation points are NLP variables.

    ``derivatives``: ``sx`` (the stage function is SX and the NLP is expanded to SX), ``mx``
    (no expansion: the SX stage function is called from an MX graph) or ``compiled`` (the
    point function and its derivatives in a cached C library, called from an MX graph).

    ``shared_end`` (Radau only): the last collocation point is tau = 1, so the interval's end
    value D^T [x_k, XC] is that point's state (D = e_d), and the next node *is* that point. The
    NLP then has no separate end state and no gap-closing constraint: an exact substitution that
    removes nx variables and nx equality constraints per interval (and the path constraints
    imposed twice at each node). FATROP needs the explicit gap-closing constraint, so it is off
    there. ``tau`` is then the points of the collocation *variables* (the last one excluded).
    """

    name = "collocation"

    def __init__(self, scheme: str = "radau", degree: int = 3, derivatives: str = "sx", log=None,
                 shared_end: bool = False):
        self.scheme, self.degree, self.derivatives = scheme, degree, derivatives
        tau, self.C, self.D, self.B = collocation_coefficients(degree, scheme)
        self.shared_end = shared_end and scheme == "radau"
        if self.shared_end and not (tau[-1] == 1.0 and np.allclose(self.D, np.eye(degree + 1)[-1])):
            raise AssertionError("Radau points must end at tau = 1")
        self.tau = tau[:-1] if self.shared_end else tau
        self.log, self.compile_info = log, {}

    def stage_function(self, prob: Problem):
        """(x_k, XC, z, u_fixed, w, h, on) -> (residuals / x_scale, x_end, integral): an SX
        Function, or (compiled) a Python function that builds the interval's MX expressions."""
        nx, nz, d = prob.nx, prob.nz, self.degree
        P = point_function(prob)
        scale = ca.DM(prob.x_scale)

        def interval(xk, XC, z, uf, w, h, on):
            Xall = ca.horzcat(xk, XC)
            res, q = [], 0
            for j in range(d):
                xp = ca.mtimes(Xall, ca.DM(self.C[:, j]))
                fj, lj = P(XC[:, j], z, uf, w, on)
                res.append((h * fj - xp) / scale)
                q += self.B[j] * h * lj
            return ca.vertcat(*res), ca.mtimes(Xall, ca.DM(self.D)), q

        if self.derivatives == "compiled":
            from .codegen import CompileError, compiled
            try:
                P, self.compile_info = compiled(P, self.log)
                # inline, not wrapped in an MX Function: the NLP's derivative graph then calls
                # the compiled point derivatives directly. Measured at N = 100: Lagrangian
                # Hessian 11 ms against 26 ms, constraint Jacobian 5.5 ms against 12 ms
                return interval
            except CompileError as exc:   # no compiler: the interpreted SX graph, said so
                self.compile_info = {"fallback": f"sx ({exc})"}
                if self.log is not None:
                    self.log.notice(f"compiled derivatives unavailable ({exc}): using sx, "
                                    "slower to build and to run")
        xk, XC = ca.SX.sym("xk", nx), ca.SX.sym("XC", nx, d)
        z, uf = ca.SX.sym("z", nz), ca.SX.sym("uf", prob.model.u.numel())
        w, h, on = ca.SX.sym("w", prob.model.w.numel()), ca.SX.sym("h"), ca.SX.sym("on")
        return ca.Function("interval", [xk, XC, z, uf, w, h, on],
                           list(interval(xk, XC, z, uf, w, h, on)))

    def _collocation_states(self, core, prob):
        n = len(self.tau)
        return core.variable(prob.nx, n) if n else None

    def _stage(self, F, xk, xc, xn, z, uf, w, h, on):
        if not self.shared_end:
            return F(xk, xc, z, uf, w, h, on)
        res, _, q = F(xk, xn if xc is None else ca.horzcat(xc, xn), z, uf, w, h, on)
        return res, None, q   # the end value is xn itself: nothing to close


class MultipleShooting(_Transcription):
    """Direct multiple shooting: the states at the nodes are variables; inside each interval
    an implicit collocation integrator (CasADi's ``collocation`` plugin, Newton solve in each
    step) carries them across."""

    name = "multiple_shooting"

    def __init__(self, scheme: str = "radau", degree: int = 3, steps: int = 1,
                 derivatives: str = "sx"):
        self.compile_info = {}
        if derivatives == "compiled":   # the implicit integrator is not compiled: plain MX
            derivatives = "mx"
            self.compile_info = {"fallback": "mx (multiple shooting's integrator is not compiled)"}
        self.scheme, self.degree, self.steps, self.derivatives = scheme, degree, steps, derivatives

    def stage_function(self, prob: Problem) -> ca.Function:
        nx, nz = prob.nx, prob.nz
        x, z = ca.SX.sym("x", nx), ca.SX.sym("z", nz)
        uf, w = ca.SX.sym("uf", prob.model.u.numel()), ca.SX.sym("w", prob.model.w.numel())
        h, on = ca.SX.sym("h"), ca.SX.sym("on")
        scale = ca.DM(prob.x_scale)
        xs = ca.SX.sym("xs", nx)
        dae = {"x": xs, "p": ca.vertcat(z, uf, w, h, on),
               "ode": h * prob.f(xs * scale, z, uf, w) / scale,
               "quad": h * prob.stage_cost(xs * scale, z, on)}
        opts = {"number_of_finite_elements": self.steps, "interpolation_order": self.degree,
                "collocation_scheme": self.scheme, "rootfinder": "fast_newton",
                "simplify": True}
        I = ca.integrator("step", "collocation", dae, 0.0, 1.0, opts)
        out = I(x0=x / scale, p=ca.vertcat(z, uf, w, h, on))
        return ca.Function("shoot", [x, z, uf, w, h, on], [out["xf"] * scale, out["qf"]])

    def _collocation_states(self, core, prob):
        return None

    def _stage(self, F, xk, xc, xn, z, uf, w, h, on):
        x_end, q = F(xk, z, uf, w, h, on)
        return None, x_end, q


def make_transcription(settings, log=None) -> Collocation | MultipleShooting:
    """The settings' transcription, shaped for their solver (FATROP: no shared end, the
    controls carried where a rate term couples two stages). ``log``: a ``progress.Reporter``
    for the compile's notice (None: silent)."""
    if settings.transcription == "collocation":
        tr = Collocation(settings.scheme, settings.degree, settings.derivatives, log,
                         shared_end=settings.solver != "fatrop")
    else:
        tr = MultipleShooting(settings.scheme, settings.degree, settings.shooting_steps,
                              settings.derivatives)
    tr.carry_controls = settings.solver == "fatrop" and settings.weights.rate > 0
    return tr
