"""Why a robust plan's iterations grow faster than its cases: the fill of the KKT factor.

    python -m studies.robust_fill [--cases 1 2 4]

A probe for docs/performance.md, *Robust plans*. For n copies of the default rise's nominal
case (N = 30, mean), it builds the robust NLP and reports the KKT system's size and nonzeros
(Lagrangian Hessian, constraint Jacobian, a diagonal), the nonzeros of its LDL' factor under
CasADi's AMD ordering (``Sparsity.ldl``: the structure alone), and the numbers MUMPS holds for
its factor in IPOPT (INFO(9), read from IPOPT's log at ``print_level`` 8 after a few
iterations; with its METIS ordering and its numerical pivoting). One case's factor against n
cases' says what the shared controls cost the factorisation.
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import ctypes  # noqa: E402
import io  # noqa: E402
import dataclasses  # noqa: E402
import re  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def fill(n: int, iterations: int = 3) -> dict:
    import casadi as ca

    from subopt.ocp.cases import build_cases
    from subopt.ocp.robust import RobustNlp
    from subopt.ocp.problem import build_problem
    from subopt.scenario import load_scenario
    from subopt.scenario.settings import Robust, RobustCase
    from subopt.simulate import simulate

    sc = load_scenario(ROOT / "scenarios" / "emergency_rise.yaml")
    rb = Robust(tuple(RobustCase(f"copy {i + 1}") for i in range(n)), "mean",
                tuple([1.0 / n] * n))
    opt = dataclasses.replace(sc.optimisation, robust=rb, max_iterations=iterations,
                              solver_options={"print_level": 8})
    std = simulate(sc)
    nlp = RobustNlp(sc, opt, std, build_cases(sc, opt, build_problem(sc, opt)))
    o = nlp.core.opti
    lam = ca.MX.sym("lam", o.ng)
    H = ca.hessian(o.f + ca.dot(lam, o.g), o.x)[0].sparsity()
    J = ca.jacobian(o.g, o.x).sparsity()
    K = (ca.vertcat(ca.horzcat(H, J.T), ca.horzcat(J, ca.Sparsity(o.ng, o.ng)))
         + ca.Sparsity.diag(o.nx + o.ng))
    L, _ = K.ldl(True)
    # IPOPT writes through CasADi to Python's sys.stdout, or to file descriptor 1
    with tempfile.TemporaryFile("w+") as log, contextlib.redirect_stdout(io.StringIO()) as out:
        saved = os.dup(1)
        os.dup2(log.fileno(), 1)
        try:
            nlp.run()
        finally:
            ctypes.CDLL(None).fflush(None)   # buffered C output, into the log
            os.dup2(saved, 1)
            os.close(saved)
        log.seek(0)
        text = log.read() + out.getvalue()
    mumps = [int(v) for v in re.findall(r"factorization \(INFO\(9\)\) = (\d+)", text)]
    return {"cases": n, "kkt_size": o.nx + o.ng, "kkt_nonzeros": K.nnz(),
            "amd_factor_nonzeros": L.nnz(), "mumps_factor_numbers": max(mumps) if mumps else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, nargs="+", default=[1, 2, 4])
    a = ap.parse_args(argv)
    rows = [fill(n) for n in a.cases]
    print(f"{'cases':>5} {'KKT size':>9} {'KKT nnz':>9} {'AMD factor':>11} {'MUMPS factor':>13}")
    for r in rows:
        print(f"{r['cases']:>5} {r['kkt_size']:>9} {r['kkt_nonzeros']:>9} "
              f"{r['amd_factor_nonzeros']:>11} {r['mumps_factor_numbers'] or '-':>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
