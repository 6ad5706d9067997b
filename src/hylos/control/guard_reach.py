"""The guard's sub-optimal target realised on its ground plane, batched: the clearance search of
:func:`hylos.posture.suboptimal_reach.reachable_posture` with its candidates solved together.

The reference tries p, then the last clearance found (``z_first``), then CLEARANCE_CANDIDATES
clearances on each side of p's z_g in order, one inverse posture solve each (the Newton inverse
of :func:`hylos.posture.newton.newton_inverse` behind
:func:`hylos.posture.inverse.posture_to_configuration`: residual within 1e-11 m and the joints
within their limits), and refines the first realisable one by bisection to
CLEARANCE_RESOLUTION; it does so first for clearances *inside* the workspace (z_g +-
EXTENSION_MARGIN realisable, no leg near a singular configuration), then for any realisable
one. On a plane the compiled Newton solves every batch element on its own
(:mod:`hylos.posture.newton_jit`), so solving the candidates as one batch gives each the numbers
of its own solve: :func:`reachable_on_plane` returns the clearance and configuration the
reference returns, with two batched calls instead of up to eighteen single ones (the bisection
stays sequential). Where the compiled Newton does not apply (``HYLOS_JIT=0``, a vehicle without
a kinematic tree, Hylos' closed form) it returns None and the caller runs the reference.
"""

from __future__ import annotations

import numpy as np

from hylos.errors import UnreachablePostureError
from hylos.posture.inverse import check_posture_vector
from hylos.posture.suboptimal_reach import (
    CLEARANCE_CANDIDATES,
    CLEARANCE_RESOLUTION,
    CLEARANCE_SPAN,
    EXTENSION_MARGIN,
)
from hylos.posture.vector import Z_G

#: posture_to_configuration's defaults that reachable_posture uses: accepted residual [m],
#: Newton's own tolerance (0.1 of it) and its iterations
TOLERANCE = 1e-11
MAX_ITERATIONS = 50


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
    tol = 1e-9  # Vehicle.check_limits' tolerance
    inside = np.all((q >= vehicle.q_lower - tol) & (q <= vehicle.q_upper + tol), axis=(-1, -2))
    return (res <= TOLERANCE) & inside, q, position, res, iterations


def _first_error(vehicle, p: np.ndarray, plane) -> UnreachablePostureError:
    """The error the reference raises for p itself (posture_to_configuration's message)."""
    _, q, _, res, iterations = _solve(vehicle, p[None], plane)
    if not res[0] <= TOLERANCE:
        return UnreachablePostureError(
            f"no configuration of {vehicle.name!r} realises this posture on {plane.name!r}: "
            f"residual {float(res[0]):.3g} m after {iterations} Newton iterations (tolerance "
            f"{TOLERANCE:.1e} m); the legs cannot reach the requested wheelbases and ground "
            "clearance"
        )
    try:
        vehicle.check_limits(q[0])
    except UnreachablePostureError as exc:
        return exc
    return UnreachablePostureError("no clearance realises this posture")  # pragma: no cover


def _far_from_singular(vehicle, q: np.ndarray) -> bool:
    """:func:`hylos.posture.suboptimal_reach.far_from_singular` with its nominal reference
    (the legs' singular values at the nominal configuration) computed once per vehicle and
    the wheel-centre columns from the compiled tree chain (equal to ``vehicle.chain``'s to
    1e-12) where there is one."""
    from hylos.model.vehicle import POSTURE
    from hylos.posture.fast_chain import compiled_chain_spec
    from hylos.posture.suboptimal_reach import SINGULAR_RATIO, _leg_singular_values

    cached = vehicle.__dict__.get("_guard_nominal_singular")
    if cached is None:
        nominal_chain = vehicle.chain(vehicle.q_nominal)
        cached = (
            _leg_singular_values(vehicle, vehicle.q_nominal),
            vehicle.role_mask(POSTURE)[..., None],
            np.asarray(nominal_chain.joint_is_slide, dtype=bool)[..., None],
        )
        vehicle.__dict__["_guard_nominal_singular"] = cached
    (nominal, rank), posture, slide = cached
    q = np.asarray(q, dtype=float)
    spec = compiled_chain_spec(vehicle)
    if spec is None:
        sig, _ = _leg_singular_values(vehicle, q, rank)
    else:  # the reference's center_columns on the compiled chain
        chain_batch, chain, _ = spec
        n, k = q.shape
        center, sigma = np.empty((1, n, 3)), np.empty((1, n, 3))
        axis, anchor, com = np.empty((1, n, k, 3)), np.empty((1, n, k, 3)), np.empty((1, 3))
        chain_batch(np.ascontiguousarray(q[None]), chain, center, sigma, axis, anchor, com)
        cols = np.cross(axis[0], center[0][:, None, :] - anchor[0])
        cols = np.where(posture, np.where(slide, axis[0], cols), 0.0)
        s = np.linalg.svd(cols, compute_uv=False)
        idx = np.maximum(rank - 1, 0)
        sig = np.where(rank > 0, s[np.arange(len(rank)), idx], np.inf)
    return bool(np.all(sig >= SINGULAR_RATIO * nominal))


