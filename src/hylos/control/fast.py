"""The controller's per-tick computations with fewer, fused NumPy calls (same equations).

:func:`hylos.control.inverse_velocity.posture_inverse_velocity` and
:func:`hylos.control.controller.average_plane_normal` are the readable, general reference; this
module computes the same quantities (equal to rounding, checked in the tests to 1e-9) for the
controller's hot path:

- per-vehicle constants (masks, slots, signs, wheel radii) are computed once
  (:class:`FastPostureSolver`);
- Hylos' closed-form chain is evaluated with one trigonometric pass and one einsum, since every
  point of the leg (hips, knees, centres, link centres of mass) is linear in
  (1, cos a, sin a, cos(a+b), sin(a+b)) (Eq. B-1) (:func:`hylos_chain`);
- in the steering fixed point of Eq. (19)/(23) only the wheel axis sigma_i changes with the
  steering angle (Eq. B-5), so the chain is not recomputed for Hylos (other vehicles: it is);
- the wheel-centre columns, D (Eq. A-3) and the trajectory part of Eq. (27) are computed once
  per tick, not once per fixed-point pass;
- cross products are written out on the (n, k, 3) arrays (``np.cross`` is slow on tiny ones).
- with three active joints per leg (Hylos), J*_i's active 3 x 3 block is inverted by its
  adjugate when its Frobenius condition estimate is <= cond_max (then no leg is damped and
  the inverse is the SVD pseudo-inverse to rounding), else the SVD path; the least-squares
  plane normal is the closed-form smallest eigenvector of the 3 x 3 scatter matrix
  (:func:`plane_normal`), not a batched SVD (LAPACK calls on tiny matrices dominate at large
  batches).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.inverse_velocity import (
    COND_MAX,
    STEERING_HOLD_SPEED,
    STEERING_TOL,
    InverseVelocity,
    generic_steering_angle,
)
from hylos.errors import SingularConfigurationError
from hylos.geometry.plane_fit import _plane_normal_single, fcross, plane_normal
from hylos.geometry.rotations import euler_rate_matrix
from hylos.kinetostatics.contact import ContactGeometry
from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, HylosClosedForm
from hylos.model.hylos_linear_chain import hylos_chain, hylos_sigma  # noqa: F401 - re-export
from hylos.model.hylos_linear_chain import vehicle_chain as fast_chain  # noqa: F401 - re-export
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle


# --- contacts ---------------------------------------------------------------------------------
def contact_points(center: np.ndarray, sigma: np.ndarray, rw: np.ndarray, n: np.ndarray):
    """Disk contacts r_i = C_i - r_w u_i (slip 7) from unit normals n (platform frame)."""
    u = n - np.sum(n * sigma, axis=-1, keepdims=True) * sigma
    un = np.sqrt(np.sum(u * u, axis=-1, keepdims=True))
    if np.any(un < 1e-9):
        raise SingularConfigurationError(
            "a wheel axis is parallel to the contact normal: no contact point is defined"
        )
    return center - rw * (u / un)


def average_plane_normal_fast(
    center: np.ndarray, sigma: np.ndarray, rw: np.ndarray, iterations: int = 2
) -> np.ndarray:
    """:func:`hylos.control.controller.average_plane_normal` on the chain arrays (rw (n, 1))."""
    if center.ndim == 2:  # one run: plain floats (NumPy calls dominate on (4, 3) arrays)
        single = _average_plane_normal_single(center, sigma, rw, iterations)
        if single is not None:
            return single
    elif center.ndim == 3 and center.shape[0] == 1:  # a batch of one run: the same
        single = _average_plane_normal_single(center[0], sigma[0], rw, iterations)
        if single is not None:
            return single[None]
    batch = center.shape[:-2]
    n = np.zeros(batch + (3,))
    n[..., 2] = 1.0
    for _ in range(max(iterations, 1)):
        r = contact_points(center, sigma, rw, n[..., None, :])
        n = plane_normal(r)
    return n


def _average_plane_normal_single(
    center: np.ndarray, sigma: np.ndarray, rw: np.ndarray, iterations: int
) -> np.ndarray | None:
    """:func:`average_plane_normal_fast` for one run ((n, 3) arrays) in plain floats; None
    where the array path must decide (degenerate contact or plane)."""
    cs, ss, rws = center.tolist(), sigma.tolist(), rw.reshape(-1).tolist()
    n = (0.0, 0.0, 1.0)
    for _ in range(max(iterations, 1)):
        pts = []
        for c, s, r in zip(cs, ss, rws, strict=True):
            ns = n[0] * s[0] + n[1] * s[1] + n[2] * s[2]
            u0, u1, u2 = n[0] - ns * s[0], n[1] - ns * s[1], n[2] - ns * s[2]
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            if un < 1e-9:
                return None  # the array path raises its named error
            k = r / un
            pts.append((c[0] - k * u0, c[1] - k * u1, c[2] - k * u2))
        n = _plane_normal_single(pts)
        if n is None:
            return None
    return np.array(n)


def _platform_contacts_single(
    center: np.ndarray, sigma: np.ndarray, rw: np.ndarray, normals: np.ndarray
) -> ContactGeometry | None:
    """:func:`platform_contact_geometry` of one run in plain floats: r_i = C_i - r_w u_i,
    frame rows (t, n x t, n) with t = sigma x n / |sigma x n|; None where a wheel axis is
    (nearly) parallel to its normal (the array path raises the named error)."""
    cs, ss, ns = center.tolist(), sigma.tolist(), normals.tolist()
    rws = rw.reshape(-1).tolist()
    rows = []
    for c, s, n, rad in zip(cs, ss, ns, rws, strict=True):
        d = n[0] * s[0] + n[1] * s[1] + n[2] * s[2]
        u0, u1, u2 = n[0] - d * s[0], n[1] - d * s[1], n[2] - d * s[2]
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        t0 = s[1] * n[2] - s[2] * n[1]
        t1 = s[2] * n[0] - s[0] * n[2]
        t2 = s[0] * n[1] - s[1] * n[0]
        tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if un < 1e-9 or tn < 1e-9:
            return None
        k = rad / un
        t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
        rows.append(
            (
                c[0] - k * u0, c[1] - k * u1, c[2] - k * u2,
                t0, t1, t2,
                n[1] * t2 - n[2] * t1, n[2] * t0 - n[0] * t2, n[0] * t1 - n[1] * t0,
                n[0], n[1], n[2],
            )
        )  # fmt: skip
    flat = np.array(rows)
    r = flat[:, :3]
    frame = flat[:, 3:].reshape(-1, 3, 3)
    return ContactGeometry(
        point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(r.shape[0])
    )


def platform_contact_geometry(
    center: np.ndarray, sigma: np.ndarray, rw: np.ndarray, normals: np.ndarray
) -> ContactGeometry:
    """:func:`hylos.control.inverse_velocity.platform_contacts` for unit normals (n, 3)."""
    if center.ndim == 2:  # one run: plain floats
        single = _platform_contacts_single(center, sigma, rw, normals)
        if single is not None:
            return single
    elif center.ndim == 3 and center.shape[0] == 1 and normals.shape == center.shape:
        single = _platform_contacts_single(center[0], sigma[0], rw, normals[0])
        if single is not None:  # a batch of one run: the same, with its batch axis
            return _contact_with_batch_axis(single)
    r = contact_points(center, sigma, rw, normals)
    t = fcross(sigma, normals)
    tn = np.sqrt(np.sum(t * t, axis=-1, keepdims=True))
    if np.any(tn < 1e-9):
        raise SingularConfigurationError(
            "a wheel axis is parallel to the terrain normal (wheel lying flat): the contact frame "
            "t = sigma x n is undefined; keep each wheel plane within 90 deg of the normal"
        )
    t = t / tn
    frame = np.stack([t, fcross(normals, t), normals], axis=-2)
    return ContactGeometry(
        point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(r.shape[:-1])
    )


# --- the inverse velocity model of the controller ---------------------------------------------
class FastPostureSolver:
    """:func:`~hylos.control.inverse_velocity.posture_inverse_velocity` with cached constants.

    Same algorithm and results (the module docstring lists what is saved); the inputs are
    trusted (the controller checks them).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.is_hylos = type(vehicle) is HylosClosedForm
        self.posture = vehicle.role_mask(POSTURE)
        self.steer_mask = vehicle.role_mask(STEERING)
        self.active = self.posture | vehicle.role_mask(WHEEL)
        self.has = self.steer_mask.any(axis=-1)
        self.slot = np.argmax(self.steer_mask, axis=-1)
        self.legs = np.arange(vehicle.n_legs)
        self.rw = np.asarray(vehicle.wheel_radius, dtype=float)[:, None]
        n_active = self.active.sum(axis=-1)
        self.rank = np.minimum(3, n_active)
        self.keep = np.arange(3) < self.rank[:, None]  # (n, 3)
        self.last = np.maximum(self.rank - 1, 0)
        self.active_rows = self.active[:, None, :].astype(float)
        self.posture_f = self.posture.astype(float)
        self.hs = self.legs[self.has]
        self.ss = self.slot[self.has]
        self.uniform_rank = bool(np.all(self.rank == self.rank[0]))
        self.keep_f = self.keep.astype(float)
        self.inv_n = 1.0 / vehicle.n_legs
        self.L_template = np.zeros((vehicle.n_legs, 3, 7))
        self.L_template[:, 2, 6] = 1.0
        # square case (three active joints per leg, the same slots on every leg, e.g. Hylos):
        # J*_i restricted to its active columns is 3 x 3 and is inverted by its adjugate
        cols = np.flatnonzero(self.active[0])
        self.square_cols = (
            cols if len(cols) == 3 and bool(np.all(self.active == self.active[0])) else None
        )

    def solve(
        self,
        q: np.ndarray,
        chain: ChainGeometry,
        normals: np.ndarray,
        pdot: np.ndarray,
        v_t: np.ndarray,
        pitch: np.ndarray,
        roll: np.ndarray,
        *,
        normal_rate: np.ndarray | None = None,
        zg_model: str = "exact",
        singular: str = "damped",
        steering: str = "auto",
        contact_drift: bool = True,
        cond_max: float = COND_MAX,
        damping: float = 1e-3,
        iterations: int = 4,
        tol: float = STEERING_TOL,
    ) -> InverseVelocity:
        """Eq. (27), (22), (23) for a checked q (..., n, k) whose chain is ``chain``."""
        v = self.vehicle
        single = q.ndim == 2 or (q.ndim == 3 and q.shape[0] == 1)
        if self.is_hylos and single and steering in ("auto", "closed-form"):
            one = q.ndim == 3  # a batch of one run: solve it alone, then restore the axis
            out = hylos_solve_single(
                v,
                q[0] if one else q,
                normals.reshape(q.shape[-2], 3),
                np.ravel(pdot),
                np.ravel(np.broadcast_to(v_t, q.shape[:-2] + (3,))),
                float(np.ravel(pitch)[0]),
                float(np.ravel(roll)[0]),
                normal_rate=None if normal_rate is None else np.ravel(normal_rate),
                zg_model=zg_model,
                contact_drift=contact_drift,
                cond_max=cond_max,
                iterations=iterations,
                tol=tol,
            )
            if out is not None:
                return _with_batch_axis(out) if one else out
        q = q.copy()
        nrm = normals / np.sqrt(np.sum(normals * normals, axis=-1, keepdims=True))
        has, slot, legs = self.has, self.slot, self.legs
        closed = steering == "closed-form" or (
            steering == "auto" and isinstance(v, HylosClosedForm)
        )
        # per tick: Eq. (27) without the v_z entry (D of Eq. A-3 times C_p pdot + C_t v_t)
        E = euler_rate_matrix(pitch, roll)
        rates = np.stack(np.broadcast_arrays(pdot[..., 0], pdot[..., 1], v_t[..., 2]), axis=-1)
        omega = np.einsum("...ij,...j->...i", E, rates)
        v_p0 = np.empty(omega.shape[:-1] + (6,))
        v_p0[..., 0] = v_t[..., 0]
        v_p0[..., 1] = v_t[..., 1]
        v_p0[..., 2] = -pdot[..., 2]
        v_p0[..., 3:] = omega
        xdot = pdot[..., 3:]
        batch = q.shape[:-2]
        n_legs = v.n_legs
        center = chain.wheel_center
        axis, anchor = chain.joint_axis, chain.joint_anchor
        slide = chain.joint_is_slide
        any_slide = bool(np.any(slide))
        if self.is_hylos:
            ab = q[..., 0] + q[..., 1]
            sab, cab = np.sin(ab), np.cos(ab)
        ccols = None
        f_prev = g_prev = None
        for it in range(max(iterations, 1)):
            if it > 0:
                if self.is_hylos:
                    sigma = hylos_sigma(sab, cab, q[..., 2])
                    axis = axis.copy()
                    axis[..., 3, :] = sigma
                else:
                    chain = v.chain(q)
                    center, axis, anchor = chain.wheel_center, chain.joint_axis, chain.joint_anchor
                    ccols = None
            sigma = axis[..., 3, :] if self.is_hylos else chain.wheel_axis
            r = contact_points(center, sigma, self.rw, nrm)
            t_ = fcross(sigma, nrm)
            tn = np.sqrt(np.sum(t_ * t_, axis=-1, keepdims=True))
            if np.any(tn < 1e-9):
                platform_contact_geometry(center, sigma, self.rw, nrm)  # raises, names it
            t_ = t_ / tn
            F2 = np.stack([t_, nrm], axis=-2)  # (..., n, 2, 3) rows t and n of R_i
            cols = fcross(axis, r[..., None, :] - anchor)
            if ccols is None:
                ccols = fcross(axis, center[..., None, :] - anchor)
                if any_slide:
                    ccols = np.where(slide[..., None], axis, ccols)
                ccx = ccols[..., 0] * self.active
            if any_slide:
                cols = np.where(slide[..., None], axis, cols)
            # J*_i (Eq. 21): rows t.c, n.c, centre x; active slots only
            J_star = np.empty(batch + (n_legs, 3, cols.shape[-2]))
            J_star[..., :2, :] = np.einsum("...nij,...nkj->...nik", F2, cols) * self.active_rows
            J_star[..., 2, :] = ccx
            # L*_i (Eq. 21): rows [-t, t x r], [-n, n x r], [0, 0, 0, 0, -d_z, d_y, 1]
            L_star = np.broadcast_to(self.L_template, batch + self.L_template.shape).copy()
            L_star[..., :2, :3] = -F2
            L_star[..., :2, 3:6] = fcross(F2, r[..., None, :])
            d = center - r
            if contact_drift:
                L_star[..., 2, 4] = -d[..., 2]
                L_star[..., 2, 5] = d[..., 1]
            M, cond, damped, pinv = self._pinv(J_star, L_star, singular, cond_max, damping)
            J_last = J_star
            N = pinv[..., 1]
            extra = None if normal_rate is None else N * normal_rate[..., None]
            # Eq. (26) v_z, then the exact z_g model
            v_p = v_p0.copy()
            mx = r[..., 0].sum(axis=-1) * self.inv_n
            my = r[..., 1].sum(axis=-1) * self.inv_n
            v_p[..., 2] = -pdot[..., 2] + v_p[..., 4] * mx - v_p[..., 3] * my
            arg = np.empty(batch + (n_legs, 7))
            arg[..., :6] = v_p[..., None, :]
            arg[..., 6] = xdot
            if zg_model != "paper":
                jz = ccols[..., 2]
                G = np.einsum("...nk,...nkj->...nj", jz, M)
                w = v_p[..., None, 3:]
                drift = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) if contact_drift else 0.0
                arg[..., 2] = 0.0
                rest = np.sum(G * arg, axis=-1) + drift
                if extra is not None:
                    rest = rest + np.sum(jz * extra, axis=-1)
                rest = rest.sum(axis=-1) * self.inv_n
                a = G[..., 2].sum(axis=-1) * self.inv_n
                ok = np.abs(a) > 1e-6
                vz = np.where(ok, (pdot[..., 2] - rest) / np.where(ok, a, 1.0), v_p[..., 2])
                v_p[..., 2] = vz
                arg[..., 2] = vz[..., None]
            qdot = np.einsum("...nkj,...nj->...nk", M, arg)
            if extra is not None:
                qdot = qdot + extra
            v_prime = (
                v_p[..., None, :3]
                + fcross(v_p[..., None, 3:], r)
                + np.einsum("...nk,...nkj->...nj", qdot * self.posture_f, cols)
            )
            f = np.sum(sigma * v_prime, axis=-1)
            residual = np.abs(f)
            if it == iterations - 1 or np.all(residual[..., has] < tol):
                break
            current = q[..., legs, slot]
            if closed:
                gamma = _hylos_gamma(q[..., 0] + q[..., 1], v_prime, current)
            else:
                mu = axis[..., legs, slot, :]
                gamma = generic_steering_angle(sigma, mu, v_prime, current)
            gamma = np.where(has, gamma, current)
            if f_prev is not None and g_prev is not None:
                df = f - f_prev
                dg = current - g_prev
                ok = (np.abs(df) > 1e-14) & (np.abs(dg) > 1e-14)
                sec = current - f * np.where(ok, dg / np.where(ok, df, 1.0), 0.0)
                near = np.abs(sec - current) < 0.5
                gamma = np.where(ok & near, sec, gamma)
            # a run whose legs all meet Eq. (19) keeps its steering: each run's answer is the
            # one it gets alone, whatever else is in the batch
            done = np.all(np.where(has, residual, 0.0) < tol, axis=-1, keepdims=True)
            gamma = np.where(done, current, gamma)
            f_prev, g_prev = f, current
            q[..., self.hs, self.ss] = gamma[..., has]
        steer = self.steer_mask
        if cond is None:  # adjugate path: the 2-norm condition of the final J*_i only
            sv = np.linalg.svd(J_last[..., self.square_cols], compute_uv=False)
            cond = sv[..., 0] / sv[..., -1]
        contact = platform_contact_geometry(center, sigma, self.rw, nrm)
        return InverseVelocity(
            qdot=np.where(steer, 0.0, qdot),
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
            M=np.where(steer[..., None], 0.0, M),
            normal_rate=np.zeros(damped.shape) if normal_rate is None else normal_rate,
            N=np.where(steer, 0.0, N),
        )

    def _pinv(self, J_star, L_star, singular, cond_max, damping):
        """As :func:`hylos.control.inverse_velocity._solve_legs` (SVD, cond, damped).

        Square case (``square_cols``): the 3 x 3 active block is inverted by its adjugate
        when every leg's Frobenius condition estimate ``|J|_F |J^-1|_F`` (>= the 2-norm
        condition number) is <= cond_max, so no leg is damped and the pseudo-inverse is the
        inverse (equal to the SVD one to rounding); cond is then None (computed once by the
        caller). Otherwise the SVD path below.
        """
        if self.square_cols is not None:
            out = self._inv_square(J_star, L_star, cond_max)
            if out is not None:
                return out
        U, s, Vt = np.linalg.svd(J_star, full_matrices=False)
        smax = s[..., 0]
        if self.uniform_rank:
            smin = s[..., int(self.last[0])]
        else:
            smin = np.take_along_axis(
                s, np.broadcast_to(self.last[:, None], s.shape[:-1] + (1,)), -1
            )[..., 0]
        pos = smin > 0
        cond = np.where(pos, smax / np.where(pos, smin, 1.0), np.inf)
        bad = ~(cond <= cond_max)
        keep = self.keep
        if np.any(bad):
            if singular == "raise":
                from hylos.control.inverse_velocity import _solve_legs

                _solve_legs(self.vehicle, J_star, L_star, "raise", cond_max, damping)
            lam = damping * smax[..., None]
            with np.errstate(divide="ignore", invalid="ignore"):
                inv_plain = np.where(keep & (s > 0), 1.0 / np.where(s > 0, s, 1.0), 0.0)
            inv_damped = np.where(keep, s / (s * s + lam * lam), 0.0)
            inv = np.where(bad[..., None], inv_damped, inv_plain)
        else:
            sp = s > 0
            inv = self.keep_f * sp / np.where(sp, s, 1.0)
        pinv = np.swapaxes(Vt, -1, -2) @ (inv[..., :, None] * np.swapaxes(U, -1, -2))
        return pinv @ L_star, cond, bad, pinv

    def _inv_square(self, J_star, L_star, cond_max):
        """(M, None, damped = False, pinv) by the adjugate of the active 3 x 3 blocks, or None
        when a block may be ill-conditioned (then the SVD path decides)."""
        A = J_star[..., self.square_cols]  # (..., n, 3, 3)
        a, b, c = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
        d, e, f = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
        g, h, k = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
        adj = np.empty(A.shape)
        adj[..., 0, 0] = e * k - f * h
        adj[..., 1, 0] = f * g - d * k
        adj[..., 2, 0] = d * h - e * g
        det = a * adj[..., 0, 0] + b * adj[..., 1, 0] + c * adj[..., 2, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_det = 1.0 / det
        if not np.all(np.isfinite(inv_det)):
            return None
        adj[..., 0, 1] = c * h - b * k
        adj[..., 0, 2] = b * f - c * e
        adj[..., 1, 1] = a * k - c * g
        adj[..., 1, 2] = c * d - a * f
        adj[..., 2, 1] = b * g - a * h
        adj[..., 2, 2] = a * e - b * d
        inv = adj * inv_det[..., None, None]
        nj = np.einsum("...ij,...ij->...", A, A)
        ni = np.einsum("...ij,...ij->...", inv, inv)
        if not np.all(nj * ni <= cond_max * cond_max):
            return None
        pinv = np.zeros(J_star.shape[:-2] + (J_star.shape[-1], 3))
        pinv[..., self.square_cols, :] = inv
        damped = np.zeros(J_star.shape[:-2], dtype=bool)
        return pinv @ L_star, None, damped, pinv


def _hylos_gamma(ab: np.ndarray, v: np.ndarray, current: np.ndarray) -> np.ndarray:
    """:func:`hylos.control.inverse_velocity.hylos_steering_angle` (Eq. 23, our signs)."""
    num = v[..., 1]
    den = -v[..., 0] * np.sin(ab) + SIGN_X * v[..., 2] * np.cos(ab)
    gamma = np.arctan2(num * np.where(den < 0, -1.0, 1.0), np.abs(den))
    # the branch gamma + k pi (k in -1, 0, 1) closest to the current angle (_closest_branch)
    gamma = gamma + np.pi * np.clip(np.round((current - gamma) / np.pi), -1.0, 1.0)
    still = np.hypot(num, den) < STEERING_HOLD_SPEED
    return np.where(still, current, gamma)


# --- plain-float kernel: one Hylos run (no batch axes) ----------------------------------------
def hylos_solve_single(
    vehicle: HylosClosedForm,
    q: np.ndarray,
    normals: np.ndarray,
    pdot: np.ndarray,
    v_t: np.ndarray,
    pitch: float,
    roll: float,
    *,
    normal_rate: np.ndarray | None = None,
    zg_model: str = "exact",
    contact_drift: bool = True,
    cond_max: float = COND_MAX,
    iterations: int = 4,
    tol: float = STEERING_TOL,
) -> InverseVelocity | None:
    """Eq. (27), (22), (23) for one Hylos configuration, in plain float arithmetic.

    The arrays are (4, 4) and smaller: per-leg float math beats NumPy calls there. Same
    algorithm as :func:`hylos.control.inverse_velocity.posture_inverse_velocity` with the
    closed-form steering; J*_i is the 3 x 3 matrix of the active joints (hip, knee, wheel) and
    is inverted by its adjugate. Returns None (the caller then uses the array path) where a
    J*_i may be near singular: the Frobenius condition estimate ``|J| |J^-1|`` (>= the 2-norm
    condition number) exceeds ``cond_max``.
    """
    p = vehicle.params
    lx, ly, l1, l2 = p.l_x, p.l_y, p.l_1, p.l_2
    rws = [float(x) for x in vehicle.wheel_radius]
    qq = q.tolist()
    nl = normals.tolist()
    pd = [float(x) for x in pdot]
    vx, vy, yaw_rate = (float(x) for x in v_t)
    s_rate = [0.0] * 4 if normal_rate is None else [float(x) for x in normal_rate]
    # Eq. (27) and: omega = E(pitch, roll) (roll_dot, pitch_dot, yaw_rate)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sr, cr = math.sin(roll), math.cos(roll)
    rd, pdt = pd[0], pd[1]
    wx = rd - sp * yaw_rate
    wy = cr * pdt + cp * sr * yaw_rate
    wz = -sr * pdt + cp * cr * yaw_rate
    zdot = pd[2]
    xdot = pd[3:]
    legs = []
    for i in range(4):
        a, b, g = qq[i][0], qq[i][1], qq[i][2]
        sx, sy = float(SIGN_X[i]), float(SIGN_Y[i])
        ca, sa = math.cos(a), math.sin(a)
        cab, sab = math.cos(a + b), math.sin(a + b)
        hip = (sx * lx, sy * ly, 0.0)
        knee = (hip[0] + l1 * sx * ca, hip[1], l1 * sa)
        C = (knee[0] + l2 * sx * cab, hip[1], knee[2] + l2 * sab)
        n = nl[i]
        nn = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        n = (n[0] / nn, n[1] / nn, n[2] / nn)
        hy = -sx  # hinge axes (0, -s_x, 0): a x v = (hy v_z, 0, -hy v_x)
        legs.append([sx, cab, sab, hip, knee, C, n, hy, g, a + b])
    f_prev = g_prev = None
    for it in range(max(iterations, 1)):
        per = []
        mx = my = 0.0
        for i in range(4):
            sx, cab, sab, hip, knee, C, n, hy, g, ab = legs[i]
            cg, sg = math.cos(g), math.sin(g)
            sig = (sg * sab, cg, -(sg * sx * cab))  # Eq. (B-5), our signs
            ns = n[0] * sig[0] + n[1] * sig[1] + n[2] * sig[2]
            u0, u1, u2 = n[0] - ns * sig[0], n[1] - ns * sig[1], n[2] - ns * sig[2]
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            if un < 1e-9:
                return None
            rw = rws[i]
            r = (C[0] - rw * (u0 / un), C[1] - rw * (u1 / un), C[2] - rw * (u2 / un))
            t0 = sig[1] * n[2] - sig[2] * n[1]
            t1 = sig[2] * n[0] - sig[0] * n[2]
            t2 = sig[0] * n[1] - sig[1] * n[0]
            tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if tn < 1e-9:
                return None
            t = (t0 / tn, t1 / tn, t2 / tn)
            # contact-point columns: hip, knee (hinges), wheel (sigma x (r - C))
            ch = (hy * (r[2] - hip[2]), 0.0, -hy * (r[0] - hip[0]))
            ck = (hy * (r[2] - knee[2]), 0.0, -hy * (r[0] - knee[0]))
            dr = (r[0] - C[0], r[1] - C[1], r[2] - C[2])
            cw = (
                sig[1] * dr[2] - sig[2] * dr[1],
                sig[2] * dr[0] - sig[0] * dr[2],
                sig[0] * dr[1] - sig[1] * dr[0],
            )
            # J*_i over (hip, knee, wheel): rows t.c, n.c, centre x (Eq. 21)
            cxh, cxk = hy * (C[2] - hip[2]), hy * (C[2] - knee[2])
            czh, czk = -hy * (C[0] - hip[0]), -hy * (C[0] - knee[0])
            J = (
                (t[0] * ch[0] + t[2] * ch[2], t[0] * ck[0] + t[2] * ck[2],
                 t[0] * cw[0] + t[1] * cw[1] + t[2] * cw[2]),
                (n[0] * ch[0] + n[2] * ch[2], n[0] * ck[0] + n[2] * ck[2],
                 n[0] * cw[0] + n[1] * cw[1] + n[2] * cw[2]),
                (cxh, cxk, 0.0),
            )  # fmt: skip
            inv = _inv3(J, cond_max)
            if inv is None:
                return None
            d = (C[0] - r[0], C[1] - r[1], C[2] - r[2])
            # L*_i rows (7 columns): [-t, t x r, 0], [-n, n x r, 0], [0, 0, 0, 0, -d_z, d_y, 1]
            L0 = (-t[0], -t[1], -t[2], t[1] * r[2] - t[2] * r[1], t[2] * r[0] - t[0] * r[2],
                  t[0] * r[1] - t[1] * r[0], 0.0)  # fmt: skip
            L1 = (-n[0], -n[1], -n[2], n[1] * r[2] - n[2] * r[1], n[2] * r[0] - n[0] * r[2],
                  n[0] * r[1] - n[1] * r[0], 0.0)  # fmt: skip
            L2 = (0.0, 0.0, 0.0, 0.0, -d[2], d[1], 1.0) if contact_drift else (
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # fmt: skip
            # L*_i (v, omega, xdot_i) without v_z (added below, column 2 of L*: (-t_z, -n_z, 0))
            xi = xdot[i]
            b0 = -t[0] * vx - t[1] * vy + L0[3] * wx + L0[4] * wy + L0[5] * wz
            b1 = -n[0] * vx - n[1] * vy + L1[3] * wx + L1[4] * wy + L1[5] * wz
            b2 = L2[4] * wy + L2[5] * wz + xi
            per.append((sig, r, t, n, ch, ck, J, inv, L0, L1, L2, (b0, b1, b2), d, czh, czk))
            mx += r[0]
            my += r[1]
        mx *= 0.25
        my *= 0.25
        vz = -zdot + wy * mx - wx * my  # Eq. (26)
        if zg_model != "paper":
            rest = 0.0
            a_sum = 0.0
            for i in range(4):
                sig, r, t, n, ch, ck, J, inv, L0, L1, L2, b, d, czh, czk = per[i]
                # G_i = jz_i M_i with jz_i = (czh, czk, 0) over the active joints
                y0 = czh * inv[0][0] + czk * inv[1][0]
                y1 = czh * inv[0][1] + czk * inv[1][1]
                y2 = czh * inv[0][2] + czk * inv[1][2]
                val = y0 * b[0] + y1 * b[1] + y2 * b[2]
                if contact_drift:
                    val += wx * d[1] - wy * d[0]
                val += y1 * s_rate[i]
                rest += val
                a_sum += -(y0 * t[2] + y1 * n[2])
            rest *= 0.25
            a_mean = a_sum * 0.25
            if abs(a_mean) > 1e-6:
                vz = (zdot - rest) / a_mean
        qd_all = []
        fs = []
        vps = []
        for i in range(4):
            sig, r, t, n, ch, ck, J, inv, L0, L1, L2, b, d, czh, czk = per[i]
            c0 = b[0] - t[2] * vz
            c1 = b[1] - n[2] * vz + s_rate[i]
            c2 = b[2]
            qd = [row[0] * c0 + row[1] * c1 + row[2] * c2 for row in inv]
            qd_all.append(qd)
            vp = (
                vx + (wy * r[2] - wz * r[1]) + qd[0] * ch[0] + qd[1] * ck[0],
                vy + (wz * r[0] - wx * r[2]),
                vz + (wx * r[1] - wy * r[0]) + qd[0] * ch[2] + qd[1] * ck[2],
            )
            vps.append(vp)
            fs.append(sig[0] * vp[0] + sig[1] * vp[1] + sig[2] * vp[2])
        if it == iterations - 1 or all(abs(f) < tol for f in fs):
            break
        currents = []
        for i in range(4):
            leg = legs[i]
            current = leg[8]
            currents.append(current)
            vp = vps[i]
            num = vp[1]
            den = -vp[0] * math.sin(leg[9]) + leg[0] * vp[2] * math.cos(leg[9])
            if math.hypot(num, den) < STEERING_HOLD_SPEED:
                gnew = current
            else:
                g0 = math.atan2(-num if den < 0 else num, abs(den))
                gnew = g0 - math.pi
                best = abs(gnew - current)
                for cand in (g0, g0 + math.pi):
                    if abs(cand - current) < best:
                        gnew, best = cand, abs(cand - current)
            if f_prev is not None:
                df = fs[i] - f_prev[i]
                dg = current - g_prev[i]
                if abs(df) > 1e-14 and abs(dg) > 1e-14:
                    sec = current - fs[i] * (dg / df)
                    if abs(sec - current) < 0.5:
                        gnew = sec
            leg[8] = gnew
        f_prev, g_prev = fs, currents
    return _pack_single(vehicle, q, legs, per, qd_all, fs, (vx, vy, vz, wx, wy, wz), xdot, s_rate)


def _inv3(J, cond_max: float):
    """Inverse of a 3 x 3 (tuple rows) by its adjugate; None if the Frobenius condition
    estimate exceeds cond_max (or the matrix is singular)."""
    (a, b, c), (d, e, f), (g, h, k) = J
    A, B, Cc = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * A + b * B + c * Cc
    if det == 0.0 or not math.isfinite(det):
        return None
    s = 1.0 / det
    inv = (
        (A * s, (c * h - b * k) * s, (b * f - c * e) * s),
        (B * s, (a * k - c * g) * s, (c * d - a * f) * s),
        (Cc * s, (b * g - a * h) * s, (a * e - b * d) * s),
    )
    nj = a * a + b * b + c * c + d * d + e * e + f * f + g * g + h * h + k * k
    (i0, i1, i2), (i3, i4, i5), (i6, i7, i8) = inv
    ni = i0 * i0 + i1 * i1 + i2 * i2 + i3 * i3 + i4 * i4 + i5 * i5 + i6 * i6 + i7 * i7 + i8 * i8
    if not math.sqrt(nj * ni) <= cond_max:
        return None
    return inv


def _pack_single(vehicle, q, legs, per, qd_all, fs, v_p, xdot, s_rate) -> InverseVelocity:
    """The arrays of :class:`InverseVelocity` from the float kernel's per-leg results."""
    gam = [leg[8] for leg in legs]
    qn = q.copy()
    qn[:, 2] = gam
    qdot = np.array([[qd[0], qd[1], 0.0, qd[2]] for qd in qd_all])
    # one array of the per-leg J*_i (3 x 3 active), inverses, L*_i rows, r, t, n: (4, 48)
    flat = np.array(
        [
            [*pr[6][0], *pr[6][1], *pr[6][2], *pr[7][0], *pr[7][1], *pr[7][2], *pr[8], *pr[9],
             *pr[10], *pr[1], *pr[2], *pr[3]]
            for pr in per
        ]
    )  # fmt: skip
    Ja = flat[:, 0:9].reshape(4, 3, 3)  # over (hip, knee, wheel)
    inv = flat[:, 9:18].reshape(4, 3, 3)
    L_star = flat[:, 18:39].reshape(4, 3, 7)
    r, t, n = flat[:, 39:42], flat[:, 42:45], flat[:, 45:48]
    J_star = np.zeros((4, 3, 4))
    J_star[:, :, _ACTIVE] = Ja
    M = np.zeros((4, 4, 7))
    M[:, _ACTIVE] = inv @ L_star  # Eq. (22)
    N = np.zeros((4, 4))
    N[:, _ACTIVE] = inv[:, :, 1]
    frame = np.empty((4, 3, 3))
    frame[:, 0] = t
    frame[:, 1] = fcross(n, t)
    frame[:, 2] = n
    contact = ContactGeometry(point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(4))
    s = np.linalg.svd(Ja, compute_uv=False)
    return InverseVelocity(
        qdot=qdot,
        steering=np.array(gam),
        q=qn,
        v_p=np.array(v_p),
        xdot=np.array(xdot, dtype=float),
        contact=contact,
        condition=s[:, 0] / s[:, 2],
        damped=np.zeros(4, dtype=bool),
        eq19_residual=np.abs(np.array(fs)),
        J_star=J_star,
        L_star=L_star,
        M=M,
        normal_rate=np.array(s_rate, dtype=float),
        N=N,
    )


#: the active (hip, knee, wheel) joint slots of Hylos in the float kernel's 3 x 3 blocks.
_ACTIVE = [0, 1, 3]


def _contact_with_batch_axis(c: ContactGeometry) -> ContactGeometry:
    """The same contacts with a leading batch axis of length one."""
    return ContactGeometry(
        point_world=c.point_world[None],
        frame_world=c.frame_world[None],
        r=c.r[None],
        frame=c.frame[None],
        gap=c.gap[None],
    )


def _with_batch_axis(inv: InverseVelocity) -> InverseVelocity:
    """The same result with a leading batch axis of length one."""
    contact = _contact_with_batch_axis(inv.contact)
    fields = {
        k: getattr(inv, k)[None]
        for k in inv.__dataclass_fields__
        if k != "contact" and getattr(inv, k) is not None
    }
    return InverseVelocity(contact=contact, **fields)
