"""Hylos' closed-form chain (Eq. B-1, B-5) as one linear map: the constants of the hot paths.

Every point of a Hylos leg (hip, knee, wheel centre, link centres of mass) is linear in
(1, cos a, sin a, cos(a+b), sin(a+b)) (Eq. B-1). :func:`hylos_chain_constants` holds that map
per parameter set; the kinematic simulator's per-step chain and its compiled version evaluate
it (equal to :meth:`HylosClosedForm.chain`, the reference, to rounding: tested).
"""

from __future__ import annotations

import numpy as np

from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, WHEEL_BODY_SHARE, HylosClosedForm


class HylosChainConstants:
    """Per-parameter constants of the linear map (module docstring)."""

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
