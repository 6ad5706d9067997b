"""The never-worse guard on a posture target: keep the rigid posture where the target is worse."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hylos.control.ground_plane import fit_plane_normal, plane_of_normal
from hylos.control.tick_io import PostureTarget, TargetInput
from hylos.model.vehicle import Vehicle
from hylos.posture.vector import Z_G, posture_from_contacts

#: tolerances of :class:`GuardedTarget`: the target must be worse than the rigid posture by
#: more than these to be replaced (m_s [rad], rho_max [-])
GUARD_MARGIN_TOLERANCE = 1e-3
GUARD_RHO_TOLERANCE = 1e-3
#: tolerances on the *reached* posture (m_s [rad], rho_max [-]): it lags the target while the
#: legs move, so the check is looser; worse than rigid by more than these reverts the run
GUARD_REACHED_MARGIN_TOLERANCE = 0.01
GUARD_REACHED_RHO_TOLERANCE = 0.01


@dataclass
class GuardedTarget:
    """A posture target that is never worse than doing nothing (issue: never worse).

    Every tick, the wrapped target's p* and the rigid nominal posture are both placed on the
    current ground estimate (the least-squares plane of the estimated contact points P_i, in
    the yaw-free frame of the inclinometer) and compared by the stability margin m_s (Eq. 10)
    and the largest traction ratio rho_max (Eq. 11, forces of Eq. 13). Where p* has a lower
    m_s or a higher rho_max (beyond :data:`GUARD_MARGIN_TOLERANCE`,
    :data:`GUARD_RHO_TOLERANCE`), or cannot be realised (outside the workspace), the rigid
    posture's p is returned instead; this is counted (``guarded_ticks`` of ``ticks``), the
    last reason kept in ``last_reason``, and said once per run by a ``RuntimeWarning``.

    The posture actually *reached* is judged too: the measured configuration (steering at
    nominal) placed on the same plane. A good target can still be followed along a bad path
    (legs at their stops, a lateral drift); where the reached posture has a lower m_s or a
    higher rho_max than the rigid one (beyond :data:`GUARD_REACHED_MARGIN_TOLERANCE`,
    :data:`GUARD_REACHED_RHO_TOLERANCE`), that run goes back to the rigid posture for the rest
    of the run (until :meth:`reset`; no switching back and forth), its reason kept in
    ``reverted`` (run index of the batch -> reason) and counted like the others.

    With ``adapt_clearance`` (default), a target out of the leg workspace at its clearance z_g
    is tried at the nearest clearance the legs reach, same attitude and wheelbases
    (:func:`hylos.posture.suboptimal_reach.reachable_posture`), and that p is followed if it
    passes the same comparison (counted in ``adapted_ticks``).
    """

    vehicle: Vehicle
    target: PostureTarget
    margin_tolerance: float = GUARD_MARGIN_TOLERANCE
    rho_tolerance: float = GUARD_RHO_TOLERANCE
    reached_margin_tolerance: float = GUARD_REACHED_MARGIN_TOLERANCE
    reached_rho_tolerance: float = GUARD_REACHED_RHO_TOLERANCE
    adapt_clearance: bool = True
    guarded_ticks: int = 0
    adapted_ticks: int = 0
    ticks: int = 0
    last_reason: str = ""
    reverted: dict = field(default_factory=dict)
    _z_last: dict = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return f"{getattr(self.target, 'name', type(self.target).__name__)} (guarded)"

    def reset(self) -> None:
        self.guarded_ticks = self.adapted_ticks = self.ticks = 0
        self._z_last = {}
        self.last_reason = ""
        self.reverted = {}
        if hasattr(self.target, "reset"):
            self.target.reset()

    def _criteria(self, q, pose, plane) -> tuple[float, float]:
        from hylos.posture.optimal import criteria_terms

        t = criteria_terms(self.vehicle, q, pose.position, pose.rotation, plane)
        rho = np.max(t.rho)
        return float(t.margin), float(rho) if np.isfinite(rho) else math.inf

    def _rigid(self, plane):
        from hylos.kinetostatics.contact import contact_geometry
        from hylos.posture.placement import place_on_terrain

        v = self.vehicle
        pose = place_on_terrain(v, v.q_nominal, plane, (0.0, 0.0), 0.0)
        contact = contact_geometry(
            pose.position, pose.rotation, v.chain(v.q_nominal), v.wheel_radius, plane
        )
        p = posture_from_contacts(pose.roll, pose.pitch, contact)
        return p, self._criteria(v.q_nominal, pose, plane)

    def _reached(self, q, plane) -> tuple[float, float] | None:
        """(m_s, rho_max) of the measured configuration q (steering at nominal) on ``plane``,
        or None where it cannot be placed there."""
        from hylos.errors import HylosError
        from hylos.model.vehicle import STEERING
        from hylos.posture.placement import place_on_terrain

        v = self.vehicle
        q = np.where(v.role_mask(STEERING), v.q_nominal, np.asarray(q, dtype=float))
        try:
            pose = place_on_terrain(v, q, plane, (0.0, 0.0), 0.0)
            return self._criteria(q, pose, plane)
        except HylosError:
            return None

    def _judge(
        self, p_star: np.ndarray, q: np.ndarray, r: np.ndarray, pitch: float, roll: float, run: int
    ):
        """(p to use, reason or "") for one run (index ``run`` of the batch)."""
        from hylos.errors import HylosError
        from hylos.geometry.rotations import platform_to_world
        from hylos.posture.inverse import posture_to_configuration
        from hylos.posture.suboptimal_reach import reachable_posture

        R = platform_to_world(0.0, pitch, roll)
        plane = plane_of_normal(fit_plane_normal(np.asarray(r, dtype=float) @ R.T))
        try:
            p_rigid, (m_r, rho_r) = self._rigid(plane)
        except HylosError:
            return p_star, ""  # no rigid reference on this ground: nothing to compare with
        if run in self.reverted:
            return p_rigid, self.reverted[run]
        reached = self._reached(q, plane)
        if reached is not None:
            m_a, rho_a = reached
            why = ""
            if m_a < m_r - self.reached_margin_tolerance:
                why = f"reached posture m_s {m_a:.3f} rad < rigid {m_r:.3f} rad"
            elif rho_a > rho_r + self.reached_rho_tolerance:
                why = f"reached posture rho_max {rho_a:.3f} > rigid {rho_r:.3f}"
            if why:
                self.reverted[run] = f"{why}: back to the rigid posture for the rest of the run"
                return p_rigid, self.reverted[run]
        try:
            if self.adapt_clearance:  # the target's z_g moved into the leg workspace if needed
                sol = reachable_posture(
                    self.vehicle, p_star, plane, (0.0, 0.0), 0.0, z_first=self._z_last.get(run)
                )
            else:
                sol = posture_to_configuration(
                    self.vehicle, p_star, plane, (0.0, 0.0), 0.0, check_limits=True
                )
            m_t, rho_t = self._criteria(sol.q, sol.pose, plane)
        except HylosError as exc:
            return p_rigid, f"target not realisable on this ground ({exc})"
        if m_t < m_r - self.margin_tolerance:
            return p_rigid, f"target m_s {m_t:.3f} rad < rigid {m_r:.3f} rad"
        if rho_t > rho_r + self.rho_tolerance:
            return p_rigid, f"target rho_max {rho_t:.3f} > rigid {rho_r:.3f}"
        p_use = np.array(p_star, dtype=float)
        z = float(sol.p[Z_G]) if sol.p is not None else float(p_use[Z_G])
        if abs(z - p_use[Z_G]) > 1e-12:
            self.adapted_ticks += 1
            self._z_last[run] = z
            p_use[Z_G] = z
        else:
            self._z_last.pop(run, None)
        return p_use, ""

    def __call__(self, inp: TargetInput) -> np.ndarray:
        p_star = np.array(self.target(inp), dtype=float)
        flat = p_star.reshape(-1, p_star.shape[-1])
        n = self.vehicle.n_legs
        r = np.asarray(inp.contact.r, dtype=float).reshape(-1, n, 3)
        batch = inp.p.shape[:-1]
        pitch = np.broadcast_to(np.asarray(inp.pitch, dtype=float), batch).reshape(-1)
        roll = np.broadcast_to(np.asarray(inp.roll, dtype=float), batch).reshape(-1)
        q = np.asarray(inp.q, dtype=float).reshape((-1,) + self.vehicle.q_nominal.shape)
        for b in range(flat.shape[0]):
            self.ticks += 1
            p_use, reason = self._judge(flat[b], q[b], r[b], float(pitch[b]), float(roll[b]), b)
            if reason:
                if self.guarded_ticks == 0:
                    import warnings

                    warnings.warn(
                        f"posture target {getattr(self.target, 'name', self.target)!r}: "
                        f"{reason} at t = {float(inp.time):.2f} s; the controller keeps the "
                        "rigid posture while the target is worse (counted in guarded_ticks)",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                self.guarded_ticks += 1
                self.last_reason = reason
                flat[b] = p_use
        return flat.reshape(p_star.shape)
