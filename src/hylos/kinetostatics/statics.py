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

Passive joints (rocker, bogie, oscillating axle: no actuator) must also have zero torque. A
passive joint p moves the wheels of the legs S_p that share it, so Eq. (9) for it reads
``tau_p = -(sum_{i in S_p} J_ip^t f_i + Q_g,p) = 0``: one more linear equation ``P_p f =
-Q_g,p`` on the contact forces, with ``P_p`` the columns ``J_ip`` placed at each leg's force
block. The contact forces are then the minimum-norm solution of the stacked system

    A f = b,   A = [L^t; P] (6 + n_p rows),   b = [w_t; -Q_g,passive],   f = A^+ b,

which is Eq. (13) when there is no passive joint (``A^+ = L (L^t L)^-1``). A^+ is taken by
SVD with a relative cut-off, so dependent rows (two rockers on one axle: their torques and the
body's moment about the axle are one equation) are allowed when consistent; an inconsistent
system (no force distribution holds every passive joint at rest: the mechanism would move)
raises :class:`~hylos.errors.SingularConfigurationError`. Passive joints coupled by a
differential (``theta = T phi + t0``, :mod:`hylos.model.passive_coupling`) have one row per
independent motion instead: ``T^t P f = T^t (-Q_g)``, zero generalised torque along it.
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


#: relative singular-value cut-off of A^+ in :func:`solve_contact_forces_passive`.
PASSIVE_RCOND = 1e-10
#: largest relative residual |A f - b| / |b| accepted as a static equilibrium.
EQUILIBRIUM_TOL = 1e-6


@dataclass(frozen=True)
class StaticSolution:
    """Quasi-static contact forces.

    Attributes
    ----------
    forces : (..., n, 3) f_i = (f_t, f_l, f_n) in each contact frame [N].
    wrench : (..., 6) w_t (force, moment about G) in platform coordinates [N, N m].
    residual : (...,) |L^t f - w_t| [N and N m mixed, 2-norm].
    passive_residual : (...,) |P f + Q_g,passive|, the passive joints' torques [N m or N]
        (zero when the vehicle has no passive joint).
    """

    forces: np.ndarray
    wrench: np.ndarray
    residual: np.ndarray
    passive_residual: np.ndarray | None = None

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


def passive_constraints(
    J_legs: npt.ArrayLike,
    gravity_force: npt.ArrayLike,
    groups: tuple[tuple[tuple[int, int], ...], ...],
    basis: npt.ArrayLike | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(P, rhs) of the zero-torque rows ``P f = rhs`` of the passive joints (module docstring).

    Parameters
    ----------
    J_legs : (..., n, 3, k) leg Jacobians (Eq. 5-7), contact frames.
    gravity_force : (..., n, k) Q_g (:func:`generalized_gravity`), or zeros (lumped mass).
    groups : one tuple of (leg, slot) pairs per passive joint (``Vehicle.passive_groups``).
    basis : (n_p, r) T of coupled passive joints (a differential: ``Vehicle.passive_basis``);
        the rows are then ``T^t P f = T^t rhs``, zero generalised torque along each motion the
        couplings allow (:mod:`hylos.model.passive_coupling`). None: every joint free (T = I).

    Returns
    -------
    P : (..., n_p or r, 3 n) ; rhs : (..., n_p or r) = -Q_g of each passive joint (or motion)
    [N m or N].
    """
    J = np.asarray(J_legs, dtype=float)
    Q = np.broadcast_to(
        np.asarray(gravity_force, dtype=float), J.shape[:-3] + J.shape[-3:-2] + J.shape[-1:]
    )
    n = J.shape[-3]
    P = np.zeros(J.shape[:-3] + (len(groups), n, 3))
    rhs = np.zeros(J.shape[:-3] + (len(groups),))
    for row, group in enumerate(groups):
        for leg, slot in group:
            P[..., row, leg, :] += J[..., leg, :, slot]
        leg, slot = group[0]
        rhs[..., row] = -Q[..., leg, slot]
    P = P.reshape(P.shape[:-2] + (3 * n,))
    if basis is not None:
        T = np.asarray(basis, dtype=float)
        P = np.einsum("pr,...pc->...rc", T, P)
        rhs = np.einsum("pr,...p->...r", T, rhs)
    return P, rhs


def solve_contact_forces_passive(
    L: npt.ArrayLike, w_t: npt.ArrayLike, P: npt.ArrayLike, rhs: npt.ArrayLike
) -> StaticSolution:
    """Minimum-norm contact forces with zero torque at the passive joints: f = A^+ b.

    ``A = [L^t; P]``, ``b = [w_t; rhs]`` (module docstring; Eqs. 8, 9, 13).

    Parameters
    ----------
    L : (..., 3n, 6) stacked locomotion matrix; w_t : (..., 6) applied wrench.
    P, rhs : from :func:`passive_constraints`.

    Raises
    ------
    SingularConfigurationError
        The system has no solution (|A f - b| > 1e-6 |b|): the contacts cannot balance the
        wrench with every passive joint at rest in this posture.
    """
    L = np.asarray(L, dtype=float)
    w = np.asarray(w_t, dtype=float)
    P = np.asarray(P, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    A = np.concatenate([np.swapaxes(L, -1, -2), P], axis=-2)
    b = np.concatenate([w, rhs], axis=-1)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise SingularConfigurationError("the statics received a non-finite matrix or wrench")
    f = np.einsum("...ij,...j->...i", np.linalg.pinv(A, rcond=PASSIVE_RCOND), b)
    residual = np.linalg.norm(np.einsum("...ji,...j->...i", L, f) - w, axis=-1)
    passive = np.linalg.norm(np.einsum("...ij,...j->...i", P, f) - rhs, axis=-1)
    scale = np.linalg.norm(b, axis=-1) + 1e-300
    worst = float(np.max(np.hypot(residual, passive) / scale))
    if not worst <= EQUILIBRIUM_TOL:
        raise SingularConfigurationError(
            "no contact forces hold the passive joints at zero torque here (relative residual "
            f"{worst:.2g}): the mechanism is not in static equilibrium in this posture (e.g. a "
            "body that can swing about a rocker axle with its centre of mass off the axle)"
        )
    return StaticSolution(
        forces=f.reshape(f.shape[:-1] + (-1, 3)),
        wrench=w,
        residual=residual,
        passive_residual=passive,
    )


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
    J_legs: npt.ArrayLike,
    forces: npt.ArrayLike,
    gravity_force: npt.ArrayLike,
    shared_slots: tuple[tuple[tuple[int, int], ...], ...] = (),
) -> np.ndarray:
    """Actuator torques holding the static posture, from Eq. (9): tau = -(J_i^t f_i + Q_g).

    A joint shared by several legs (``shared_slots``, one group of (leg, slot) per joint) feels
    the contact forces of all of them: its torque -(sum_i J_i^t f_i + Q_g) is put in each of
    its slots.
    """
    J = np.asarray(J_legs, dtype=float)
    f = np.asarray(forces, dtype=float)
    contact = np.einsum("...nik,...ni->...nk", J, f)
    Q = np.broadcast_to(np.asarray(gravity_force, dtype=float), contact.shape)
    tau = -(contact + Q)
    for group in shared_slots:
        total = sum(contact[..., leg, slot] for leg, slot in group) + Q[(..., *group[0])]
        for leg, slot in group:
            tau[..., leg, slot] = -total
    return tau
