"""The kinematic simulator: ideal rolling over any terrain, quasi-static forces and criteria.

Each simulation step (``dt``, 100 Hz by default), for every run of a batch in lockstep:

1. contacts of the wheels on the true terrain at the current pose and joints
   (:func:`hylos.kinetostatics.contact_geometry`, disk contact);
2. the support: the least-squares correction of (z, pitch, roll) that closes the wheel gaps
   (one Gauss-Newton step per sim step, warm-started, so the gaps stay at the level of the
   step's second-order motion). If the best four-wheel fit leaves a wheel more than
   ``contact_tolerance`` (1 mm, tyre compliance) from the ground, the vehicle rests on the best
   three: among the tripods whose dropped wheel is above the ground, for four wheels the one
   whose centre-of-mass vertical falls furthest inside it (largest smallest barycentric
   coordinate), otherwise the one with the lowest centre of mass; the lifted wheel is recorded.
   (With the COM exactly above a diagonal two tripods tie and rounding decides.) For Hylos on
   plane, profile and heightfield terrains these steps run compiled
   (:mod:`hylos.sim.kinematic_jit`);
3. the platform twist consistent with rolling: ``v_p`` minimising sum_i |L_i v_p - J_i qdot_i|^2
   over the wheels on the ground (Eq. 7, least squares), with qdot the applied joint rates
   (posture, steering and wheel). It moves G (x, y, z) and the attitude (yaw, pitch, roll via
   Eq. A-2);
4. the joints integrate their rate commands (clipped to their limits); the steering joints
   move towards their commanded angle at their speed limit.

The controller (:class:`hylos.control.controller.PostureController`) runs at its own rate (10 Hz)
on what a robot measures: inclinometer pitch/roll (optionally with Gaussian noise, seeded),
joint positions and, if it asks for them, the true terrain normals at the contacts (platform
frame). Between ticks its commands are held. When the controller's load balancing is on
(``twist_gain > 0``, an extension beyond the paper) it also gets sensed normal wheel loads
(``wheel_forces``): the quasi-static normal forces on the supporting wheels (Eq. 13, minimum
norm, 0 on a lifted wheel) plus a tyre term ``-k_tyre * residual gap`` (the four-wheel fit leaves
residual gaps in the twist mode, up to ``contact_tolerance``; a tyre of stiffness k_tyre turns
them into load differences; default ``k_tyre = m g / (n contact_tolerance)``, so that a wheel at
the tolerance is unloaded and the loads are continuous when it lifts), clipped at 0.

Logged samples (``log_hz``) then get the quasi-static contact forces and criteria in one batched
pass (:func:`quasi_static_criteria`: :func:`hylos.analysis.evaluate` when all wheels touch,
the same equations on the supporting wheels otherwise). The kinematic simulator is the fast
engine for studies; it ignores inertia (no tip-over dynamics: a negative margin is reported,
the run goes on).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from hylos.analysis import axis_names
from hylos.control.controller import ControlCommand, PostureController, SensorReading
from hylos.criteria.objective import objective
from hylos.criteria.stability import stability_margin, tipover_angles
from hylos.criteria.traction import traction_ratios
from hylos.errors import InvalidParameterError, SimulationError
from hylos.geometry.plane_fit import fcross, plane_normal
from hylos.geometry.rotations import platform_to_world, skew
from hylos.kinetostatics.contact import contact_frames, contact_geometry
from hylos.kinetostatics.statics import GRAVITY, applied_wrench, solve_contact_forces
from hylos.kinetostatics.velocity import locomotion_matrices
from hylos.limits import check_run_size
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.hylos_linear_chain import hylos_chain_constants
from hylos.model.vehicle import STEERING, Vehicle
from hylos.posture.placement import attitude_on_normal
from hylos.posture.vector import posture_from_contacts, posture_names
from hylos.sim.log import SimLog, standard_labels
from hylos.sim.normal_error import BatchNormalErrors
from hylos.terrain.base import Terrain
from hylos.terrain.jit import raise_if_off

ENGINE_NAME = "kinematic"


@dataclass(frozen=True)
class KinematicConfig:
    """Settings of the kinematic simulator.

    dt : simulation step [s] (0.01: 100 Hz). log_hz : logging rate [Hz] (criteria are computed
    for logged samples). contact_tolerance : largest wheel gap [m] still counted as contact
    (tyre compliance) in the four-wheel fit. contact_model : "exact" or "paper".
    stability_method : "force-angle" or "axis-centre". inclinometer_noise : standard deviation
    of the pitch/roll noise [rad]. seed : of the noise generator. sense_wheel_forces : give
    the controller sensed wheel loads (used by its load balancing, module docstring).
    tyre_stiffness : k_tyre [N/m] of the sensed loads (None: m g / (n contact_tolerance)).
    """

    dt: float = 0.01
    log_hz: float = 20.0
    contact_tolerance: float = 1e-3
    contact_model: str = "exact"
    stability_method: str = "force-angle"
    inclinometer_noise: float = 0.0
    seed: int = 0
    sense_wheel_forces: bool = True
    tyre_stiffness: float | None = None

    def __post_init__(self) -> None:
        for key in ("dt", "log_hz", "contact_tolerance", "inclinometer_noise"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise InvalidParameterError(f"kinematic sim {key} = {value!r}: need a number")
        if self.dt <= 0 or self.dt > 0.1:
            raise InvalidParameterError(f"sim step dt = {self.dt} s: must be in (0, 0.1]")
        if self.log_hz <= 0:
            raise InvalidParameterError(f"log_hz = {self.log_hz}: must be > 0")
        if self.contact_tolerance <= 0 or self.inclinometer_noise < 0:
            raise InvalidParameterError("contact_tolerance must be > 0, inclinometer_noise >= 0")
        k = self.tyre_stiffness
        if k is not None and not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
            raise InvalidParameterError(
                f"tyre_stiffness = {k!r}: need a number > 0 [N/m] or None (m g / (n tol))"
            )


@dataclass(frozen=True)
class _Contacts:
    """Per-step contacts: points and normals in world, r and normals in platform, gaps."""

    point_world: np.ndarray
    normal_world: np.ndarray
    r: np.ndarray
    normal: np.ndarray
    gap: np.ndarray


@dataclass
class _State:
    q: np.ndarray  # (B, n, k)
    pos: np.ndarray  # (B, 3)
    yaw: np.ndarray  # (B,)
    pitch: np.ndarray
    roll: np.ndarray


class _StepChain:
    """The chain quantities a sim step uses (wheel centres and axes, joint screws, COM)."""

    __slots__ = ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "joint_is_slide")
    __slots__ += ("com", "mass", "has_slide")

    def __init__(self, center, sigma, axis, anchor, slide, com, mass) -> None:
        self.wheel_center, self.wheel_axis = center, sigma
        self.joint_axis, self.joint_anchor, self.joint_is_slide = axis, anchor, slide
        self.com, self.mass = com, mass
        self.has_slide = bool(np.any(slide))


class _HylosStepChain:
    """:meth:`HylosClosedForm.chain` (Eq. B-1, B-5) reduced to what a step
    uses, the linear map from (1, cos a, sin a, cos(a+b), sin(a+b)) to the leg points as one
    matmul."""

    def __init__(self, vehicle: HylosClosedForm) -> None:
        k = hylos_chain_constants(vehicle)
        # (n, 5, 4 points * 3): hip, knee, centre, hip-subtree COM; and mu (the column 5 of K)
        pts = k.K[:, [0, 1, 2, 3, 5]]  # (n, 5 points, 3, 5)
        self.M = np.ascontiguousarray(pts.transpose(0, 3, 1, 2).reshape(4, 5, 15))
        self.hinge = k.hinge
        self.slide = k.slide
        self.leg_mass, self.total = k.leg_mass, k.total

    def __call__(self, q: np.ndarray) -> _StepChain:
        q0 = q[..., 0]
        ab = q0 + q[..., 1]
        basis = np.stack(
            [np.ones_like(q0), np.cos(q0), np.sin(q0), np.cos(ab), np.sin(ab)], axis=-1
        )
        pts = (basis[..., None, :] @ self.M)[..., 0, :].reshape(q.shape[:-1] + (5, 3))
        center, mu = pts[..., 2, :], pts[..., 4, :]
        cg, sg = np.cos(q[..., 2]), np.sin(q[..., 2])
        # sigma = cos g y - sin g e1, e1 = y x mu = (mu_z, 0, -mu_x) (Eq. B-5)
        sigma = np.empty(center.shape)
        sigma[..., 0] = -sg * mu[..., 2]
        sigma[..., 1] = cg
        sigma[..., 2] = -sg * -mu[..., 0]
        axis = np.empty(q.shape + (3,))
        axis[..., :2, :] = self.hinge[:, None, :]
        axis[..., 2, :] = mu
        axis[..., 3, :] = sigma
        anchor = np.empty(q.shape + (3,))
        anchor[..., :3, :] = pts[..., :3, :]
        anchor[..., 3, :] = center
        com = (self.leg_mass * pts[..., 3, :]).sum(axis=-2) / self.total
        return _StepChain(center, sigma, axis, anchor, self.slide, com, self.total)


class _Radii:
    """Stand-in for ContactGeometry in :func:`posture_from_contacts` (only ``r`` is used)."""

    def __init__(self, r: np.ndarray) -> None:
        self.r = r


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (..., 3) arrays (faster than np.cross on small arrays)."""
    return fcross(a, b)


