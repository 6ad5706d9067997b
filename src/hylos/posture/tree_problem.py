"""Phi (Eq. 12), the optimiser's constraints and their finite differences in one compiled call,
for a vehicle whose legs are a kinematic tree on a plane.

:class:`hylos.posture.optimal_problem.PostureProblem` evaluates, for a batch of posture vectors
p (Eq. 15), the inverse posture model (the Newton of :mod:`hylos.posture.newton`), the contacts,
the forces of Eq. (13), the criteria of Eq. (10)-(12) and g(p) >= 0 through half a dozen NumPy
front-ends; for a tree vehicle on a plane each piece runs compiled already
(:mod:`hylos.posture.newton_jit`, :mod:`hylos.kinetostatics.evaluation_jit`), and the front-ends
were most of the time of a slope map. :func:`problem_batch` is the same pipeline in one loop
that numba compiles, per posture:

1. R_world_platform = Rz(yaw) Ry(pitch) Rx(roll) and the plane's normal in the platform frame
   n_p = R^t n; a left/right symmetric vehicle with n_p,y > 0 solved as its mirror image, n_p
   snapped to the 2^-40 grid (all as :func:`hylos.posture.newton._newton_on_planes`);
2. the Newton inverse (the compiled kernel of :mod:`~hylos.posture.newton_jit`, the same
   iterates), the platform height from the plane's offset, ``ok`` where max |F| < 1e-9;
3. the chain, contacts, Eq. (13) forces and the criteria (the compiled ``evaluate_batch`` of
   :mod:`~hylos.kinetostatics.evaluation_jit`);
4. Phi's finite extension and g = (joint limits, hip clearance, theta_i, f_n, the other joints'
   clearance rows of :func:`~hylos.posture.ground_check.joint_clearances`) in the order of
   :meth:`~hylos.posture.optimal_problem.PostureProblem.constraint_names`, and where a
   posture is not ``ok`` or Phi_ext is not finite: Phi_ext = 1e12, g = -1 (as ``terms``).
   The anchors' world points pos + R a are summed in the order of ``PostureProblem``'s NumPy
   code (``optimal_problem._rotated``): the same bits. (The front-end computed the clearance
   rows in NumPy after each call until session 12: 30 % of a call's time on the quadruped.)

For a gradient (:meth:`TreeEvaluator.with_gradient`) the batch is p and p +- h e_k (central
differences) or p and p + h e_k (forward ones, the problem's ``forward_differences``), h =
FD_STEP, as the NumPy path (``PostureProblem.difference_postures``), every posture's Newton from
the problem's warm start. Tested equal to ``PostureProblem.terms`` / ``with_gradient``
(tests/test_tree_problem.py).

:func:`tree_evaluator` is the front-end: None where it does not apply (no numba or
``HYLOS_JIT=0``, a vehicle without a kinematic tree or with passive joints, another terrain
than a :class:`~hylos.terrain.plane.PlaneTerrain`, another contact model or stability method).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.kinetostatics import evaluation_jit as _ev
from hylos.posture import newton_jit as _nj

#: the compiled pieces called by :func:`problem_batch`, rebound by :func:`_compile`
_newton = _nj.newton_planes_batch
_chain = _nj.tree_chain_run
_evaluate = _ev.evaluate_batch

#: use the compiled pipeline where it applies (False: the NumPy front-ends, the earlier path;
#: the benchmarks compare both in one process)
ENABLED = True
NORMAL_GRID = 2.0**40  #: hylos.posture.newton.NORMAL_GRID
BAD_PHI_EXT = 1e12  #: Phi_ext where a posture is not admissible (PostureProblem.terms)
NEWTON_OK = 1e-9  #: [m] max |F| of an accepted inverse (PostureProblem.configurations)
#: the perturbed postures of a gradient start their Newton from the base posture's answer
#: (measured and left out: the quadruped's chains at 90, 120, 150, 180 deg took 164 s CPU
#: instead of 19 s, with central differences: where the inverse's first stage is cut, its
#: answer depends on the start, so the differences are noise and SLSQP wanders)
WARM_FROM_BASE = False


def _floor_inverse_square(x, floor):
    """1/x^2 for x >= floor, continued below by its 2nd-order Taylor polynomial (NaN stays);
    ``floor`` = (f, 1/f^2, f^3, f^4), the powers from Python, so that the rounding is that of
    :func:`hylos.posture.optimal_problem._floor_inverse_square`."""
    if x >= floor[0]:
        return 1.0 / (x * x)
    d = x - floor[0]
    return floor[1] - 2 * d / floor[2] + 3 * (d * d) / floor[3]


def problem_batch(
    P, warm_from_first, q0, yaw, xy, nw, h_xy, mirror, msig, msign,
    rw, paper, tree, slide, steer, tracked, lateral, y_ref, redundant, tasks, free_leg,
    free_slot, q_ref, tolerance, max_iterations,
    mass, kind, tp, tk, tb, tdm, cycle, method, lump, gravity, k_s, k_rho,
    q_lower, q_upper, lo_all, hi_all, lo_mask, hi_mask, hips, clearance, theta_floor,
    load_floor, weight, j_legs, j_slots, j_clear,
    q_out, pos_out, R, ok_out, phi_out, phi_ext_out, g_out, within_out, bad_out,
):  # fmt: skip
    """The module docstring's pipeline for B postures P (B, m): q_out (B, n, k), pos_out (B, 3)
    [m, world], ok_out (B,) the inverse converged, phi_out (B,) Phi (inf: not admissible),
    phi_ext_out (B,), g_out (B, n_g), within_out (B,) every joint within the vehicle's limits
    (the next warm start), R (B, 3, 3) R_world_platform, bad_out (B,) Phi_ext and g replaced
    (not admissible). ``warm_from_first``: elements 1.. start from element 0's answer."""
    B, m = P.shape
    n, k = q0.shape
    nb = tree[0].shape[0]
    nrows = 2 * n + 1
    p_c = np.empty((1, m))
    n_c = np.empty((1, 3))
    q_c = np.empty((1, n, k))
    pos_c = np.empty((1, 3))
    F = np.empty((1, nrows))
    its = np.zeros(1, dtype=np.int64)
    st = np.zeros(1, dtype=np.int64)
    q_start = np.empty((n, k))
    ct, s_t = math.cos(yaw), math.sin(yaw)
    for b in range(B):
        roll, pitch = P[b, 0], P[b, 1]
        cp, sp = math.cos(pitch), math.sin(pitch)
        cr, sr = math.cos(roll), math.sin(roll)
        R[b, 0, 0], R[b, 0, 1], R[b, 0, 2] = (
            ct * cp,
            ct * sp * sr - s_t * cr,
            ct * sp * cr + s_t * sr,
        )
        R[b, 1, 0], R[b, 1, 1], R[b, 1, 2] = (
            s_t * cp,
            s_t * sp * sr + ct * cr,
            s_t * sp * cr - ct * sr,
        )
        R[b, 2, 0], R[b, 2, 1], R[b, 2, 2] = -sp, cp * sr, cp * cr
        npv = np.empty(3)
        for c in range(3):  # n_p = R^t n
            npv[c] = R[b, 0, c] * nw[0] + R[b, 1, c] * nw[1] + R[b, 2, c] * nw[2]
        flip = mirror and npv[1] > 0
        for i in range(n):
            for j in range(k):
                q_start[i, j] = q_out[0, i, j] if warm_from_first and b > 0 else q0[i, j]
        for c in range(m):
            p_c[0, c] = P[b, c]
        if flip:
            for i in range(n):
                p_c[0, 3 + i] = P[b, 3 + msig[i]]
                for j in range(k):
                    q_c[0, i, j] = msign[msig[i], j] * q_start[msig[i], j]
            npv[1] = -npv[1]
        else:
            for i in range(n):
                for j in range(k):
                    q_c[0, i, j] = q_start[i, j]
        norm = 0.0
        for c in range(3):
            npv[c] = np.round(npv[c] * NORMAL_GRID) / NORMAL_GRID
            norm += npv[c] * npv[c]
        norm = math.sqrt(norm)
        for c in range(3):
            n_c[0, c] = npv[c] / norm
        pos_c[0, 0], pos_c[0, 1], pos_c[0, 2] = 0.0, 0.0, -p_c[0, 2]
        st[0] = 0
        _newton(
            p_c, n_c, q_c, pos_c, rw, paper, tree, slide, steer, tracked, lateral, y_ref,
            redundant, tasks, free_leg, free_slot, q_ref, tolerance, max_iterations, F, its, st,
        )  # fmt: skip
        res = 0.0
        for r in range(nrows):
            res = max(res, abs(F[0, r]))
        ok_out[b] = st[0] == _nj.OK and res < NEWTON_OK
        for i in range(n):
            for j in range(k):
                if flip:
                    q_out[b, i, j] = msign[msig[i], j] * q_c[0, msig[i], j]
                else:
                    q_out[b, i, j] = q_c[0, i, j]
        off = -n_c[0, 2] * pos_c[0, 2]  # the plane's offset n_p . r in the platform frame
        pos_out[b, 0], pos_out[b, 1] = xy[0], xy[1]
        pos_out[b, 2] = h_xy - off / nw[2]
        inside = True
        for i in range(n):
            for j in range(k):
                if not (q_out[b, i, j] >= q_lower[i, j] and q_out[b, i, j] <= q_upper[i, j]):
                    inside = False
        within_out[b] = ok_out[b] and inside
    # --- criteria (Eq. 10-13) ---------------------------------------------------------------
    center, sigma = np.empty((B, n, 3)), np.empty((B, n, 3))
    axis, anchor, com = np.empty((B, n, k, 3)), np.empty((B, n, k, 3)), np.empty((B, 3))
    X, Rw, acc = np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3))
    t_i, t_f, j_i, j_f, wheel = tree
    for b in range(B):
        _chain(
            q_out[b], t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center[b], sigma[b], axis[b],
            anchor[b], com[b],
        )  # fmt: skip
    na = cycle.shape[0]
    forces, point = np.empty((B, n, 3)), np.empty((B, n, 3))
    rho, gap = np.empty((B, n)), np.empty((B, n))
    theta = np.full((B, na), np.nan)
    margin, residual = np.empty(B), np.empty(B)
    com_w = np.empty((B, 3))
    status = np.zeros(B, dtype=np.int64)
    for b in range(B):
        phi_out[b] = math.inf
    _evaluate(
        center, sigma, com, mass, pos_out, R, rw, paper, 1, kind, tp, tk, tb, tdm, cycle,
        method, lump, gravity, k_s, k_rho, forces, rho, theta, margin, phi_out, gap, point,
        com_w, residual, status,
    )  # fmt: skip
    # --- Phi_ext and g (PostureProblem.terms) -------------------------------------------------
    nf = free_leg.shape[0]
    for b in range(B):
        if status[b] == _ev.WHEEL_FLAT:
            phi_out[b] = math.inf
        s_theta = 0.0  # the sums in NumPy's order (the same rounding as PostureProblem.terms)
        for e in range(na):
            s_theta += _floor_inverse_square(theta[b, e], theta_floor)
        s_rho = 0.0
        for i in range(n):
            f0, f1, fn = forces[b, i, 0], forces[b, i, 1], forces[b, i, 2]
            s_rho += (f0 * f0 + f1 * f1) * _floor_inverse_square(fn, load_floor)
        ext = k_s * s_theta + k_rho * s_rho
        row = 0
        for c in range(nf):
            if lo_mask[c]:
                g_out[b, row] = q_out[b, free_leg[c], free_slot[c]] - lo_all[c]
                row += 1
        for c in range(nf):
            if hi_mask[c]:
                g_out[b, row] = hi_all[c] - q_out[b, free_leg[c], free_slot[c]]
                row += 1
        for i in range(n):
            hx = R[b, 0, 0] * hips[i, 0] + R[b, 0, 1] * hips[i, 1] + R[b, 0, 2] * hips[i, 2]
            hy = R[b, 1, 0] * hips[i, 0] + R[b, 1, 1] * hips[i, 1] + R[b, 1, 2] * hips[i, 2]
            hz = R[b, 2, 0] * hips[i, 0] + R[b, 2, 1] * hips[i, 1] + R[b, 2, 2] * hips[i, 2]
            hx, hy, hz = pos_out[b, 0] + hx, pos_out[b, 1] + hy, pos_out[b, 2] + hz
            ground = hz - (tp[0] + (hx * tp[1] + hy * tp[2]))  # a plane's height (terrain.jit)
            g_out[b, row] = ground - clearance
            row += 1
        for e in range(na):
            g_out[b, row] = theta[b, e] - theta_floor[0]
            row += 1
        for i in range(n):
            g_out[b, row] = (forces[b, i, 2] - load_floor[0]) / weight
            row += 1
        for r in range(j_legs.shape[0]):  # the other joints' clearance rows (joint_heights)
            a0 = anchor[b, j_legs[r], j_slots[r], 0]
            a1 = anchor[b, j_legs[r], j_slots[r], 1]
            a2 = anchor[b, j_legs[r], j_slots[r], 2]
            wx = pos_out[b, 0] + (R[b, 0, 0] * a0 + R[b, 0, 1] * a1 + R[b, 0, 2] * a2)
            wy = pos_out[b, 1] + (R[b, 1, 0] * a0 + R[b, 1, 1] * a1 + R[b, 1, 2] * a2)
            wz = pos_out[b, 2] + (R[b, 2, 0] * a0 + R[b, 2, 1] * a1 + R[b, 2, 2] * a2)
            g_out[b, row] = (wz - (tp[0] + (wx * tp[1] + wy * tp[2]))) - j_clear[r]
            row += 1
        bad_out[b] = not ok_out[b] or status[b] == _ev.WHEEL_FLAT or not math.isfinite(ext)
        if bad_out[b]:
            ext = BAD_PHI_EXT
            for r in range(row):
                g_out[b, r] = -1.0
        phi_ext_out[b] = ext


