"""Passive joints settling in the kinematic engine (rocker-bogie, oscillating axles).

A passive joint (no actuator) turns until the mechanism rests with every wheel it carries on
the ground. In the kinematic engine's support step (:mod:`hylos.sim.kinematic`, step 2) the
angles of the passive joints are therefore unknowns beside the platform's (z, pitch, roll):
the gap of a wheel i carried by passive joint p changes at the rate (platform frame)

    d g_i / d theta_p = n_i . (a_p x (r_i - o_p))   (hinge of axis a_p through o_p)
                      = n_i . a_p                   (slide)

(the joint screw at the contact point r_i, n_i the terrain normal; the same first-order rate
as the pose columns of the support). One Gauss-Newton step per sim step closes the gaps with
the minimum-norm correction. Where the contacts leave a motion free - rocker6: the body turning
about the rocker axle through its own centre of mass, which no force resists - that motion
brings the passive angles back towards their nominal values (the projection of
``theta_nominal - theta`` on the null space of the gap Jacobian), which is what a differential
bar does (the body at the mean of the two rockers). The contact forces on a settled pose are
the passive statics' (Eq. 9 with tau_passive = 0: :mod:`hylos.kinetostatics.statics`).

Where the wheels cannot all touch with the passive joints inside their limits, the step is not
taken and the rigid support (passive joints held) decides which wheels carry the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hylos.model.vehicle import Vehicle

#: relative singular-value cut-off of the settling step's pseudo-inverse
SETTLE_RCOND = 1e-10


@dataclass(frozen=True)
class PassiveJoints:
    """The passive joints of a vehicle: group g is one joint, shared by the (leg, slot) pairs
    ``legs[g], slots[g]`` (``Vehicle.passive_groups``); its value is the one of its first pair."""

    legs: tuple[np.ndarray, ...]
    slots: tuple[np.ndarray, ...]
    lower: np.ndarray  # (m,) [rad or m]
    upper: np.ndarray
    nominal: np.ndarray
    #: (m, r) theta = T phi + t0 over the independent passive joints (a differential couples
    #: two: ``Vehicle.passive_basis``); the identity without couplings
    basis: np.ndarray | None = None

    @classmethod
    def of(cls, vehicle: Vehicle) -> PassiveJoints | None:
        groups = tuple(vehicle.passive_groups)
        if not groups:
            return None
        legs = tuple(np.array([leg for leg, _ in g], dtype=int) for g in groups)
        slots = tuple(np.array([slot for _, slot in g], dtype=int) for g in groups)
        first = [(int(leg[0]), int(slot[0])) for leg, slot in zip(legs, slots, strict=True)]
        pick = (np.array([a for a, _ in first]), np.array([b for _, b in first]))
        return cls(
            legs=legs,
            slots=slots,
            lower=np.asarray(vehicle.q_lower, dtype=float)[pick],
            upper=np.asarray(vehicle.q_upper, dtype=float)[pick],
            nominal=np.asarray(vehicle.q_nominal, dtype=float)[pick],
            basis=vehicle.passive_basis[0] if vehicle.passive_couplings else None,
        )

    @property
    def count(self) -> int:
        return len(self.legs)

    def values(self, q: np.ndarray) -> np.ndarray:
        """(B, m) passive joint values of q (B, n, k)."""
        return np.stack(
            [q[:, leg[0], slot[0]] for leg, slot in zip(self.legs, self.slots, strict=True)], -1
        )

    def apply(self, q: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
        """q (B, n, k) with every slot of passive joint g moved by dtheta[:, g]."""
        out = np.array(q, dtype=float)
        for g, (leg, slot) in enumerate(zip(self.legs, self.slots, strict=True)):
            out[:, leg, slot] = out[:, leg, slot] + dtheta[:, g : g + 1]
        return out

    def gap_columns(self, chain, r: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """(B, n, m) gap rates d g_i / d theta_p (module docstring), platform frame inputs:
        contacts r (B, n, 3) from G, terrain normals (B, n, 3). Every (leg, slot) pair of every
        group in one pass (a leg is moved by a passive joint through one slot at most)."""
        B, n = r.shape[:2]
        group = np.concatenate([np.full(len(leg), g) for g, leg in enumerate(self.legs)])
        leg = np.concatenate(self.legs)
        slot = np.concatenate(self.slots)
        a = chain.joint_axis[:, leg, slot]  # (B, pairs, 3)
        lever = r[:, leg] - chain.joint_anchor[:, leg, slot]
        screw = np.stack(
            [
                a[..., 1] * lever[..., 2] - a[..., 2] * lever[..., 1],
                a[..., 2] * lever[..., 0] - a[..., 0] * lever[..., 2],
                a[..., 0] * lever[..., 1] - a[..., 1] * lever[..., 0],
            ],
            axis=-1,
        )  # a x (r - o), a hinge
        slide = np.broadcast_to(np.asarray(chain.joint_is_slide), chain.joint_axis.shape[:-1])
        screw = np.where(slide[:, leg, slot][..., None], a, screw)
        cols = np.zeros((B, n, self.count))
        cols[:, leg, group] = np.einsum("bpj,bpj->bp", normal[:, leg], screw)
        return cols

    def settle(
        self,
        J_pose: np.ndarray,
        gap: np.ndarray,
        J_passive: np.ndarray,
        theta: np.ndarray,
        tol: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One settling step: (delta (B, 3) of (z, pitch, roll), dtheta (B, m), predicted gaps
        (B, n), ok (B,)). ``ok`` where every predicted gap is within ``tol`` [m] and the
        passive joints stay inside their limits (elsewhere the caller keeps its rigid support).
        """
        T = self.basis
        if T is not None:  # coupled joints: the unknowns are the independent ones, phi
            J_passive = J_passive @ T
        J = np.concatenate([J_pose, J_passive], axis=-1)  # (B, n, 3 + r)
        Jp = np.linalg.pinv(J, rcond=SETTLE_RCOND)  # (B, 3 + r, n)
        step = -(Jp @ gap[..., None])[..., 0]
        # the free motion (null space of J) towards the nominal passive angles
        e = np.zeros(step.shape)
        to_nominal = self.nominal - theta
        e[:, 3:] = to_nominal if T is None else to_nominal @ np.linalg.pinv(T).T
        null = e - (Jp @ (J @ e[..., None]))[..., 0]
        step = step + null
        pred = gap + (J @ step[..., None])[..., 0]
        dtheta = step[:, 3:] if T is None else step[:, 3:] @ T.T
        new = theta + dtheta
        inside = np.all((new >= self.lower - 1e-12) & (new <= self.upper + 1e-12), axis=-1)
        ok = inside & (np.max(np.abs(pred), axis=-1) <= tol) & np.all(np.isfinite(step), axis=-1)
        return step[:, :3], dtheta, pred, ok


