"""Starting postures for the optimiser (:func:`hylos.posture.optimal.optimal_posture`).

Cold solves start from every seed below that is admissible, and keep the best optimum:

- ``"level"``: the level body (roll = pitch = 0) with the nominal wheelbases x_n and ground
  clearance z_g, i.e. the sub-optimal posture of Eq. (28) at psi = 0 (Section 4.4);
- ``"suboptimal"``: roll 0, the pitch the rigid nominal posture takes on the terrain, wheelbases
  from Eq. (28) (``x_i = x_n / cos(psi) - z_g tan(psi)``);
- ``"nominal"``: the rigid nominal configuration placed on the terrain (Section 5's reference);
- ``"crouched"`` and ``"crouched level"``: the attitude of ``"nominal"`` (body parallel to the
  ground) or the level body, with the body lowered and the wheelbases widened
  (z_g and x_i of the nominal posture scaled by one of :data:`CROUCH_SCALES`). On side slopes
  Phi has two families of local minima, the level body and the crouched one parallel to the
  ground (the latter lower from about 20 deg on); a local solver started from the first three
  seeds alone ends in the level family.

Seeds closer than :data:`SAME_SEED` to an earlier one are dropped.

:func:`screen_postures` is a fixed grid of further candidates around both families (each wheel
at its nominal or a widened wheelbase, two body heights, both attitudes); the optimiser keeps
the admissible ones of lowest Phi as extra starts (a deterministic global screen).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from hylos.errors import UnreachablePostureError, WheelsOffGroundError
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.vehicle import Vehicle
from hylos.posture.placement import place_on_terrain
from hylos.posture.suboptimal import suboptimal_posture
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

SAME_SEED = 1e-6  #: [rad, m] seeds this close (max norm) count as one
#: (z_g, x_i) scale factors of the crouched seeds, tried in this order; the first admissible
#: one is kept (a lower body, wider wheelbases)
CROUCH_SCALES = ((0.4, 1.5), (0.6, 1.3), (0.8, 1.15))


def nominal_posture_vector(vehicle: Vehicle, contact_model: str = "exact") -> np.ndarray:
    """p of the nominal configuration on flat ground (roll = pitch = 0): x_n and z_g (a new
    array; computed once per vehicle, contact model and nominal configuration)."""
    key = f"_nominal_posture_vector_{contact_model}"
    cached = vehicle.__dict__.get(key)
    if cached is None or cached[0] is not vehicle.q_nominal:
        cached = (vehicle.q_nominal, _nominal_posture_vector(vehicle, contact_model))
        vehicle.__dict__[key] = cached
    return cached[1].copy()


def _nominal_posture_vector(vehicle: Vehicle, contact_model: str) -> np.ndarray:
    flat = PlaneTerrain(0.0)
    q = vehicle.q_nominal
    pose = place_on_terrain(vehicle, q, flat, (0.0, 0.0), 0.0, contact_model)
    chain = vehicle.chain(q)
    contact = contact_geometry(
        pose.position, pose.rotation, chain, vehicle.wheel_radius, flat, contact_model
    )
    return posture_from_contacts(0.0, 0.0, contact)


def posture_seeds(
    vehicle: Vehicle,
    terrain: Terrain,
    xy: np.ndarray,
    yaw: float,
    contact_model: str,
    lo: np.ndarray,
    hi: np.ndarray,
    admissible: Callable[[np.ndarray], bool] | None = None,
    compiled: bool = False,
) -> list[tuple[str, np.ndarray]]:
    """The named seeds above, clipped to the box [lo, hi], duplicates dropped.

    ``admissible`` (p -> bool) picks each crouched seed's first admissible scale; without it
    the first scale is used. ``compiled``: place the rigid nominal posture on a plane with the
    compiled placement (:func:`_rigid_on_plane`; the caller checks it is ready).
    """
    level = nominal_posture_vector(vehicle, contact_model)
    seeds = [("level", level)]
    attitudes = [("crouched level", 0.0, 0.0)]
    try:
        rigid = _rigid_on_plane(vehicle, terrain, yaw, contact_model) if compiled else None
        if rigid is None:
            pose = place_on_terrain(vehicle, vehicle.q_nominal, terrain, xy, yaw, contact_model)
            contact = contact_geometry(
                pose.position, pose.rotation, vehicle.chain(vehicle.q_nominal),
                vehicle.wheel_radius, terrain, contact_model,
            )  # fmt: skip
            rigid = posture_from_contacts(pose.roll, pose.pitch, contact)
        seeds.append(
            ("suboptimal", suboptimal_posture(level[X_FIRST:], level[Z_G], float(rigid[PITCH])))
        )
        seeds.append(("nominal", rigid))
        attitudes.insert(0, ("crouched", float(rigid[ROLL]), float(rigid[PITCH])))
    except (WheelsOffGroundError, UnreachablePostureError):
        pass
    for name, roll, pitch in attitudes:
        for z_scale, x_scale in CROUCH_SCALES:
            p = level.copy()
            p[ROLL], p[PITCH] = roll, pitch
            p[Z_G] *= z_scale
            p[X_FIRST:] *= x_scale
            p = np.clip(p, lo, hi)
            if admissible is None or admissible(p):
                seeds.append((name, p))
                break
    out: list[tuple[str, np.ndarray]] = []
    for name, p in seeds:
        p = np.clip(np.asarray(p, dtype=float), lo, hi)
        if all(np.max(np.abs(p - other)) > SAME_SEED for _, other in out):
            out.append((name, p))
    return out


def _rigid_on_plane(vehicle: Vehicle, terrain: Terrain, yaw: float, contact_model: str):
    """p of the rigid nominal posture placed on the plane ``terrain`` (the ``"nominal"`` seed)
    by the compiled placement (:func:`hylos.control.guard_jit.placed_on_plane`, the algorithm
    of :func:`~hylos.posture.placement.place_on_terrain`): the plane seen from the heading's
    frame (its downhill azimuth minus yaw, through the platform origin; p does not depend on
    the position on a plane), so the same posture to rounding. None where it does not apply
    (another terrain, no numba, a wheel lying flat: the reference then says why);
    WheelsOffGroundError where the reference raises it."""
    if type(terrain) is not PlaneTerrain:
        return None
    from hylos.control.guard_jit import OFF_GROUND, PLACED, placed_on_plane

    turned = PlaneTerrain(
        terrain.slope, math.remainder(terrain.downhill_azimuth - float(yaw), 2 * math.pi)
    )
    placed = placed_on_plane(vehicle, vehicle.chain(vehicle.q_nominal), turned, contact_model)
    if placed is None or placed[0] not in (PLACED, OFF_GROUND):
        return None
    status, x, r = placed
    if status == OFF_GROUND:
        raise WheelsOffGroundError("the rigid nominal posture does not fit this plane")
    return np.concatenate([[x[2], x[1], r[:, 2].mean()], r[:, 0]])


#: z_g and wheelbase scales of :func:`screen_postures`
SCREEN_Z_SCALES = (0.4, 0.7, 1.0)
SCREEN_X_SCALES = (0.75, 1.0, 1.5)


def screen_postures(
    level: np.ndarray,
    attitudes: list[tuple[float, float]],
    lo: np.ndarray,
    hi: np.ndarray,
    per_wheel: bool = False,
    z_scales: tuple[float, ...] = SCREEN_Z_SCALES,
) -> np.ndarray:
    """Candidate postures (S, m): for each (roll, pitch) attitude [rad] and each z_g scale of
    ``z_scales``, the nominal posture ``level`` with its wheelbases scaled by each
    of :data:`SCREEN_X_SCALES` (all wheels alike; ``per_wheel``: every choice per wheel),
    clipped to the box [lo, hi]."""
    n = level.shape[0] - X_FIRST
    scales = np.array(SCREEN_X_SCALES)
    if per_wheel:
        pats = np.stack(np.meshgrid(*([scales] * n), indexing="ij"), -1).reshape(-1, n)
    else:
        pats = np.repeat(scales[:, None], n, axis=1)
    out = []
    for roll, pitch in attitudes:
        for z_scale in z_scales:
            P = np.tile(level, (pats.shape[0], 1))
            P[:, ROLL], P[:, PITCH] = roll, pitch
            P[:, Z_G] *= z_scale
            P[:, X_FIRST:] *= pats
            out.append(P)
    return np.clip(np.concatenate(out, axis=0), lo, hi)
