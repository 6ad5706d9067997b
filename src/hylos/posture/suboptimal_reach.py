"""The sub-optimal posture (Section 4.4, Eq. 28) of any leg layout: its clearance adapted to the
leg workspace.

The paper keeps the nominal ground clearance z_g while it levels the body. Hylos' long legs
allow it on its slopes; a vehicle with little extension reserve (bent legs near their reach)
cannot: on a side slope its downhill legs would have to extend beyond their reach (or its
uphill legs fold beyond their stops). Levelled at another clearance, the same posture can be
within the workspace. :func:`reachable_posture` returns p itself where the inverse posture
model realises it, else the same roll, pitch and wheelbases at the realisable z_g nearest to
p's (searched on both sides within :data:`CLEARANCE_SPAN` of |z_g|, then refined by bisection
to :data:`CLEARANCE_RESOLUTION`), else raises the inverse model's error for p. The
controller's guard (:class:`hylos.control.guard.GuardedTarget`) uses it; ``analyze`` and the
slope maps keep the paper's nominal clearance.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.errors import UnreachablePostureError
from hylos.model.vehicle import Vehicle
from hylos.posture.inverse import PostureSolution, posture_to_configuration
from hylos.posture.vector import Z_G
from hylos.terrain.base import Terrain

#: the clearance is searched within z_g (1 +- CLEARANCE_SPAN) [fraction of |z_g|]
CLEARANCE_SPAN = 0.5
#: candidate clearances on each side before the bisection
CLEARANCE_CANDIDATES = 8
#: [m] the bisection stops when the bracket is this narrow
CLEARANCE_RESOLUTION = 1e-3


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

    def solve(z: float) -> PostureSolution | None:
        trial = p.copy()
        trial[Z_G] = z
        try:
            return posture_to_configuration(
                vehicle, trial, terrain, xy, yaw, contact_model=contact_model
            )
        except UnreachablePostureError:
            return None

    z0 = float(p[Z_G])
    try:
        return posture_to_configuration(vehicle, p, terrain, xy, yaw, contact_model=contact_model)
    except UnreachablePostureError as exc:
        first_error = exc
    if z_first is not None and z_first < 0:
        sol = solve(z_first)
        if sol is not None:
            return sol
    span = CLEARANCE_SPAN * abs(z0)
    for k in range(1, CLEARANCE_CANDIDATES + 1):
        for sign in (1.0, -1.0):
            z = z0 + sign * span * k / CLEARANCE_CANDIDATES
            if z >= 0:
                continue
            sol = solve(z)
            if sol is None:
                continue
            near = z0 + sign * span * (k - 1) / CLEARANCE_CANDIDATES  # unreachable side
            far = z
            while abs(far - near) > CLEARANCE_RESOLUTION:
                mid = 0.5 * (near + far)
                trial = solve(mid)
                if trial is None:
                    near = mid
                else:
                    far, sol = mid, trial
            return sol
    raise first_error
