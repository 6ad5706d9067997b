"""The guard's sub-optimal target realised on its ground plane, compiled: the clearance search of
:func:`hylos.posture.suboptimal_reach.reachable_posture` as one numba call.

The reference tries p, then the last clearance found (``z_first``), then CLEARANCE_CANDIDATES
clearances on each side of p's z_g in order, one inverse posture solve each (the Newton inverse
of :func:`hylos.posture.newton.newton_inverse` behind
:func:`hylos.posture.inverse.posture_to_configuration`: residual within 1e-11 m and the joints
within their limits), and refines the first realisable one by bisection to
CLEARANCE_RESOLUTION; it does so first for clearances *inside* the workspace (z_g +-
EXTENSION_MARGIN realisable, no leg near a singular configuration), then for any realisable
one. On a plane the compiled Newton solves every element on its own
(:mod:`hylos.posture.newton_jit`, each candidate the same problem but for z_g), so
:func:`reach_kernel` calls that kernel candidate by candidate in the reference's order, inside
one compiled loop: the clearance and configuration the reference returns, without the Python
front-ends of up to eighteen solves (``newton_inverse``'s plane set-up is done once, by
:func:`_plane_problem`: the problem in the platform frame, mirrored for a symmetric vehicle and
its normal snapped as there). The singular-value test of ``far_from_singular`` runs on the
compiled chain and the small SVD (:mod:`hylos.control.small_svd`, equal to LAPACK's singular
values to rounding). Where the compiled Newton does not apply (``HYLOS_JIT=0``, a vehicle
without a kinematic tree, Hylos' closed form), declines a start, or finds no clearance for a
vehicle whose posture map has rank < dim p (the reference then returns its most level
configuration, :mod:`hylos.posture.joint_space_level`) it returns None and the caller runs
the reference.
"""

from __future__ import annotations

import numpy as np

from hylos.control.guard_jit import _rotation
from hylos.control.small_svd import svd_rows_into
from hylos.errors import UnreachablePostureError
from hylos.model.kinematic_tree import tree_chain_run
from hylos.posture.inverse import check_posture_vector
from hylos.posture.newton import NORMAL_GRID
from hylos.posture.newton_jit import newton_planes_batch
from hylos.posture.suboptimal_reach import (
    CLEARANCE_CANDIDATES,
    CLEARANCE_RESOLUTION,
    CLEARANCE_SPAN,
    EXTENSION_MARGIN,
    SINGULAR_RATIO,
)
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G

#: posture_to_configuration's defaults that reachable_posture uses: accepted residual [m],
#: Newton's own tolerance (0.1 of it) and its iterations
TOLERANCE = 1e-11
MAX_ITERATIONS = 50
#: Vehicle.check_limits' tolerance on the joints [rad | m]
LIMIT_TOLERANCE = 1e-9
#: reach_kernel's status: a clearance found; none (the reference raises); the Newton kernel
#: declined a start (the reference decides)
FOUND, UNREACHABLE, DECLINED = 0, 1, 2

#: the Newton kernel, the chain and the SVD, rebound to their compiled versions by _compile
#: (and _rotation, _problem_into below)
_newton = newton_planes_batch
_chain = tree_chain_run
_svd = svd_rows_into


def _solve(vehicle, P: np.ndarray, plane):
    """(ok (B,), q (B, n, k), position (B, 3)) of the inverse posture of each row of P on
    ``plane`` at xy = 0, yaw = 0, or None where the compiled Newton does not apply."""
    from hylos.posture.newton import newton_inverse
    from hylos.posture.newton_jit import compiled_newton_kernel

    if compiled_newton_kernel() is None:
        return None
    B = P.shape[0]
    q, position, _, res, iterations = newton_inverse(
        vehicle, P, plane, np.zeros((B, 2)), np.zeros(B), "exact", None, None,
        tolerance=0.1 * TOLERANCE, max_iterations=MAX_ITERATIONS,
    )  # fmt: skip
    tol = LIMIT_TOLERANCE
    inside = np.all((q >= vehicle.q_lower - tol) & (q <= vehicle.q_upper + tol), axis=(-1, -2))
    return (res <= TOLERANCE) & inside, q, position, res, iterations


