"""The never-worse guard on a posture target: keep the rigid posture where the target is worse."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hylos.control.ground_plane import fit_plane_normal, plane_of_normal
from hylos.control.guard_jit import OFF_GROUND, PLACED, placed_on_plane
from hylos.control.guard_reach import reachable_on_plane
from hylos.control.tick_io import PostureTarget, TargetInput
from hylos.errors import HylosError, SingularConfigurationError, WheelsOffGroundError
from hylos.geometry.rotations import platform_to_world
from hylos.model.vehicle import Vehicle
from hylos.posture.fast_chain import compiled_chain_spec
from hylos.posture.ground_check import buried_joints, buried_text
from hylos.posture.steering_tilt import (
    STEER_TILT_MAX,
    steering_slots,
    tilted_steering,
    tilted_text,
)
from hylos.posture.vector import PITCH, ROLL, Z_G

#: tolerances of :class:`GuardedTarget`: the target must be worse than the rigid posture by
#: more than these to be replaced (m_s [rad], rho_max [-])
GUARD_MARGIN_TOLERANCE = 1e-3
GUARD_RHO_TOLERANCE = 1e-3
#: tolerances on the *reached* posture (m_s [rad], rho_max [-]): it lags the target while the
#: legs move, so the check is looser; worse than rigid by more than these reverts the run
GUARD_REACHED_MARGIN_TOLERANCE = 0.01
GUARD_REACHED_RHO_TOLERANCE = 0.01

#: the decisions of GuardedTarget._judge, by code (the compiled judge,
#: :mod:`hylos.control.guard_judge_jit`, returns the code and the numbers of its reason):
#: the target followed; no rigid reference on this ground (p* followed, not guarded); the run
#: went back to the rigid posture earlier; it goes back now (reached posture worse by m_s, by
#: rho_max); the target not realisable (no clearance reached, joint limits, no contact); a
#: joint below the ground; a steering axis near the ground; the target worse by m_s, rho_max
ACCEPT, NO_REFERENCE, KEPT_REVERTED, REVERT_MARGIN, REVERT_RHO = 0, 1, 2, 3, 4
TARGET_UNREACHABLE, TARGET_LIMITS, TARGET_SINGULAR, BURIED, TILTED = 5, 6, 7, 8, 9
TARGET_MARGIN, TARGET_RHO = 10, 11
#: the reason of each decision that keeps the rigid posture (str.format of its numbers)
REASONS = {
    REVERT_MARGIN: "reached posture m_s {:.3f} rad < rigid {:.3f} rad",
    REVERT_RHO: "reached posture rho_max {:.3f} > rigid {:.3f}",
    TARGET_UNREACHABLE: "target not realisable on this ground ({})",
    BURIED: "target puts {}",
    TILTED: "target puts the {}",
    TARGET_MARGIN: "target m_s {:.3f} rad < rigid {:.3f} rad",
    TARGET_RHO: "target rho_max {:.3f} > rigid {:.3f}",
}
#: a reverted run's reason, kept in GuardedTarget.reverted
REVERTED = "{}: back to the rigid posture for the rest of the run"


@dataclass(frozen=True)
class _PlacementChain:
    """The wheel centres and axes (n, 3) of a chain (platform frame), all a placement uses,
    and the joint axes (n, k, 3) the steering check uses."""

    wheel_center: np.ndarray
    wheel_axis: np.ndarray
    joint_axis: np.ndarray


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
    ``reverted`` (run index of the batch -> reason) and counted like the others. "The rigid
    one" is the rigid posture *as the vehicle realises it*: until a run's first adopted target
    the reached posture is the rigid posture itself (compliant servos sag under the load, e.g.
    a hip 0.02 rad on a side slope), so it is not judged; its shortfall from the placed
    nominal (m_r - m_a, rho_a - rho_r, the last tick before adoption, at least 0) is kept in
    ``rigid_shortfall`` and allowed for afterwards. On the kinematic engine the measured q is
    the commanded one and the shortfall is 0. Not on a vehicle with a leg singular at its
    nominal posture (a straight knee, :func:`~hylos.control.singular_escape.singular_at_nominal`):
    there the escape drives the sagged joints fast (on MuJoCo a run tipped over in 0.4 s), so
    the reached posture is judged against the placed nominal from the first tick.

    A target that lays a steering axis toward the ground is not followed either: where any
    steering joint's axis in the realised target is tilted from the ground normal by more than
    ``max(max_steer_tilt, its tilt in the rigid posture)`` (default
    :data:`~hylos.posture.steering_tilt.STEER_TILT_MAX`, 60 deg), Eq. (19) cannot steer that
    wheel (:mod:`hylos.posture.steering_tilt`) and the rigid posture is kept. Each tick the
    rigid reference on the plane, ``reference[run] = (plane, normal, m_r)``, is kept for the
    controller's steering look-ahead (:mod:`hylos.control.steering_margin`).

    With ``adapt_clearance`` (default), a target out of the leg workspace at its clearance z_g
    is tried at the nearest clearance the legs reach, same attitude and wheelbases
    (:func:`hylos.posture.suboptimal_reach.reachable_posture`), and that p is followed if it
    passes the same comparison (counted in ``adapted_ticks``).

    With ``fast`` (default; the controller passes its own) the placements run compiled
    (:mod:`hylos.control.guard_jit`), the clearance search solves its candidates as one batch
    of the compiled Newton (:mod:`hylos.control.guard_reach`) and the three criteria are one
    compiled call: the same decisions and targets as ``fast=False`` (the reference functions;
    tested tick by tick on drives), some 30 times faster.

    After each call, ``configuration`` (..., n, k) holds the joint configuration that realises
    the p returned on the ground plane (platform frame, steering at nominal): the target's
    Newton solution, or the nominal configuration where the rigid posture is kept, or the
    measured q where there is no ground to compare on. The controller steers legs that are
    singular where they stand toward it in joint space (:mod:`hylos.control.singular_escape`).
    """

    vehicle: Vehicle
    target: PostureTarget
    margin_tolerance: float = GUARD_MARGIN_TOLERANCE
    rho_tolerance: float = GUARD_RHO_TOLERANCE
    reached_margin_tolerance: float = GUARD_REACHED_MARGIN_TOLERANCE
    reached_rho_tolerance: float = GUARD_REACHED_RHO_TOLERANCE
    adapt_clearance: bool = True
    max_steer_tilt: float = STEER_TILT_MAX
    guarded_ticks: int = 0
    adapted_ticks: int = 0
    ticks: int = 0
    last_reason: str = ""
    reverted: dict = field(default_factory=dict)
    fast: bool = True
    configuration: np.ndarray | None = None
    reference: dict = field(default_factory=dict)
    rigid_shortfall: dict = field(default_factory=dict)
    adopted: set = field(default_factory=set)
    _z_last: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._nominal_chain = self.vehicle.chain(self.vehicle.q_nominal)
        self._steered = bool(steering_slots(self.vehicle)[0].size)
        from hylos.control.singular_escape import vehicle_singular_at_nominal

        self._sag_allowed = not vehicle_singular_at_nominal(self.vehicle)

    @property
    def name(self) -> str:
        return f"{getattr(self.target, 'name', type(self.target).__name__)} (guarded)"

    def reset(self) -> None:
        self.guarded_ticks = self.adapted_ticks = self.ticks = 0
        self._z_last = {}
        self.configuration = None
        self.reference = {}
        self.last_reason = ""
        self.reverted = {}
        self.rigid_shortfall = {}
        self.adopted = set()
        if hasattr(self.target, "reset"):
            self.target.reset()

    def _criteria(self, q, position, R, plane) -> tuple[float, float]:
        return self._criteria_of([(q, position, R)], plane)[0]

    def _criteria_of(self, items: list, plane) -> list:
        """(m_s, rho_max) of each (q, position, R) on ``plane``, or the HylosError it raises
        (``fast``: one call for all, where none raises; else one call each)."""
        from hylos.posture.optimal import criteria_terms

        def pairs(t) -> list:
            rho = np.max(t.rho, axis=-1)
            return [
                (float(m), float(r) if np.isfinite(r) else math.inf)
                for m, r in zip(np.ravel(t.margin), np.ravel(rho), strict=True)
            ]

        if len(items) > 1 and self.fast:
            try:
                q, position, R = (np.stack(a) for a in zip(*items, strict=True))
                return pairs(criteria_terms(self.vehicle, q, position, R, plane))
            except HylosError:
                pass  # one of them raises: each on its own, as the reference
        out = []
        for q, position, R in items:
            try:
                out.append(pairs(criteria_terms(self.vehicle, q, position, R, plane))[0])
            except HylosError as exc:
                out.append(exc)
        return out

    def _chain(self, q: np.ndarray):
        """The chain of q: the compiled tree's where the placement runs compiled (equal to
        ``vehicle.chain`` to 1e-12), else ``vehicle.chain``."""
        v = self.vehicle
        if q is v.q_nominal:
            return self._nominal_chain
        spec = compiled_chain_spec(v) if self.fast else None
        if spec is None:
            return v.chain(q)
        chain_batch, chain, _ = spec
        n, k = q.shape
        center, sigma = np.empty((1, n, 3)), np.empty((1, n, 3))
        axis, anchor, com = np.empty((1, n, k, 3)), np.empty((1, n, k, 3)), np.empty((1, 3))
        chain_batch(np.ascontiguousarray(q[None]), chain, center, sigma, axis, anchor, com)
        return _PlacementChain(center[0], sigma[0], axis[0])

    def _place(self, q: np.ndarray, plane):
        """(position (3,), R (3, 3), pitch, roll, r (n, 3)) of configuration q placed on
        ``plane`` at xy = 0, yaw = 0 (:func:`~hylos.posture.placement.place_on_terrain`; its
        compiled form :func:`hylos.control.guard_jit.placed_on_plane` where it applies, the
        same numbers); raises the reference's :class:`~hylos.errors.HylosError` where q cannot
        be placed there."""
        v = self.vehicle
        placed = placed_on_plane(v, self._chain(q), plane) if self.fast else None
        if placed is None:
            from hylos.kinetostatics.contact import contact_geometry
            from hylos.posture.placement import place_on_terrain

            chain = v.chain(q)
            pose = place_on_terrain(v, q, plane, (0.0, 0.0), 0.0)  # raises where it must
            contact = contact_geometry(pose.position, pose.rotation, chain, v.wheel_radius, plane)
            return pose.position, pose.rotation, float(pose.pitch), float(pose.roll), contact.r
        if placed[0] == OFF_GROUND:
            raise WheelsOffGroundError(
                f"the wheels of {v.name!r} cannot all touch the guard's ground plane in this "
                "configuration"
            )
        if placed[0] != PLACED:
            raise SingularConfigurationError(
                "a wheel axis is parallel to the guard's ground plane normal: no contact point"
            )
        _, (z, pitch, roll), r = placed
        R = platform_to_world(0.0, pitch, roll)
        return np.array([0.0, 0.0, z]), R, float(pitch), float(roll), r

    def _target_on(self, p_star: np.ndarray, plane, run: int):
        """(q, position, R, z_g) of the target realised on ``plane`` (its clearance adapted
        with ``adapt_clearance``), or the HylosError that says why it cannot be."""
        from hylos.posture.inverse import posture_to_configuration
        from hylos.posture.suboptimal_reach import reachable_posture

        z_first = self._z_last.get(run)
        try:
            fast = None
            if self.adapt_clearance and self.fast:  # the same search, candidates batched
                fast = reachable_on_plane(self.vehicle, p_star, plane, z_first)
            if fast is not None:
                q_t, position_t, z = fast
                return q_t, position_t, platform_to_world(0.0, p_star[PITCH], p_star[ROLL]), z
            if self.adapt_clearance:  # the target's z_g moved into the leg workspace
                sol = reachable_posture(
                    self.vehicle, p_star, plane, (0.0, 0.0), 0.0, z_first=z_first
                )
            else:
                sol = posture_to_configuration(
                    self.vehicle, p_star, plane, (0.0, 0.0), 0.0, check_limits=True
                )
        except HylosError as exc:
            return exc
        z = float(sol.p[Z_G]) if sol.p is not None else float(p_star[Z_G])
        return sol.q, sol.pose.position, sol.pose.rotation, z

    def _judge(
        self, p_star: np.ndarray, q: np.ndarray, r: np.ndarray, pitch: float, roll: float, run: int
    ):
        """(p to use, reason or "", the configuration realising it) for one run (index ``run``
        of the batch; the configuration as ``configuration``).

        The placements and the target's realisation are computed first, then their criteria
        in one call; the decisions are taken in the order of the class docstring."""
        from hylos.model.vehicle import STEERING

        v = self.vehicle
        R = platform_to_world(0.0, pitch, roll)
        normal = fit_plane_normal(np.asarray(r, dtype=float) @ R.T)
        plane = plane_of_normal(normal)
        try:
            position_r, R_r, pitch_r, roll_r, r_r = self._place(v.q_nominal, plane)
        except HylosError:
            return p_star, "", q  # no rigid reference on this ground: nothing to compare with
        p_rigid = np.concatenate([[roll_r, pitch_r, r_r[:, 2].mean()], r_r[:, 0]])
        items = [(v.q_nominal, position_r, R_r)]
        if run not in self.reverted:
            q_a = np.where(v.role_mask(STEERING), v.q_nominal, np.asarray(q, dtype=float))
            try:
                items.append((q_a,) + self._place(q_a, plane)[:2])
            except HylosError:
                items.append(None)  # the measured posture does not fit this ground
            target = self._target_on(p_star, plane, run)
            if not isinstance(target, HylosError):
                items.append(target[:3])
        crit = self._criteria_of([it for it in items if it is not None], plane)
        if isinstance(crit[0], HylosError):
            return p_star, "", q
        m_r, rho_r = crit[0]
        self.reference[run] = (plane, normal, m_r)  # the steering look-ahead's (steering_margin)
        rigid = v.q_nominal
        if run in self.reverted:
            return p_rigid, self.reverted[run], rigid
        k = 1
        reached = None
        if items[1] is not None:
            reached = crit[k]
            k += 1
        if reached is not None and not isinstance(reached, HylosError):
            m_a, rho_a = reached
            why = ""
            if run not in self.adopted and self._sag_allowed:  # the rigid posture as realised
                self.rigid_shortfall[run] = (max(0.0, m_r - m_a), max(0.0, rho_a - rho_r))
            else:
                dm, drho = self.rigid_shortfall.get(run, (0.0, 0.0))
                if m_a < m_r - dm - self.reached_margin_tolerance:
                    why = REASONS[REVERT_MARGIN].format(m_a, m_r - dm)
                elif rho_a > rho_r + drho + self.reached_rho_tolerance:
                    why = REASONS[REVERT_RHO].format(rho_a, rho_r + drho)
            if why:
                self.reverted[run] = REVERTED.format(why)
                return p_rigid, self.reverted[run], rigid
        if not isinstance(target, HylosError) and isinstance(crit[k], HylosError):
            target = crit[k]
        if isinstance(target, HylosError):
            return p_rigid, REASONS[TARGET_UNREACHABLE].format(target), rigid
        buried = buried_joints(v, target[0], target[1], target[2], plane)
        if buried:  # a knee through the ground: no vehicle takes it (hylos.posture.ground_check)
            return p_rigid, REASONS[BURIED].format(buried_text(buried)), rigid
        if self._steered:  # a steering axis near the ground: Eq. 19 cannot steer it
            tilted = tilted_steering(
                v, self._chain(target[0]).joint_axis, target[2],
                self._nominal_chain.joint_axis, R_r, normal, self.max_steer_tilt,
            )  # fmt: skip
            if tilted:
                why = tilted_text(tilted, self.max_steer_tilt)
                return p_rigid, REASONS[TILTED].format(why), rigid
        m_t, rho_t = crit[k]
        if m_t < m_r - self.margin_tolerance:
            return p_rigid, REASONS[TARGET_MARGIN].format(m_t, m_r), rigid
        if rho_t > rho_r + self.rho_tolerance:
            return p_rigid, REASONS[TARGET_RHO].format(rho_t, rho_r), rigid
        p_use = np.array(p_star, dtype=float)
        z = target[3]
        if abs(z - p_use[Z_G]) > 1e-12:
            self.adapted_ticks += 1
            self._z_last[run] = z
            p_use[Z_G] = z
        else:
            self._z_last.pop(run, None)
        self.adopted.add(run)
        return p_use, "", target[0]

    def __call__(self, inp: TargetInput) -> np.ndarray:
        p_star = np.array(self.target(inp), dtype=float)
        flat = p_star.reshape(-1, p_star.shape[-1])
        n = self.vehicle.n_legs
        r = np.asarray(inp.contact.r, dtype=float).reshape(-1, n, 3)
        batch = inp.p.shape[:-1]
        pitch = np.broadcast_to(np.asarray(inp.pitch, dtype=float), batch).reshape(-1)
        roll = np.broadcast_to(np.asarray(inp.roll, dtype=float), batch).reshape(-1)
        q = np.asarray(inp.q, dtype=float).reshape((-1,) + self.vehicle.q_nominal.shape)
        configuration = q.copy()
        self.reference = {}
        judge = self._judge
        if self.fast:  # the same decisions by one compiled call (hylos.control.guard_judge_jit)
            from hylos.control.guard_judge import compiled_judge

            judge = compiled_judge(self) or judge
        for b in range(flat.shape[0]):
            self.ticks += 1
            p_use, reason, configuration[b] = judge(
                flat[b], q[b], r[b], float(pitch[b]), float(roll[b]), b
            )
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
            flat[b] = p_use  # the rigid posture, or the target (its clearance adapted)
        self.configuration = configuration.reshape(batch + self.vehicle.q_nominal.shape)
        return flat.reshape(p_star.shape)
