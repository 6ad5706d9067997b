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
    far_from_singular,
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
    ladder = []  # (z, the unreachable neighbour toward z0) in the reference's order
    for k in range(1, CLEARANCE_CANDIDATES + 1):
        for sign in (1.0, -1.0):
            z = z0 + sign * span * k / CLEARANCE_CANDIDATES
            if z < 0:
                ladder.append((z, z0 + sign * span * (k - 1) / CLEARANCE_CANDIDATES))

    def plain(zs: list[float]):
        P = np.repeat(p[None], len(zs), axis=0)
        P[:, Z_G] = zs
        return _solve(vehicle, P, plane)

    def inside(zs: list[float]):
        """The reference's ``solve``: z and z +- EXTENSION_MARGIN realisable, far from
        singular configurations (one batch of 3 len(zs) rows)."""
        d = EXTENSION_MARGIN
        solved = plain(list(zs) + [z - d for z in zs] + [z + d for z in zs])
        if solved is None:
            return None
        ok, q, position = solved[:3]
        m = len(zs)
        good = ok[:m] & ok[m : 2 * m] & ok[2 * m :]
        good &= np.array([z + d < 0 for z in zs])
        good = np.array([bool(g) and far_from_singular(vehicle, q[j]) for j, g in enumerate(good)])
        return good, q[:m], position[:m]

    reached = plain([z0])
    if reached is None:
        return None
    reached_ok, reached_q, reached_pos = reached[:3]
    for batch in (inside, plain):  # inside the workspace if possible, else on its edge
        solved = batch(first)
        ok, q, position = solved[:3]
        for j, z in enumerate(first):
            if ok[j]:
                return q[j], position[j], z
        solved = batch([z for z, _ in ladder]) if ladder else None
        if solved is not None:
            ok, q, position = solved[:3]
            hits = np.flatnonzero(ok)
            if hits.size:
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
        if reached_ok[0]:
            return reached_q[0], reached_pos[0], z0  # realisable, on the workspace's edge
    raise _first_error(vehicle, p, plane)
