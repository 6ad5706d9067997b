"""The velocity model, Eqs. (1)-(7): ``L v_p = J qdot``.

``v_p = (v, omega)`` is the platform twist: velocity of G and angular velocity, both in platform
coordinates. For leg i, with R_i the contact frame (rows t, l, n in platform coordinates) and
r_i the vector G -> P_i, pure rolling (Eq. 2) projected on R_i gives Eq. (4)::

    L_i = -( R_i , -R_i [r_i]x )          (3 x 6),   [u]x v = u x v (standard; slip 1)

i.e. ``L_i v_p = -R_i (v + omega x r_i)``, and J_i (3 x n_joints) maps the leg's joint rates to
the velocity, relative to the platform, of the wheel's material point at P_i, in R_i::

    J_i[:, j] = R_i (a_j x (r_i - anchor_j))  (hinge)      J_i[:, j] = R_i a_j  (slide)

For a wheel joint this column is -r_w t_i, as in Eq. (18).
"""

from __future__ import annotations

import numpy as np

from hylos.geometry.rotations import cross, skew
from hylos.kinetostatics.contact import ContactGeometry
from hylos.model.vehicle import ChainGeometry


def locomotion_matrices(contact: ContactGeometry) -> np.ndarray:
    """Per-leg locomotion matrices L_i, Eq. (4)-(5); shape (..., n, 3, 6)."""
    Ri = contact.frame
    return np.concatenate([-Ri, Ri @ skew(contact.r)], axis=-1)


def leg_jacobians(contact: ContactGeometry, chain: ChainGeometry) -> np.ndarray:
    """Per-leg Jacobians J_i in the contact frames, Eq. (4); shape (..., n, 3, n_joints)."""
    lever = contact.r[..., :, None, :] - chain.joint_anchor  # (..., n, k, 3)
    cols = cross(chain.joint_axis, lever)
    cols = np.where(chain.joint_is_slide[..., None], chain.joint_axis, cols)
    return np.einsum("...nij,...nkj->...nik", contact.frame, cols)


def stack_locomotion(L_legs: np.ndarray) -> np.ndarray:
    """Stack L_i into L, Eq. (6)-(7); (..., n, 3, 6) -> (..., 3n, 6)."""
    return L_legs.reshape(L_legs.shape[:-3] + (-1, 6))


def stack_jacobian(J_legs: np.ndarray) -> np.ndarray:
    """Block-diagonal J of Eq. (6); (..., n, 3, k) -> (..., 3n, n k), qdot ordered leg by leg."""
    n, k = J_legs.shape[-3], J_legs.shape[-1]
    out = np.zeros(J_legs.shape[:-3] + (3 * n, n * k))
    for i in range(n):
        out[..., 3 * i : 3 * i + 3, k * i : k * i + k] = J_legs[..., i, :, :]
    return out
