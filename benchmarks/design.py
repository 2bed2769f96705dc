"""Moerder-Calise against BFGS with the analytic gradient, to the same gain accuracy.

    python benchmarks/design.py --json

The problem: the shipped loaded cantilever (ClMass) with 10 modes (20 states),
two moment-pair actuators with collocated moment-rate sensors (MIMO, 2 x 2
gain), zeta = 0.005, Q = plant energy, R = I.  A reference gain comes from
Moerder-Calise run to a gain residual of 1e-11.  Each method is then timed
until its gain is within --accuracy (relative) of the reference: Moerder-
Calise by its residual tolerance, BFGS (scipy) by its gradient tolerance; the
loosest tolerance that reaches the accuracy is the one timed.  Both work on the
same balanced problem (the diagonal similarity output_feedback applies, which
changes neither G nor J).  When BFGS cannot reach --accuracy at all (J is flat
near the optimum and its line search stops on precision loss), both are
compared at the tightest accuracy BFGS does reach, and the JSON says so.  The
goal is Moerder-Calise at least 3x faster.

The "impulse_response" entry times the closed-loop impulse response of the
design as `design` simulates it (ClMass, R = I, the 80-element plant, 320
states) by process CPU time, medians of --repeats: the pointwise evaluation
every exponential (the implementation before issue 12, kept here as the
baseline) against cmr_kb's one-eigenvalue-per-conjugate-pair sum with a
reused exp(lambda dt j) table, and their largest difference relative to the
peak.  The "default_r" entry times design_controller with the default r
search against an explicit r, both without simulation.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

# One BLAS thread unless the caller says otherwise: on these small matrices
# threads cost more CPU than they give, and their spinning swamps CPU-time ratios
# on a shared machine (set OMP_NUM_THREADS / OPENBLAS_NUM_THREADS to change it).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import scipy.linalg
import scipy.optimize
from _timing import best_time

from cmr_kb.control import (
    design_controller,
    energy_weight,
    impulse_response,
    instrumentation,
    modal_state_space,
    output_feedback,
    output_feedback_cost,
)
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.structures import solve_modes, spec_for_frame


def problem(modes: int):
    """The balanced MIMO ClMass problem with ``modes`` modes (2 x modes states).

    The shipped mesh has 20 elements (40 degrees of freedom); beyond 20 modes the
    beam is meshed with as many elements as modes, so the kept modes are the
    mesh's lower half.
    """
    kb = load_knowledge(default_knowledge_path())
    overrides = {"damping_ratio": 0.005}
    if modes > 20:
        overrides["elements"] = modes
    spec = spec_for_frame(kb, "ClMass", overrides)
    sol = solve_modes(spec, modes)
    acts, sens = instrumentation("moment-rate", spec.actuators_x)
    ss = modal_state_space(sol, acts, sens)
    A, B, C, Q, X0 = ss.A, ss.B, ss.C, energy_weight(ss.omega), np.eye(ss.n_states)
    _, (t, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A, B, C = A / t[:, None] * t[None, :], B / t[:, None], C * t[None, :]
    Q, X0 = Q * t[:, None] * t[None, :], X0 / t[:, None] / t[None, :]
    return A, B, C, Q, np.eye(len(acts)), X0


def cpu_median(fn, repeats: int):
    """Median process CPU time of ``repeats`` calls [s], and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


