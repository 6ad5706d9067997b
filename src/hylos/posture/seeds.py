"""Starting postures for the optimiser (:func:`hylos.posture.optimal.optimal_posture`).

Cold solves start from every seed below that is admissible, and keep the best optimum:

- ``"level"``: the level body (roll = pitch = 0) with the nominal wheelbases x_n and ground
  clearance z_g, i.e. the sub-optimal posture of Eq. (28) at psi = 0 (Section 4.4);
- ``"suboptimal"``: roll 0, the pitch the rigid nominal posture takes on the terrain, wheelbases
  from Eq. (28) (``x_i = x_n / cos(psi) - z_g tan(psi)``);
- ``"nominal"``: the rigid nominal configuration placed on the terrain (Section 5's reference).

Seeds closer than :data:`SAME_SEED` to an earlier one are dropped.
"""

from __future__ import annotations

import numpy as np

from hylos.errors import UnreachablePostureError, WheelsOffGroundError
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.vehicle import Vehicle
from hylos.posture.placement import place_on_terrain
from hylos.posture.suboptimal import suboptimal_posture
from hylos.posture.vector import PITCH, X_FIRST, Z_G, posture_from_contacts
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

SAME_SEED = 1e-6  #: [rad, m] seeds this close (max norm) count as one


def nominal_posture_vector(vehicle: Vehicle, contact_model: str = "exact") -> np.ndarray:
    """p of the nominal configuration on flat ground (roll = pitch = 0): x_n and z_g."""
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
) -> list[tuple[str, np.ndarray]]:
    """The named seeds above, clipped to the box [lo, hi], duplicates dropped."""
    level = nominal_posture_vector(vehicle, contact_model)
    seeds = [("level", level)]
    try:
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
    except (WheelsOffGroundError, UnreachablePostureError):
        pass
    out: list[tuple[str, np.ndarray]] = []
    for name, p in seeds:
        p = np.clip(np.asarray(p, dtype=float), lo, hi)
        if all(np.max(np.abs(p - other)) > SAME_SEED for _, other in out):
            out.append((name, p))
    return out