def _first_error(vehicle, p: np.ndarray, plane) -> UnreachablePostureError:
    """The error the reference raises for p itself (posture_to_configuration's message)."""
    _, q, _, res, iterations = _solve(vehicle, p[None], plane)
    if not res[0] <= TOLERANCE:
        return residual_error(vehicle, plane, float(res[0]), int(iterations))
    try:
        vehicle.check_limits(q[0])
    except UnreachablePostureError as exc:
        return exc
    return UnreachablePostureError("no clearance realises this posture")  # pragma: no cover


def residual_error(vehicle, plane, residual: float, iterations: int) -> UnreachablePostureError:
    """posture_to_configuration's error for a residual above TOLERANCE after ``iterations``."""
    return UnreachablePostureError(
        f"no configuration of {vehicle.name!r} realises this posture on {plane.name!r}: "
        f"residual {residual:.3g} m after {iterations} Newton iterations (tolerance "
        f"{TOLERANCE:.1e} m); the legs cannot reach the requested wheelbases and ground "
        "clearance"
    )


def far_row(q, tree, posture, slide, nominal, rank, work) -> bool:
    """:func:`hylos.posture.suboptimal_reach.far_from_singular` of q (n, k): every leg's
    wheel-centre columns over its posture joints (the slide's axis, else axis x (C - anchor))
    keep their singular value of index ``rank - 1`` >= SINGULAR_RATIO x ``nominal`` (legs of
    rank 0: no test). On the chain of :func:`~hylos.model.kinematic_tree.tree_chain_run` and the
    SVD of :func:`~hylos.control.small_svd.svd_rows_into`; ``work``: :func:`reach_work`'s."""
    t_i, t_f, j_i, j_f, wheel = tree
    X, Rw, acc, center, sigma, axis, anchor, com, A, s, U, Vt, W, V = work[:14]
    _chain(q, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com)
    n, k = q.shape[0], q.shape[1]
    for i in range(n):
        if rank[i] <= 0:
            continue
        for j in range(k):
            a0, a1, a2 = axis[i, j, 0], axis[i, j, 1], axis[i, j, 2]
            if not posture[i, j]:
                A[0, j] = A[1, j] = A[2, j] = 0.0
            elif slide[i, j]:
                A[0, j], A[1, j], A[2, j] = a0, a1, a2
            else:
                d0 = center[i, 0] - anchor[i, j, 0]
                d1 = center[i, 1] - anchor[i, j, 1]
                d2 = center[i, 2] - anchor[i, j, 2]
                A[0, j], A[1, j], A[2, j] = a1 * d2 - a2 * d1, a2 * d0 - a0 * d2, a0 * d1 - a1 * d0
        _svd(A, s, U, Vt, W, V)
        if not s[rank[i] - 1] >= SINGULAR_RATIO * nominal[i]:
            return False
    return True


def reach_work(n, k, nb):
    """Scratch arrays of :func:`reach_kernel` (n legs, k joint slots, nb tree bodies)."""
    chain = (np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3)), np.empty((n, 3)))
    chain += (np.empty((n, 3)), np.empty((n, k, 3)), np.empty((n, k, 3)), np.empty(3))
    svd = (np.empty((3, k)), np.empty(3), np.empty((3, 3)), np.empty((3, k)))
    svd += (np.empty((k, 3)), np.empty((3, 3)))
    rows = (np.empty((1, n + X_FIRST)), np.empty((1, n, k)), np.empty((1, 3)))
    rows += (np.empty((1, 2 * n + 1)), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))
    return chain + svd + rows + (np.empty((n, k)), np.empty((n, k)), np.empty(3))


