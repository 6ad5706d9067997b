"""The local solvers of :func:`hylos.posture.optimal.optimal_posture` (module docstring there).

Each takes ``at`` (p -> dict with ``log_phi``, ``log_grad``, ``g``, ``gjac``: log(Phi_ext), its
gradient, the constraints g >= 0 and their Jacobian), a start, the box [lo, hi] and a budget,
and returns (p, status, message, iterations). ``on_iteration`` (p -> None, after each
iteration) may be None for slsqp (SciPy then skips its per-call callback inspection).
"""

from __future__ import annotations

import numpy as np

from hylos.posture import phi_kernel as pk
from hylos.posture import sqp
from hylos.posture.optimal_problem import LOG_OFFSET
from hylos.posture.optimal_result import OptimizationStatus

#: SLSQP works on p / SLSQP_SCALE [rad, m]: its first quasi-Newton step is the gradient itself
#: (identity Hessian), which in p's own units jumps metres where |grad log Phi| is ~5 and sends
#: the run to whichever family it lands in (measured: 0.02 finds the best family at 25/90,
#: 30/60, 35/45, 20/0 from the seeds alone; 1 misses three of them)
SLSQP_SCALE = 0.02


def slsqp(at, start, lo, hi, max_iterations, tolerance, on_iteration):
    """scipy SLSQP on log(Phi_ext) with the constraints g >= 0 and the box (scaled p)."""
    from scipy.optimize import minimize  # here: importing this module loads no SciPy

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
    from scipy.optimize import minimize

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
    from scipy.optimize import minimize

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


#: use the compiled SQP (:mod:`hylos.posture.sqp`) where the exact-gradient kernel applies
#: (False: scipy's SLSQP everywhere, the reference path; the benchmark compares both)
COMPILED_SQP = True
_SQP_STATUS = {}


def compiled_sqp(prob, start, lo, hi, max_iterations, tolerance, out_of_time, on_iteration):
    """:mod:`hylos.posture.sqp` on the problem of :func:`slsqp` (the same scaling, box and
    stopping tolerance), for a problem with the compiled kernel (``prob._kernel_prm``).

    out_of_time (() -> bool) or None: checked between iterations (then one iteration per
    compiled call). Returns (p, status, message, iterations, final) where ``final`` is
    (values, jacobian) at p [the kernel's layout] and (best_p, best_phi) the best admissible
    point evaluated; status None when the solver gave up (incompatible linearised
    constraints, undefined start): the caller then runs the reference path.
    """
    if not _SQP_STATUS:
        _SQP_STATUS.update({
            sqp.CONVERGED: OptimizationStatus.CONVERGED,
            sqp.MAX_ITERATIONS: OptimizationStatus.MAX_ITERATIONS,
            sqp.LINE_SEARCH_FAILED: OptimizationStatus.STALLED,
        })  # fmt: skip
    solver = sqp.compiled_solver()
    n = start.shape[0]
    m = pk.N_G + 2 * n
    s = SLSQP_SCALE
    y = np.array(start, dtype=float) / s
    B = np.empty((n, n))
    mu = np.empty(m)
    lam = np.empty(m)
    istate = np.zeros(sqp.N_ISTATE, dtype=np.int64)
    fstate = np.zeros(sqp.N_FSTATE)
    values = np.empty(pk.N_OUT)
    jac = np.empty((pk.N_OUT, n))
    best_x = np.array(start, dtype=float)
    work = np.empty(pk.N_OUT, dtype=np.complex128)
    stepwise = out_of_time is not None or on_iteration is not None
    steps = 1 if stepwise else max_iterations + 1
    timed_out = False
    while True:
        done = int(istate[sqp.I_ITER])
        code = solver(
            y, B, mu, istate, fstate, values, jac, best_x, lam, prob._kernel_prm, lo, hi, s,
            pk.PHI_EXT, pk.PHI, pk.G0, pk.N_G, LOG_OFFSET, float(tolerance), int(max_iterations),
            steps, work,
        )  # fmt: skip
        if on_iteration is not None and istate[sqp.I_ITER] > done:
            on_iteration(y * s)
        if code != sqp.RUNNING:
            break
        if out_of_time is not None and out_of_time():
            timed_out = True
            break
    prob.evaluations += int(istate[sqp.I_EVALS])
    best = (best_x.copy(), float(fstate[sqp.F_BEST_PHI]))
    iters = int(istate[sqp.I_ITER])
    if timed_out:
        return y * s, OptimizationStatus.TIME_BUDGET, "", iters, ((values, jac), best)
    if code not in _SQP_STATUS:
        return y * s, None, sqp.STATUS_TEXT[code], iters, (None, best)
    return y * s, _SQP_STATUS[code], sqp.STATUS_TEXT[code], iters, ((values, jac), best)