def _compile():
    """The compiled :func:`problem_batch`, or None (no numba, or HYLOS_JIT=0)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    newton = _nj.compiled_newton_kernel()
    kernels = _ev.compiled_evaluation_kernels()
    if newton is None or kernels is None:
        return None
    g = globals()
    g["_newton"], g["_chain"], g["_evaluate"] = newton, _nj._chain, kernels["evaluate_batch"]
    opts = dict(NJIT_OPTIONS, cache=NJIT_OPTIONS["cache"] and _cache_is_fresh())
    g["_floor_inverse_square"] = numba.njit(**opts)(_floor_inverse_square)
    return numba.njit(**opts)(problem_batch)


#: the sources whose compiled code :func:`problem_batch` embeds (numba's cache checks this file
#: only): a change to any of them recompiles it
_EMBEDDED = (
    "hylos.posture.newton_jit",
    "hylos.kinetostatics.evaluation_jit",
    "hylos.model.kinematic_tree",
    "hylos.terrain.jit",
)


def _cache_is_fresh() -> bool:
    """Delete this module's numba cache files when a source it embeds changed since they were
    written (a stamp file holds their hash); True if caching is safe."""
    import hashlib
    import importlib
    from pathlib import Path

    from hylos._compile_cache import cache_folder_of

    digest = hashlib.sha256()
    for name in _EMBEDDED:
        digest.update(Path(importlib.import_module(name).__file__).read_bytes())
    cache_dir = cache_folder_of(__file__)
    if cache_dir is None:
        return False
    stamp = cache_dir / "tree_problem.jit-sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return True
        cache_dir.mkdir(parents=True, exist_ok=True)
        for f in cache_dir.glob("tree_problem.*-*.nb*"):
            f.unlink()
        stamp.write_text(digest.hexdigest())
        return True
    except OSError:  # a read-only cache: compile in each process instead
        return False


_COMPILED: list = []


def compiled_problem_kernel():
    """The compiled kernel (compiled or loaded from the cache on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]