def reachable_on_plane(vehicle, p: np.ndarray, plane, z_first: float | None = None):
    """(q (n, k), position (3,), z_g) of ``reachable_posture(vehicle, p, plane, (0, 0), 0,
    z_first=z_first)`` (module docstring), or None where the compiled Newton does not apply.

    Raises :class:`~hylos.errors.UnreachablePostureError` where the reference does (no
    clearance within the span realises p), :class:`~hylos.errors.InvalidParameterError` for a
    malformed p."""
    from hylos.model.hylos_closed_form import HylosClosedForm

    if isinstance(vehicle, HylosClosedForm):
        return None  # the closed-form inverse: the reference
    p = check_posture_vector(vehicle, np.array(p, dtype=float))
    z0 = float(p[Z_G])
    first = [z0] + ([float(z_first)] if z_first is not None and z_first < 0 else [])
    span = CLEARANCE_SPAN * abs(z0)
    ladder = []  # (z, the unaccepted neighbour toward z0) in the reference's order
    for k in range(1, CLEARANCE_CANDIDATES + 1):
        for sign in (1.0, -1.0):
            z = z0 + sign * span * k / CLEARANCE_CANDIDATES
            if z < 0:
                ladder.append((z, z0 + sign * span * (k - 1) / CLEARANCE_CANDIDATES))
    d = EXTENSION_MARGIN

    def plain(zs: list[float]):
        P = np.repeat(p[None], len(zs), axis=0)
        P[:, Z_G] = zs
        return _solve(vehicle, P, plane)

    def inside_of(zs: list[float], solved):
        """The reference's ``solve`` on the rows of ``plain(zs + zs - d + zs + d)``: z and
        z +- EXTENSION_MARGIN realisable, far from singular configurations."""
        ok, q, position = solved[:3]
        m = len(zs)
        good = ok[:m] & ok[m : 2 * m] & ok[2 * m :] & np.array([z + d < 0 for z in zs])
        good = np.array([bool(g) and _far_from_singular(vehicle, q[j]) for j, g in enumerate(good)])
        return good, q[:m], position[:m]

    def inside(zs: list[float]):
        solved = plain(list(zs) + [z - d for z in zs] + [z + d for z in zs])
        return None if solved is None else inside_of(zs, solved)

    def nearest(batch):
        """The reference's _nearest_clearance for the acceptance ``batch``, or None."""
        solved = batch([z for z, _ in ladder]) if ladder else None
        if solved is None:
            return None
        ok, q, position = solved[:3]
        hits = np.flatnonzero(ok)
        if not hits.size:
            return None
        j = int(hits[0])
        far, near = ladder[j]
        best = (q[j], position[j], far)
        while abs(far - near) > CLEARANCE_RESOLUTION:
            mid = 0.5 * (near + far)
            okm, qm, pm = batch([mid])[:3]
            if okm[0]:
                far, best = mid, (qm[0], pm[0], mid)
            else:
                near = mid
        return best

    # one batch for the first clearances: plain at z0 (the reference's ``reached``) and at
    # z_first, and the +- EXTENSION_MARGIN rows of the inside test
    solved = plain(first + [z - d for z in first] + [z + d for z in first])
    if solved is None:
        return None
    plain_ok, plain_q, plain_pos = solved[:3]
    for batch, first_ok in ((inside, inside_of(first, solved)[0]), (plain, plain_ok)):
        for j, z in enumerate(first):  # inside the workspace if possible, else on its edge
            if first_ok[j]:
                return plain_q[j], plain_pos[j], z
        best = nearest(batch)
        if best is not None:
            return best
        if plain_ok[0]:
            return plain_q[0], plain_pos[0], z0  # realisable, on the workspace's edge
    raise _first_error(vehicle, p, plane)
