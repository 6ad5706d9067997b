"""The sub-optimal posture (Section 4.4, Eq. 28) of any leg layout: its clearance adapted to the
leg workspace.

The paper keeps the nominal ground clearance z_g while it levels the body. Hylos' long legs
allow it on its slopes; a vehicle with little extension reserve (bent legs near their reach)
cannot: on a side slope its downhill legs would have to extend beyond their reach (or its
uphill legs fold beyond their stops). Levelled at another clearance, the same posture can be
within the workspace. :func:`reachable_posture` returns p itself where the inverse posture
model realises it *inside* the workspace, else the same roll, pitch and wheelbases at the
nearest such z_g (searched on both sides within :data:`CLEARANCE_SPAN` of |z_g|, then refined
by bisection to :data:`CLEARANCE_RESOLUTION`), else p where it is realisable at all, else raises
the inverse model's error for p.

Inside means that the clearance z_g +- :data:`EXTENSION_MARGIN` is realisable too (every leg
can still extend and fold by that much), and that no leg is near a singular configuration:
the smallest singular value of each leg's wheel-centre Jacobian over its posture joints (of
the rank it has at the nominal posture) is at least :data:`SINGULAR_RATIO` of its nominal
value. A stretched leg (the knee straight) is such a configuration: there the joint rates to
follow the ground grow without bound, and a controller overshoots into the other knee branch
(a four-wheeler with abduction + hip + knee legs, knees 4 deg from straight, flipped them back
and forth on a 14 deg side slope; abduction still gave it 1 cm of reach). The controller's guard
(:class:`hylos.control.guard.GuardedTarget`) uses it; ``analyze`` and the slope maps keep the
paper's nominal clearance and plain reachability.

A vehicle whose posture map has rank < dim p (:func:`hylos.posture.joint_space.joint_space_needed`:
e.g. one pitch hip per leg) cannot level its body exactly on a slope at any clearance: there
the answer is the most level configuration its legs allow
(:func:`hylos.posture.joint_space_level.level_solution`: least squares on roll and pitch, then
on the clearance and wheelbases; its ``p`` is the posture reached, ``method`` "joint-space").
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.errors import UnreachablePostureError
from hylos.model.vehicle import Vehicle
from hylos.posture.inverse import PostureSolution, posture_to_configuration
from hylos.posture.newton import leg_centre_singular_values as _leg_singular_values
from hylos.posture.vector import Z_G
from hylos.terrain.base import Terrain

#: the clearance is searched within z_g (1 +- CLEARANCE_SPAN) [fraction of |z_g|]
CLEARANCE_SPAN = 0.5
#: candidate clearances on each side before the bisection
CLEARANCE_CANDIDATES = 8
#: [m] the bisection stops when the bracket is this narrow
CLEARANCE_RESOLUTION = 1e-3
#: [m] extension and folding reserve every leg keeps at the guard's target (module docstring)
EXTENSION_MARGIN = 0.01
#: smallest singular value of a leg's centre Jacobian, as a fraction of its nominal value
SINGULAR_RATIO = 0.25


def far_from_singular(vehicle: Vehicle, q: np.ndarray) -> bool:
    """True if no leg of configuration ``q`` is near a singular one (module docstring); the
    nominal reference is computed once per vehicle."""
    nominal = vehicle.__dict__.get("_nominal_singular_values")
    if nominal is None:
        nominal = _leg_singular_values(vehicle, vehicle.q_nominal)
        vehicle.__dict__["_nominal_singular_values"] = nominal
    sig, _ = _leg_singular_values(vehicle, np.asarray(q, dtype=float), nominal[1])
    return bool(np.all(sig >= SINGULAR_RATIO * nominal[0]))


def _nearest_clearance(solve, z0: float) -> PostureSolution | None:
    """The solution at the clearance nearest to z0 [m] that ``solve`` accepts (candidates on
    both sides within CLEARANCE_SPAN, then bisection to CLEARANCE_RESOLUTION), or None."""
    span = CLEARANCE_SPAN * abs(z0)
    for k in range(1, CLEARANCE_CANDIDATES + 1):
        for sign in (1.0, -1.0):
            z = z0 + sign * span * k / CLEARANCE_CANDIDATES
            if z >= 0:
                continue
            sol = solve(z)
            if sol is None:
                continue
            near = z0 + sign * span * (k - 1) / CLEARANCE_CANDIDATES  # not accepted
            far = z
            while abs(far - near) > CLEARANCE_RESOLUTION:
                mid = 0.5 * (near + far)
                trial = solve(mid)
                if trial is None:
                    near = mid
                else:
                    far, sol = mid, trial
            return sol
    return None


def reachable_posture(
    vehicle: Vehicle,
    p: npt.ArrayLike,
    terrain: Terrain,
    xy: npt.ArrayLike = (0.0, 0.0),
    yaw: float = 0.0,
    *,
    contact_model: str = "exact",
    z_first: float | None = None,
) -> PostureSolution:
    """p realised on ``terrain`` (module docstring), or p at the nearest realisable clearance.

    ``z_first`` [m]: a clearance to try first after p's own (e.g. the last one found, for a
    controller tick). The solution's ``p`` is the posture realised (its z_g says which).

    Raises
    ------
    UnreachablePostureError
        No clearance within the span realises p's attitude and wheelbases (the error of p).
    """
    p = np.array(p, dtype=float)

    def plain(z: float) -> PostureSolution | None:
        """The solution at clearance z [m], or None where the legs cannot realise it."""
        trial = p.copy()
        trial[Z_G] = z
        try:
            return posture_to_configuration(
                vehicle, trial, terrain, xy, yaw, contact_model=contact_model
            )
        except UnreachablePostureError:
            return None

    def solve(z: float, sol: PostureSolution | None = None) -> PostureSolution | None:
        """The solution at clearance z (``sol`` if already solved) if z +- EXTENSION_MARGIN
        are realisable too."""
        sol = plain(z) if sol is None else sol
        if sol is None or not far_from_singular(vehicle, sol.q):
            return None
        for dz in (-EXTENSION_MARGIN, EXTENSION_MARGIN):
            if z + dz >= 0 or plain(z + dz) is None:
                return None
        return sol

    z0 = float(p[Z_G])
    try:
        reached = posture_to_configuration(
            vehicle, p, terrain, xy, yaw, contact_model=contact_model
        )
    except UnreachablePostureError as exc:
        reached, first_error = None, exc
    if reached is not None and solve(z0, reached) is not None:
        return reached
    for ok in (solve, plain):  # inside the workspace if possible, else on its edge
        if z_first is not None and z_first < 0:
            sol = ok(z_first)
            if sol is not None:
                return sol
        sol = _nearest_clearance(ok, z0)
        if sol is not None:
            return sol
        if reached is not None:
            return reached  # realisable at z0, though on the edge of the workspace
    from hylos.posture.joint_space import joint_space_needed  # (lazy: rarely needed)
    from hylos.posture.joint_space_level import level_solution

    if joint_space_needed(vehicle, contact_model):  # realisable postures: a manifold of p
        try:
            return level_solution(vehicle, p, terrain, xy, yaw, contact_model)
        except UnreachablePostureError:
            pass
    raise first_error
