"""Closed-form kinematics of Hylos (Appendix B), with the angle conventions fixed.

Appendix B-1 as printed does not give the paper's own nominal posture (paper slip 2). Here
every leg is mirrored so that the front legs reach forward and the rear legs backward. With
``s_x = +1`` (front) or ``-1`` (rear) and ``s_y = +1`` (left) or ``-1`` (right), the wheel centre
of leg i in the platform frame is (Eq. B-1, corrected)::

    x_i = s_x (l_x + l_1 cos(alpha_i) + l_2 cos(alpha_i + beta_i))
    y_i = s_y l_y
    z_i = l_1 sin(alpha_i) + l_2 sin(alpha_i + beta_i)        (contact height: z_i - r_w on flat)

so the nominal posture alpha = 0, beta = -pi/2 gives x_i = +-(l_x + l_1) and a contact height
-(l_2 + r_w). Hip and knee axes are ``(0, -s_x, 0)`` (positive alpha lifts link 1 on every leg).
The steering axis mu_i points up along link 2; positive steering turns the wheel to the left
(REP-103) when the leg is vertical, so the wheel axis is (Eq. B-5 with our signs)::

    sigma_i = cos(gamma_i) y - sin(gamma_i) e1_i,
    e1_i = y x mu_i = (-sin(alpha+beta), 0, s_x cos(alpha+beta))

which differs from the printed B-5 only by the sign of gamma (and the mirroring of rear legs).
Joint slots per leg: (alpha: hip, beta: knee, gamma: steering, omega: wheel).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.geometry.rotations import cross
from hylos.model.params import HylosParams
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle

LEG_NAMES = ("FL", "FR", "RL", "RR")
#: fore-aft and lateral sign of each leg, in LEG_NAMES order.
SIGN_X = np.array([1.0, 1.0, -1.0, -1.0])
SIGN_Y = np.array([1.0, -1.0, 1.0, -1.0])
#: counter-clockwise seen from above: FL -> RL -> RR -> FR.
SUPPORT_CYCLE = (0, 2, 3, 1)
#: share of the wheel-and-steering-unit mass carried by the wheel body (the rest: steering body).
WHEEL_BODY_SHARE = 0.75
JOINT_SLOTS = ("hip", "knee", "steer", "wheel")


def hylos_joint_names() -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(f"{leg}_{slot}" for slot in JOINT_SLOTS) for leg in LEG_NAMES)


class HylosClosedForm(Vehicle):
    """Hylos with the closed-form kinematics of Appendix B (fast, batch-first)."""

    backend = "closed-form"

    def __init__(self, params: HylosParams | None = None) -> None:
        self.params = p = params if params is not None else HylosParams()
        self.name = p.name
        self.leg_names = LEG_NAMES
        self.joint_names = hylos_joint_names()
        self.joint_roles = np.array([[POSTURE, POSTURE, STEERING, WHEEL]] * 4)
        self.wheel_radius = np.full(4, p.r_w)
        self.q_nominal = np.tile([0.0, -np.pi / 2, 0.0, 0.0], (4, 1))
        self.q_lower = np.tile([p.alpha_min, p.beta_min, p.steering_min, -np.inf], (4, 1))
        self.q_upper = np.tile([p.alpha_max, p.beta_max, p.steering_max, np.inf], (4, 1))
        self.qdot_max = np.tile([p.leg_speed, p.leg_speed, p.steering_speed, p.wheel_speed], (4, 1))
        self.support_cycle = SUPPORT_CYCLE
        self.friction = p.friction

    def chain(self, q: npt.ArrayLike) -> ChainGeometry:
        """Eq. (B-1), (B-5) and the joint screws, in platform coordinates."""
        q = self.check_q(q)
        p = self.params
        alpha, beta, gamma, omega = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        ab = alpha + beta
        sx, sy = SIGN_X, SIGN_Y
        batch = q.shape[:-2]
        legs = batch + (4, 3)  # (..., leg, xyz): filled component by component (fewer calls)

        hip = np.zeros(legs)
        hip[..., 0], hip[..., 1] = sx * p.l_x, sy * p.l_y
        d1 = np.zeros(legs)  # link 1 direction
        d1[..., 0], d1[..., 2] = sx * np.cos(alpha), np.sin(alpha)
        d2 = np.zeros(legs)  # link 2 direction
        d2[..., 0], d2[..., 2] = sx * np.cos(ab), np.sin(ab)
        knee = hip + p.l_1 * d1
        center = knee + p.l_2 * d2  # Eq. (B-1), corrected

        y = np.broadcast_to(np.array([0.0, 1.0, 0.0]), batch + (4, 3))
        mu = -d2  # steering axis, up along link 2
        e1 = cross(y, mu)  # forward in the wheel plane at zero steering
        cg, sg = np.cos(gamma)[..., None], np.sin(gamma)[..., None]
        sigma = cg * y - sg * e1  # Eq. (B-5), our signs
        forward = cg * e1 + sg * y  # e1 rotated by gamma about mu
        # wheel body: steering frame (forward, sigma, mu) spun by omega about sigma
        co, so = np.cos(omega)[..., None], np.sin(omega)[..., None]
        w1 = co * forward - so * mu
        w3 = so * forward + co * mu
        wheel_rot = np.empty(legs + (3,))
        wheel_rot[..., 0], wheel_rot[..., 1], wheel_rot[..., 2] = w1, sigma, w3

        joint_axis = np.zeros(batch + (4, 4, 3))  # hinge, hinge (-s_x y), mu, sigma
        joint_axis[..., :2, 1] = -sx[:, None]
        joint_axis[..., 2, :], joint_axis[..., 3, :] = mu, sigma
        joint_anchor = np.empty(batch + (4, 4, 3))  # hip, knee, centre, centre
        joint_anchor[..., 0, :], joint_anchor[..., 1, :] = hip, knee
        joint_anchor[..., 2, :] = joint_anchor[..., 3, :] = center

        m1, m2, mw = p.m_link_1, p.m_link_2, p.m_wheel
        c1 = hip + 0.5 * p.l_1 * d1
        c2 = knee + 0.5 * p.l_2 * d2
        leg_mass = m1 + m2 + mw
        com_hip = (m1 * c1 + m2 * c2 + mw * center) / leg_mass
        com_knee = (m2 * c2 + mw * center) / (m2 + mw)
        subtree_com = np.empty(batch + (4, 4, 3))  # hip, knee, centre, centre
        subtree_com[..., 0, :], subtree_com[..., 1, :] = com_hip, com_knee
        subtree_com[..., 2, :] = subtree_com[..., 3, :] = center
        subtree_mass = np.tile([leg_mass, m2 + mw, mw, WHEEL_BODY_SHARE * mw], (4, 1))
        total = p.m_platform + 4 * leg_mass
        com = (leg_mass * com_hip).sum(axis=-2) / total  # platform COM at the origin G
        return ChainGeometry(
            wheel_center=center,
            wheel_axis=sigma,
            wheel_rotation=wheel_rot,
            joint_axis=joint_axis,
            joint_anchor=joint_anchor,
            joint_is_slide=np.zeros((4, 4), dtype=bool),
            subtree_com=subtree_com,
            subtree_mass=subtree_mass,
            com=com,
            mass=total,
        )
