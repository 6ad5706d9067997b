"""A compiled SQP for the optimal posture (Eq. 12) with exact gradients: no Python per iteration.

The same problem as :func:`hylos.posture.local_solvers.slsqp` (the readable reference path,
scipy's SLSQP): minimise f(y) = log(Phi_ext(s y) + LOG_OFFSET) over the scaled posture
y = p / s (s = :data:`~hylos.posture.local_solvers.SLSQP_SCALE`) subject to g(s y) >= 0 and the
box lo <= s y <= hi. Each iteration (sequential quadratic programming, Powell 1978; the steps
of Kraft's SLSQP):

1. the QP min 1/2 d^T B d + grad f^T d s.t. J_g d + g >= 0 and the box, solved by the dual
   active-set method of Goldfarb & Idnani (1983) (:func:`hylos.posture.sqp_qp.qp_solve`:
   strictly convex, starts from the unconstrained minimum, no feasible start needed; n ~ 7,
   m ~ 42, dense);
2. a line search on the L1 merit function f + sum_j mu_j max(0, -g_j) (mu_j from the QP's
   multipliers, raised as in SLSQP), Armijo with quadratic interpolation, steps >= 0.1;
3. a damped BFGS update of B (Powell's damping keeps B positive definite) with the gradient of
   the Lagrangian; B starts as the identity (as SLSQP), and is reset to it when a QP fails
   (rounding can make B singular), before the QP is declared incompatible.

Stopping test (SLSQP's, ``tolerance`` = its ftol): after a step, (|f_new - f| < tol or
|step| < tol) and the summed constraint violation < tol; or the QP's predicted decrease
|grad^T d| + sum |lambda_j g_j| < tol at an admissible point.

The objective terms and their Jacobian come from one kernel interface,
``evaluate(x, prm, values, jacobian, work) -> bool`` (:func:`hylos.posture.phi_kernel.
terms_and_jacobian_into` for Hylos on a plane): ``values`` (n_out,) holds the objective at
``values[obj]`` and the constraints in ``values[g0 : g0 + n_g]``, ``jacobian`` (n_out, n)
their derivatives; False marks a point where the terms are not defined (rejected by the line
search). :func:`build_solver` compiles the solver around any kernel with that contract (a tree
vehicle's kernel can plug in); :func:`compiled_solver` is Hylos' (cached, in ``hylos warmup``).

Deterministic: loops only, no BLAS, the same answer for any thread count. Anytime: the solver
runs at most ``steps`` iterations per call and keeps its whole state in the caller's arrays
(:class:`SqpState`), so the caller may check a clock between calls.
"""

from __future__ import annotations

import math
import types

import numpy as np

from hylos.posture import kkt_jit
from hylos.posture.sqp_qp import qp_solve

# status codes of :func:`sqp_run`
RUNNING, CONVERGED, MAX_ITERATIONS, LINE_SEARCH_FAILED, QP_INFEASIBLE, UNDEFINED = range(6)
STATUS_TEXT = {
    RUNNING: "iterating",
    CONVERGED: "Optimization terminated successfully (compiled SQP)",
    MAX_ITERATIONS: "Iteration limit reached (compiled SQP)",
    LINE_SEARCH_FAILED: "Positive directional derivative for linesearch (compiled SQP)",
    QP_INFEASIBLE: "Inequality constraints incompatible (compiled SQP)",
    UNDEFINED: "the objective is not defined at the start (compiled SQP)",
}
# layout of the integer state vector
I_STATUS, I_ITER, I_EVALS = 0, 1, 2
N_ISTATE = 3
# layout of the float state vector
F_F, F_BEST_PHI, F_PHI = 0, 1, 2
N_FSTATE = 3
#: largest violation [rad, m] of a point counted as admissible for the best-point fallback
BEST_FEASIBILITY = 1e-12
LINE_SEARCH_STEPS = 10  #: merit evaluations per line search before it fails


def _evaluate(x, prm, values, jacobian, work):  # replaced by the kernel in build_solver
    raise NotImplementedError


def _merit_terms(values, obj, g0, n_g, offset):
    """(f = log(values[obj] + offset), summed violation of the kernel's constraints)."""
    v = 0.0
    for j in range(n_g):
        if values[g0 + j] < 0.0:
            v -= values[g0 + j]
    return math.log(values[obj] + offset), v


