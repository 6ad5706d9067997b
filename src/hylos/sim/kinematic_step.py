"""One step of the kinematic engine in NumPy: contacts, support, rolling twist, sensed loads.

:class:`KinematicStep` holds the per-step methods of
:class:`hylos.sim.kinematic.KinematicSimulator` (steps 1-4 of that module's docstring) and the
small types they pass around. Where the run can go compiled, the contacts and the support are
computed by :mod:`hylos.sim.kinematic_jit` (the same operations, tested equal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hylos.geometry.plane_fit import fcross
from hylos.geometry.rotations import platform_to_world, skew
from hylos.kinetostatics.contact import contact_frames
from hylos.kinetostatics.statics import GRAVITY, applied_wrench
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.hylos_linear_chain import hylos_chain_constants
from hylos.terrain.jit import raise_if_off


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
        self.has_slide = bool(slide.any())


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
        basis = np.empty(q0.shape + (5,))  # (1, cos a, sin a, cos(a+b), sin(a+b))
        basis[..., 0] = 1.0
        basis[..., 1], basis[..., 2] = np.cos(q0), np.sin(q0)
        basis[..., 3], basis[..., 4] = np.cos(ab), np.sin(ab)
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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (..., 3) arrays (faster than np.cross on small arrays)."""
    return fcross(a, b)


def _solve_sym3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b for symmetric (..., 3, 3) A, b (..., 3), by the adjugate (Cramer's rule);
    ``np.linalg.solve`` (LU) where a determinant is not safely away from 0 relative to |A|^3.

    One system (an interpreted run's usual case, ~10,000 a run) is solved in plain floats by
    the same formula (:func:`_adjugate`: the same IEEE operations in the same order, so the
    same bits as on arrays, tests/test_kinematic_loop_pieces.py), without ~70 small array
    operations."""
    if A.size == 9 and b.size == 3:
        a = A.reshape(9).tolist()
        x = _adjugate(a[0], a[1], a[2], a[4], a[5], a[8], *b.reshape(3).tolist(), math.sqrt)
        if x is not None:
            return np.array(x).reshape(np.broadcast_shapes(A.shape[:-1], b.shape))
        return np.linalg.solve(A, b[..., None])[..., 0]
    x = _adjugate(
        A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 1, 1], A[..., 1, 2], A[..., 2, 2],
        b[..., 0], b[..., 1], b[..., 2], np.sqrt,
    )  # fmt: skip
    if x is None:
        return np.linalg.solve(A, b[..., None])[..., 0]
    out = np.empty(np.broadcast_shapes(x[0].shape, b.shape[:-1]) + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x
    return out


def _adjugate(a00, a01, a02, a11, a12, a22, b0, b1, b2, sqrt):
    """(x0, x1, x2) of :func:`_solve_sym3` for numbers or arrays alike (the upper triangle of
    A read), or None where a determinant is not safely away from 0 relative to |A|^3."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    norm2 = a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    scale = norm2 * sqrt(norm2)  # |A|^3 (Frobenius; a square root, not a power)
    ok = abs(det) > 1e-10 * scale
    if not (ok.all() if isinstance(ok, np.ndarray) else ok):
        return None
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    inv = 1.0 / det
    return (
        (c00 * b0 + c01 * b1 + c02 * b2) * inv,
        (c01 * b0 + c11 * b1 + c12 * b2) * inv,
        (c02 * b0 + c12 * b1 + c22 * b2) * inv,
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


class KinematicStep:
    """The per-step methods of :class:`~hylos.sim.kinematic.KinematicSimulator` (a mixin: it
    reads the simulator's vehicle, terrain, config, controller and compiled kernels)."""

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
                u = n - (n * sigma).sum(axis=-1, keepdims=True) * sigma
                point = center - rw * u / np.sqrt((u * u).sum(axis=-1, keepdims=True))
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
        need = np.abs(pred).max(axis=-1) > self.config.contact_tolerance
        if need.any() and n >= 4:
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
        if getattr(self, "_passive", None) is not None:
            return self._settle_passive(s, chain, contact, Jg, g, delta, in_contact, pred)
        return delta, in_contact, pred

    def _settle_passive(self, s, chain, contact, Jg, g, delta, in_contact, pred):
        """The support with the passive joints free (:mod:`hylos.sim.passive_settle`):
        delta (B, 3 + m) = (z, pitch, roll, passive joints); runs whose wheels cannot all touch
        with the passive joints inside their limits keep the rigid support (passive part 0)."""
        pj = self._passive
        cols = pj.gap_columns(chain, contact.r, contact.normal)
        d, dth, pred_s, ok = pj.settle(Jg, g, cols, pj.values(s.q), self.config.contact_tolerance)
        full = np.zeros((delta.shape[0], 3 + pj.count))
        full[:, :3] = np.where(ok[:, None], d, delta)
        full[:, 3:] = np.where(ok[:, None], dth, 0.0)
        pred = np.where(ok[:, None], pred_s, pred)
        in_contact = np.where(ok[:, None], True, in_contact)
        return full, in_contact, pred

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
        diag = r2 - (sr * sr).sum(axis=-1) * iW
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
            step = (steer_cmd[:, legs] - cur).clip(-rate * dt, rate * dt) / dt
            qdot[:, legs, slots] = step
        twist = self._twist(contact, chain, qdot, in_contact)
        # pose: correction of the support, then the rolling motion
        vel_w = (R @ twist[:, :3, None])[..., 0]
        # (roll, pitch, yaw) rates: E^-1 omega, E of Eq. inverted in closed form
        wx, wy, wz = twist[:, 3], twist[:, 4], twist[:, 5]
        sp, cp = np.sin(s.pitch), np.cos(s.pitch)
        sr, cr = np.sin(s.roll), np.cos(s.roll)
        yaw_rate = (sr * wy + cr * wz) / cp
        roll_rate, pitch_rate = wx + sp * yaw_rate, cr * wy - sr * wz
        pos = s.pos + vel_w * dt
        pos[:, 2] += delta[:, 0]
        new = _State(
            q=(
                (s.q if delta.shape[1] == 3 else self._passive.apply(s.q, delta[:, 3:])) + qdot * dt
            ).clip(v.q_lower, v.q_upper),
            pos=pos,
            yaw=s.yaw + yaw_rate * dt,
            pitch=s.pitch + delta[:, 1] + pitch_rate * dt,
            roll=s.roll + delta[:, 2] + roll_rate * dt,
        )
        return new, contact, in_contact, pred, qdot, delta, chain