class TreeEvaluator:
    """:meth:`PostureProblem.terms`-equivalent values and finite-difference gradients of one
    problem, in one compiled call each (module docstring). Shares the problem's warm start
    (``problem._q_warm``) and counts its evaluations."""

    def __init__(self, problem, kernel, consts: tuple, fd_step: float, log_offset: float):
        self.problem = problem
        self.kernel = kernel
        self.consts = consts
        self.fd_step = fd_step
        self.log_offset = log_offset
        v = problem.vehicle
        from hylos.posture.newton import newton_start

        #: the Newton start without a warm start (newton_inverse's q0=None: bent hinges on
        #: legs that are singular at the nominal posture)
        self.q_nominal = np.ascontiguousarray(newton_start(v), dtype=float)
        self.n_g = problem.n_bounds + 2 * v.n_legs + len(v.support_cycle)
        self.n_g += len(problem.joint_names)  # the other joints' clearance rows, last

    def _run(self, P: np.ndarray, warm_from_first: bool, q0=None, update_warm=True) -> tuple:
        prob = self.problem
        P = np.ascontiguousarray(P, dtype=float)
        B = P.shape[0]
        n, k = self.q_nominal.shape
        if q0 is None:
            q0 = self.start()
        q, pos, R = np.empty((B, n, k)), np.empty((B, 3)), np.empty((B, 3, 3))
        ok, within = np.empty(B, dtype=np.bool_), np.empty(B, dtype=np.bool_)
        bad = np.empty(B, dtype=np.bool_)
        phi, phi_ext, g = np.empty(B), np.empty(B), np.empty((B, self.n_g))
        self.kernel(
            P, warm_from_first, q0, *self.consts, q, pos, R, ok, phi, phi_ext, g, within, bad
        )  # fmt: skip
        if update_warm and np.any(within):  # as PostureProblem.configurations
            prob._q_warm = q[int(np.argmax(within))]
        return q, pos, ok, phi, phi_ext, g, within

    def start(self) -> np.ndarray:
        """The Newton start of the next evaluation (the problem's warm start)."""
        q_warm = self.problem._q_warm
        return self.q_nominal if q_warm is None else np.ascontiguousarray(q_warm, dtype=float)

    def values(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi (B,), g (B, n_g)) at postures P (B, m), each from the warm start."""
        _, _, _, phi, _, g, _ = self._run(np.asarray(P, dtype=float).reshape(-1, self.m), False)
        return phi, g

    @property
    def m(self) -> int:
        return 3 + self.problem.vehicle.n_legs

    def with_gradient(self, p: np.ndarray) -> dict:
        """Values at p and their finite-difference Jacobians (PostureProblem.with_gradient).

        The Jacobians are computed when first read (a line search reads the values of most
        points only): the perturbed postures are then solved from the start the values
        used, so every number is the one of the whole batch solved at once, and
        the next warm start is the same (where p itself is not within the limits the batch
        is solved at once, as its first posture within them is the next warm start)."""
        p = np.asarray(p, dtype=float)
        q0 = self.start().copy()
        q, pos, _, phi, phi_ext, g, within = self._run(p[None], False, q0)
        if not within[0]:
            return self._record(self._batch(p, q0, True))
        return LazyGradient(self, p, q0, (q, pos, phi, phi_ext, g))

    def _batch(self, p: np.ndarray, q0: np.ndarray, update_warm: bool) -> tuple:
        """p and its perturbed postures (PostureProblem.difference_postures) from the start
        q0: (q, pos, phi, phi_ext, g) of the batch."""
        P = self.problem.difference_postures(p)
        q, pos, _, phi, phi_ext, g, _ = self._run(P, WARM_FROM_BASE, q0, update_warm)
        return q, pos, phi, phi_ext, g

    def _record(self, batch: tuple) -> dict:
        q, pos, phi, phi_ext, g = batch
        out = _values_record(q, pos, phi, phi_ext, g, self.log_offset)
        out.update(self._derivatives(phi_ext, g, out["phi_ext"]))
        return out

    def _derivatives(self, phi_ext: np.ndarray, g: np.ndarray, base: float) -> dict:
        """The finite differences (PostureProblem.differences) from the batch's Phi_ext, g."""
        grad, gjac = self.problem.differences(phi_ext, g)
        return {"grad": grad, "log_grad": grad / (base + self.log_offset), "gjac": gjac}