def pointwise_impulse_response(A_c, z0, rows, t):
    """The impulse response as evaluated before issue 12: every exponential, both of each pair."""
    rows = np.atleast_2d(rows)
    lam, V = np.linalg.eig(A_c)
    coef = np.linalg.solve(V, z0.astype(complex))
    RV = rows @ V
    out = np.empty((rows.shape[0], len(t)))
    chunk = max(1, 2_000_000 // max(1, len(lam)))
    for start in range(0, len(t), chunk):
        tt = t[start:start + chunk]
        E = np.exp(np.outer(lam, tt)) * coef[:, None]
        out[:, start:start + chunk] = (RV @ E).real
    return out


def impulse_benchmark(repeats: int, seconds: float) -> dict:
    kb = load_knowledge(default_knowledge_path())
    report = design_controller(kb, "ClMass", zeta=0.005, r=1.0, simulate=False)
    plant, G = report.plant, report.G
    A_c = plant.A - plant.B @ G @ plant.C
    x = 1.0
    z0 = plant.force_column(x)
    rows = np.vstack([plant.velocity_row(x), -G @ plant.C])
    t = np.arange(0.0, seconds, 2 * np.pi / float(report.design.omega.max()) / 20)
    old_s, old = cpu_median(lambda: pointwise_impulse_response(A_c, z0, rows, t), repeats)
    new_s, new = cpu_median(lambda: impulse_response(A_c, z0, rows, t).outputs, repeats)
    return {"states": A_c.shape[0], "samples": len(t), "window_s": seconds,
            "pointwise_cpu_s": old_s, "paired_table_cpu_s": new_s, "speedup": old_s / new_s,
            "max_difference_relative_to_peak": float(np.abs(old - new).max() / np.abs(old).max())}


def default_r_benchmark(repeats: int) -> dict:
    kb = load_knowledge(default_knowledge_path())
    auto_s, auto = cpu_median(lambda: design_controller(kb, "ClMass", zeta=0.005, simulate=False), repeats)
    given_s, _ = cpu_median(lambda: design_controller(kb, "ClMass", zeta=0.005, r=auto.settings["r"],
                                                      simulate=False), repeats)
    return {"auto_cpu_s": auto_s, "given_r_cpu_s": given_s, "ratio": auto_s / given_s,
            "r": auto.settings["r"], "solves": auto.r_choice.designs}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, default=10, help="modes in the design model (states = 2x)")
    parser.add_argument("--accuracy", type=float, default=1e-6, help="relative gain accuracy to reach")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    parser.add_argument("--impulse-window", type=float, default=60.0, metavar="S",
                        help="simulated window of the impulse-response timing [s]")
    args = parser.parse_args(argv)
    A, B, C, Q, R, X0 = problem(args.modes)
    m, p = B.shape[1], C.shape[0]
    ref = output_feedback(A, B, C, Q, R, X0, tol=1e-11)
    G_ref = ref.G

    def error(G):
        return float(np.linalg.norm(G - G_ref) / np.linalg.norm(G_ref))

    def fun(g):
        J, grad = output_feedback_cost(A, B, C, Q, R, X0, g.reshape(m, p))
        return J, grad.ravel()

    def run_bfgs(gtol):
        return scipy.optimize.minimize(fun, np.zeros(m * p), jac=True, method="BFGS",
                                       options={"gtol": gtol, "maxiter": 10000})

    gtols = (1e1, 1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12)
    reachable = min(error(run_bfgs(g).x.reshape(m, p)) for g in gtols)
    target = max(args.accuracy, reachable)

    mc = None
    for tol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        seconds, result = best_time(lambda tol=tol: output_feedback(A, B, C, Q, R, X0, tol=tol), args.repeats)
        if error(result.G) <= target:
            mc = {"seconds": seconds, "iterations": result.iterations, "tolerance": tol,
                  "gain_error": error(result.G), "J": result.J}
            break
    bfgs = None
    for gtol in gtols:
        seconds, res = best_time(lambda gtol=gtol: run_bfgs(gtol), args.repeats)
        if error(res.x.reshape(m, p)) <= target:
            bfgs = {"seconds": seconds, "iterations": int(res.nit), "evaluations": int(res.nfev), "gtol": gtol,
                    "gain_error": error(res.x.reshape(m, p)), "J": float(res.fun), "message": res.message}
            break
    out = {
        "states": A.shape[0], "inputs": m, "outputs": p, "requested_accuracy": args.accuracy,
        "bfgs_best_accuracy": reachable, "compared_at_accuracy": target,
        "reference": {"J": ref.J, "iterations": ref.iterations, "residual": ref.residual},
        "moerder_calise": mc, "bfgs": bfgs,
        "speedup": (bfgs["seconds"] / mc["seconds"]) if mc and bfgs else None,
        "goal_speedup": 3.0,
        "blas_threads": os.environ.get("OMP_NUM_THREADS"),
        "impulse_response": impulse_benchmark(args.repeats, args.impulse_window),
        "default_r": default_r_benchmark(args.repeats),
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