def _passive_rows(vehicle: Vehicle, contact, chain, R: np.ndarray, legs):
    """(P, rhs): Eq. (9)'s zero-torque rows of the passive joints
    (:func:`~hylos.kinetostatics.statics.passive_constraints`), P's columns restricted to the
    supporting wheels ``legs``: P (S, rows, 3 len(legs)), rhs (S, rows)."""
    from hylos.kinetostatics.statics import generalized_gravity, passive_constraints
    from hylos.kinetostatics.velocity import leg_jacobians

    P, rhs = passive_constraints(
        leg_jacobians(contact, chain),
        generalized_gravity(chain, R),
        vehicle.passive_groups,
        vehicle.passive_basis[0],
    )
    S = P.shape[0]
    return P.reshape(S, -1, vehicle.n_legs, 3)[:, :, legs].reshape(S, P.shape[1], -1), rhs


def supported_forces(vehicle: Vehicle, contact, chain, R: np.ndarray, L: np.ndarray, w, legs):
    """Contact forces (S, len(legs), 3) of samples resting on the wheels ``legs``: Eq. (13),
    and, for a vehicle with passive joints, with zero torque at them (Eq. 9 with
    tau_passive = 0, :func:`~hylos.kinetostatics.statics.solve_contact_forces_passive`; the
    lifted wheels carry nothing). Samples where no such forces exist (the mechanism is not in
    static equilibrium there) get the unconstrained Eq. (13) forces and a ``RuntimeWarning``.

    ``L`` (S, len(legs), 3, 6) are the supporting wheels' locomotion matrices, ``w`` (S, 6)."""
    from hylos.errors import SingularConfigurationError
    from hylos.kinetostatics.statics import solve_contact_forces, solve_contact_forces_passive

    S = L.shape[0]
    Ls = L.reshape(S, -1, 6)
    if not vehicle.passive_groups:
        return solve_contact_forces(Ls, w).forces
    P, rhs = _passive_rows(vehicle, contact, chain, R, legs)
    try:
        return solve_contact_forces_passive(Ls, w, P, rhs).forces
    except SingularConfigurationError:
        pass
    forces = solve_contact_forces(Ls, w).forces
    bad = 0
    for i in range(S):
        try:
            forces[i] = solve_contact_forces_passive(Ls[i], w[i], P[i], rhs[i]).forces
        except SingularConfigurationError:
            bad += 1
    import warnings

    warnings.warn(
        f"{vehicle.name}: at {bad} of {S} logged samples no contact forces hold the passive "
        "joints at zero torque (the mechanism is not in static equilibrium there); their loads "
        "are the unconstrained minimum-norm ones (Eq. 13)",
        RuntimeWarning,
        stacklevel=2,
    )
    return forces


def supported_margin(vehicle: Vehicle, contact, chain, p, R, L, w, legs, method: str):
    """Eq. (10) on the effective support polygon of samples resting on the wheels ``legs``
    (:mod:`hylos.criteria.passive_stability`: the passive joints at zero torque, the lifted
    wheels carrying nothing): an
    :class:`~hylos.criteria.passive_stability.EffectiveMargin` over those wheels. Arguments as
    :func:`supported_forces`, ``p`` (S, 3) the platform origins [m]; ``method`` an angle
    method of Eq. (10)."""
    from hylos.criteria.passive_stability import (
        effective_tipover_angles,
        ray_matrix,
        without_neutral_rows,
    )

    S = L.shape[0]
    P, rhs = _passive_rows(vehicle, contact, chain, R, legs)
    P, rhs = without_neutral_rows(P, rhs, L.reshape(S, -1, 6), w)
    f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
    com_w = p + np.einsum("...ij,...j->...i", R, chain.com)
    frames = contact.frame_world[:, legs]
    A = ray_matrix(frames, P, rhs, f_w)
    return effective_tipover_angles(contact.point_world[:, legs], A, com_w, f_w, None, method)