def solve_row(z, pb, problem, q_out, pos_out, work) -> int:
    """The inverse posture of ``pb`` at clearance z on the guard's plane (``problem``:
    :func:`_plane_problem`'s, then the Newton kernel's constants): q_out (n, k), pos_out (3,)
    as ``_solve`` gives them. Returns 1 (realised: residual within TOLERANCE, joints within
    their limits), 0 (not), -1 (the Newton kernel declined the start)."""
    n_c, flip, sigma, sign, q_start, h, n_wz, q_lo, q_hi, newton = problem
    tree, slide, steer, tracked, lateral, y_ref, redundant, tasks, fl, fs, q_ref, rw = newton
    P, Q, pos, F, its, status = work[14:20]
    for a in range(pb.shape[0]):
        P[0, a] = pb[a]
    P[0, Z_G] = z
    n, k = Q.shape[1], Q.shape[2]
    for i in range(n):
        for j in range(k):
            Q[0, i, j] = q_start[i, j]
    pos[0, 0] = pos[0, 1] = 0.0
    pos[0, 2] = -z
    _newton(
        P, n_c, Q, pos, rw, False, tree, slide, steer, tracked, lateral, y_ref, redundant,
        tasks, fl, fs, q_ref, 0.1 * TOLERANCE, MAX_ITERATIONS, F, its, status,
    )  # fmt: skip
    if status[0] != 0:
        return -1
    res = 0.0
    for a in range(F.shape[1]):
        res = max(res, abs(F[0, a]))
    for i in range(n):
        for j in range(k):
            if flip:  # the image of the image: back (newton._newton_on_planes)
                q_out[i, j] = sign[sigma[i], j] * Q[0, sigma[i], j]
            else:
                q_out[i, j] = Q[0, i, j]
    ok = res <= TOLERANCE
    for i in range(n):
        for j in range(k):
            x = q_out[i, j]
            ok = ok and x >= q_lo[i, j] - LIMIT_TOLERANCE and x <= q_hi[i, j] + LIMIT_TOLERANCE
    c = -n_c[0, 2] * pos[0, 2]  # the plane offset n_p . r in the platform frame
    pos_out[0], pos_out[1], pos_out[2] = 0.0, 0.0, h - c / n_wz
    return 1 if ok else 0


def _accept(z, inside, pb, problem, far, q_out, pos_out, work) -> int:
    """1 if clearance z is accepted (``inside``: z realised, far from singular configurations,
    z +- EXTENSION_MARGIN below 0 and realised, checked in the reference's order; else z
    realised), its solution in q_out, pos_out; 0 if not; -1 if the Newton kernel declined."""
    got = solve_row(z, pb, problem, q_out, pos_out, work)
    if got != 1 or not inside:
        return got
    if not far_row(q_out, *far, work):
        return 0
    q_t, p_t = work[20], work[22]
    for dz in (-EXTENSION_MARGIN, EXTENSION_MARGIN):
        if z + dz >= 0:
            return 0
        side = solve_row(z + dz, pb, problem, q_t, p_t, work)
        if side != 1:
            return side
    return 1


def reach_kernel(pb, z_first, has_first, problem, far, q_out, pos_out, work):
    """(status, z) of the reference's clearance search for ``pb`` (the posture, mirrored as
    the plane problem is) from the last clearance ``z_first`` (if ``has_first``): the module
    docstring's order, each candidate solved when the reference looks at it (every solve on
    its own, so the first accepted candidate and the bisection are the reference's).
    ``problem``: :func:`_plane_problem`'s; ``far``: (tree, posture, slide, nominal, rank)."""
    z0 = pb[Z_G]
    span = CLEARANCE_SPAN * abs(z0)
    n_first = 2 if has_first and z_first < 0 else 1
    ladder = np.empty((2 * CLEARANCE_CANDIDATES, 2))
    m = 0
    for kk in range(1, CLEARANCE_CANDIDATES + 1):
        for sgn in (1.0, -1.0):
            z = z0 + sgn * span * kk / CLEARANCE_CANDIDATES
            if z < 0:
                ladder[m, 0] = z
                ladder[m, 1] = z0 + sgn * span * (kk - 1) / CLEARANCE_CANDIDATES
                m += 1
    q_b, p_b = work[21], np.empty(3)
    for inside in (True, False):
        for f in range(n_first):  # inside the workspace if possible, else on its edge
            z = z0 if f == 0 else z_first
            got = _accept(z, inside, pb, problem, far, q_out, pos_out, work)
            if got != 0:
                return (FOUND if got == 1 else DECLINED), z
        for j in range(m):  # the nearest accepted clearance, refined by bisection
            got = _accept(ladder[j, 0], inside, pb, problem, far, q_out, pos_out, work)
            if got == -1:
                return DECLINED, 0.0
            if got == 1:
                far_z, near = ladder[j, 0], ladder[j, 1]
                while abs(far_z - near) > CLEARANCE_RESOLUTION:
                    mid = 0.5 * (near + far_z)
                    got = _accept(mid, inside, pb, problem, far, q_b, p_b, work)
                    if got == -1:
                        return DECLINED, 0.0
                    if got == 1:
                        far_z = mid
                        q_out[:, :] = q_b
                        pos_out[:] = p_b
                    else:
                        near = mid
                return FOUND, far_z
        got = solve_row(z0, pb, problem, q_out, pos_out, work)
        if got != 0:  # realisable, on the workspace's edge
            return (FOUND if got == 1 else DECLINED), z0
    return UNREACHABLE, 0.0