def _values_record(q, pos, phi, phi_ext, g, log_offset) -> dict:
    base = float(phi_ext[0])
    return {
        "phi": float(phi[0]), "phi_ext": base, "log_phi": math.log(base + log_offset),
        "g": g[0], "q": q[0], "pos": pos[0],
    }  # fmt: skip


#: the keys of :meth:`TreeEvaluator.with_gradient`'s record computed when first read
DERIVATIVE_KEYS = ("grad", "log_grad", "gjac")


class LazyGradient(dict):
    """:meth:`TreeEvaluator.with_gradient`'s record: the values now, the Jacobians
    (:data:`DERIVATIVE_KEYS`) from the perturbed postures when first read."""

    def __init__(self, evaluator: TreeEvaluator, p: np.ndarray, q0: np.ndarray, values):
        super().__init__(_values_record(*values, evaluator.log_offset))
        self._source = (evaluator, p.copy(), q0)

    def __missing__(self, key):
        if key not in DERIVATIVE_KEYS or self._source is None:
            raise KeyError(key)
        evaluator, p, q0 = self._source
        _, _, _, phi_ext, g = evaluator._batch(p, q0, False)  # the warm start: already set
        self.update(evaluator._derivatives(phi_ext, g, self["phi_ext"]))
        self._source = None
        return self[key]


