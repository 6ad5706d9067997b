"""The static model, Eqs. (8), (9) and (13).

Principle of virtual work with the locomotion matrices of :mod:`hylos.kinetostatics.velocity`:
contact forces f_i (ground on wheel, contact-frame components (f_t, f_l, f_n)) and the applied
wrench w_t balance as ``L^t f = w_t`` (Eq. 8), where ``w_t = (F, M)`` is the total applied
wrench (gravity plus any external wrench), force and moment about G, in platform coordinates.
The minimum-norm solution is ``f = (L^t)^+ w_t = L (L^t L)^-1 w_t`` (Eq. 13).

Joint torques (Eq. 9): over a virtual joint motion with the platform held, the work of the
contact forces, of gravity on the leg bodies and of the actuators sums to zero, so the actuator
torque that holds the leg is ``tau = -(J^t f + Q_g)`` with Q_g the generalised gravity force.
(The paper writes ``J^t f = tau + w_s``: the same balance with tau counted as the reaction
torque and w_s = -Q_g.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields
from hylos.errors import SingularConfigurationError
from hylos.geometry.rotations import cross
from hylos.model.vehicle import ChainGeometry

GRAVITY = 9.81  #: [m/s^2]


@dataclass(frozen=True)
class StaticSolution:
    """Quasi-static contact forces.

    Attributes
    ----------
    forces : (..., n, 3) f_i = (f_t, f_l, f_n) in each contact frame [N].
    wrench : (..., 6) w_t (force, moment about G) in platform coordinates [N, N m].
    residual : (...,) |L^t f - w_t| [N and N m mixed, 2-norm].
    """

    forces: np.ndarray
    wrench: np.ndarray
    residual: np.ndarray

    def __post_init__(self) -> None:
        freeze_array_fields(self)


def applied_wrench(
    R_world_platform: npt.ArrayLike,
    com: npt.ArrayLike,
    mass: float,
    external_force: npt.ArrayLike | None = None,
    external_moment: npt.ArrayLike | None = None,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """w_t of Eq. (8): weight applied at the COM plus an optional external wrench.

    Parameters
    ----------
    R_world_platform : (..., 3, 3)
    com : (..., 3) centre of mass in platform coordinates [m].
    mass : total mass [kg].
    external_force, external_moment : (3,) or (..., 3), platform coordinates, moment about G.
    """
    R = np.asarray(R_world_platform, dtype=float)
    c = np.asarray(com, dtype=float)
    g_p = R[..., 2, :] * (-gravity)  # R^T (0, 0, -g)
    force = mass * g_p
    moment = cross(c, force)
    if external_force is not None:
        force = force + np.asarray(external_force, dtype=float)
    if external_moment is not None:
        moment = moment + np.asarray(external_moment, dtype=float)
    force, moment = np.broadcast_arrays(force, moment)
    return np.concatenate([force, moment], axis=-1)


def solve_contact_forces(L: npt.ArrayLike, w_t: npt.ArrayLike) -> StaticSolution:
    """Minimum-norm contact forces f = (L^t)^+ w_t, Eq. (13).

    Parameters
    ----------
    L : (..., 3n, 6) stacked locomotion matrix.
    w_t : (..., 6) applied wrench.
    """
    L = np.asarray(L, dtype=float)
    w = np.asarray(w_t, dtype=float)
    LtL = np.swapaxes(L, -1, -2) @ L
    try:
        x = np.linalg.solve(LtL, w[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.full(w.shape, np.nan)
    f = np.einsum("...ij,...j->...i", L, x)
    residual = np.linalg.norm(np.einsum("...ji,...j->...i", L, f) - w, axis=-1)
    scale = np.linalg.norm(w, axis=-1) + 1e-300
    if np.any(~np.isfinite(residual) | (residual > 1e-6 * scale)):
        raise SingularConfigurationError(
            "L^t L is singular: the contacts cannot balance an arbitrary wrench (fewer than three "
            "non-collinear contacts?)"
        )
    return StaticSolution(forces=f.reshape(f.shape[:-1] + (-1, 3)), wrench=w, residual=residual)


def generalized_gravity(
    chain: ChainGeometry, R_world_platform: npt.ArrayLike, gravity: float = GRAVITY
) -> np.ndarray:
    """Q_g: generalised gravity force on each leg joint, (..., n, k) [N m or N].

    ``Q_g[j] = M_j g . (a_j x (c_j - anchor_j))`` (hinge), ``M_j g . a_j`` (slide), with M_j, c_j
    the mass and COM of everything joint j moves; g in platform coordinates.
    """
    R = np.asarray(R_world_platform, dtype=float)
    g_p = R[..., 2, :] * (-gravity)
    lever = chain.subtree_com - chain.joint_anchor
    screw = cross(chain.joint_axis, lever)
    screw = np.where(chain.joint_is_slide[..., None], chain.joint_axis, screw)
    return chain.subtree_mass * np.einsum("...nkj,...j->...nk", screw, g_p)


def joint_torques(
    J_legs: npt.ArrayLike, forces: npt.ArrayLike, gravity_force: npt.ArrayLike
) -> np.ndarray:
    """Actuator torques holding the static posture, from Eq. (9): tau = -(J_i^t f_i + Q_g)."""
    J = np.asarray(J_legs, dtype=float)
    f = np.asarray(forces, dtype=float)
    return -(np.einsum("...nik,...ni->...nk", J, f) + np.asarray(gravity_force, dtype=float))