def sqp_run(
    y, B, mu, istate, fstate, values, jacobian, best_x, lam,
    prm, lo, hi, scale, obj, phi_index, g0, n_g, offset, tolerance, max_iterations, steps,
    work,
):  # fmt: skip
    """Run up to ``steps`` SQP iterations (module docstring) from the state; returns the status.

    State (the caller's arrays, kept between calls): y (n,) the scaled iterate p / scale;
    B (n, n) the quasi-Newton matrix; mu (n_g + 2 n,) merit weights; istate (status,
    iterations, evaluations); fstate (f, best Phi, Phi); values (n_out,), jacobian (n_out, n)
    the kernel's outputs at y; best_x (n,) the best admissible point evaluated [p units]; lam
    (n_g + 2 n,) the last QP's multipliers. istate[I_ITER] == 0 and istate[I_EVALS] == 0 on the
    first call (y = the start; B, mu are then reset). lo, hi: the box [p units]; obj, phi_index,
    g0, n_g: the kernel's layout (objective Phi_ext, Phi, constraints); offset: LOG_OFFSET.
    """
    n = y.shape[0]
    m = n_g + 2 * n
    x = np.empty(n)
    if istate[I_EVALS] == 0:
        for i in range(n):
            x[i] = y[i] * scale
        istate[I_EVALS] += 1
        if not _evaluate(x, prm, values, jacobian, work):
            istate[I_STATUS] = UNDEFINED
            return UNDEFINED
        f0, v0 = _merit_terms(values, obj, g0, n_g, offset)
        fstate[F_F] = f0
        fstate[F_PHI] = values[phi_index]
        fstate[F_BEST_PHI] = math.inf
        if v0 <= BEST_FEASIBILITY and values[phi_index] < math.inf:
            fstate[F_BEST_PHI] = values[phi_index]
            for i in range(n):
                best_x[i] = x[i]
        for i in range(n):
            for j in range(n):
                B[i, j] = 1.0 if i == j else 0.0
        for j in range(m):
            mu[j] = 0.0
            lam[j] = 0.0
        istate[I_STATUS] = RUNNING
    H = np.empty((n, n))
    c = np.empty(n)
    A = np.zeros((m, n))
    bvec = np.empty(m)
    d = np.empty(n)
    lam_new = np.empty(m)
    grad_l = np.empty(n)
    grad_l_new = np.empty(n)
    y_try = np.empty(n)
    trial_values = np.empty(values.shape[0])
    trial_jac = np.empty(jacobian.shape)
    sv = np.empty(n)
    yv = np.empty(n)
    bs = np.empty(n)
    for _step in range(steps):
        if istate[I_ITER] >= max_iterations:
            istate[I_STATUS] = MAX_ITERATIONS
            return MAX_ITERATIONS
        # --- the QP at y: rows J_g (scaled), then the box (y - lo/s >= 0, hi/s - y >= 0)
        for i in range(n):
            c[i] = jacobian[obj, i] * scale / (values[obj] + offset)
            for j in range(n):
                H[i, j] = B[i, j]
        for j in range(n_g):
            bvec[j] = values[g0 + j]
            for i in range(n):
                A[j, i] = jacobian[g0 + j, i] * scale
        for i in range(n):
            A[n_g + i, i] = 1.0
            bvec[n_g + i] = y[i] - lo[i] / scale
            A[n_g + n + i, i] = -1.0
            bvec[n_g + n + i] = hi[i] / scale - y[i]
        if not qp_solve(H, c, A, bvec, d, lam_new):
            # B may have lost its positive definiteness to rounding (eigenvalues ~1e-18 seen):
            # restart the quasi-Newton model from the identity, as SLSQP resets its factor
            for i in range(n):
                for j in range(n):
                    B[i, j] = 1.0 if i == j else 0.0
                    H[i, j] = B[i, j]
            if not qp_solve(H, c, A, bvec, d, lam_new):
                istate[I_STATUS] = QP_INFEASIBLE
                return QP_INFEASIBLE
        istate[I_ITER] += 1
        for j in range(m):
            lam[j] = lam_new[j]
        # --- convergence by the QP's prediction (SLSQP's h1, h2)
        f0 = fstate[F_F]
        gd = 0.0
        for i in range(n):
            gd += c[i] * d[i]
        h1 = abs(gd)
        viol0 = 0.0
        for j in range(m):
            h1 += abs(lam_new[j] * bvec[j])
            if bvec[j] < 0.0:
                viol0 -= bvec[j]
        if h1 < tolerance and viol0 < tolerance:
            istate[I_STATUS] = CONVERGED
            return CONVERGED
        # --- merit weights (SLSQP: mu = max(|lam|, (mu + |lam|) / 2))
        for j in range(m):
            a = abs(lam_new[j])
            mu[j] = max(a, 0.5 * (mu[j] + a))
        merit0 = f0
        for j in range(n_g):
            if bvec[j] < 0.0:
                merit0 -= mu[j] * bvec[j]
        dmerit = gd
        for j in range(n_g):
            if bvec[j] < 0.0:
                dmerit += mu[j] * bvec[j]  # d/dalpha of -mu max(0, -(g + alpha A d)) = mu * g
        # --- gradient of the Lagrangian at y (constraints of the kernel; the box is linear)
        for i in range(n):
            v = c[i]
            for j in range(n_g):
                v -= lam_new[j] * A[j, i]
            grad_l[i] = v
        # --- line search on the merit function
        alpha = 1.0
        accepted = False
        f_new = 0.0
        for _ls in range(LINE_SEARCH_STEPS):
            for i in range(n):
                y_try[i] = min(max(y[i] + alpha * d[i], lo[i] / scale), hi[i] / scale)
                x[i] = y_try[i] * scale
            istate[I_EVALS] += 1
            merit = math.inf
            if _evaluate(x, prm, trial_values, trial_jac, work):
                f_new, v_new = _merit_terms(trial_values, obj, g0, n_g, offset)
                merit = f_new
                for j in range(n_g):
                    if trial_values[g0 + j] < 0.0:
                        merit -= mu[j] * trial_values[g0 + j]
                if v_new <= BEST_FEASIBILITY and trial_values[phi_index] < fstate[F_BEST_PHI]:
                    fstate[F_BEST_PHI] = trial_values[phi_index]
                    for i in range(n):
                        best_x[i] = x[i]
            if merit <= merit0 + 0.1 * alpha * min(dmerit, 0.0) or (
                merit < math.inf and merit - merit0 <= 1e-15 * abs(merit0)
            ):
                accepted = True
                break
            if merit < math.inf and dmerit < 0.0:  # quadratic interpolation, >= 0.1 alpha
                denom = 2.0 * (merit - merit0 - alpha * dmerit)
                a_new = -dmerit * alpha * alpha / denom if denom > 0.0 else 0.1 * alpha
                alpha = min(max(a_new, 0.1 * alpha), 0.5 * alpha)
            else:
                alpha *= 0.1
        if not accepted:
            istate[I_STATUS] = LINE_SEARCH_FAILED
            return LINE_SEARCH_FAILED
        # --- accept, BFGS update with Powell's damping on the Lagrangian's gradient
        step_norm = 0.0
        for i in range(n):
            sv[i] = y_try[i] - y[i]
            step_norm += sv[i] * sv[i]
            y[i] = y_try[i]
        step_norm = math.sqrt(step_norm)
        for k in range(values.shape[0]):
            values[k] = trial_values[k]
            for i in range(n):
                jacobian[k, i] = trial_jac[k, i]
        fstate[F_F] = f_new
        fstate[F_PHI] = values[phi_index]
        for i in range(n):
            v = jacobian[obj, i] * scale / (values[obj] + offset)
            for j in range(n_g):
                v -= lam_new[j] * jacobian[g0 + j, i] * scale
            grad_l_new[i] = v
            yv[i] = grad_l_new[i] - grad_l[i]
        sbs = 0.0
        sy = 0.0
        for i in range(n):
            v = 0.0
            for j in range(n):
                v += B[i, j] * sv[j]
            bs[i] = v
            sbs += sv[i] * v
            sy += sv[i] * yv[i]
        if sbs > 0.0:
            theta = 1.0
            if sy < 0.2 * sbs:
                theta = 0.8 * sbs / (sbs - sy)
            for i in range(n):
                yv[i] = theta * yv[i] + (1.0 - theta) * bs[i]
            sy = 0.0
            for i in range(n):
                sy += sv[i] * yv[i]
            if sy > 0.0:
                for i in range(n):
                    for j in range(n):
                        B[i, j] += yv[i] * yv[j] / sy - bs[i] * bs[j] / sbs
        viol = 0.0
        for j in range(n_g):
            if values[g0 + j] < 0.0:
                viol -= values[g0 + j]
        if (abs(f_new - f0) < tolerance or step_norm < tolerance) and viol < tolerance:
            istate[I_STATUS] = CONVERGED
            return CONVERGED
    return RUNNING


