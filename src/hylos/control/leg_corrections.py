"""What Eq. (22) leaves to the minimum-norm solution or neglects, on legs other than Hylos'.

:func:`lateral_hold`: the wheel centre's lateral rate on legs whose posture joints move it
sideways (hip abduction), a row added to J*_i in its null space. :func:`steering_compensation`:
the leg rates that cancel the motion of the wheel by its own steering (a tilted or offset
steering axis), which Section 4.2 neglects. Platform frame throughout.
"""

from __future__ import annotations

import numpy as np

from hylos.kinetostatics.contact import ContactGeometry
from hylos.model.vehicle import ChainGeometry


def lateral_hold(
    qdot: np.ndarray,
    J_star: np.ndarray,
    ccols: np.ndarray,
    posture: np.ndarray,
    lateral_rate: np.ndarray,
) -> np.ndarray:
    """Eq. (22) completed on legs whose posture joints also move the wheel sideways.

    The t, n and x rows of Eq. (21) do not fix a wheel centre's lateral position y_i (platform
    frame) on a leg with, e.g., hip abduction: the minimum-norm rates of Eq. (22) then move it
    at some rate of their own, and those rates also enter v'_i of Eq. (19), i.e. the steering.
    This adds the lateral row ``c_i . qdot_i = ydot_i`` (``c_i = dy_i/dq_i``, posture joints)
    in the null space of J*_i, so the t, n, x rows are unchanged:
    ``qdot_i += N_i c_i (ydot_i - c_i . qdot_i) / (c_i . N_i c_i)``, ``N_i = I - J*^+ J*``
    (the minimum-norm solution of J*_i and the lateral row together). Legs whose null space
    has no lateral component (square legs, e.g. Hylos; ``c . N c <= 1e-6 |c|^2``) are left as
    they are.

    qdot : (..., n, k); J_star : (..., n, 3, k) of Eq. (21) (its null space from the plain
    pseudo-inverse, also where Eq. 22 was damped); ccols : (..., n, k, 3) wheel-centre
    columns; posture : (n, k) mask; lateral_rate : (..., n) the asked ydot_i [m/s].
    """
    cy = np.where(posture, ccols[..., 1], 0.0)
    proj = np.eye(J_star.shape[-1]) - np.linalg.pinv(J_star) @ J_star
    nc = np.einsum("...ij,...j->...i", proj, cy)
    den = np.sum(cy * nc, axis=-1)
    ok = (den > 1e-6 * np.sum(cy * cy, axis=-1)) & (den > 0.0)
    ydot_0 = np.sum(cy * qdot, axis=-1)
    rate = np.where(ok, (lateral_rate - ydot_0) / np.where(ok, den, 1.0), 0.0)
    return qdot + nc * rate[..., None]


def steering_compensation(
    chain: ChainGeometry,
    contact: ContactGeometry,
    J_star: np.ndarray,
    steer_mask: np.ndarray,
    steering_rate: np.ndarray,
) -> np.ndarray:
    """Leg rates (..., n, k) that cancel the steering's own motion of the wheel, Eq. (21).

    Section 4.2 neglects the steering rate in Eq. (18) (``mu x c`` almost null: Hylos' steering
    axis passes near the contact). A steering axis that is tilted or offset from the wheel
    (a caster) moves the contact point and the wheel centre when it turns:
    ``c_s = mu x (r_i - anchor_s)`` per unit rate. The posture joints take it out of the t, n
    and x rows: ``dq_i = -(J*_i)^+ [t.c_s, n.c_s, (mu x (C_i - anchor_s))_x] gamma_dot_i``, so
    the wheel keeps its contact and wheelbase while it steers.

    chain, contact : at the current configuration (platform frame); J_star : (..., n, 3, k);
    steer_mask : (n, k); steering_rate : (..., n) the commanded steering rates [rad/s].
    """
    legs = np.arange(steer_mask.shape[0])
    slot = np.argmax(steer_mask, axis=-1)
    has = steer_mask.any(axis=-1)
    mu = chain.joint_axis[..., legs, slot, :]
    anchor = chain.joint_anchor[..., legs, slot, :]
    c_s = np.cross(mu, contact.r - anchor)
    cc_s = np.cross(mu, chain.wheel_center - anchor)
    rows = np.stack(
        [
            np.sum(contact.frame[..., 0, :] * c_s, axis=-1),
            np.sum(contact.frame[..., 2, :] * c_s, axis=-1),
            cc_s[..., 0],
        ],
        axis=-1,
    )  # (..., n, 3)
    rate = np.where(has, steering_rate, 0.0)
    dq = -np.einsum("...nki,...ni->...nk", np.linalg.pinv(J_star), rows * rate[..., None])
    return np.where(steer_mask, 0.0, dq)