def _compile():
    """The compiled :func:`reach_kernel` (its callees bound compiled), or None."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none
    from hylos.control import jit_tree
    from hylos.posture.newton_jit import compiled_newton_kernel

    numba = numba_or_none()
    newton = compiled_newton_kernel()
    if numba is None or newton is None or jit_tree.compiled_tree_kernels() is None:
        return None
    opts = dict(NJIT_OPTIONS)
    opts["cache"] = bool(opts["cache"]) and _drop_stale_cache()
    g = globals()
    g["_newton"], g["_chain"], g["_svd"] = newton, jit_tree._chain, jit_tree._svd
    for name in ("far_row", "solve_row", "_accept", "_rotation"):
        g[name] = numba.njit(**opts)(g[name])
    g["_problem_into"] = numba.njit(**opts)(plane_problem_into)
    return numba.njit(**opts)(reach_kernel)


def _drop_stale_cache() -> bool:
    """Delete this module's numba cache files if a file whose loops they embed changed (the
    Newton kernel's, the chain's, the SVD's; :func:`hylos._compile_cache.drop_stale_cache`);
    True if caching is safe."""
    import importlib

    from hylos._compile_cache import drop_stale_cache

    names = ("posture.newton_jit", "model.kinematic_tree", "control.small_svd")
    names += ("control.small_linalg", "posture.suboptimal_reach", "control.guard_jit")
    names += ("posture.newton",)
    sources = [importlib.import_module(f"hylos.{name}").__file__ for name in names]
    return drop_stale_cache(__file__, "guard_reach.*-*.nb*", "guard_reach.embedded-sha256", sources)


_COMPILED: list = []


def compiled_reach():
    """The compiled :func:`reach_kernel` (compiled on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]


def _constants(vehicle):
    """The vehicle's constant inputs of :func:`reach_kernel` (cached), or None."""
    cached = vehicle.__dict__.get("_guard_reach_constants")
    if cached is None:
        cached = (_build_constants(vehicle),)
        vehicle.__dict__["_guard_reach_constants"] = cached
    return cached[0]


def _build_constants(vehicle):
    from hylos.model.hylos_closed_form import HylosClosedForm
    from hylos.model.kinematic_tree import kinematic_tree
    from hylos.model.vehicle import POSTURE
    from hylos.posture.newton import mirror_of, newton_start
    from hylos.posture.newton_jit import _vehicle_constants
    from hylos.posture.suboptimal_reach import _leg_singular_values

    if isinstance(vehicle, HylosClosedForm):
        return None  # the closed-form inverse: the reference
    newton = _vehicle_constants(vehicle)
    tree = kinematic_tree(vehicle)
    if newton is None or tree is None:
        return None
    nominal, rank = _leg_singular_values(vehicle, vehicle.q_nominal)
    chain = vehicle.chain(vehicle.q_nominal)
    far = (
        tree, np.ascontiguousarray(vehicle.role_mask(POSTURE), dtype=np.bool_),
        np.ascontiguousarray(chain.joint_is_slide, dtype=np.bool_),
        np.ascontiguousarray(nominal, dtype=float), np.ascontiguousarray(rank, dtype=np.int64),
    )  # fmt: skip
    lo, hi = (np.ascontiguousarray(a, dtype=float) for a in (vehicle.q_lower, vehicle.q_upper))
    n, k = vehicle.q_nominal.shape
    mirror = mirror_of(vehicle)
    return {
        "newton": newton, "far": far, "limits": (lo, hi), "mirror": mirror,
        "start": np.array(newton_start(vehicle), dtype=float),
        "work": reach_work(n, k, tree[0].shape[0]),
    }  # fmt: skip


