"""The guard's placements on its ground plane, compiled: the reference
:func:`hylos.posture.placement.place_on_terrain` for a plane through the origin, at xy = 0 and
yaw = 0, as one loop numba compiles.

:class:`hylos.control.guard.GuardedTarget` places two configurations on the plane it fits to the
contact points every tick: the rigid nominal posture and the measured one. The readable
:func:`~hylos.posture.placement.place_on_terrain` runs Gauss-Newton on the wheel gaps with a
central finite-difference Jacobian (7 gap evaluations per iteration, up to 30 iterations); a
measured configuration that does not fit a plane (rough ground: the four contacts are not
coplanar) runs all 30 and is refused, some 5 ms of NumPy each tick. :func:`place_on_plane` is the
same algorithm (the same start, finite differences, stopping rules and acceptance test,
:data:`~hylos.posture.placement.GAP_TOLERANCE`) in plain loops:

- disk contact ``P = C - r_w u/|u|``, ``u = n - (n . sigma) sigma`` (paper slip 7), or the
  paper's point straight below the centre (Appendix B-1);
- gap ``n_z (P_z - h(P_xy))`` with the plane's height ``h = g . xy`` (its gradient g);
- attitude start ``roll = asin(-n_y)``, ``pitch = atan2(n_x, n_z)`` (yaw 0), the height at the
  mean depth of the wheels, R = Rz(0) Ry(pitch) Rx(roll) (Eq. A-1 transposed);
- the Gauss-Newton step by the 3 x 3 normal equations (lstsq's solution for a full-rank
  Jacobian, to rounding; lstsq itself where J^t J is near singular).

Equal to the reference to rounding (tests/test_guard_jit.py); ``HYLOS_JIT=0`` runs the reference.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hylos.posture.placement import GAP_TOLERANCE

#: place_on_plane's status: placed (every gap within the tolerance).
PLACED = 0
#: the wheels cannot all touch the plane in this configuration (the reference raises
#: WheelsOffGroundError).
OFF_GROUND = 1
#: a wheel axis along the normal: no contact point (the reference raises
#: SingularConfigurationError).
WHEEL_FLAT = 2


def _rotation(pitch, roll, R) -> None:
    """R = Ry(pitch) Rx(roll) (platform_to_world at yaw 0), into R (3, 3)."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # platform_to_world with ct = 1, st = 0, the same products
    R[0, 0] = 1.0 * cp
    R[0, 1] = 1.0 * sp * sr - 0.0 * cr
    R[0, 2] = 1.0 * sp * cr + 0.0 * sr
    R[1, 0] = 0.0 * cp
    R[1, 1] = 0.0 * sp * sr + 1.0 * cr
    R[1, 2] = 0.0 * sp * cr - 1.0 * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr


def _gaps(x, center, sigma, rw, nrm, grad, paper, R, point, g) -> bool:
    """Wheel gaps g (n,) of the pose x = (z, pitch, roll) and the contact points (world) into
    ``point`` (n, 3); False where a wheel axis lies along the normal (exact model)."""
    _rotation(x[1], x[2], R)
    n0, n1, n2 = nrm[0], nrm[1], nrm[2]
    for i in range(center.shape[0]):
        c0 = R[0, 0] * center[i, 0] + R[0, 1] * center[i, 1] + R[0, 2] * center[i, 2]
        c1 = R[1, 0] * center[i, 0] + R[1, 1] * center[i, 1] + R[1, 2] * center[i, 2]
        c2 = x[0] + (R[2, 0] * center[i, 0] + R[2, 1] * center[i, 1] + R[2, 2] * center[i, 2])
        s0 = R[0, 0] * sigma[i, 0] + R[0, 1] * sigma[i, 1] + R[0, 2] * sigma[i, 2]
        s1 = R[1, 0] * sigma[i, 0] + R[1, 1] * sigma[i, 1] + R[1, 2] * sigma[i, 2]
        s2 = R[2, 0] * sigma[i, 0] + R[2, 1] * sigma[i, 1] + R[2, 2] * sigma[i, 2]
        t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
        if math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) < 1e-9:
            return False  # the contact frame t = sigma x n is undefined (the reference raises)
        if paper:
            p0, p1, p2 = c0 - rw[i] * R[0, 2], c1 - rw[i] * R[1, 2], c2 - rw[i] * R[2, 2]
        else:
            d = n0 * s0 + n1 * s1 + n2 * s2
            u0, u1, u2 = n0 - d * s0, n1 - d * s1, n2 - d * s2
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            if un < 1e-9:
                return False
            p0, p1, p2 = c0 - rw[i] * u0 / un, c1 - rw[i] * u1 / un, c2 - rw[i] * u2 / un
        point[i, 0], point[i, 1], point[i, 2] = p0, p1, p2
        g[i] = n2 * (p2 - (p0 * grad[0] + p1 * grad[1]))
    return True