def _solve_sym3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b for symmetric (..., 3, 3) A, b (..., 3), by the adjugate (Cramer's rule);
    ``np.linalg.solve`` (LU) where a determinant is not safely away from 0 relative to |A|^3."""
    a00, a01, a02 = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    a11, a12, a22 = A[..., 1, 1], A[..., 1, 2], A[..., 2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = (a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) ** 1.5
    if not np.all(np.abs(det) > 1e-10 * scale):
        return np.linalg.solve(A, b[..., None])[..., 0]
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    inv = 1.0 / det
    return np.stack(
        [
            (c00 * b0 + c01 * b1 + c02 * b2) * inv,
            (c01 * b0 + c11 * b1 + c12 * b2) * inv,
            (c02 * b0 + c12 * b1 + c22 * b2) * inv,
        ],
        axis=-1,
    )


def _barycentric(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (..., 3) of 2-D points p (..., 2) in triangles (..., 3, 2)."""
    a, b, c = tri[..., 0, :], tri[..., 1, :], tri[..., 2, :]

    def cross2(u: np.ndarray, w: np.ndarray) -> np.ndarray:
        return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]

    area = cross2(b - a, c - a)
    area = np.where(np.abs(area) > 1e-12, area, 1e-12)
    la = cross2(b - p, c - p) / area
    lb = cross2(c - p, a - p) / area
    return np.stack([la, lb, 1.0 - la - lb], axis=-1)


def _plane_normal(points: np.ndarray) -> np.ndarray:
    """Upward unit normal of the least-squares plane of (..., n, 3) points."""
    return plane_normal(points)  # closed form of the SVD's last right singular vector