def plane_problem_into(n_w, pitch, roll, mirrored, sigma, sign, start, p, pb, q_start, n_c, R):
    """newton._newton_on_planes' set-up for postures of attitude (pitch, roll) on the plane of
    unit normal ``n_w`` (3,) at xy = 0, yaw = 0, in loops (the compiled judge's too,
    :mod:`hylos.control.guard_judge_jit`): the normal's platform coordinates n_p = R^t n_w;
    for a ``mirrored`` vehicle with n_p,y > 0 the mirror image (legs ``sigma``, joint signs
    ``sign``: p's wheelbases permuted into ``pb``, the start ``start`` into ``q_start``,
    n_p,y negated); n_c (1, 3) snapped to the 2^-40 grid and normalised, as there. R (3, 3) is
    scratch. Returns whether the problem is mirrored."""
    _rotation(pitch, roll, R)  # platform_to_world(0, pitch, roll)
    for a in range(3):
        n_c[0, a] = R[0, a] * n_w[0] + R[1, a] * n_w[1] + R[2, a] * n_w[2]  # R^t n
    flip = mirrored and n_c[0, 1] > 0
    for a in range(p.shape[0]):
        pb[a] = p[a]
    n, k = start.shape[0], start.shape[1]
    for i in range(n):
        s = sigma[i] if flip else i
        if flip:
            pb[X_FIRST + i] = p[X_FIRST + s]
        for j in range(k):
            q_start[i, j] = sign[s, j] * start[s, j] if flip else start[i, j]
    if flip:
        n_c[0, 1] = -n_c[0, 1]
    norm = 0.0
    for a in range(3):
        n_c[0, a] = np.rint(n_c[0, a] * NORMAL_GRID) / NORMAL_GRID
        norm += n_c[0, a] * n_c[0, a]
    norm = np.sqrt(norm)
    for a in range(3):
        n_c[0, a] = n_c[0, a] / norm
    return flip


_problem_into = plane_problem_into  # the compiled one after _compile


def _plane_problem(vehicle, consts, p: np.ndarray, plane):
    """(pb, problem) of :func:`reach_kernel`: newton._newton_on_planes' set-up for postures
    of p's attitude on ``plane`` at xy = 0, yaw = 0 (the same for every candidate z_g), by
    :func:`plane_problem_into`."""
    xy = np.zeros(2)
    n_w = np.ascontiguousarray(plane.normal(xy), dtype=float)
    h = float(plane.height(xy))
    mirror = consts["mirror"]
    start = consts["start"]
    sigma, sign = (np.arange(vehicle.n_legs), np.ones(start.shape)) if mirror is None else mirror
    sigma = np.ascontiguousarray(sigma, dtype=np.int64)
    sign = np.ascontiguousarray(sign, dtype=float)
    p = np.ascontiguousarray(p, dtype=float)
    pb, q_start, n_c = np.empty(p.shape), np.empty(start.shape), np.empty((1, 3))
    flip = _problem_into(
        n_w, float(p[PITCH]), float(p[ROLL]), mirror is not None, sigma, sign, start, p, pb,
        q_start, n_c, np.empty((3, 3)),
    )  # fmt: skip
    problem = (
        n_c, bool(flip), sigma, sign, q_start, h, float(n_w[2]), *consts["limits"],
        consts["newton"],
    )  # fmt: skip
    return pb, problem


def _far_from_singular(vehicle, q: np.ndarray) -> bool:
    """:func:`hylos.posture.suboptimal_reach.far_from_singular` by the kernel's
    :func:`far_row` (compiled), for the tests; None where the kernel does not apply."""
    consts = _constants(vehicle)
    if consts is None or compiled_reach() is None:
        return None
    q = np.ascontiguousarray(q, dtype=float)
    return bool(far_row(q, *consts["far"], consts["work"]))


def reachable_on_plane(vehicle, p: np.ndarray, plane, z_first: float | None = None):
    """(q (n, k), position (3,), z_g) of ``reachable_posture(vehicle, p, plane, (0, 0), 0,
    z_first=z_first)`` (module docstring), or None where the compiled kernel does not apply
    (the caller runs the reference).

    Raises :class:`~hylos.errors.UnreachablePostureError` where the reference does (no
    clearance within the span realises p), :class:`~hylos.errors.InvalidParameterError` for a
    malformed p."""
    consts = _constants(vehicle)
    kernel = compiled_reach() if consts is not None else None
    if kernel is None:
        return None
    p = check_posture_vector(vehicle, np.array(p, dtype=float))
    pb, problem = _plane_problem(vehicle, consts, p, plane)
    q, position = np.empty(vehicle.q_nominal.shape), np.empty(3)
    has = z_first is not None
    status, z = kernel(
        pb, float(z_first) if has else 0.0, has, problem, consts["far"], q, position,
        consts["work"],
    )  # fmt: skip
    if status == DECLINED:
        return None
    if status == UNREACHABLE:
        from hylos.posture.joint_space import joint_space_needed

        if joint_space_needed(vehicle, "exact"):
            return None  # the reference's most level configuration (posture rank < dim p)
        raise _first_error(vehicle, p, plane)
    return q, position, float(z)