def _normal_step(Jac, g, step) -> bool:
    """The least-squares step ``-(J^t J)^-1 J^t g`` of a full-rank J (n, 3) into step (what
    lstsq returns there, to rounding), by the 3 x 3 adjugate; False where J^t J is near
    singular (relative determinant below 1e-12: the caller uses lstsq)."""
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for i in range(Jac.shape[0]):
        for j in range(3):
            b[j] -= Jac[i, j] * g[i]
            for k in range(3):
                a[j, k] += Jac[i, j] * Jac[i, k]
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    scale = a[0, 0] * a[1, 1] * a[2, 2]
    if not (math.isfinite(det) and scale > 0.0 and det > 1e-12 * scale):
        return False
    c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    step[0] = (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det
    step[1] = (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det
    step[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
    return True


def place_on_plane(
    center, sigma, rw, nrm, grad, paper, tolerance, max_iterations, x, point, r
) -> int:
    """Place the chain (wheel centres ``center``, axes ``sigma`` (n, 3), platform frame) on the
    plane through the origin of unit normal ``nrm`` and height gradient ``grad`` (2,), at
    xy = 0, yaw = 0 (module docstring). Out: x = (z, pitch, roll), the contact points r (n, 3)
    in the platform frame. Returns :data:`PLACED`, :data:`OFF_GROUND` or :data:`WHEEL_FLAT`."""
    n = center.shape[0]
    R = np.empty((3, 3))
    g = np.empty(n)
    gp = np.empty(n)
    gm = np.empty(n)
    Jac = np.empty((n, 3))
    xt = np.empty(3)
    step = np.empty(3)
    ny = -nrm[1]
    roll = math.asin(min(max(ny, -1.0), 1.0))
    pitch = math.atan2(nrm[0], nrm[2])
    _rotation(pitch, roll, R)
    depth = 0.0
    rw_mean = 0.0
    for i in range(n):
        depth += R[2, 0] * center[i, 0] + R[2, 1] * center[i, 1] + R[2, 2] * center[i, 2]
        rw_mean += rw[i]
    x[0] = 0.0 - depth / n + rw_mean / n
    x[1], x[2] = pitch, roll
    eps = 1e-7
    rcond = 2.220446049250313e-16 * max(n, 3)
    for _ in range(max_iterations):
        if not _gaps(x, center, sigma, rw, nrm, grad, paper, R, point, g):
            return WHEEL_FLAT
        small = True
        for i in range(n):
            small = small and abs(g[i]) < 1e-13
        if small:
            break
        finite = True
        for k in range(3):
            for j in range(3):
                xt[j] = x[j] + (eps if j == k else 0.0)
            if not _gaps(xt, center, sigma, rw, nrm, grad, paper, R, point, gp):
                return WHEEL_FLAT
            for j in range(3):
                xt[j] = x[j] - (eps if j == k else 0.0)
            if not _gaps(xt, center, sigma, rw, nrm, grad, paper, R, point, gm):
                return WHEEL_FLAT
            for i in range(n):
                Jac[i, k] = (gp[i] - gm[i]) / (2 * eps)
                finite = finite and math.isfinite(Jac[i, k]) and math.isfinite(g[i])
        if not finite:
            break
        if not _normal_step(Jac, g, step):
            step = np.linalg.lstsq(Jac, -g, rcond=rcond)[0]  # rank-deficient: as NumPy's
        big = 0.0
        for j in range(3):
            x[j] = x[j] + step[j]
            big = max(big, abs(step[j]))
        if big < 1e-14:
            break
    if not _gaps(x, center, sigma, rw, nrm, grad, paper, R, point, g):
        return WHEEL_FLAT
    worst = 0.0
    for i in range(n):
        if not math.isfinite(g[i]):
            return OFF_GROUND
        worst = max(worst, abs(g[i]))
    _rotation(x[1], x[2], R)
    for i in range(n):  # r = R^t (P - G), G = (0, 0, z)
        d0, d1, d2 = point[i, 0], point[i, 1], point[i, 2] - x[0]
        for j in range(3):
            r[i, j] = R[0, j] * d0 + R[1, j] * d1 + R[2, j] * d2
    return PLACED if worst <= tolerance else OFF_GROUND


def _compile():
    from hylos._jit import bind_compiled, njit, numba_or_none

    if numba_or_none() is None:
        return None
    bind_compiled(globals(), _rotation=_rotation, _gaps=_gaps, _normal_step=_normal_step)
    return njit(place_on_plane)


@functools.cache
def compiled_placement():
    """The compiled :func:`place_on_plane` (compiled or loaded from the cache), or None."""
    return _compile()


def placement_ready() -> bool:
    """:func:`compiled_placement` runs now without compiling: built in this process or in
    numba's cache for the current source (False without numba or with ``HYLOS_JIT=0``)."""
    if compiled_placement.cache_info().currsize:
        return compiled_placement() is not None
    from hylos._jit import numba_or_none
    from hylos.posture.phi_kernel import cached_for_source

    return numba_or_none() is not None and cached_for_source(__file__, (place_on_plane,))


def placed_on_plane(vehicle, chain, plane, contact_model: str = "exact"):
    """(status, (z, pitch, roll), r (n, 3) platform frame) of ``chain`` (one configuration of
    ``vehicle``) placed on ``plane`` (a :class:`~hylos.terrain.plane.PlaneTerrain` through the
    origin) at xy = 0, yaw = 0, compiled; None where it does not apply (no numba,
    ``HYLOS_JIT=0``, another contact model)."""
    if contact_model not in ("exact", "paper"):
        return None
    kernel = compiled_placement()
    if kernel is None:
        return None
    n = vehicle.n_legs
    x, point, r = np.empty(3), np.empty((n, 3)), np.empty((n, 3))
    status = kernel(
        np.ascontiguousarray(chain.wheel_center, dtype=float),
        np.ascontiguousarray(chain.wheel_axis, dtype=float),
        np.ascontiguousarray(np.broadcast_to(vehicle.wheel_radius, (n,)), dtype=float),
        np.ascontiguousarray(plane.normal(np.zeros(2)), dtype=float),
        np.ascontiguousarray(plane._gradient, dtype=float),
        contact_model == "paper",
        float(GAP_TOLERANCE),
        30,
        x,
        point,
        r,
    )
    return int(status), x, r


def warm_up() -> None:
    """Compile (or load from the cache) :func:`place_on_plane`, the clearance search of
    :mod:`hylos.control.guard_reach` and the judge of :mod:`hylos.control.guard_judge_jit` by
    one tiny placement, search and judged tick of the built-in quadruped (``hylos warmup``)."""
    from hylos.control.guard import GuardedTarget
    from hylos.control.guard_judge import compiled_judge
    from hylos.control.guard_reach import reachable_on_plane
    from hylos.control.targets import SuboptimalTarget
    from hylos.model.registry import get_vehicle
    from hylos.terrain.plane import PlaneTerrain

    v = get_vehicle("quadruped")
    plane = PlaneTerrain(0.1)
    status, (_, pitch, roll), r = placed_on_plane(v, v.chain(v.q_nominal), plane)
    target = SuboptimalTarget.for_vehicle(v)
    p = np.concatenate([[0.0, 0.0, target.z_g], target.x_nominal])
    reachable_on_plane(v, p, plane)
    judge = compiled_judge(GuardedTarget(v, target))
    if judge is not None and status == PLACED:
        judge(p, v.q_nominal, r, pitch, roll, 0)