#: the compiled helpers of sqp_run: (module, name)
_FUNCTIONS = (
    ("sqp_qp", "_dist"),
    ("sqp_qp", "_add_constraint"),
    ("sqp_qp", "_delete_constraint"),
    ("sqp_qp", "qp_solve"),
    ("sqp", "_merit_terms"),
)


def _helpers() -> dict:
    """The QP and the helpers of :func:`sqp_run`, compiled (cached: they embed no kernel) once
    per process, in a namespace of their own; interpreted without numba."""
    if not _HELPERS:
        from hylos._jit import NJIT_OPTIONS, numba_or_none

        numba = numba_or_none()
        from hylos.posture import sqp_qp

        env = {**vars(sqp_qp), **globals()}
        modules = {"sqp_qp": vars(sqp_qp), "sqp": globals()}
        for module, name in _FUNCTIONS:
            fn = types.FunctionType(modules[module][name].__code__, env, name)
            env[name] = fn if numba is None else numba.njit(**NJIT_OPTIONS)(fn)
        _HELPERS.update(env)
    return _HELPERS


def compiled_qp():
    """:func:`qp_solve` compiled (as the solver runs it)."""
    return _helpers()["qp_solve"]


def build_solver(evaluate, cache: bool = False):
    """:func:`sqp_run` compiled around the kernel ``evaluate`` (the interface of the module
    docstring; a numba dispatcher), or interpreted without numba. ``cache`` only for one kernel
    per process and source (numba keys its cache on this file and the function's line)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    env = dict(_helpers())
    env["_evaluate"] = evaluate
    fn = types.FunctionType(sqp_run.__code__, env, "sqp_run")
    if numba is None:
        return fn
    opts = dict(NJIT_OPTIONS, cache=bool(cache and NJIT_OPTIONS["cache"]))
    return numba.njit(SIGNATURE, **opts)(fn)


_HELPERS: dict = {}


_V, _M = "float64[::1]", "float64[:, ::1]"
#: the types of :func:`sqp_run` (compiled eagerly, once: C-contiguous float64 arrays)
SIGNATURE = (
    f"int64({_V}, {_M}, {_V}, int64[::1], {_V}, {_V}, {_M}, {_V}, {_V}, {_V}, {_V}, {_V}, "
    "float64, int64, int64, int64, int64, float64, float64, int64, int64, complex128[::1])"
)


_SOLVER: list = []


def compiled_solver():
    """:func:`sqp_run` around :func:`hylos.posture.phi_kernel.terms_and_jacobian_into`,
    compiled (cached; the cache is dropped when phi_kernel's source changed), once per
    process."""
    if not _SOLVER:
        from hylos.posture import phi_kernel as pk

        kernel = pk.compiled_jacobian()
        kkt_jit.compile_kkt()  # the answers' KKT test (hylos.posture.kkt_jit), cached beside
        _SOLVER.append(build_solver(kernel, cache=_cache_is_fresh()))
    return _SOLVER[0]


def _cache_is_fresh() -> bool:
    """Delete this module's numba cache files if phi_kernel.py or sqp_qp.py (which the solver
    embeds) changed since they were written; True if caching is safe (as
    :func:`hylos.kinetostatics.evaluation_jit._cache_is_fresh`)."""

    from hylos._compile_cache import cache_folder_of

    digest = _embedded_digest()
    cache_dir = cache_folder_of(__file__)
    if cache_dir is None:
        return False
    stamp = cache_dir / "sqp.jit-sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return True
        cache_dir.mkdir(parents=True, exist_ok=True)
        for f in cache_dir.glob("sqp.*-*.nb*"):
            f.unlink()
        stamp.write_text(digest)
        return True
    except OSError:
        return False


def sqp_ready() -> bool:
    """The compiled SQP can run now without compiling: built in this process, or its kernel
    and this module in numba's cache for the current sources. Otherwise False (the caller runs
    the reference path) and one background process compiles both
    (:func:`hylos.posture.phi_kernel.compile_in_background`). False without numba or with
    ``HYLOS_JIT=0`` (the interpreted solver would be slower than the reference path)."""
    if _SOLVER:
        return True
    from hylos.control.jit import numba_or_none
    from hylos.posture import phi_kernel as pk

    if numba_or_none() is None:
        return False
    if pk._COMPILED and pk._COMPILED["jacobian"] is pk.terms_and_jacobian_into:
        return False
    ok = (
        pk.kernel_ready()
        and pk.cached_for_source(__file__, (sqp_run,))
        and pk.cached_for_source(kkt_jit.__file__, (kkt_jit.kkt_residual_loops,))
        and _stamp_current()
    )
    if not ok:
        pk.compile_in_background()
    return ok


def _stamp_current() -> bool:
    """The cached solver was built around the current phi_kernel source (its stamp file)."""

    from hylos._compile_cache import cache_folder_of

    folder = cache_folder_of(__file__)
    try:
        stamp = (folder / "sqp.jit-sha256").read_text()
    except (OSError, TypeError):
        return False
    return stamp == _embedded_digest()


def _embedded_digest() -> str:
    """SHA-256 of the sources the cached solver embeds (numba checks only this file's)."""
    import hashlib
    from pathlib import Path

    from hylos.posture import phi_kernel, sqp_qp

    digest = hashlib.sha256()
    for module in (phi_kernel, sqp_qp):
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()
