"""The inverse velocity model of Section 4.2 (Eqs. 16-23) and the operational velocities of 4.3.

Frames and signs. Everything is in platform coordinates R = (G, x, y, z) (REP-103). The
platform twist is ``v_p = (v, omega)`` (velocity of G, angular velocity), [m/s, rad/s]. The
cross product is the standard one (``skew(u) v = u x v``, paper slip 1).

Per leg i, pure rolling (Eq. 2-3, 16) reads ``-(v + omega x r_i) = sum_j qdot_j c_ij`` with
``c_ij = a_j x (r_i - anchor_j)`` the velocity of the wheel's material point at P_i per unit
rate of joint j (hinge; ``a_j`` for a slide). For the wheel joint ``c = -r_w t_i`` exactly with
the disk contact; the steering rate is neglected (Section 4.2: ``mu x c`` is almost null), so the
inverse model sets it to zero and returns the steering *angle* compatible with the motion.

Eq. (20)-(22): keep the t and n rows of Eq. (18) (``B = [[1,0,0],[0,0,1]]``) and add the wheelbase
row, ``xdot_i = j_i qdot_i + (omega x (C_i - r_i))_x`` where ``j_i`` is the x row of the wheel
*centre* Jacobian (Appendix B: the contact's x is the centre's, ``j_i = dx_i/dq``) and the last
term is the drift of the contact point in the platform frame when the platform turns (the
contact follows the ground normal, not the leg; ``contact_drift=False`` drops it and gives the
paper's exact form)::

    L*_i (v_p, xdot_i) = J*_i qdot_i ,   J*_i = [B J_i ; j_i],
    L*_i = [[B L_i, 0], [0, 0, 0, 0, -d_z, d_y, 1]],  d = C_i - r_i          (21)
    qdot_i = (J*_i)^-1 L*_i (v_p, xdot_i)                                      (22)

J*_i is over the *active* slots of the leg (posture joints and wheel). For Hylos it is 3 x 3
(alpha, beta, omega); for another vehicle with more posture joints the rolling (t row) is given
to the wheel and the n and x rows to the posture joints, minimum norm among themselves
(:mod:`hylos.control.leg_inverse`: the plain pseudo-inverse would also roll the contact by
turning the shank about the wheel centre). A singular J*_i (condition number above
``cond_max``) raises :class:`~hylos.errors.SingularConfigurationError` naming the leg, or with
``singular="damped"`` its posture part is solved by damped least squares
``(J^t J + lambda^2 I)^-1 J^t`` with ``lambda = damping * s_max`` (documented fallback: finite
rates, the rolling constraint of that leg is then only approximate; the leg is flagged in
:attr:`InverseVelocity.damped`).

Steering (Eq. 19, 23, B-6). The l row of Eq. (18) is the non-holonomic constraint
``sigma_i . v'_i = 0`` with ``v'_i = v + omega x r_i + sum_{posture j} qdot_j c_ij`` (Eq. 19).
With *our* Hylos convention (``hylos_closed_form``: ``sigma = cos(g) y - sin(g) e1``,
``e1 = (-sin(a+b), 0, s_x cos(a+b))``, positive steering turns left), Eq. (19) gives::

    tan(gamma_i) = v'_iy / (-v'_ix sin(a_i + b_i) + s_x v'_iz cos(a_i + b_i))       (23, ours)

The paper's (23) ``v'_y / (v'_x S - v'_z C)`` has the opposite sign for the front legs (its B-5
turns the wheel the other way) and no mirroring for the rear ones. Of the two roots (pi apart:
the same wheel line, rolled either way) the one closest to the current steering angle is taken,
so the steering is continuous through +-90 deg; driving backwards is a negative wheel rate. For
a generic vehicle the angle is solved from the steering joint screw (Rodrigues rotation of sigma
about the steering axis mu). Since the contact point and frame depend on the steering (the disk
contact), rates and steering are iterated (fixed point, then secant steps on Eq. 19) until
|sigma . v'| < tol.

Operational velocities (Section 4.3). The posture rate ``pdot = (roll_dot, pitch_dot, z_g_dot,
xdot_1..n)`` and the trajectory inputs ``v_t = (v_x, v_y, yaw_rate)`` give (Eq. 27)::

    v_p = D (C_p pdot + C_t v_t),      xdot_i = C_x_i pdot

with D of Eq. (A-3) (``omega = E(pitch, roll) (roll_dot, pitch_dot, yaw_dot)``, Eq. A-2). The
vertical velocity v_z is what makes the mean contact height move at z_g_dot:

- ``zg_model="paper"``: Eq. (25)/(26) with the standard cross product,
  ``z_g_dot = -v_z + omega_y mean(x_i) - omega_x mean(y_i)`` (contacts fixed in the ground,
  B-9). Exact for feet; for wheels the contact point rolls along the ground, so on a slope that
  the platform does not follow the loop has a steady error.
- ``zg_model="exact"`` (default): ``z_g_dot = mean_i(jz_i qdot_i + (omega x d_i)_z)`` with
  ``qdot_i`` from Eq. (22) (jz: z row of the centre Jacobian), linear in v_z, solved for v_z.
  (B-8 with the rolling contact: the geometric contact point moves with the wheel hub.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos.control.leg_corrections import lateral_hold
from hylos.control.leg_inverse import rolling_priority_inverse
from hylos.control.steering_angles import (  # noqa: F401  (re-exported: public names)
    STEERING_HOLD_SPEED,
    generic_steering_angle,
    hylos_steering_angle,
)
from hylos.errors import InvalidParameterError, SingularConfigurationError
from hylos.geometry.rotations import cross, euler_rate_matrix
from hylos.kinetostatics.contact import ContactGeometry, contact_frames
from hylos.kinetostatics.velocity import locomotion_matrices
from hylos.model.hylos_closed_form import SIGN_X, HylosClosedForm
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle

#: Eq. (20): B keeps the t and n rows of Eq. (18).
REDUCTION_B = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
ZG_MODELS = ("exact", "paper")
SINGULAR_POLICIES = ("raise", "damped")
STEERING_METHODS = ("auto", "closed-form", "generic")
#: Eq. (19) residual [m/s] below which the steering fixed point stops.
STEERING_TOL = 1e-12
#: largest condition number of J*_i solved as it is (above: raise or the damped fallback).
COND_MAX = 1e8


@dataclass(frozen=True)
class InverseVelocity:
    """Joint rates and steering from the inverse velocity model (leading batch axes ``...``).

    Attributes
    ----------
    qdot : (..., n, k) joint rates [rad/s]: posture joints and wheels from Eq. (22); steering
        slots 0 (the steering is commanded as an angle).
    steering : (..., n) steering angles compatible with the motion, Eq. (23) [rad] (the current
        angle for legs without a steering joint or when standing still).
    q : (..., n, k) the configuration with the compatible steering.
    v_p : (..., 6) the platform twist used (v, omega), platform frame.
    xdot : (..., n) the wheelbase rates used [m/s].
    contact : the estimated contact geometry at ``q`` (platform frame, ``point_world`` = r).
    condition : (..., n) condition number of J*_i.
    damped : (..., n) True where the damped fallback was used.
    eq19_residual : (..., n) |sigma_i . v'_i| [m/s] (0 when the steering is compatible).
    J_star, L_star : (..., n, 3, k), (..., n, 3, 7) the matrices of Eq. (21) at ``q``.
    M : (..., n, k, 7) the leg maps ``qdot_i = M_i (v_p, xdot_i)`` (Eq. 22).
    normal_rate : (..., n) the extra normal velocity s_i of each wheel's material point at P_i
        asked for (the load-balancing extension, 0 without it) [m/s].
    N : (..., n, k) the joint rates per unit s_i (column of (J*_i)^+ for the n row), so that
        ``qdot_i = M_i (v_p, xdot_i) + N_i s_i``.
    """

    qdot: np.ndarray
    steering: np.ndarray
    q: np.ndarray
    v_p: np.ndarray
    xdot: np.ndarray
    contact: ContactGeometry
    condition: np.ndarray
    damped: np.ndarray
    eq19_residual: np.ndarray
    J_star: np.ndarray
    L_star: np.ndarray
    M: np.ndarray
    normal_rate: np.ndarray | None = None
    N: np.ndarray | None = None


# --- Eq. (27) and Appendix A ----------------------------------------------------------------
def coupling_matrix(pitch: npt.ArrayLike, roll: npt.ArrayLike) -> np.ndarray:
    """D of Eq. (A-3): ``v_p = D (v_x, v_y, v_z, roll_dot, pitch_dot, yaw_dot)``; (..., 6, 6)."""
    E = euler_rate_matrix(pitch, roll)
    D = np.zeros(E.shape[:-2] + (6, 6))
    D[..., 0, 0] = D[..., 1, 1] = D[..., 2, 2] = 1.0
    D[..., 3:, 3:] = E
    return D


def selection_matrices(n_legs: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C_p (6, 3+n), C_t (6, 3) and C_x (n, 3+n) of Eq. (27), with Eq. (26)'s v_z = -z_g_dot.

    ``(v_x, v_y, v_z, roll_dot, pitch_dot, yaw_dot) = C_p pdot + C_t v_t``: roll_dot and
    pitch_dot come from pdot, v_z = -z_g_dot (Eq. 26, the approximation; ``zg_model="exact"``
    replaces that entry), v_x, v_y and yaw_dot from v_t. ``xdot_i = C_x[i] @ pdot``.
    """
    m = 3 + n_legs
    C_p = np.zeros((6, m))
    C_p[3, 0] = 1.0  # roll_dot
    C_p[4, 1] = 1.0  # pitch_dot
    C_p[2, 2] = -1.0  # v_z = -z_g_dot
    C_t = np.zeros((6, 3))
    C_t[0, 0] = C_t[1, 1] = C_t[5, 2] = 1.0
    C_x = np.zeros((n_legs, m))
    C_x[np.arange(n_legs), 3 + np.arange(n_legs)] = 1.0
    return C_p, C_t, C_x


