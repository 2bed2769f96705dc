"""Moerder-Calise against BFGS with the analytic gradient, to the same gain accuracy.

    python benchmarks/design.py --json

The problem: the shipped loaded cantilever (ClMass) with 10 modes (20 states),
two moment-pair actuators with collocated moment-rate sensors (MIMO, 2 x 2
gain), zeta = 0.005, Q = plant energy, R = I.  A reference gain comes from
Moerder-Calise run to a gain residual of 1e-11.  Each method is then timed
until its gain is within --accuracy (relative) of the reference (CPU time,
median of --repeats): Moerder-Calise by its residual tolerance, BFGS (scipy)
by its gradient tolerance; the loosest tolerance that reaches the accuracy is the one timed.  Both work on the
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

The "sampled_auto_r" entry (--auto-r-modes, default 4 8 16 32) times r = auto of the
sampled design (500 Hz, one-sample delay) at each design order, once each (CPU time):
designs per search (goal at most 30) and the exponent of CPU time in the order (goal at
most 2).

The "states_sweep" entry (--sweep-modes, default 10 20 40 80: 20 to 160
states) compares Moerder-Calise with a well-tuned BFGS at equal gain accuracy,
CPU time, medians of --repeats.  The BFGS starts where Moerder-Calise does
(G = 0), uses the analytic gradient, and its initial inverse Hessian is
Moerder-Calise's own step, H0 = (1/2) R^-1 (x) (C S0 C')^-1 at the start, so
its first step is Moerder-Calise's first step; it is stopped by an oracle at
the first iteration whose gain is within the accuracy (the most favourable
stopping rule it can have: its gradient test stalls on the round-off of J
near the optimum).  Both share cmr_kb's evaluation (one Schur form for the
stability check and both Lyapunov solves), so their ratio is that of the
algorithms; "bfgs_scipy_solvers" runs the same BFGS on the evaluation as a
user writes it with scipy (eigvals and two solve_continuous_lyapunov calls,
the implementation before issue 12), and "evaluation" times one evaluation
each way.  "well_tuned_bfgs_own_stop" is the same BFGS stopped by its own
gradient test, the loosest gtol whose result is within the accuracy (what a
user without the reference gain gets).

Each sweep point reports ``goal``, ``measured`` (the CPU-time ratio BFGS /
Moerder-Calise), ``met`` and, when missed, a ``reason`` computed from the counts:
the ratio factors exactly into (BFGS evaluations / Moerder-Calise evaluations) x
(BFGS time per evaluation / Moerder-Calise time per evaluation).  ``goals`` at the
top collects every goal of issue 12 this script checks.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

# One BLAS thread unless the caller says otherwise: on these small matrices
# threads cost more CPU than they give, and their spinning swamps CPU-time ratios
# on a shared machine (set OMP_NUM_THREADS / OPENBLAS_NUM_THREADS to change it).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import scipy.linalg
import scipy.optimize

from cmr_kb.control import (
    balance_problem,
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _timing import cpu_median  # noqa: E402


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
    A, B, C, Q, X0 = balance_problem(ss.A, ss.B, ss.C, energy_weight(ss.omega), np.eye(ss.n_states))
    return A, B, C, Q, np.eye(len(acts)), X0


def pointwise_impulse_response(A_c, z0, rows, t):
    """The impulse response as evaluated before issue 12: every exponential, both of each pair."""
    rows = np.atleast_2d(rows)
    lam, V = np.linalg.eig(A_c)
    coef = np.linalg.solve(V, z0.astype(complex))
    RV = rows @ V
    out = np.empty((rows.shape[0], len(t)))
    chunk = max(1, 2_000_000 // max(1, len(lam)))
    for start in range(0, len(t), chunk):
        tt = t[start : start + chunk]
        E = np.exp(np.outer(lam, tt)) * coef[:, None]
        out[:, start : start + chunk] = (RV @ E).real
    return out


def impulse_benchmark(repeats: int, seconds: float) -> dict:
    kb = load_knowledge(default_knowledge_path())
    report = design_controller(kb, "ClMass", damping_ratio=0.005, r=1.0, simulate=False)
    plant, G = report.plant, report.G
    A_c = plant.A - plant.B @ G @ plant.C
    x = 1.0
    z0 = plant.force_column(x)
    rows = np.vstack([plant.velocity_row(x), -G @ plant.C])
    t = np.arange(0.0, seconds, 2 * np.pi / float(report.design.omega.max()) / 20)
    old_s, old = cpu_median(lambda: pointwise_impulse_response(A_c, z0, rows, t), repeats)
    new_s, new = cpu_median(lambda: impulse_response(A_c, z0, rows, t).outputs, repeats)
    return {
        "states": A_c.shape[0],
        "samples": len(t),
        "window_s": seconds,
        "pointwise_cpu_s": old_s,
        "paired_table_cpu_s": new_s,
        "speedup": old_s / new_s,
        "max_difference_relative_to_peak": float(np.abs(old - new).max() / np.abs(old).max()),
    }


def default_r_benchmark(repeats: int) -> dict:
    kb = load_knowledge(default_knowledge_path())
    auto_s, auto = cpu_median(lambda: design_controller(kb, "ClMass", damping_ratio=0.005, simulate=False), repeats)
    given_s, _ = cpu_median(
        lambda: design_controller(kb, "ClMass", damping_ratio=0.005, r=auto.settings["r"], simulate=False), repeats
    )
    return {
        "auto_cpu_s": auto_s,
        "given_r_cpu_s": given_s,
        "ratio": auto_s / given_s,
        "r": auto.settings["r"],
        "solves": auto.r_choice.designs,
    }


def sampled_auto_r_benchmark(modes: list[int], repeats: int) -> dict:
    """r = auto of the sampled design (500 Hz, one-sample delay, ClMass, moment-rate, 2 pairs) at
    each design order: CPU time, designs per search, and the cost exponent in the order."""
    kb = load_knowledge(default_knowledge_path())
    points = []
    for n in modes:
        seconds, report = cpu_median(
            lambda n=n: design_controller(
                kb, "ClMass", damping_ratio=0.005, n_modes=n, rate_hz=500.0, delay=True, simulate=False
            ),
            repeats,
        )
        points.append(
            {
                "modes": n,
                "cpu_s": seconds,
                "designs": report.r_choice.designs,
                "r": report.settings["r"],
                "limited_by": report.r_choice.limited_by,
                "first_mode_damping": report.margins.first_mode_damping,
                "gain_margin_db": report.margins.gain_margin_db,
                "delay_margin_samples": report.margins.delay_margin_samples,
            }
        )
    most = max(p["designs"] for p in points)
    exponent = None
    if len(points) > 1:
        x = np.log([p["modes"] for p in points])
        y = np.log([p["cpu_s"] for p in points])
        exponent = float(np.polyfit(x, y, 1)[0])
    goals = {
        "designs_per_search": {"goal": 30, "measured": most, "met": most <= 30},
        "cost_exponent_in_order": {"goal": 2.0, "measured": exponent, "met": exponent is not None and exponent <= 2.0},
    }
    if not goals["cost_exponent_in_order"]["met"] and exponent is not None:
        per_design = [p["cpu_s"] / p["designs"] for p in points]
        goals["cost_exponent_in_order"]["reason"] = (
            f"CPU per design grows from {per_design[0]:.3g} s to {per_design[-1]:.3g} s "
            f"({len(points)} orders); the designs per search stay within {most}"
        )
    return {"points": points, "goals": goals}


def textbook_cost(A, B, C, Q, R, X0, G):
    """J and dJ/dG as evaluated before issue 12: eigvals, then scipy's Lyapunov solver twice."""
    Ac = A - B @ G @ C
    lam = np.linalg.eigvals(Ac)
    if lam.real.max() >= -1e-12 * max(1.0, float(np.abs(lam).max())):
        return float("inf"), np.zeros_like(G)
    P = scipy.linalg.solve_continuous_lyapunov(Ac.T, -(Q + C.T @ G.T @ R @ G @ C))
    S = scipy.linalg.solve_continuous_lyapunov(Ac, -X0)
    P, S = (P + P.T) / 2, (S + S.T) / 2
    CSC = C @ S @ C.T
    return float(np.trace(P @ X0)), 2 * (R @ G @ CSC - B.T @ P @ S @ C.T)


