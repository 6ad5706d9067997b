"""Hylos' closed-form chain (Eq. B-1, B-5) as one linear map, for the hot paths.

Every point of a Hylos leg (hip, knee, wheel centre, link centres of mass) is linear in
(1, cos a, sin a, cos(a+b), sin(a+b)) (Eq. B-1); :func:`hylos_chain` evaluates
:meth:`HylosClosedForm.chain` with one trigonometric pass and one einsum (equal to it to
rounding, tested), and the per-parameter constants (:func:`hylos_chain_constants`) are shared
with the kinematic simulator's per-step chain and its compiled copy. :func:`vehicle_chain` is
the chain of any vehicle by the fastest implementation it has.
"""

from __future__ import annotations

import numpy as np

from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, WHEEL_BODY_SHARE, HylosClosedForm
from hylos.model.vehicle import ChainGeometry, Vehicle


class HylosChainConstants:
    """Per-parameter constants of :func:`hylos_chain`."""

    def __init__(self, vehicle: HylosClosedForm) -> None:
        p = vehicle.params
        sx, sy = SIGN_X, SIGN_Y
        m1, m2, mw = p.m_link_1, p.m_link_2, p.m_wheel
        leg_mass = m1 + m2 + mw
        # basis (1, cos a, sin a, cos ab, sin ab); points (n, 7 points, 3, 5)
        K = np.zeros((4, 7, 3, 5))
        for i in range(4):
            hip = np.zeros((3, 5))
            hip[0, 0], hip[1, 0] = sx[i] * p.l_x, sy[i] * p.l_y
            d1 = np.zeros((3, 5))
            d1[0, 1], d1[2, 2] = sx[i], 1.0
            d2 = np.zeros((3, 5))
            d2[0, 3], d2[2, 4] = sx[i], 1.0
            knee = hip + p.l_1 * d1
            center = knee + p.l_2 * d2
            c1 = hip + 0.5 * p.l_1 * d1
            c2 = knee + 0.5 * p.l_2 * d2
            com_hip = (m1 * c1 + m2 * c2 + mw * center) / leg_mass
            com_knee = (m2 * c2 + mw * center) / (m2 + mw)
            K[i] = np.stack([hip, knee, center, com_hip, com_knee, -d2, np.zeros((3, 5))])
        self.K = K
        self.total = p.m_platform + 4 * leg_mass
        self.leg_mass = leg_mass
        self.hinge = np.stack([np.zeros(4), -sx, np.zeros(4)], axis=-1)  # (4, 3)
        self.slide = np.zeros((4, 4), dtype=bool)
        self.subtree_mass = np.tile([leg_mass, m2 + mw, mw, WHEEL_BODY_SHARE * mw], (4, 1))
        self.sx = sx


def hylos_chain_constants(vehicle: HylosClosedForm) -> HylosChainConstants:
    """The constants of ``vehicle``'s parameters (cached on the vehicle, rebuilt when its
    ``params`` object is replaced)."""
    key = "_hylos_fast_constants"
    c = vehicle.__dict__.get(key)
    if c is None or c[0] is not vehicle.params:
        c = (vehicle.params, HylosChainConstants(vehicle))
        vehicle.__dict__[key] = c
    return c[1]


def hylos_sigma(sab: np.ndarray, cab: np.ndarray, gamma: np.ndarray, sx=SIGN_X) -> np.ndarray:
    """Wheel axis of Eq. (B-5) (our signs): ``sigma = cos g y - sin g e1``,
    ``e1 = (-sin(a+b), 0, s_x cos(a+b))``; (..., n, 3)."""
    cg, sg = np.cos(gamma), np.sin(gamma)
    out = np.empty(gamma.shape + (3,))
    out[..., 0] = sg * sab
    out[..., 1] = cg
    out[..., 2] = -(sg * sx * cab)
    return out


def hylos_chain(vehicle: HylosClosedForm, q: np.ndarray) -> ChainGeometry:
    """:meth:`HylosClosedForm.chain` (Eq. B-1, B-5, joint screws) in few array operations.

    ``q`` must already be checked (finite, shape (..., 4, 4)). Equal to the closed form to
    rounding (tested).
    """
    k = hylos_chain_constants(vehicle)
    ang = q.copy()
    ang[..., 1] += q[..., 0]  # (alpha, alpha + beta, gamma, omega)
    c, s = np.cos(ang), np.sin(ang)
    basis = np.empty(q.shape[:-1] + (5,))
    basis[..., 0] = 1.0
    basis[..., 1] = c[..., 0]
    basis[..., 2] = s[..., 0]
    basis[..., 3] = c[..., 1]
    basis[..., 4] = s[..., 1]
    pts = np.einsum("npjm,...nm->...npj", k.K, basis)  # (..., 4, 7, 3)
    center = pts[..., 2, :]
    com_hip, com_knee, mu = pts[..., 3, :], pts[..., 4, :], pts[..., 5, :]
    cg, sg, co, so = c[..., 2, None], s[..., 2, None], c[..., 3, None], s[..., 3, None]
    # e1 = y x mu = (mu_z, 0, -mu_x); sigma = cg y - sg e1; forward = cg e1 + sg y
    e1 = np.zeros(mu.shape)
    e1[..., 0] = mu[..., 2]
    e1[..., 2] = -mu[..., 0]
    sigma = -sg * e1
    sigma[..., 1] += cg[..., 0]
    forward = cg * e1
    forward[..., 1] += sg[..., 0]
    w1 = co * forward - so * mu
    w3 = so * forward + co * mu
    wheel_rot = np.stack([w1, sigma, w3], axis=-1)
    batch = q.shape[:-2]
    joint_axis = np.empty(batch + (4, 4, 3))
    joint_axis[..., 0, :] = k.hinge
    joint_axis[..., 1, :] = k.hinge
    joint_axis[..., 2, :] = mu
    joint_axis[..., 3, :] = sigma
    joint_anchor = np.empty(batch + (4, 4, 3))
    joint_anchor[..., :3, :] = pts[..., :3, :]
    joint_anchor[..., 3, :] = center
    subtree_com = np.empty(batch + (4, 4, 3))
    subtree_com[..., 0, :] = com_hip
    subtree_com[..., 1, :] = com_knee
    subtree_com[..., 2, :] = center
    subtree_com[..., 3, :] = center
    com = (k.leg_mass * com_hip).sum(axis=-2) / k.total
    return ChainGeometry(
        wheel_center=center,
        wheel_axis=sigma,
        wheel_rotation=wheel_rot,
        joint_axis=joint_axis,
        joint_anchor=joint_anchor,
        joint_is_slide=k.slide,
        subtree_com=subtree_com,
        subtree_mass=k.subtree_mass,
        com=com,
        mass=k.total,
    )


def vehicle_chain(vehicle: Vehicle, q: np.ndarray) -> ChainGeometry:
    """The vehicle's chain: :func:`hylos_chain` for the closed form, else ``vehicle.chain``."""
    if type(vehicle) is HylosClosedForm:
        return hylos_chain(vehicle, q)
    return vehicle.chain(q)