class KinematicSimulator:
    """Steps a vehicle over a terrain under a posture controller (module docstring).

    Parameters
    ----------
    vehicle : any Vehicle.
    terrain : any Terrain (height/normal).
    controller : the posture controller (its rate sets the control period; it must be a
        multiple of ``config.dt`` within 1e-9).
    config : :class:`KinematicConfig`.
    """

    engine = ENGINE_NAME

    def __init__(
        self,
        vehicle: Vehicle,
        terrain: Terrain,
        controller: PostureController,
        config: KinematicConfig | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.terrain = terrain
        self.controller = controller
        self.config = config if config is not None else KinematicConfig()
        ratio = controller.period / self.config.dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise InvalidParameterError(
                f"control period {controller.period} s is not a multiple of the sim step "
                f"{self.config.dt} s; choose a rate such that 1/rate = m * dt"
            )
        self.control_every = int(round(ratio))
        self.log_every = max(1, int(round(1.0 / (self.config.log_hz * self.config.dt))))
        self._steer = vehicle.role_mask(STEERING)
        self._rw = vehicle.wheel_radius
        legs = np.arange(vehicle.n_legs)
        slot = np.argmax(self._steer, axis=-1)
        has = self._steer.any(axis=-1)
        # steering joints: (legs, slots) of the legs that have one, and their rate limits
        self._steer_idx = (legs[has], slot[has])
        self._steer_rate = vehicle.qdot_max[legs, slot][has]
        self._steer_slot = slot
        if type(vehicle) is HylosClosedForm:
            self._chain_numpy = _HylosStepChain(vehicle)
            self._chain = self._chain_numpy
        else:
            self._chain = self._generic_chain
        self._last_normal: np.ndarray | None = None
        self._compiled = self._compiled_steps()

    def _compiled_steps(self) -> tuple | None:
        """(constant inputs, terrain spec, compiled kernels) when the run can go compiled (a
        plane, profile or heightfield terrain; Hylos' closed form or any vehicle whose legs are
        a tree of hinges and slides, :mod:`hylos.model.kinematic_tree`; hylos.sim.kinematic_jit),
        else None."""
        from hylos.model.kinematic_tree import kinematic_tree
        from hylos.sim.kinematic_jit import compiled_kernels, terrain_spec

        v = self.vehicle
        n = v.n_legs
        spec = terrain_spec(self.terrain)
        if spec is None:
            return None
        no_int, no_float = np.zeros((0, 3), dtype=np.int64), np.zeros((0, 7))
        if type(v) is HylosClosedForm:
            ch = self._chain_numpy
            chain = (0, np.ascontiguousarray(ch.M), np.ascontiguousarray(ch.hinge, dtype=float))
            chain += (float(ch.leg_mass), float(ch.total), no_int, np.zeros((0, 17)), no_int)
            chain += (no_float, np.zeros((0, 2), dtype=np.int64))
            total = float(ch.total)
        else:
            tree = kinematic_tree(v)
            if tree is None:
                return None
            chain = (1, np.zeros((n, 5, 15)), np.zeros((n, 3)), 0.0, 0.0, *tree)
            total = float(tree[1][0, 16])
        kernels = compiled_kernels()
        if kernels is None:
            return None
        legs = np.arange(n)
        has = self._steer.any(axis=-1)
        slot = np.where(has, self._steer_slot, -1).astype(np.int64)
        rate = np.where(has, v.qdot_max[legs, self._steer_slot], 0.0)
        consts = {
            "chain": chain,
            "rw": np.ascontiguousarray(self._rw, dtype=float),
            "steer_rate": np.ascontiguousarray(rate, dtype=float),
            "steer_slot": slot,
            "slide": np.ascontiguousarray(v.chain(v.q_nominal).joint_is_slide, dtype=np.bool_),
            "q_lower": np.ascontiguousarray(v.q_lower, dtype=float),
            "q_upper": np.ascontiguousarray(v.q_upper, dtype=float),
            "tol": float(self.config.contact_tolerance),
            "paper": self.config.contact_model == "paper",
            "total": total,
        }
        return consts, spec, kernels

    def _generic_chain(self, q: np.ndarray) -> _StepChain:
        c = self.vehicle.chain(q)
        return _StepChain(
            c.wheel_center,
            c.wheel_axis,
            c.joint_axis,
            c.joint_anchor,
            c.joint_is_slide,
            c.com,
            c.mass,
        )

    # --- contacts and support ---------------------------------------------------------------
    def _contacts(self, s: _State, chain) -> tuple[_Contacts, np.ndarray]:
        """Disk contacts on the true terrain, as :func:`contact_geometry` (two normal passes)."""
        paper = self.config.contact_model == "paper"
        B = s.pos.shape[0]
        n_w = chain.wheel_center.shape[-2]
        if self._compiled is not None and (
            paper or (self._last_normal is not None and self._last_normal.shape[:2] == (B, n_w))
        ):
            return self._contacts_compiled(s, chain, paper)
        R = platform_to_world(s.yaw, s.pitch, s.roll)
        # wheel centres and axes to world in one batched product (rows: v^t R^t = (R v)^t)
        Rt = np.swapaxes(R, -1, -2)
        cs = np.concatenate([chain.wheel_center, chain.wheel_axis], axis=-2) @ Rt
        center = s.pos[:, None, :] + cs[:, :n_w]
        sigma = cs[:, n_w:]
        rw = self._rw[:, None]
        if self.config.contact_model == "paper":
            down = np.broadcast_to(R[:, None, :, 2], center.shape)
            point = center - rw * down
            n = self.terrain.normal(point)
        else:
            # warm start: the normal found at the previous step (else the one below the centre)
            n = self._last_normal
            if n is None or n.shape != center.shape:
                n = self.terrain.normal(center)
            for _ in range(2):
                u = n - np.sum(n * sigma, axis=-1, keepdims=True) * sigma
                point = center - rw * u / np.sqrt(np.sum(u * u, axis=-1, keepdims=True))
                if _ == 0:
                    n = self.terrain.normal(point)
            self._last_normal = n
        gap = n[..., 2] * (point[..., 2] - self.terrain.height(point))
        # r_i and the normals in platform coordinates, v^t R = (R^t v)^t, one product
        rn = np.concatenate([point - s.pos[:, None, :], n], axis=-2) @ R
        r, n_p = rn[:, :n_w], rn[:, n_w:]
        return _Contacts(point_world=point, normal_world=n, r=r, normal=n_p, gap=gap), R

    def _contacts_compiled(self, s: _State, chain, paper: bool) -> tuple[_Contacts, np.ndarray]:
        """:meth:`_contacts` by ``kinematic_jit.contacts_batch`` (the same operations)."""
        consts, (kind, tp, tk, tb, tdm), k = self._compiled
        B, n_w = s.pos.shape[0], self.vehicle.n_legs
        if paper:  # the paper's contact model keeps no warm start: a scratch array
            last = np.zeros((B, n_w, 3))
        else:
            last = self._last_normal = np.ascontiguousarray(self._last_normal, dtype=float)
        R = np.empty((B, 3, 3))
        point, n, r, n_p = (np.empty((B, n_w, 3)) for _ in range(4))
        gap = np.empty((B, n_w))
        k["contacts_batch"](
            *(np.ascontiguousarray(a, dtype=float) for a in (s.pos, s.yaw, s.pitch, s.roll)),
            np.ascontiguousarray(chain.wheel_center), np.ascontiguousarray(chain.wheel_axis),
            last, consts["rw"], paper, kind, tp, tk, tb, tdm, R, point, n, gap, r, n_p,
        )  # fmt: skip
        raise_if_off(self.terrain, self._compiled[1])
        return _Contacts(point_world=point, normal_world=n, r=r, normal=n_p, gap=gap), R

    def _support(
        self, s: _State, chain, contact: _Contacts, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(delta (B, 3) for (z, pitch, roll), in_contact (B, n), predicted gaps (B, n))."""
        if self._compiled is not None:
            k, tol = self._compiled[2], self._compiled[0]["tol"]
            B, n_w = contact.gap.shape
            delta, pred, w = np.empty((B, 3)), np.empty((B, n_w)), np.empty((B, n_w))
            k["support_batch"](
                *(np.ascontiguousarray(a, dtype=float) for a in (s.pos, s.yaw, s.pitch)),
                contact.point_world, contact.normal_world, contact.gap,
                np.ascontiguousarray(chain.com, dtype=float), R, tol, delta, pred, w,
            )  # fmt: skip
            return delta, w > 0.5, pred
        g = contact.gap
        nrm = contact.normal_world
        rho = contact.point_world - s.pos[:, None, :]
        cy, sy = np.cos(s.yaw), np.sin(s.yaw)
        cp, sp = np.cos(s.pitch), np.sin(s.pitch)
        # columns: the rotation axes of d/dpitch (-sin y, cos y, 0) and d/droll
        # (cos y cos p, sin y cos p, -sin p); a gap's rate (a x rho) . n = (rho x n) . a
        ax = np.empty(cy.shape + (3, 2))
        ax[:, 0, 0], ax[:, 1, 0], ax[:, 2, 0] = -sy, cy, 0.0
        ax[:, 0, 1], ax[:, 1, 1], ax[:, 2, 1] = cy * cp, sy * cp, -sp
        Jg = np.empty(g.shape + (3,))  # (B, n, 3)
        Jg[..., 0] = nrm[..., 2]
        Jg[..., 1:] = _cross(rho, nrm) @ ax
        n = g.shape[-1]
        Jt = np.swapaxes(Jg, -1, -2)
        delta = -_solve_sym3(Jt @ Jg, (Jt @ g[..., None])[..., 0])
        pred = g + (Jg @ delta[..., None])[..., 0]
        in_contact = np.ones(g.shape, dtype=bool)
        need = np.max(np.abs(pred), axis=-1) > self.config.contact_tolerance
        if np.any(need) and n >= 4:
            keep = ~np.eye(n, dtype=bool)  # tripod k drops wheel k
            Jk = np.stack([Jg[:, keep[k]] for k in range(n)], axis=1)  # (B, n, n-1, 3)
            gk = np.stack([g[:, keep[k]] for k in range(n)], axis=1)
            Jkt = np.swapaxes(Jk, -1, -2)
            dk = -_solve_sym3(Jkt @ Jk, (Jkt @ gk[..., None])[..., 0])  # (B, k, 3)
            pred_k = g[:, None, :] + (Jg[:, None] @ dk[..., None])[..., 0]  # (B, k, n)
            dropped = pred_k[:, np.arange(n), np.arange(n)]
            com = s.pos + (R @ chain.com[..., None])[..., 0]  # (B, 3) world
            valid = dropped >= -1e-7
            if n == 4:
                # the COM's vertical must fall inside the tripod (vertical loads all >= 0)
                tri = np.array([np.flatnonzero(keep[k]) for k in range(n)])  # (4, 3)
                P = contact.point_world[:, tri, :2]  # (B, 4, 3, 2)
                bary = _barycentric(P, com[:, None, :2])  # (B, 4, 3)
                score = np.where(valid, bary.min(axis=-1), -np.inf)
                best = np.argmax(score, axis=-1)
            else:  # lowest centre of mass
                a_p, a_r = ax[:, None, :, 0], ax[:, None, :, 1]
                c_rel = (com - s.pos)[:, None, :]
                Jc = np.stack(
                    [np.ones_like(cy), _cross(a_p, c_rel)[:, 0, 2], _cross(a_r, c_rel)[:, 0, 2]],
                    axis=-1,
                )
                score = np.where(valid, (dk @ Jc[:, :, None])[..., 0], np.inf)  # (B, k)
                best = np.argmin(score, axis=-1)
            use = need & np.any(valid, axis=-1)
            rows = np.arange(len(best))
            delta = np.where(use[:, None], dk[rows, best], delta)
            pred = np.where(use[:, None], pred_k[rows, best], pred)
            in_contact = np.where(use[:, None], keep[best], in_contact)
        return delta, in_contact, pred

    def _twist(
        self, contact: _Contacts, chain, qdot: np.ndarray, in_contact: np.ndarray
    ) -> np.ndarray:
        """Least-squares rolling twist (B, 6) over the supporting wheels, Eq. (7).

        ``L_i v_p = J_i qdot_i`` is ``R_i (v + w x r_i + u_i) = 0`` with ``u_i = sum_j qdot_ij
        c_ij`` (the wheel's material velocity at P_i relative to the platform); R_i being
        orthonormal, the least-squares twist minimises sum_i |v - [r_i]x w + u_i|^2, so the
        normal equations need no contact frames.
        """
        lever = contact.r[..., None, :] - chain.joint_anchor
        cols = _cross(chain.joint_axis, lever)
        if getattr(chain, "has_slide", True):
            cols = np.where(chain.joint_is_slide[..., None], chain.joint_axis, cols)
        u = np.einsum("...j,...jk->...k", qdot, cols)  # (B, n, 3)
        w = in_contact.astype(float)  # 0 or 1, so w r_i x u_i = (w r_i) x u_i exactly
        r = contact.r
        wr = w[..., None] * r
        # normal equations of A_i = [I, -[r_i]x]: sum_i w_i A_i^t A_i and -sum_i w_i A_i^t u_i
        W = w.sum(axis=-1)  # (B,)
        sr = wr.sum(axis=-2)  # (B, 3)
        rr = np.swapaxes(wr, -1, -2) @ r  # (B, 3, 3) sum_i w_i r_i r_i^t
        r2 = rr[:, 0, 0] + rr[:, 1, 1] + rr[:, 2, 2]
        b1 = -(w[..., None] * u).sum(axis=-2)
        b2 = -_cross(wr, u).sum(axis=-2)
        # N [v; om] = [b1; b2], N = [[W I, -[sr]x], [[sr]x, r2 I - rr]]: eliminate
        # v = (b1 + sr x om) / W; then K om = b2 - sr x b1 / W with the symmetric
        # K = r2 I - rr + [sr]x [sr]x / W = (r2 - |sr|^2 / W) I - rr + sr sr^t / W
        iW = 1.0 / W
        K = (sr[:, :, None] * sr[:, None, :]) * iW[:, None, None] - rr
        diag = r2 - np.sum(sr * sr, axis=-1) * iW
        K[:, 0, 0] += diag
        K[:, 1, 1] += diag
        K[:, 2, 2] += diag
        om = _solve_sym3(K, b2 - _cross(sr, b1) * iW[:, None])
        vel = (b1 + _cross(sr, om)) * iW[:, None]
        return np.concatenate([vel, om], axis=-1)

    def _sensed_loads(
        self,
        chain,
        contact: _Contacts,
        R: np.ndarray,
        in_contact: np.ndarray,
        pred: np.ndarray,
    ) -> np.ndarray:
        """Normal wheel loads (B, n) [N] a load sensor would give (module docstring).

        Eq. (13) on the supporting wheels: ``f = W L (L^t W L)^-1 w_t`` with W = 1 on the rows
        of wheels in contact and 0 on the lifted ones (the minimum-norm forces of the support),
        then the tyre term ``- k_tyre * residual gap`` on the wheels in contact, clipped at 0.
        """
        v = self.vehicle
        n = v.n_legs
        k = self.config.tyre_stiffness
        if k is None:
            k = chain.mass * GRAVITY / (n * self.config.contact_tolerance)
        frame = contact_frames(chain.wheel_axis, contact.normal)  # (B, n, 3, 3) platform
        L = np.concatenate([-frame, frame @ skew(contact.r)], axis=-1)  # Eq. (4), (B, n, 3, 6)
        w_t = applied_wrench(R, chain.com, chain.mass)
        Wm = in_contact.astype(float)[..., None, None]
        WL = (Wm * L).reshape(L.shape[0], 3 * n, 6)
        LtWL = np.swapaxes(WL, -1, -2) @ WL
        x = np.linalg.solve(LtWL, w_t[..., None])  # (B, 6, 1)
        fn = (WL @ x)[..., 0].reshape(-1, n, 3)[..., 2]
        fn = fn - k * np.where(in_contact, pred, 0.0)
        return np.maximum(np.where(in_contact, fn, 0.0), 0.0)

    def _senses_loads(self) -> bool:
        c = self.controller
        return (
            self.config.sense_wheel_forces
            and c.mode == "posture"
            and float(getattr(c, "twist_gain", 0.0)) > 0
        )

    # --- one step ---------------------------------------------------------------------------
    def _step(
        self,
        s: _State,
        qdot_cmd: np.ndarray,
        steer_cmd: np.ndarray,
        dt: float,
        pre: tuple | None = None,
    ):
        v = self.vehicle
        if pre is None:
            chain = self._chain(s.q)
            contact, R = self._contacts(s, chain)
            delta, in_contact, pred = self._support(s, chain, contact, R)
        else:  # computed at this state already (control tick)
            chain, contact, R, (delta, in_contact, pred) = pre
        # applied joint rates: commands, steering towards its command at its speed limit
        qdot = qdot_cmd.copy()
        legs, slots = self._steer_idx
        if len(legs):
            cur = s.q[:, legs, slots]
            rate = self._steer_rate
            step = np.clip(steer_cmd[:, legs] - cur, -rate * dt, rate * dt) / dt
            qdot[:, legs, slots] = step
        twist = self._twist(contact, chain, qdot, in_contact)
        # pose: correction of the support, then the rolling motion
        vel_w = (R @ twist[:, :3, None])[..., 0]
        # (roll, pitch, yaw) rates: E^-1 omega, E of Eq. inverted in closed form
        wx, wy, wz = twist[:, 3], twist[:, 4], twist[:, 5]
        sp, cp = np.sin(s.pitch), np.cos(s.pitch)
        sr, cr = np.sin(s.roll), np.cos(s.roll)
        yaw_rate = (sr * wy + cr * wz) / cp
        rates = np.stack([wx + sp * yaw_rate, cr * wy - sr * wz, yaw_rate], axis=-1)
        pos = s.pos + vel_w * dt
        pos[:, 2] += delta[:, 0]
        new = _State(
            q=np.clip(s.q + qdot * dt, v.q_lower, v.q_upper),
            pos=pos,
            yaw=s.yaw + rates[:, 2] * dt,
            pitch=s.pitch + delta[:, 1] + rates[:, 1] * dt,
            roll=s.roll + delta[:, 2] + rates[:, 0] * dt,
        )
        return new, contact, in_contact, pred, qdot, delta, chain

    # --- runs -------------------------------------------------------------------------------
    def initial_state(
        self, xy: npt.ArrayLike, yaw: npt.ArrayLike, q0: npt.ArrayLike | None = None
    ) -> _State:
        """Place the vehicle (all joints ``q0``, default nominal) at ``xy`` with ``yaw``."""
        v = self.vehicle
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        B = xy.shape[0]
        yaw = np.broadcast_to(np.asarray(yaw, dtype=float), (B,)).copy()
        q = v.q_nominal if q0 is None else np.asarray(q0, dtype=float)
        q = np.broadcast_to(v.check_q(q), (B, v.n_legs, v.n_joints)).copy()
        self._last_normal = None
        v.check_limits(q)
        pitch, roll = attitude_on_normal(self.terrain.normal(xy), yaw)
        R = platform_to_world(yaw, pitch, roll)
        chain = v.chain(q)
        depth = np.einsum("bij,bnj->bni", R, chain.wheel_center)[..., 2].mean(axis=-1)
        z = self.terrain.height(xy) - depth + self._rw.mean()
        s = _State(q=q, pos=np.column_stack([xy, z]), yaw=yaw, pitch=pitch, roll=roll)
        for _ in range(30):
            contact, R = self._contacts(s, chain)
            delta, _, _ = self._support(s, chain, contact, R)
            s.pos[:, 2] += delta[:, 0]
            s.pitch = s.pitch + delta[:, 1]
            s.roll = s.roll + delta[:, 2]
            if np.max(np.abs(delta)) < 1e-13:
                break
        return s

    def run(
        self,
        duration: float,
        v_t: npt.ArrayLike,
        xy: npt.ArrayLike = (0.0, 0.0),
        yaw: float = 0.0,
        q0: npt.ArrayLike | None = None,
        meta: dict[str, Any] | None = None,
        heading_gain: float = 0.0,
    ) -> SimLog:
        """One run: ``v_t = (v_x, v_y, yaw_rate)`` held for ``duration`` [s]; returns its log.

        ``heading_gain`` [1/s] > 0 adds a heading hold to the trajectory input (the trajectory
        loop the paper does not detail): ``yaw_rate += gain * (yaw_0 - yaw)``, yaw from
        odometry (the simulator's yaw).
        """
        return self.run_batch(
            duration, np.atleast_2d(v_t), np.atleast_2d(xy), [yaw], q0, meta, heading_gain
        )[0]

    def run_batch(
        self,
        duration: float,
        v_t: npt.ArrayLike,
        xy: npt.ArrayLike,
        yaw: npt.ArrayLike,
        q0: npt.ArrayLike | None = None,
        meta: dict[str, Any] | None = None,
        heading_gain: float = 0.0,
    ) -> list[SimLog]:
        """B runs in lockstep (same vehicle, terrain, controller settings): v_t (B, 3),
        xy (B, 2), yaw (B,) (initial yaw, also the heading held when ``heading_gain`` > 0).
        Returns one log per run."""
        if not (math.isfinite(heading_gain) and heading_gain >= 0):
            raise InvalidParameterError(f"heading_gain = {heading_gain!r}: must be >= 0 [1/s]")
        if not (math.isfinite(duration) and duration > 0):
            raise InvalidParameterError(f"duration = {duration!r} s: must be > 0")
        runs = np.atleast_2d(np.asarray(xy, dtype=float)).shape[0]
        check_run_size(duration, self.config.dt, self.config.log_hz, runs=runs)  # hylos.limits
        wall0 = _time.perf_counter()
        if self._compiled is not None:  # the terrain or settings may have been replaced
            self._compiled = self._compiled_steps()
        v, cfg = self.vehicle, self.config
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        B = xy.shape[0]
        v_t = np.broadcast_to(np.asarray(v_t, dtype=float), (B, 3)).copy()
        self._last_normal = None
        s = self.initial_state(xy, yaw, q0)
        heading = s.yaw.copy()
        rng = np.random.default_rng(cfg.seed)
        n_steps = int(round(duration / cfg.dt))
        self.controller.reset()
        self._normal_errors = BatchNormalErrors(B)  # controller normals vs the terrain's
        cmd: ControlCommand | None = None
        rec: dict[str, list[np.ndarray]] = {k: [] for k in _RECORDED + ("_r", "_point")}
        qdot_cmd = np.zeros_like(s.q)
        steer_cmd = s.q[:, np.arange(v.n_legs), self._steer_slot]
        sense = self._senses_loads()
        if self._compiled is not None:  # the whole loop by control periods, compiled
            rec = self._run_periods(s, v_t, heading, heading_gain, rng, n_steps, sense)
            return self._finish(rec, B, dict(meta or {}, heading_gain=heading_gain), wall0)
        for k in range(n_steps + 1):
            t = k * cfg.dt
            pre = None
            if k % self.control_every == 0 or k == n_steps:
                chain = self._chain(s.q)
                contact, R = self._contacts(s, chain)
                support = self._support(s, chain, contact, R)
                pre = (chain, contact, R, support)
            if k % self.control_every == 0:
                noise = cfg.inclinometer_noise
                loads = None
                if sense:
                    loads = self._sensed_loads(chain, contact, R, support[1], support[2])
                reading = SensorReading(
                    pitch=s.pitch + (rng.normal(0.0, noise, B) if noise else 0.0),
                    roll=s.roll + (rng.normal(0.0, noise, B) if noise else 0.0),
                    q=s.q,
                    normals=contact.normal,
                    time=t,
                    wheel_forces=loads,
                )
                v_cmd = v_t
                if heading_gain > 0:
                    v_cmd = v_t.copy()
                    err = (heading - s.yaw + np.pi) % (2 * np.pi) - np.pi
                    v_cmd[:, 2] += heading_gain * err
                cmd = self.controller.step(reading, v_cmd)
                self._normal_errors.add(cmd.normals, contact.normal, support[1])
                qdot_cmd, steer_cmd = cmd.qdot, cmd.steering
            if k == n_steps:
                if k % self.log_every == 0:
                    delta, in_contact, pred = support
                    self._record(rec, t, s, contact, in_contact, pred, qdot_cmd, cmd)
                break
            s_new, contact, in_contact, pred, qdot, delta, chain = self._step(
                s, qdot_cmd, steer_cmd, cfg.dt, pre
            )
            if k % self.log_every == 0:
                # log the supported pose (gaps closed), with its own contacts
                s_log = _State(
                    q=s.q,
                    pos=s.pos + np.column_stack([np.zeros((B, 2)), delta[:, 0]]),
                    yaw=s.yaw,
                    pitch=s.pitch + delta[:, 1],
                    roll=s.roll + delta[:, 2],
                )
                c_log, _ = self._contacts(s_log, chain)  # the chain of s.q
                self._record(rec, t, s_log, c_log, in_contact, pred, qdot, cmd)
            s = s_new
            if not np.all(np.isfinite(s.pos)):
                raise SimulationError(
                    f"the kinematic simulation diverged at t = {t:.3f} s (non-finite pose); "
                    "check the terrain and the commands"
                )
        logs = self._finish(rec, B, dict(meta or {}, heading_gain=heading_gain), wall0)
        return logs

    def _run_periods(self, s, v_t, heading, heading_gain, rng, n_steps, sense) -> dict:
        """The loop of :meth:`run_batch` with each control period's steps and logged samples in
        one compiled call (``kinematic_jit.period_begin`` / ``period_run``); the controller
        tick stays :meth:`PostureController.step`. Same operations, same order; returns the
        recorded channels for :meth:`_finish`."""
        cfg = self.config
        consts, (kind, tp, tk, tb, tdm), kj = self._compiled
        chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper, total = (
            consts[key]
            for key in (
                "chain", "rw", "steer_rate", "steer_slot", "slide", "q_lower", "q_upper", "tol",
                "paper", "total",
            )
        )  # fmt: skip
        dt, ce, le = cfg.dt, self.control_every, self.log_every
        B, nw, nj = s.q.shape
        q, pos, yaw, pitch, roll = (
            np.array(a, dtype=float) for a in (s.q, s.pos, s.yaw, s.pitch, s.roll)
        )
        last = np.zeros((B, nw, 3)) if paper else np.array(self._last_normal, dtype=float)
        pre = {
            "center": (B, nw, 3), "sigma": (B, nw, 3), "axis": (B, nw, nj, 3),
            "anchor": (B, nw, nj, 3), "com": (B, 3), "R": (B, 3, 3), "point": (B, nw, 3),
            "n": (B, nw, 3), "gap": (B, nw), "r": (B, nw, 3), "n_p": (B, nw, 3), "delta": (B, 3),
            "pred": (B, nw), "in_c": (B, nw), "loads": (B, nw),
        }  # fmt: skip
        P = {key: np.empty(shape) for key, shape in pre.items()}
        T = n_steps // le + 1
        shapes = {
            "time": (), "position": (3,), "yaw": (), "pitch": (), "roll": (), "q": (nw, nj),
            "qdot": (nw, nj), "in_contact": (nw,), "gap": (nw,), "_r": (nw, 3),
            "_point": (nw, 3), "steering_cmd": (nw,), "p_target": (3 + nw,), "speed_scale": (),
            "speed_saturated": (), "joint_limited": (nw, nj), "steering_limited": (nw,),
            "twist_rate": (nw,), "load_imbalance": (),
        }  # fmt: skip
        boolean = {"in_contact", "speed_saturated", "joint_limited", "steering_limited"}
        L = {
            key: np.zeros((T, B) + shape, dtype=bool if key in boolean else float)
            for key, shape in shapes.items()
        }
        k_tyre = cfg.tyre_stiffness
        if k_tyre is None:
            k_tyre = float(total) * GRAVITY / (nw * cfg.contact_tolerance)
        qdot_cmd = np.zeros((B, nw, nj))
        steer_cmd = np.ascontiguousarray(q[:, np.arange(nw), self._steer_slot])
        cmd_keys = (
            "steering_cmd", "p_target", "speed_scale", "speed_saturated", "joint_limited",
            "steering_limited", "twist_rate", "load_imbalance",
        )  # fmt: skip
        c = {key: L[key][0].copy() for key in cmd_keys}  # held-command buffers (B, ...)
        # the inclinometer noise of every tick, drawn in the Python loop's order
        noise = cfg.inclinometer_noise
        n_ticks = n_steps // ce + 1
        draws = np.zeros((n_ticks, 2, B))
        if noise:
            for i in range(n_ticks):
                draws[i, 0] = rng.normal(0.0, noise, B)
                draws[i, 1] = rng.normal(0.0, noise, B)
        full = self._full_loop_inputs(B, sense, v_t, heading, heading_gain)
        j, k = 0, 0
        in_full = full is not None
        while True:
            t = k * dt
            if in_full and k % ce == 0:  # ticks and periods compiled until a tick declines
                status, k, j = kj["run_full"](
                    k, n_steps, ce, le, dt, q, pos, yaw, pitch, roll, last, qdot_cmd,
                    steer_cmd, full["heading"], full["v_t"], float(heading_gain), draws,
                    *(P[key] for key in pre),
                    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper,
                    kind, tp, tk, tb, tdm, sense, float(total), GRAVITY, float(k_tyre),
                    *full["controller"], full["acc"],
                    *(c[key] for key in cmd_keys),
                    *(L[key] for key in shapes), j,
                )  # fmt: skip
                t = k * dt
                raise_if_off(self.terrain, self._compiled[1])
                if status == 0:
                    break
                if status == 2:
                    raise SimulationError(
                        f"the kinematic simulation diverged at t = {t:.3f} s (non-finite "
                        "pose); check the terrain and the commands"
                    )
                self._sync_controller(full, k, steer_cmd)  # status 1: the general path
            else:
                kj["period_begin"](
                    q, pos, yaw, pitch, roll, last, chain, rw, paper,
                    kind, tp, tk, tb, tdm, tol, sense, float(total), GRAVITY, float(k_tyre),
                    *(P[key] for key in pre),
                )  # fmt: skip
                raise_if_off(self.terrain, self._compiled[1])
            if k % ce == 0:
                it = k // ce
                reading = SensorReading(
                    pitch=pitch + (draws[it, 0] if noise else 0.0),
                    roll=roll + (draws[it, 1] if noise else 0.0),
                    q=q.copy(),
                    normals=P["n_p"].copy(),
                    time=t,
                    wheel_forces=P["loads"].copy() if sense else None,
                )
                v_cmd = v_t
                if heading_gain > 0:
                    v_cmd = v_t.copy()
                    err = (heading - yaw + np.pi) % (2 * np.pi) - np.pi
                    v_cmd[:, 2] += heading_gain * err
                cmd = self.controller.step(reading, v_cmd)
                self._normal_errors.add(cmd.normals, P["n_p"], P["in_c"] > 0)
                qdot_cmd = np.array(cmd.qdot, dtype=float)
                steer_cmd = np.array(cmd.steering, dtype=float)
                tw = cmd.twist_rate if cmd.twist_rate is not None else np.zeros((B, nw))
                li = cmd.load_imbalance if cmd.load_imbalance is not None else np.zeros(B)
                c["steering_cmd"][:] = steer_cmd
                c["p_target"][:] = cmd.p_target
                c["speed_scale"][:] = np.asarray(cmd.scale, float)
                c["speed_saturated"][:] = cmd.speed_saturated
                c["joint_limited"][:] = cmd.joint_limited
                c["steering_limited"][:] = cmd.steering_limited
                c["twist_rate"][:] = tw
                c["load_imbalance"][:] = li
                if full is not None and getattr(self.controller, "_twist_int", None) is not None:
                    full["acc"][:] = np.reshape(self.controller._twist_int, (B, 4))
            if k == n_steps:
                if k % le == 0:  # the final sample: this state and its own contacts
                    kj["log_row"](
                        j, t, pos, yaw, pitch, roll, q, qdot_cmd, P["in_c"], P["gap"],
                        P["pred"], P["r"], P["point"], *(c[key] for key in cmd_keys),
                        *(L[key] for key in shapes),
                    )  # fmt: skip
                    j += 1
                break
            k_end = min(n_steps, (k // ce + 1) * ce)
            j, k_done = kj["period_run"](
                k, k_end, le, dt, q, pos, yaw, pitch, roll, last, qdot_cmd, steer_cmd,
                *(P[key] for key in list(pre)[:-1]),
                chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper,
                kind, tp, tk, tb, tdm,
                *(c[key] for key in cmd_keys),
                *(L[key] for key in shapes),
                j,
            )  # fmt: skip
            raise_if_off(self.terrain, self._compiled[1])
            if k_done < k_end:
                raise SimulationError(
                    f"the kinematic simulation diverged at t = {k_done * dt:.3f} s (non-finite "
                    "pose); check the terrain and the commands"
                )
            k = k_end
        if not paper:
            self._last_normal = last
        if full is not None:
            self._sync_controller(full, n_steps, steer_cmd)
        return {key: L[key][:j] for key in shapes}

    def _full_loop_inputs(self, B, sense, v_t, heading, heading_gain) -> dict | None:
        """The controller's compiled-tick inputs for ``kinematic_jit.run_full`` when its tick
        applies (``PostureController._jit``; a constant target), else None."""
        ctl = self.controller
        k = getattr(ctl, "_jit", None)
        if k is None or "run_full" not in self._compiled[2] or ctl._jit_for != ctl._jit_key():
            return None
        from hylos.control.controller import TargetInput
        from hylos.control.inverse_velocity import COND_MAX, STEERING_TOL

        p_star = np.asarray(
            ctl.target(TargetInput(0.0, np.zeros((B, 7)), None, None, None, None, None, None)),
            dtype=float,
        )
        if p_star.shape != (B, 7) or not np.all(np.isfinite(p_star)):
            return None
        use_forces = bool(sense and ctl.twist_gain > 0 and ctl.mode == "posture")
        acc = ctl._twist_int
        acc = np.zeros((B, 4)) if acc is None or acc.shape != (B, 4) else np.array(acc)
        controller = (
            np.ascontiguousarray(p_star), ctl.K, ctl.mode == "posture",
            ctl.normals == "known", use_forces, k["geom"], k["sign_x"], k["sign_y"],
            k["inv_qmax"], k["qdot_max"], k["lo_s"], k["hi_s"], float(ctl.period),
            ctl.zg_model != "paper", int(ctl.iterations), STEERING_TOL, COND_MAX,
            float(ctl.twist_gain), float(ctl.twist_integral_time),
            float(ctl.twist_integral_limit),
        )  # fmt: skip
        return {
            "controller": controller,
            "acc": acc,
            "use_forces": use_forces,
            "heading": np.ascontiguousarray(heading, dtype=float),
            "v_t": np.ascontiguousarray(v_t, dtype=float),
        }

    def _sync_controller(self, full: dict, k: int, steering=None) -> None:
        """Hand the compiled loop's controller state (integral term, last steering) back to
        the controller, as its own ticks would have left it."""
        ctl = self.controller
        if full["use_forces"] and ctl.twist_integral_time > 0 and k > 0:
            ctl._twist_int = full["acc"].copy()
        if steering is not None and k > 0:
            ctl._last_steering = np.array(steering, dtype=float)

    def _record(self, rec, t, s, contact, in_contact, pred, qdot, cmd) -> None:
        B = s.q.shape[0]
        rec["time"].append(np.full(B, t))
        rec["position"].append(s.pos.copy())
        rec["yaw"].append(s.yaw.copy())
        rec["pitch"].append(s.pitch.copy())
        rec["roll"].append(s.roll.copy())
        rec["q"].append(s.q.copy())
        rec["qdot"].append(qdot.copy())
        rec["in_contact"].append(in_contact.copy())
        rec["gap"].append(np.where(in_contact, contact.gap, np.maximum(contact.gap, pred)))
        # p and the ground attitude are computed for all samples at once in _finish
        rec["_r"].append(contact.r)
        rec["_point"].append(contact.point_world)
        rec["steering_cmd"].append(cmd.steering.copy())
        rec["p_target"].append(cmd.p_target.copy())
        rec["speed_scale"].append(np.asarray(cmd.scale, dtype=float).copy())
        rec["speed_saturated"].append(np.asarray(cmd.speed_saturated).copy())
        rec["joint_limited"].append(cmd.joint_limited.copy())
        rec["steering_limited"].append(cmd.steering_limited.copy())
        B_ = s.q.shape[0]
        tw = cmd.twist_rate if cmd.twist_rate is not None else np.zeros((B_, s.q.shape[1]))
        li = cmd.load_imbalance if cmd.load_imbalance is not None else np.zeros(B_)
        rec["twist_rate"].append(np.broadcast_to(tw, (B_, s.q.shape[1])).copy())
        rec["load_imbalance"].append(np.broadcast_to(li, (B_,)).copy())

    def _finish(self, rec, B: int, meta: dict, wall0: float) -> list[SimLog]:
        v = self.vehicle
        data = {  # (B, T, ...); a compiled run hands over (T, B, ...) arrays
            k: np.swapaxes(x, 0, 1) if isinstance(x, np.ndarray) else np.stack(x, axis=1)
            for k, x in rec.items()
            if len(x)
        }
        T = data["time"].shape[1]
        # posture vector (Eq. 15) and the attitude on the contacts' least-squares plane
        r, point = data.pop("_r"), data.pop("_point")
        errors = self._normal_error_results(data, point, B)
        data["p"] = posture_from_contacts(data["roll"], data["pitch"], _Radii(r))
        n_g = _plane_normal(point.reshape((B * T,) + point.shape[2:]))
        gp, gr = attitude_on_normal(n_g.reshape(B, T, 3), data["yaw"])
        data["ground_pitch"], data["ground_roll"] = gp, gr
        data = {k: data[k] for k in _RECORDED if k in data} | {
            k: a for k, a in data.items() if k not in _RECORDED
        }
        R = platform_to_world(data["yaw"], data["pitch"], data["roll"])
        crit = quasi_static_criteria(
            v,
            data["q"].reshape((B * T,) + data["q"].shape[2:]),
            data["position"].reshape(B * T, 3),
            R.reshape(B * T, 3, 3),
            self.terrain,
            data["in_contact"].reshape(B * T, -1),
            contact_model=self.config.contact_model,
            stability_method=self.config.stability_method,
        )
        for key, arr in crit.items():
            data[key] = arr.reshape((B, T) + arr.shape[1:])
        wall = _time.perf_counter() - wall0
        legs = tuple(v.leg_names)
        joints = tuple(name for leg in v.joint_names for name in leg)
        labels = {**standard_labels(v), "twist_rate": (legs,)}
        base_meta = {
            "engine": ENGINE_NAME,
            "vehicle": v.name,
            "backend": v.backend,
            "terrain": self.terrain.describe(),
            "dt": self.config.dt,
            "control_rate_hz": self.controller.rate_hz,
            "controller_mode": self.controller.mode,
            "target": getattr(self.controller.target, "name", type(self.controller.target)),
            "guarded_ticks": getattr(self.controller.target, "guarded_ticks", None),
            "guard_reason": getattr(self.controller.target, "last_reason", None) or None,
            "gains": self.controller.K.tolist(),
            "normals": self.controller.normals,
            "twist_gain": float(getattr(self.controller, "twist_gain", 0.0)),
            "load_sensing": self._senses_loads(),
            "leg_names": list(legs),
            "joint_names": list(joints),
            "axis_names": list(axis_names(v)),
            "posture_names": list(posture_names(legs)),
            "stability_method": self.config.stability_method,
            "contact_model": self.config.contact_model,
            "batch_size": B,
            "wall_time_s": wall,
            "wall_time_per_run_s": wall / B,
        }
        base_meta.update(meta)
        return [
            SimLog(
                channels={k: a[b] for k, a in data.items()},
                labels=labels,
                meta=dict(base_meta, run_index=b, **errors[b]),
            )
            for b in range(B)
        ]

    def _normal_error_results(self, data: dict, point: np.ndarray, B: int) -> list[dict]:
        """Per run, the controller's normals against the terrain's (hylos.sim.normal_error):
        metered at every Python tick; a run compiled whole (Hylos, average plane or known
        normals) is measured afterwards at its logged samples, with the same estimator."""
        meters = getattr(self, "_normal_errors", None) or BatchNormalErrors(B)
        if meters.empty:
            from hylos.control.ground_plane import average_plane_normal

            v = self.vehicle
            q = data["q"]
            T = q.shape[1]
            R = platform_to_world(data["yaw"], data["pitch"], data["roll"])
            truth = self.terrain.normal(point[..., :2].reshape(-1, 2)).reshape(point.shape)
            truth = np.einsum("btij,btni->btnj", R, truth)  # R^t n: platform frame
            if self.controller.normals == "known":
                used = truth
            else:
                chain = v.chain(q.reshape((B * T,) + q.shape[2:]))
                used = average_plane_normal(chain, v.wheel_radius).reshape(B, T, 1, 3)
            on = np.asarray(data["in_contact"], dtype=bool)
            for t in range(T):
                meters.add(np.broadcast_to(used[:, t], truth[:, t].shape), truth[:, t], on[:, t])
        return [m.result() for m in meters.meters]


#: channels recorded during the run (the criteria are added afterwards).
_RECORDED = (
    "time",
    "position",
    "yaw",
    "pitch",
    "roll",
    "ground_pitch",
    "ground_roll",
    "q",
    "qdot",
    "steering_cmd",
    "p",
    "p_target",
    "in_contact",
    "gap",
    "speed_scale",
    "speed_saturated",
    "joint_limited",
    "steering_limited",
    "twist_rate",
    "load_imbalance",
)


def quasi_static_criteria(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R_world_platform: np.ndarray,
    terrain: Terrain,
    in_contact: np.ndarray,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
) -> dict[str, np.ndarray]:
    """Forces (S, n, 3), rho (S, n), theta (S, n_axes), margin (S,), phi (S,) for S samples.

    Samples with every wheel on the ground get the quantities of
    :func:`hylos.analysis.evaluate` (contacts, Eq. 4-7; statics, Eq. 8, 13; criteria,
    Eq. 10-12; the same functions, without the joint torques the log does not keep); samples
    resting on a subset use the same equations on the supporting wheels: the lifted wheel
    carries no force (rho = inf, so Phi = inf), the tip-over axes join the supporting wheels in
    the support-cycle order (theta of a missing axis: NaN; the margin is the minimum over the
    support polygon's axes). Fewer than three supporting wheels cannot hold the vehicle: the
    margin is then <= 0 (two wheels: the angle about their line, taken both ways; one or none:
    -pi/2), so such samples count as tipping. Samples are processed by contact pattern, in
    chunks of ``_CRITERIA_CHUNK`` (all operations are per sample, so chunking changes nothing
    but the memory traffic).
    """
    S, n = in_contact.shape
    n_axes = len(vehicle.support_cycle)
    out = {
        "force": np.zeros((S, n, 3)),
        "rho": np.full((S, n), np.inf),
        "theta": np.full((S, n_axes), np.nan),
        "margin": np.zeros(S),
        "phi": np.full(S, np.inf),
    }
    in_contact = np.asarray(in_contact, dtype=bool)
    code = in_contact.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
    full_code = (1 << n) - 1
    if np.any(code == full_code):
        vehicle.check_q(q[code == full_code])  # as evaluate() does
    for c in np.unique(code).tolist():
        idx = np.flatnonzero(code == c)
        legs = np.flatnonzero([(c >> i) & 1 for i in range(n)])
        for lo in range(0, len(idx), _CRITERIA_CHUNK):
            sel = idx[lo : lo + _CRITERIA_CHUNK]
            part = _support_criteria(
                vehicle,
                q[sel],
                position[sel],
                R_world_platform[sel],
                terrain,
                legs,
                contact_model,
                stability_method,
            )
            for key, arr in part.items():
                out[key][sel] = arr
    return out


#: samples per chunk of :func:`quasi_static_criteria` (keeps the work arrays in cache).
_CRITERIA_CHUNK = 4096


def _support_criteria(
    vehicle: Vehicle,
    q: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    terrain: Terrain,
    legs: np.ndarray,
    contact_model: str,
    stability_method: str,
) -> dict[str, np.ndarray]:
    """:func:`quasi_static_criteria` of samples that all rest on the wheels ``legs``."""
    n = vehicle.n_legs
    cyc = vehicle.support_cycle
    n_axes = len(cyc)
    chain = vehicle.chain(q)
    if len(legs) < 3:
        # a line or point support cannot hold the vehicle: it is tipping. Two contacts give
        # one axis, taken both ways: the smaller angle is <= 0 unless the COM is exactly
        # above the line. One contact or none: margin -pi/2 (falling).
        margin = np.full(len(p), -np.pi / 2)
        if len(legs) == 2:
            contact = contact_geometry(p, R, chain, vehicle.wheel_radius, terrain, contact_model)
            w = applied_wrench(R, chain.com, chain.mass)
            com_w = p + np.einsum("...ij,...j->...i", R, chain.com)
            f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
            pair = (int(legs[0]), int(legs[1]))
            th = tipover_angles(contact.point_world, com_w, f_w, pair, None, stability_method)
            margin = np.minimum(np.min(th, axis=-1), 0.0)
        return {"margin": margin}
    contact = contact_geometry(p, R, chain, vehicle.wheel_radius, terrain, contact_model)
    L = locomotion_matrices(contact)
    if len(legs) < n:
        L = L[:, legs]
    w = applied_wrench(R, chain.com, chain.mass)
    st = solve_contact_forces(L.reshape(L.shape[0], -1, 6), w)
    com_w = p + np.einsum("...ij,...j->...i", R, chain.com)
    f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
    if len(legs) == n:  # all wheels down: evaluate()'s statics and criteria (Eq. 10-13)
        rho = traction_ratios(st.forces)
        theta = tipover_angles(contact.point_world, com_w, f_w, cyc, None, stability_method)
        return {
            "force": st.forces,
            "rho": rho,
            "theta": theta,
            "margin": stability_margin(theta),
            "phi": objective(theta, rho),
        }
    forces = np.zeros((len(p), n, 3))
    forces[:, legs] = st.forces
    rho = np.full((len(p), n), np.inf)
    rho[:, legs] = traction_ratios(st.forces)
    sub = tuple(i for i in cyc if i in set(legs.tolist()))
    th = tipover_angles(contact.point_world, com_w, f_w, sub, None, stability_method)
    theta = np.full((len(p), n_axes), np.nan)
    for j, a in enumerate(sub):
        # column "a-b" of the full cycle holds the support axis a-b only when b, the next wheel
        # of the cycle, also supports; an axis through a lifted wheel is NaN (the axis that
        # bridges it, a to the next supporting wheel, counts in the margin but has no column)
        b = sub[(j + 1) % len(sub)]
        if cyc[(cyc.index(a) + 1) % n_axes] == b:
            theta[:, cyc.index(a)] = th[:, j]
    return {
        "force": forces,
        "rho": rho,
        "theta": theta,
        "margin": stability_margin(th),
        "phi": objective(th, rho),
    }


def replace_config(config: KinematicConfig, **kwargs: Any) -> KinematicConfig:
    """A copy of ``config`` with some fields changed (validated)."""
    return replace(config, **kwargs)