def count_evaluations(fn):
    """Calls of cmr_kb's internal evaluation during fn() (reported, never timed)."""
    module = sys.modules["cmr_kb.control.output_feedback"]
    original, calls = module._evaluate, [0]

    def counted(*a, **k):
        calls[0] += 1
        return original(*a, **k)

    module._evaluate = counted
    try:
        fn()
    finally:
        module._evaluate = original
    return calls[0]


def sweep_point(modes: int, accuracy: float, repeats: int) -> dict:
    """Moerder-Calise against the well-tuned BFGS on 2 x modes states (see the module docstring)."""
    A, B, C, Q, R, X0 = problem(modes)
    m, p = B.shape[1], C.shape[0]
    G_ref = output_feedback(A, B, C, Q, R, X0, tol=1e-11).G

    def error(G):
        return float(np.linalg.norm(G - G_ref) / np.linalg.norm(G_ref))

    mc = None
    for tol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        result = output_feedback(A, B, C, Q, R, X0, tol=tol)
        if error(result.G) <= accuracy:
            seconds, result = cpu_median(lambda tol=tol: output_feedback(A, B, C, Q, R, X0, tol=tol), repeats)
            evaluations = count_evaluations(lambda tol=tol: output_feedback(A, B, C, Q, R, X0, tol=tol))
            mc = {
                "cpu_s": seconds,
                "iterations": result.iterations,
                "evaluations": evaluations,
                "tolerance": tol,
                "gain_error": error(result.G),
            }
            break
    G0 = np.zeros((m, p))
    S0 = scipy.linalg.solve_continuous_lyapunov(A - B @ G0 @ C, -X0)
    W = np.linalg.inv(C @ ((S0 + S0.T) / 2) @ C.T)
    H0 = 0.5 * np.kron(np.linalg.inv(R), (W + W.T) / 2)  # row-major vec(R^-1 X W) = (R^-1 (x) W) vec(X)

    def make_fun(cost, counter):
        def fun(g):
            counter[0] += 1
            J, grad = cost(A, B, C, Q, R, X0, g.reshape(m, p))
            return J, grad.ravel()

        return fun

    # The first iteration whose gain is within the accuracy (the oracle stop).
    errors: list[float] = []
    scipy.optimize.minimize(
        make_fun(output_feedback_cost, [0]),
        G0.ravel(),
        jac=True,
        method="BFGS",
        callback=lambda g: errors.append(error(g.reshape(m, p))),
        options={"gtol": 1e-12, "maxiter": 200, "hess_inv0": H0},
    )
    reached = next((k + 1 for k, e in enumerate(errors) if e <= accuracy), None)
    bfgs = scipy_bfgs = None
    if reached is not None:

        def run(cost, counter):
            return scipy.optimize.minimize(
                make_fun(cost, counter),
                G0.ravel(),
                jac=True,
                method="BFGS",
                options={"gtol": 1e-300, "maxiter": reached, "hess_inv0": H0},
            )

        counter = [0]
        seconds, res = cpu_median(lambda: run(output_feedback_cost, counter), repeats)
        bfgs = {
            "cpu_s": seconds,
            "iterations": int(res.nit),
            "evaluations": counter[0] // repeats,
            "gain_error": error(res.x.reshape(m, p)),
        }
        counter = [0]
        seconds, res = cpu_median(lambda: run(textbook_cost, counter), repeats)
        scipy_bfgs = {
            "cpu_s": seconds,
            "iterations": int(res.nit),
            "evaluations": counter[0] // repeats,
            "gain_error": error(res.x.reshape(m, p)),
        }
    # The same BFGS with its own stopping rule: the loosest gradient tolerance that reaches the accuracy.
    own_stop = None
    for gtol in (1e1, 1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):

        def run_gtol(counter, gtol=gtol):
            return scipy.optimize.minimize(
                make_fun(output_feedback_cost, counter),
                G0.ravel(),
                jac=True,
                method="BFGS",
                options={"gtol": gtol, "maxiter": 10000, "hess_inv0": H0},
            )

        if error(run_gtol([0]).x.reshape(m, p)) <= accuracy:
            counter = [0]
            seconds, res = cpu_median(lambda: run_gtol(counter), repeats)
            own_stop = {
                "cpu_s": seconds,
                "iterations": int(res.nit),
                "evaluations": counter[0] // repeats,
                "gtol": gtol,
                "gain_error": error(res.x.reshape(m, p)),
                "message": res.message,
            }
            break
    G_mid = 0.5 * G_ref
    calls = max(3, 400 // modes)
    new_s, _ = cpu_median(lambda: [output_feedback_cost(A, B, C, Q, R, X0, G_mid) for _ in range(calls)], repeats)
    old_s, _ = cpu_median(lambda: [textbook_cost(A, B, C, Q, R, X0, G_mid) for _ in range(calls)], repeats)
    return {
        "states": A.shape[0],
        "accuracy": accuracy,
        "moerder_calise": mc,
        "well_tuned_bfgs": bfgs,
        "bfgs_scipy_solvers": scipy_bfgs,
        "well_tuned_bfgs_own_stop": own_stop,
        "speedup": bfgs["cpu_s"] / mc["cpu_s"] if mc and bfgs else None,
        "speedup_vs_bfgs_scipy_solvers": scipy_bfgs["cpu_s"] / mc["cpu_s"] if mc and scipy_bfgs else None,
        "speedup_vs_bfgs_own_stop": own_stop["cpu_s"] / mc["cpu_s"] if mc and own_stop else None,
        "evaluation": {"schur_s": new_s / calls, "scipy_solvers_s": old_s / calls, "speedup": old_s / new_s},
        **speedup_goal(mc, bfgs, "the well-tuned BFGS"),
    }


#: Issue 12: Moerder-Calise at least this many times faster than BFGS (plain, and well-tuned per state count).
GOAL_SPEEDUP = 3.0


def speedup_goal(mc: dict | None, bfgs: dict | None, against: str) -> dict:
    """``goal``, ``measured``, ``met`` and, when missed, the ``reason`` from the evaluation counts."""
    out: dict = {"goal": f"Moerder-Calise >= {GOAL_SPEEDUP:g}x faster than {against} (CPU time)"}
    if not (mc and bfgs):
        missing = "Moerder-Calise" if not mc else against
        return {
            **out,
            "measured": None,
            "met": False,
            "reason": f"{missing} did not reach the accuracy, so there is no ratio",
        }
    ratio = bfgs["cpu_s"] / mc["cpu_s"]
    out.update({"measured": ratio, "met": ratio >= GOAL_SPEEDUP})
    if not out["met"]:
        count_ratio = bfgs["evaluations"] / mc["evaluations"]
        per_mc, per_bfgs = mc["cpu_s"] / mc["evaluations"], bfgs["cpu_s"] / bfgs["evaluations"]
        out["reason"] = (
            f"{against} needs {bfgs['evaluations']} evaluations and Moerder-Calise {mc['evaluations']} "
            f"(ratio {count_ratio:.2f}); per evaluation {against} takes {per_bfgs * 1e3:.3g} ms and "
            f"Moerder-Calise {per_mc * 1e3:.3g} ms (ratio {per_bfgs / per_mc:.2f}); the speed-up "
            f"{ratio:.2f} = {count_ratio:.2f} x {per_bfgs / per_mc:.2f}, and reaching {GOAL_SPEEDUP:g}x at this "
            f"evaluation count ratio would need {against} to cost {GOAL_SPEEDUP / count_ratio:.2f}x "
            "Moerder-Calise's time per evaluation"
        )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, default=10, help="modes in the design model (states = 2x)")
    parser.add_argument("--accuracy", type=float, default=1e-6, help="relative gain accuracy to reach")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    parser.add_argument(
        "--impulse-window",
        type=float,
        default=60.0,
        metavar="S",
        help="simulated window of the impulse-response timing [s]",
    )
    parser.add_argument(
        "--auto-r-modes",
        type=int,
        nargs="*",
        default=[4, 8, 16, 32],
        metavar="N",
        help="design orders of the sampled r = auto benchmark (none: skip it)",
    )
    parser.add_argument(
        "--sweep-modes",
        type=int,
        nargs="*",
        default=[10, 20, 40, 80],
        metavar="N",
        help="modes of the states sweep against the well-tuned BFGS (none: no sweep)",
    )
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
        return scipy.optimize.minimize(
            fun, np.zeros(m * p), jac=True, method="BFGS", options={"gtol": gtol, "maxiter": 10000}
        )

    gtols = (1e1, 1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12)
    reachable = min(error(run_bfgs(g).x.reshape(m, p)) for g in gtols)
    target = max(args.accuracy, reachable)

    mc = None
    for tol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        seconds, result = cpu_median(lambda tol=tol: output_feedback(A, B, C, Q, R, X0, tol=tol), args.repeats)
        if error(result.G) <= target:
            evaluations = count_evaluations(lambda tol=tol: output_feedback(A, B, C, Q, R, X0, tol=tol))
            mc = {
                "seconds": seconds,
                "iterations": result.iterations,
                "evaluations": evaluations,
                "tolerance": tol,
                "gain_error": error(result.G),
                "J": result.J,
            }
            break
    bfgs = None
    for gtol in gtols:
        seconds, res = cpu_median(lambda gtol=gtol: run_bfgs(gtol), args.repeats)
        if error(res.x.reshape(m, p)) <= target:
            bfgs = {
                "seconds": seconds,
                "iterations": int(res.nit),
                "evaluations": int(res.nfev),
                "gtol": gtol,
                "gain_error": error(res.x.reshape(m, p)),
                "J": float(res.fun),
                "message": res.message,
            }
            break
    sweep = [sweep_point(k, args.accuracy, args.repeats) for k in args.sweep_modes]
    plain = speedup_goal(
        {"cpu_s": mc["seconds"], "evaluations": mc["evaluations"]} if mc else None,
        {"cpu_s": bfgs["seconds"], "evaluations": bfgs["evaluations"]} if bfgs else None,
        "plain BFGS",
    )
    out = {
        "goals": {
            "plain_bfgs": {"states": A.shape[0], **plain},
            **{
                f"well_tuned_bfgs_{point['states']}_states": {
                    key: point[key] for key in ("goal", "measured", "met", "reason") if key in point
                }
                for point in sweep
            },
        },
        "states": A.shape[0],
        "inputs": m,
        "outputs": p,
        "requested_accuracy": args.accuracy,
        "bfgs_best_accuracy": reachable,
        "compared_at_accuracy": target,
        "reference": {"J": ref.J, "iterations": ref.iterations, "residual": ref.residual},
        "moerder_calise": mc,
        "bfgs": bfgs,
        "speedup": (bfgs["seconds"] / mc["seconds"]) if mc and bfgs else None,
        "goal_speedup": 3.0,
        "blas_threads": os.environ.get("OMP_NUM_THREADS"),
        "states_sweep": sweep,
        "goal_sweep_speedup": 3.0,
        "impulse_response": impulse_benchmark(args.repeats, args.impulse_window),
        "default_r": default_r_benchmark(args.repeats),
        "sampled_auto_r": sampled_auto_r_benchmark(args.auto_r_modes, 1) if args.auto_r_modes else None,
    }
    if out["sampled_auto_r"] is not None:
        out["goals"].update({f"sampled_auto_r_{k}": v for k, v in out["sampled_auto_r"]["goals"].items()})
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