def _powers(floor: float) -> np.ndarray:
    """(f, 1/f^2, f^3, f^4) of a floor f, in Python's rounding (:func:`_floor_inverse_square`)."""
    f = float(floor)
    return np.array([f, 1 / f**2, f**3, f**4])


def tree_evaluator(problem) -> TreeEvaluator | None:
    """A :class:`TreeEvaluator` for ``problem`` (a PostureProblem), or None where the compiled
    pipeline does not apply (module docstring)."""
    from hylos.posture import optimal_problem as op
    from hylos.posture.fast_chain import compiled_chain_spec
    from hylos.posture.newton import mirror_of
    from hylos.terrain.jit import terrain_spec
    from hylos.terrain.plane import PlaneTerrain

    v = problem.vehicle
    if not ENABLED or problem.closed or type(problem.terrain) is not PlaneTerrain:
        return None
    method = _ev._METHOD_CODES.get(problem.stability_method)
    if method is None or problem.contact_model not in ("exact", "paper") or v.passive_groups:
        return None
    nconst = _nj._vehicle_constants(v)
    spec = compiled_chain_spec(v)
    tspec = terrain_spec(problem.terrain)
    if nconst is None or spec is None or spec[1][0] != 1 or tspec is None:
        return None
    kernel = compiled_problem_kernel()
    if kernel is None:
        return None
    tree, slide, steer, tracked, lateral, y_ref, redundant, tasks, fl, fs, q_ref, rw = nconst
    mirror = mirror_of(v)
    n, k = v.q_nominal.shape
    msig = np.arange(n, dtype=np.int64) if mirror is None else np.asarray(mirror[0], np.int64)
    msign = np.ones((n, k)) if mirror is None else np.ascontiguousarray(mirror[1], dtype=float)
    xy = np.ascontiguousarray(problem.xy, dtype=float)
    nw = np.ascontiguousarray(problem.terrain.normal(xy), dtype=float).reshape(3)
    kind, tp, tk, tb, tdm = tspec

    def arr(x, dtype=float):
        return np.ascontiguousarray(x, dtype=dtype)

    consts = (
        float(problem.yaw), xy, nw, float(problem.terrain.height(xy)), mirror is not None,
        msig, msign,
        rw, problem.contact_model == "paper", tree, slide, steer, tracked, lateral, y_ref,
        bool(redundant), bool(tasks), fl, fs, q_ref, 1e-12, int(op.NEWTON_ITERATIONS),
        float(spec[2]), kind, tp, tk, tb, tdm, arr(v.support_cycle, np.int64),
        method, bool(problem.lump_mass), float(op.GRAVITY), float(problem.k_s),
        float(problem.k_rho),
        arr(v.q_lower), arr(v.q_upper), arr(problem.q_lo_all), arr(problem.q_hi_all),
        arr(problem.lo_mask, np.bool_), arr(problem.hi_mask, np.bool_), arr(problem.hips),
        float(problem.clearance), _powers(op.THETA_FLOOR), _powers(problem.load_floor),
        float(problem.weight), np.array(problem.joint_legs, np.int64),  # writable copies:
        np.array(problem.joint_slots, np.int64), np.array(problem.joint_clearance, float),
    )  # fmt: skip
    return TreeEvaluator(problem, kernel, consts, op.FD_STEP, op.LOG_OFFSET)
