"""The local solvers of :func:`hylos.posture.optimal.optimal_posture` (module docstring there).

Each takes ``at`` (p -> dict with ``log_phi``, ``log_grad``, ``g``, ``gjac``: log(Phi_ext), its
gradient, the constraints g >= 0 and their Jacobian), a start, the box [lo, hi] and a budget,
and returns (p, status, message, iterations). ``on_iteration`` (p -> None, after each
iteration) may be None for slsqp (SciPy then skips its per-call callback inspection).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from hylos.posture.optimal_result import OptimizationStatus

#: SLSQP works on p / SLSQP_SCALE [rad, m]: its first quasi-Newton step is the gradient itself
#: (identity Hessian), which in p's own units jumps metres where |grad log Phi| is ~5 and sends
#: the run to whichever family it lands in (measured: 0.02 finds the best family at 25/90,
#: 30/60, 35/45, 20/0 from the seeds alone; 1 misses three of them)
SLSQP_SCALE = 0.02


def slsqp(at, start, lo, hi, max_iterations, tolerance, on_iteration):
    """scipy SLSQP on log(Phi_ext) with the constraints g >= 0 and the box (scaled p)."""
    s = SLSQP_SCALE
    res = minimize(
        lambda y: at(y * s)["log_phi"],
        start / s,
        jac=lambda y: at(y * s)["log_grad"] * s,
        method="SLSQP",
        bounds=list(zip(lo / s, hi / s, strict=True)),
        constraints=[
            {
                "type": "ineq",
                "fun": lambda y: at(y * s)["g"],
                "jac": lambda y: at(y * s)["gjac"] * s,
            }
        ],
        callback=None if on_iteration is None else (lambda y: on_iteration(y * s)),
        options={"maxiter": max_iterations, "ftol": tolerance},
    )
    res.x = res.x * s
    raw_status = int(res.status)
    status = (
        OptimizationStatus.CONVERGED
        if raw_status == 0
        else OptimizationStatus.MAX_ITERATIONS
        if raw_status == 9
        else OptimizationStatus.STALLED
    )
    return np.asarray(res.x, dtype=float), status, str(res.message), int(res.nit)


def feasibility_phase(prob, start: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Phase 1: minimise sum min(0, g - 1e-4)^2 within the box (L-BFGS-B) for a strict start."""
    margin = 1e-4

    def fun(x):
        r = prob.with_gradient(np.clip(x, lo, hi))
        short = np.minimum(r["g"] - margin, 0.0)
        return float(np.sum(short**2)), 2 * r["gjac"].T @ short

    res = minimize(
        fun, start, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)),
        options={"maxiter": 200, "ftol": 1e-16, "gtol": 1e-14},
    )  # fmt: skip
    x = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    return x if np.all(np.isfinite(x)) else start


def penalised_cg(at, start, lo, hi, max_iterations, tolerance, on_iteration):
    """Conjugate gradient (scipy CG) on Phi + c sum min(0, g)^2, c raised over three rounds."""
    x = start.copy()
    total = 0
    status = OptimizationStatus.CONVERGED
    message = ""
    width = hi - lo

    def box_pen(x):  # keep CG inside the box too (quadratic wall)
        below = np.minimum(x - lo, 0.0) / width
        above = np.minimum(hi - x, 0.0) / width
        return below, above

    for c in (1e3, 1e5, 1e7):

        def fun(x, c=c):
            r = at(x)
            viol = np.minimum(r["g"], 0.0)
            below, above = box_pen(x)
            val = r["log_phi"] + c * (np.sum(viol**2) + np.sum(below**2) + np.sum(above**2))
            grad = r["log_grad"] + 2 * c * (r["gjac"].T @ viol) + 2 * c * (below - above) / width
            return val, grad

        budget = max(max_iterations - total, 1)
        res = minimize(
            fun, x, jac=True, method="CG", callback=on_iteration,
            options={"maxiter": budget, "gtol": max(tolerance, 1e-8) * 1e3},
        )  # fmt: skip
        total += int(res.nit)
        if np.all(np.isfinite(res.x)):
            x = np.asarray(res.x, dtype=float)
        message = f"CG (penalty {c:.0e}): {res.message}"
        if res.status == 1:
            status = OptimizationStatus.MAX_ITERATIONS
            break
        if res.status != 0:
            status = OptimizationStatus.STALLED
        if total >= max_iterations:
            status = OptimizationStatus.MAX_ITERATIONS
            break
    return x, status, message, total
