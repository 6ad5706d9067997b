"""Mobility index of a wheel-legged vehicle by the Kutzbach-Gruebler formula (Eq. 14).

    m = sum_i f_i - 6 (j - b + 1)

Counting, for a vehicle standing on the ground with every wheel in contact:

* bodies ``b`` = the platform + one body per non-inert joint (a passive joint shared by several
  legs counted once) (each joint of a chain moves its own
  body; two joints on one MuJoCo body count as a massless body between them) + the ground;
* joints ``j`` = the non-inert joints + one wheel-ground contact per leg;
* freedoms ``sum f`` = 1 per hinge or slide + 3 per contact (rolling without slipping on a
  plane: spin about the wheel axis, rotation about the contact normal, and rotation about the
  rolling direction; the two tangential translations are blocked).

Hylos (4 legs x hip, knee, steering, wheel): b = 1 + 16 + 1 = 18, j = 16 + 4 = 20,
sum f = 16 + 4 x 3 = 28, so m = 28 - 6 (20 - 18 + 1) = 10, as in Section 4.1 of the paper (the 6
platform velocities and the 4 wheelbase velocities).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hylos.model.vehicle import INERT, Vehicle

#: freedoms of one wheel-ground contact with the ideal rolling constraint.
CONTACT_FREEDOMS = 3


@dataclass(frozen=True)
class MobilityIndex:
    """Result of Eq. (14).

    Attributes
    ----------
    m : int
        Mobility index.
    b : int
        Number of bodies (ground included).
    j : int
        Number of joints (wheel-ground contacts included).
    sum_f : int
        Total number of joint freedoms.
    """

    m: int
    b: int
    j: int
    sum_f: int


def kutzbach_gruebler(sum_f: int, j: int, b: int) -> int:
    """Eq. (14): ``m = sum_f - 6 (j - b + 1)`` for a spatial mechanism."""
    return int(sum_f - 6 * (j - b + 1))


def mobility_index(vehicle: Vehicle) -> MobilityIndex:
    """Mobility index of ``vehicle`` with all its wheels on the ground (see module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Any backend; only ``joint_roles`` and ``n_legs`` are used.

    Returns
    -------
    MobilityIndex
        ``(m, b, j, sum_f)``; Hylos gives ``(10, 18, 20, 28)``.
    """
    shared = sum(len(group) - 1 for group in vehicle.shared_slots)  # a rocker counts once
    n_joints = int(np.sum(vehicle.joint_roles != INERT)) - shared
    n_contacts = vehicle.n_legs
    b = 1 + n_joints + 1
    j = n_joints + n_contacts
    sum_f = n_joints + CONTACT_FREEDOMS * n_contacts
    return MobilityIndex(m=kutzbach_gruebler(sum_f, j, b), b=b, j=j, sum_f=sum_f)