# --- contacts from known (or estimated) normals ---------------------------------------------
def platform_contacts(
    chain: ChainGeometry, wheel_radius: npt.ArrayLike, normals: npt.ArrayLike
) -> ContactGeometry:
    """Disk-plane contacts from terrain normals given in *platform* coordinates.

    ``P_i = C_i - r_w u_i``, ``u_i`` the normal projected into the wheel plane (paper slip 7);
    the frame rows (t, l, n) as in Section 2. ``point_world`` and ``frame_world`` hold the same
    platform-frame values (the controller does not know the world pose); ``gap`` is 0.
    """
    n = np.asarray(normals, dtype=float)
    n = n / np.sqrt((n * n).sum(axis=-1, keepdims=True))  # np.linalg.norm, its own sum
    sigma = chain.wheel_axis
    u = n - (n * sigma).sum(axis=-1, keepdims=True) * sigma
    un = np.sqrt((u * u).sum(axis=-1, keepdims=True))
    if (un < 1e-9).any():
        raise SingularConfigurationError(
            "a wheel axis is parallel to the contact normal: no contact point is defined"
        )
    rw = np.asarray(wheel_radius, dtype=float)[..., None]
    r = chain.wheel_center - rw * u / un
    frame = contact_frames(sigma, np.broadcast_to(n, sigma.shape))
    return ContactGeometry(
        point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(r.shape[:-1])
    )


def contact_point_columns(contact: ContactGeometry, chain: ChainGeometry) -> np.ndarray:
    """c_ij = a_j x (r_i - anchor_j) (hinge) or a_j (slide), platform frame; (..., n, k, 3)."""
    lever = contact.r[..., :, None, :] - chain.joint_anchor
    cols = cross(chain.joint_axis, lever)
    return np.where(chain.joint_is_slide[..., None], chain.joint_axis, cols)


def center_columns(chain: ChainGeometry) -> np.ndarray:
    """Wheel-centre velocity per unit joint rate, platform frame; (..., n, k, 3).

    Zero for the wheel and steering joints (their axes pass through the centre).
    """
    lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
    cols = cross(chain.joint_axis, lever)
    return np.where(chain.joint_is_slide[..., None], chain.joint_axis, cols)


# --- Eq. (20)-(22) --------------------------------------------------------------------------
def _active_mask(vehicle: Vehicle) -> np.ndarray:
    return vehicle.role_mask(POSTURE) | vehicle.role_mask(WHEEL)


def reduced_matrices(
    vehicle: Vehicle,
    chain: ChainGeometry,
    contact: ContactGeometry,
    contact_drift: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """J*_i and L*_i of Eq. (21), with the contact-point and centre columns.

    Returns
    -------
    J_star : (..., n, 3, k) rows (t row of J_i, n row of J_i, j_i) over all slots; columns of
        inactive slots (steering, inert) are zero.
    L_star : (..., n, 3, 7) acting on (v, omega, xdot_i).
    cols : (..., n, k, 3) contact-point columns c_ij (platform frame).
    ccols : (..., n, k, 3) wheel-centre columns.
    """
    active = _active_mask(vehicle)
    cols = contact_point_columns(contact, chain)
    ccols = center_columns(chain)
    J = np.einsum("...nij,...nkj->...nik", contact.frame, cols)  # Eq. (4): R_i c_ij
    J_star = np.concatenate([J[..., [0, 2], :], ccols[..., None, :, 0]], axis=-2)
    J_star = np.where(active[:, None, :], J_star, 0.0)
    L = locomotion_matrices(contact)
    L_star = np.zeros(L.shape[:-2] + (3, 7))
    L_star[..., :2, :6] = L[..., [0, 2], :]
    L_star[..., 2, 6] = 1.0
    if contact_drift:
        d = chain.wheel_center - contact.r
        L_star[..., 2, 4] = -d[..., 2]  # -(omega x d)_x = -(w_y d_z - w_z d_y)
        L_star[..., 2, 5] = d[..., 1]
    return J_star, L_star, cols, ccols


def _solve_legs(
    vehicle: Vehicle,
    J_star: np.ndarray,
    L_star: np.ndarray,
    singular: str,
    cond_max: float,
    damping: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M_i = G_i L*_i (..., n, k, 7), condition numbers, damped flags and G_i, the leg inverse
    of :func:`~hylos.control.leg_inverse.rolling_priority_inverse` ((J*_i)^-1 where regular)."""
    s = np.linalg.svd(J_star, compute_uv=False)  # (..., n, 3)
    n_active = _active_mask(vehicle).sum(axis=-1)  # (n,)
    rank = np.minimum(3, n_active)
    smax = s[..., 0]
    smin = s[..., np.arange(rank.size), np.maximum(rank - 1, 0)]  # the rank-th value per leg
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(smin > 0, smax / np.where(smin > 0, smin, 1.0), np.inf)
    bad = ~(cond <= cond_max)
    if bad.any() and singular == "raise":
        idx = np.argwhere(bad)[0]
        leg = int(idx[-1])
        raise SingularConfigurationError(
            f"leg {vehicle.leg_names[leg]}: the reduced leg Jacobian J* of Eq. (21) is singular "
            f"(condition number {float(cond[tuple(idx)]):.3g} > {cond_max:.3g}; a stretched or "
            "folded leg, or a contact normal along the platform x axis); move the leg away from "
            "the singularity or use singular='damped'"
        )
    # the rolling (t row) on the wheel, the n and x rows on the posture joints (leg_inverse)
    pinv = rolling_priority_inverse(
        J_star, vehicle.role_mask(POSTURE), vehicle.role_mask(WHEEL), bad, damping * smax
    )  # (..., n, k, 3)
    return pinv @ L_star, cond, bad, pinv


def _steer(
    vehicle: Vehicle,
    q: np.ndarray,
    chain: ChainGeometry,
    v_prime: np.ndarray,
    method: str,
) -> np.ndarray:
    """New steering angles (..., n) from v'_i (current angles for legs without steering)."""
    steer_mask = vehicle.role_mask(STEERING)
    has = steer_mask.any(axis=-1)
    slot = np.argmax(steer_mask, axis=-1)
    legs = np.arange(vehicle.n_legs)
    current = q[..., legs, slot]
    use_closed = method == "closed-form" or (
        method == "auto" and isinstance(vehicle, HylosClosedForm)
    )
    if use_closed:
        gamma = hylos_steering_angle(q[..., 0], q[..., 1], v_prime, SIGN_X, current)
    else:
        mu = chain.joint_axis[..., legs, slot, :]
        gamma = generic_steering_angle(chain.wheel_axis, mu, v_prime, current)
    return np.where(has, gamma, current)


def _check_option(value: str, choices: tuple[str, ...], what: str) -> None:
    if value not in choices:
        raise InvalidParameterError(f"{what} {value!r} unknown; choose one of {', '.join(choices)}")


def _solve(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    normals: npt.ArrayLike,
    twist_of,
    *,
    singular: str,
    steering: str,
    contact_drift: bool,
    cond_max: float,
    damping: float,
    iterations: int,
    tol: float,
    normal_rate: np.ndarray | None = None,
    lateral_rate: np.ndarray | None = None,
) -> InverseVelocity:
    _check_option(singular, SINGULAR_POLICIES, "singular policy")
    _check_option(steering, STEERING_METHODS, "steering method")
    q = vehicle.check_q(q).copy()
    nrm = np.asarray(normals, dtype=float)
    if not np.isfinite(nrm).all():
        raise InvalidParameterError("contact normals contain NaN or inf")
    steer_mask = vehicle.role_mask(STEERING)
    has = steer_mask.any(axis=-1)
    slot = np.argmax(steer_mask, axis=-1)
    legs = np.arange(vehicle.n_legs)
    posture = vehicle.role_mask(POSTURE)
    f_prev = g_prev = None
    for it in range(max(iterations, 1)):
        chain = vehicle.chain(q)
        contact = platform_contacts(chain, vehicle.wheel_radius, nrm)
        J_star, L_star, cols, ccols = reduced_matrices(vehicle, chain, contact, contact_drift)
        M, cond, damped, pinv = _solve_legs(vehicle, J_star, L_star, singular, cond_max, damping)
        # load balancing: J*_i qdot_i = L*_i (v_p, xdot_i) + (0, s_i, 0) (n row, see the
        # controller), i.e. qdot_i gains N_i s_i with N_i the n column of (J*_i)^+
        N = pinv[..., 1]
        extra = None if normal_rate is None else N * normal_rate[..., None]
        v_p, xdot = twist_of(M, contact, chain, ccols, extra)
        arg = np.concatenate(
            [np.broadcast_to(v_p[..., None, :], xdot.shape + (6,)), xdot[..., None]], axis=-1
        )
        qdot = np.einsum("...nkj,...nj->...nk", M, arg)
        if extra is not None:
            qdot = qdot + extra
        if lateral_rate is not None:  # before v' (Eq. 19): the rates that will be commanded
            qdot = lateral_hold(qdot, J_star, ccols, posture, lateral_rate)
        v, w = v_p[..., None, :3], v_p[..., None, 3:]
        v_prime = (
            v
            + cross(w, contact.r)
            + np.einsum("...nk,...nkj->...nj", np.where(posture, qdot, 0.0), cols)
        )
        f = (chain.wheel_axis * v_prime).sum(axis=-1)  # Eq. (19), signed
        residual = np.abs(f)
        if it == iterations - 1 or (residual[..., has] < tol).all():
            break
        current = q[..., legs, slot]
        gamma = _steer(vehicle, q, chain, v_prime, steering)  # fixed-point update
        if f_prev is not None and g_prev is not None:
            # secant on f(gamma) = 0: the contact (disk) depends on the steering, so the plain
            # fixed point can oscillate when the wheel is tilted on the ground
            df = f - f_prev
            dg = current - g_prev
            ok = (np.abs(df) > 1e-14) & (np.abs(dg) > 1e-14)
            sec = current - f * np.where(ok, dg / np.where(ok, df, 1.0), 0.0)
            near = np.abs(sec - current) < 0.5
            gamma = np.where(ok & near, sec, gamma)
        f_prev, g_prev = f, current
        q[..., legs[has], slot[has]] = gamma[..., has]
    qdot = np.where(steer_mask, 0.0, qdot)
    return InverseVelocity(
        qdot=qdot,
        steering=q[..., legs, slot],
        q=q,
        v_p=v_p,
        xdot=xdot,
        contact=contact,
        condition=cond,
        damped=damped,
        eq19_residual=residual,
        J_star=J_star,
        L_star=L_star,
        M=np.where(steer_mask[..., None], 0.0, M),
        normal_rate=np.zeros(damped.shape) if normal_rate is None else normal_rate,
        N=np.where(steer_mask, 0.0, N),
    )


def inverse_velocity(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    v_p: npt.ArrayLike,
    xdot: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    singular: str = "raise",
    steering: str = "auto",
    contact_drift: bool = True,
    cond_max: float = COND_MAX,
    damping: float = 1e-3,
    iterations: int = 30,
    tol: float = STEERING_TOL,
) -> InverseVelocity:
    """Eq. (22) and the compatible steering (Eq. 23) for a given platform twist.

    Parameters
    ----------
    vehicle : any :class:`~hylos.model.vehicle.Vehicle` (Hylos uses the closed-form steering).
    q : (..., n, k) current joint positions (the steering is only the starting guess).
    v_p : (..., 6) platform twist (v, omega), platform frame [m/s, rad/s].
    xdot : (..., n) wheelbase rates [m/s].
    normals : (..., n, 3) contact normals in platform coordinates (known, or estimated, e.g.
        :func:`hylos.control.ground_plane.average_plane_normal`).
    singular : "raise" (:class:`SingularConfigurationError`) or "damped" (see module doc).
    steering : "auto" (closed form for Hylos, generic otherwise), "closed-form", "generic".
    contact_drift : include the contact drift term in the wheelbase row (module doc).
    """
    v_p = np.asarray(v_p, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    if not (np.all(np.isfinite(v_p)) and np.all(np.isfinite(xdot))):
        raise InvalidParameterError("platform twist or wheelbase rates contain NaN or inf")
    if v_p.shape[-1] != 6 or xdot.shape[-1] != vehicle.n_legs:
        raise InvalidParameterError(
            f"v_p must be (..., 6) and xdot (..., {vehicle.n_legs}); got {v_p.shape}, {xdot.shape}"
        )

    def twist_of(M, contact, chain, ccols, extra):
        return v_p, xdot

    return _solve(
        vehicle,
        q,
        normals,
        twist_of,
        singular=singular,
        steering=steering,
        contact_drift=contact_drift,
        cond_max=cond_max,
        damping=damping,
        iterations=iterations,
        tol=tol,
    )


def operational_velocity(
    pdot: np.ndarray,
    v_t: np.ndarray,
    pitch: np.ndarray,
    roll: np.ndarray,
    contact: ContactGeometry,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (27) with the v_z of Eq. (25): (v_p (..., 6), xdot (..., n)).

    ``z_g_dot = -v_z + omega_y mean(x_i) - omega_x mean(y_i)`` (Eq. 25 with the standard cross
    product, r_i from ``contact``), solved for v_z.
    """
    n = pdot.shape[-1] - 3
    C_p, C_t, C_x = selection_matrices(n)
    op = np.einsum("ij,...j->...i", C_p, pdot) + np.einsum("ij,...j->...i", C_t, v_t)
    v_p = np.einsum("...ij,...j->...i", coupling_matrix(pitch, roll), op)
    mx = contact.r[..., 0].mean(axis=-1)
    my = contact.r[..., 1].mean(axis=-1)
    v_p[..., 2] = -pdot[..., 2] + v_p[..., 4] * mx - v_p[..., 3] * my  # Eq. (26)
    xdot = np.einsum("ij,...j->...i", C_x, pdot)
    return v_p, xdot


def posture_inverse_velocity(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    pdot: npt.ArrayLike,
    v_t: npt.ArrayLike,
    pitch: npt.ArrayLike,
    roll: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    zg_model: str = "exact",
    singular: str = "raise",
    steering: str = "auto",
    contact_drift: bool = True,
    cond_max: float = COND_MAX,
    damping: float = 1e-3,
    iterations: int = 30,
    tol: float = STEERING_TOL,
    normal_rate: npt.ArrayLike | None = None,
    lateral_rate: npt.ArrayLike | None = None,
) -> InverseVelocity:
    """Joint rates for a posture rate and trajectory inputs: Eq. (27) then Eq. (22) and (23).

    Parameters
    ----------
    pdot : (..., 3 + n) (roll_dot, pitch_dot, z_g_dot, xdot_1..n) [rad/s, m/s].
    v_t : (..., 3) (v_x, v_y, yaw_rate): platform-frame velocity of G along x and y [m/s] and
        the yaw rate [rad/s].
    pitch, roll : (...) measured attitude [rad] (for D, Eq. A-3).
    normals : (..., n, 3) contact normals in platform coordinates.
    zg_model : "exact" (default) or "paper" (Eq. 25/26); see the module docstring.
    normal_rate : (..., n) optional extra velocity s_i [m/s] of each wheel's material point at
        P_i along the contact normal n_i (an extension beyond the paper, used by the
        controller's load balancing: s_i < 0 pushes wheel i into the ground, i.e. extends its
        leg; the platform twist is unchanged, so with the ``"exact"`` z_g model v_z also
        accounts for the mean height change it causes). None: pure rolling, Eq. (16).
    lateral_rate : (..., n) optional lateral rate ydot_i [m/s] of each wheel centre in the
        platform frame, for legs whose posture joints move it sideways (the controller's track
        hold, 0 in rigid mode; :func:`hylos.control.leg_corrections.lateral_hold`). None: the
        minimum-norm rates of Eq. (22).
    """
    _check_option(zg_model, ZG_MODELS, "z_g model")
    pdot = np.asarray(pdot, dtype=float)
    v_t = np.asarray(v_t, dtype=float)
    pitch = np.asarray(pitch, dtype=float)
    roll = np.asarray(roll, dtype=float)
    for label, arr in (("pdot", pdot), ("v_t", v_t), ("pitch", pitch), ("roll", roll)):
        if not np.isfinite(arr).all():
            raise InvalidParameterError(f"{label} contains NaN or inf")
    if pdot.shape[-1] != 3 + vehicle.n_legs or v_t.shape[-1] != 3:
        raise InvalidParameterError(
            f"pdot must be (..., {3 + vehicle.n_legs}) and v_t (..., 3); got {pdot.shape}, "
            f"{v_t.shape}"
        )

    if normal_rate is not None:
        normal_rate = np.asarray(normal_rate, dtype=float)
        if normal_rate.shape[-1:] != (vehicle.n_legs,) or not np.all(np.isfinite(normal_rate)):
            raise InvalidParameterError(
                f"normal_rate must be a finite (..., {vehicle.n_legs}) array [m/s]; got shape "
                f"{normal_rate.shape}"
            )

    if lateral_rate is not None:
        lateral_rate = np.asarray(lateral_rate, dtype=float)
        if lateral_rate.shape[-1:] != (vehicle.n_legs,) or not np.all(np.isfinite(lateral_rate)):
            raise InvalidParameterError(
                f"lateral_rate must be a finite (..., {vehicle.n_legs}) array [m/s]; got shape "
                f"{lateral_rate.shape}"
            )

    def twist_of(M, contact, chain, ccols, extra):
        v_p, xdot = operational_velocity(pdot, v_t, pitch, roll, contact)
        if zg_model == "paper":
            return v_p, xdot
        # exact: mean_i (jz_i M_i (v_p, xdot_i) + (omega x d_i)_z) = z_g_dot, linear in v_z
        jz = ccols[..., 2]  # (..., n, k)
        G = np.einsum("...nk,...nkj->...nj", jz, M)  # (..., n, 7)
        d = chain.wheel_center - contact.r
        w = v_p[..., None, 3:]
        drift = cross(w, d)[..., 2] if contact_drift else 0.0 * d[..., 2]
        base = v_p.copy()
        base[..., 2] = 0.0
        arg = np.concatenate(
            [np.broadcast_to(base[..., None, :], xdot.shape + (6,)), xdot[..., None]], axis=-1
        )
        rest = (G * arg).sum(axis=-1) + drift
        if extra is not None:
            rest = rest + (jz * extra).sum(axis=-1)
        rest = rest.mean(axis=-1)
        a = G[..., 2].mean(axis=-1)
        ok = np.abs(a) > 1e-6
        vz = np.where(ok, (pdot[..., 2] - rest) / np.where(ok, a, 1.0), v_p[..., 2])
        v_p = v_p.copy()
        v_p[..., 2] = vz
        return v_p, xdot

    return _solve(
        vehicle,
        q,
        normals,
        twist_of,
        singular=singular,
        steering=steering,
        contact_drift=contact_drift,
        cond_max=cond_max,
        damping=damping,
        iterations=iterations,
        tol=tol,
        normal_rate=normal_rate,
        lateral_rate=lateral_rate,
    )
