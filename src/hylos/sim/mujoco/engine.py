"""The dynamic engine: a wheel-legged vehicle on a terrain in MuJoCo, with Hylos-like actuators,
simulated sensors, the posture controller in the loop, safety checks, faults and video.

Building (:func:`~hylos.sim.mujoco.model_build.build_simulation_model`): the vehicle's MJCF (e.g.
:func:`hylos.model.mjcf_hylos.hylos_mjcf`) is parsed into an ``MjSpec``; the terrain replaces
the flat ground (:mod:`hylos.sim.mujoco.terrain`); actuators become Hylos-like servos and the
contact/solver settings of :mod:`hylos.sim.mujoco.settings` are applied; every wheel gets a
MuJoCo ``contact`` sensor (net force, world frame) and, by default, a *sphere* collision geom of
the wheel radius (``wheel_collision="sphere"``; the model's own cylinder becomes visual only).
A sphere touches a surface straight below its centre along the normal, as the zero-width disk of
the kinetostatic model does when the wheel plane contains the normal: with the 3 cm cylinder the
support would jump to the tyre's outer edge as soon as the platform rolls, moving the side-slope
tip-over angle of the nominal Hylos from 35.1 to about 37.8 deg. ``"cylinder"`` keeps the model's
geometry.

Actuators (as on Hylos): hip and knee take a joint *rate* command [rad/s], limited to the speed
limit, and hold position under load (``intvelocity``); steering takes an angle (position servo);
wheels take a rate (``intvelocity`` rate servo, so a zero command brakes).

Sensors: a two-axis inclinometer (roll and pitch of the platform relative to gravity, with
white noise and a bias; seeded), joint encoders (optionally quantised), and per-wheel contact
forces (the contact sensors, read as one array: no Python loop over contacts). For the log,
frame sensors copy the wheel and platform frames and the vehicle's centre of mass into the
same sensordata row, in the same forward pass. The readings of the state (sensors, contacts,
the true margin) are :mod:`hylos.sim.mujoco.state_readings`'.

Loop (:class:`MujocoSimulation`): physics at ``timestep`` (2 ms), log samples at ``log_rate``,
the controller at its rate (10 Hz) on the simulated sensors. The physics between two events
(control tick, video frame, end) is one ``mujoco.rollout`` call on the simulation's own
mjData, which records every step's state and sensordata in C and leaves mjData exactly where
``mj_step(..., nstep=k)`` would (bitwise, warm start included); the log samples inside the
stretch, their roll/pitch limit check and the wheel-load sums of the default filter
(``SensorConfig.wheel_load_filter = "mean"``: the controller gets the contact sensors' mean
over the control period) are then read from those rows. Python runs once per control period.

Safety: a run ends cleanly, with the reason, when the true stability margin m_s (Eq. 10, from
the true contact points and centre of mass) stays below 0 for ``tipover_hold`` seconds, or when
|roll| or |pitch| passes its limit. MuJoCo's divergence warnings (bad qacc/qpos/qvel) raise
:class:`~hylos.errors.SimulationError` (MuJoCo would otherwise reset the state silently).

Faults (:class:`FaultConfig`): inclinometer noise/bias, a leg actuator stuck or slowed, a hole
in the terrain (a wheel losing contact), a payload mass offset; each run records the list.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import mujoco.rollout
import numpy as np

from hylos.errors import InvalidParameterError, SimulationError, UnreachablePostureError
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, Vehicle
from hylos.posture.placement import Pose, rest_on_terrain, settle_on_terrain
from hylos.sim.margin_jit import compiled_margin
from hylos.sim.mujoco.config import SimConfig
from hylos.sim.mujoco.controllers import Controller, make_controller
from hylos.sim.mujoco.model_build import build_simulation_model
from hylos.sim.mujoco.result import SimResult
from hylos.sim.mujoco.state_readings import StateReadings
from hylos.sim.mujoco.video import VideoConfig
from hylos.terrain.base import Terrain
from hylos.terrain.heightfield import HeightfieldTerrain, with_hole

_DIVERGENCE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
_DIV0, _DIV1, _DIV2 = (int(k) for k in _DIVERGENCE)
_CAPACITY = (mujoco.mjtWarning.mjWARN_CONTACTFULL, mujoco.mjtWarning.mjWARN_CNSTRFULL)


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


class MujocoSimulation(StateReadings):
    """A vehicle on a terrain in MuJoCo, ready to :meth:`run`.

    Parameters
    ----------
    vehicle : the kinematic model (names, roles, limits, wheel radii); the controller uses it.
    xml : the vehicle's MJCF.
    terrain : a HeightfieldTerrain or PlaneTerrain (the same object serves the analysis).
    config : run settings.
    controller : a :class:`Controller`, or a mode name ("none", "suboptimal", "optimal").
    platform_body : name of the platform body in the MJCF; default: the vehicle's
        (:func:`~hylos.sim.mujoco.model_build.platform_body_name`, e.g. a URDF's ``base_link``).

    The vehicle's nominal posture, and the initial joint values of every run, must lie within
    the joint limits (the vehicle's and the MJCF's): MuJoCo would push a joint outside them back
    to the limit in the first steps; :class:`~hylos.errors.UnreachablePostureError` instead.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        xml: str,
        terrain: Terrain,
        config: SimConfig | None = None,
        controller: Controller | str = "none",
        *,
        platform_body: str | None = None,
    ) -> None:
        self.config = cfg = config if config is not None else SimConfig()
        self.vehicle = vehicle
        faults = cfg.faults
        if faults.hole is not None:
            if not isinstance(terrain, HeightfieldTerrain):
                raise InvalidParameterError(
                    "the 'hole' fault needs a heightfield terrain; sample the terrain with "
                    "HeightfieldTerrain.from_terrain(terrain, extent, cell) first"
                )
            x, y, r, d = faults.hole
            terrain = with_hole(terrain, (x, y), r, d)
        self.terrain = terrain
        all_joints = {n for leg in vehicle.joint_names for n in leg}
        for j in list(faults.stuck_joints) + [j for j, _ in faults.slowed_joints]:
            if j not in all_joints:
                raise InvalidParameterError(
                    f"fault on joint {j!r}: no such joint; joints are "
                    f"{', '.join(sorted(all_joints))}"
                )
        for j, f in faults.slowed_joints:
            if not 0 < f < 1:
                raise InvalidParameterError(f"slowed joint {j!r}: factor {f} must be in (0, 1)")
        self.model, self.map, self.spec = build_simulation_model(
            vehicle,
            xml,
            terrain,
            platform_body=platform_body,
            contact=cfg.contact,
            actuators=cfg.actuators,
            wheel_collision=cfg.wheel_collision,
            faults=faults,
            tyre=cfg.tyre,
            actuator_source=cfg.actuator_source,
            wheel_torque_limit=cfg.wheel_drive.torque_limit if cfg.wheel_drive.torque else None,
        )
        self.data = mujoco.MjData(self.model)
        self.controller: Controller = (
            make_controller(controller, vehicle, rate_hz=cfg.control_rate)
            if isinstance(controller, str)
            else controller
        )
        self.rng = np.random.default_rng(cfg.seed)
        flat = {n: (i, j) for i, leg in enumerate(vehicle.joint_names) for j, n in enumerate(leg)}
        self._stuck = np.zeros(vehicle.joint_roles.shape, dtype=bool)
        for n in faults.stuck_joints:
            self._stuck[flat[n]] = True
        self._slow = np.ones(vehicle.joint_roles.shape)
        for n, f in faults.slowed_joints:
            self._slow[flat[n]] = f
        self._cycle = np.array(vehicle.support_cycle, dtype=int)
        self._force_idx = (self.map.force_sensor_adr[:, None] + np.arange(1, 4)).ravel()
        self._cycle_next = np.roll(self._cycle, -1)
        self._wheel_radius = np.ascontiguousarray(vehicle.wheel_radius, dtype=float)
        self._margin_kernel = compiled_margin()  # compiled or loaded now, not inside a run
        self._faulty_actuators = bool(faults.stuck_joints or faults.slowed_joints)
        self._valid = self.map.joint_qpos >= 0
        self._warn_counts = None
        self._roller = None  # mujoco.rollout.Rollout, made on first use
        self._rollout_buffers: dict = {}
        #: where qpos sits in an mjSTATE_FULLPHYSICS state vector (after the time)
        self._state_qpos = slice(
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_TIME),
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_TIME) + self.model.nq,
        )
        self._resets = 0
        self._normals_key: tuple | None = None
        act = self.map.actuator
        self._rate = vehicle.role_mask(POSTURE) | vehicle.role_mask(WHEEL)
        self._rate_lim = np.where(self._rate, vehicle.qdot_max, np.inf)
        self._steer_act = vehicle.role_mask(STEERING) & (act >= 0)
        self._has_act = act >= 0
        self._wheel_law = None
        if cfg.wheel_drive.torque:  # the wheels get torques from the law, not rate commands
            self._setup_wheel_torque(vehicle, act)
        self._act_ids = act[self._has_act]
        self._qpos_valid = self.map.joint_qpos[self._valid]
        self._mass = float(np.sum(self.model.body_mass[self.map.root_body :]))
        self.pose0: Pose | None = None
        self.check_within_limits(vehicle.q_nominal, "nominal posture")
        #: initial clearance of the wheels along the platform z axis [m] (0: touching)
        self._lift = 0.0
        #: tests only: step one physics step per call, log from mjData at each sample and sum
        #: the wheel-load sensors by fancy indexing (the loop before the rollout stretches and
        #: the contiguous-view sums), as a reference
        self._reference_loop = False

    def _setup_wheel_torque(self, vehicle: Vehicle, act: np.ndarray) -> None:
        """The torque drive's law and motors (:mod:`hylos.sim.mujoco.wheel_torque`)."""
        from hylos.sim.mujoco.wheel_torque import WheelTorqueLaw, wheel_slots

        m, cfg = self.model, self.config
        slots = wheel_slots(vehicle)
        legs = np.arange(vehicle.n_legs)
        self._wheel_slots = slots
        self._wheel_act = act[legs, slots]
        if np.any(self._wheel_act < 0):
            raise InvalidParameterError("wheel_drive = 'torque': a wheel joint has no motor")
        self._wheel_gear = np.array(m.actuator_gear[self._wheel_act, 0], dtype=float)
        self._has_act = self._has_act & ~vehicle.role_mask(WHEEL)
        # m_eff: the vehicle's mass plus the wheels' rotor inertia (armature included) over r^2
        dofs = self.map.joint_dof[legs, slots]
        rotor = float(np.sum(m.dof_M0[dofs] / np.asarray(vehicle.wheel_radius) ** 2))
        mass = float(np.sum(m.body_mass[self.map.root_body :]))
        self._wheel_law = WheelTorqueLaw(
            vehicle, cfg.wheel_drive, 1.0 / cfg.control_rate, mass + rotor
        )

    def apply_wheel_torques(self, tau: np.ndarray) -> None:
        """Send wheel torques (n_legs,) [N m] to the wheel motors (divided by their gear)."""
        tau = np.asarray(tau, dtype=float)
        if not np.all(np.isfinite(tau)):
            raise SimulationError("a wheel torque is not finite")  # the law never does this
        self.data.ctrl[self._wheel_act] = tau / self._wheel_gear

    # --- state --------------------------------------------------------------------------------
    def reset(self, q0: np.ndarray | None = None) -> Pose:
        """Place the vehicle (joint values q0, default nominal) on the terrain at rest."""
        v, cfg, m, d = self.vehicle, self.config, self.model, self.data
        q0 = v.q_nominal if q0 is None else v.check_q(q0)
        self.check_within_limits(q0, "initial configuration")
        self._resets += 1
        #: [m] per wheel, its height above the ground at the start (0: touching); not all 0
        #: where the wheels cannot all touch at q0 (rough ground under a rigid vehicle): the
        #: vehicle is then dropped onto the wheels that carry it (rest_on_terrain)
        self.start_gaps = np.zeros(v.n_legs)
        if v.passive_groups:  # the passive joints settle with the wheels on the ground
            q0, pose = settle_on_terrain(v, q0, self.terrain, cfg.start_xy, cfg.yaw)
        else:
            pose, self.start_gaps = rest_on_terrain(v, q0, self.terrain, cfg.start_xy, cfg.yaw)
        mujoco.mj_resetData(m, d)
        fq = self.map.free_qpos
        R = pose.rotation
        qa = self.map.joint_qpos
        d.qpos[qa[self._valid]] = q0[self._valid]
        # the platform body frame is the platform frame (origin G), wheels touching the ground;
        # the free joint moves the root body, which may sit elsewhere (REP-105: base_footprint)
        p_root, R_root = self._root_pose(pose.position, R)
        d.qpos[fq : fq + 3] = p_root + self._lift * R[..., :, 2]
        d.qpos[fq + 3 : fq + 7] = _quat_from_matrix(R_root)
        for a in range(m.nu):
            adr = m.actuator_actadr[a]
            if adr >= 0 and m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                d.act[adr] = d.qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]]
        act = self.map.actuator
        steer = v.role_mask(STEERING) & (act >= 0)
        d.ctrl[act[steer]] = q0[steer]
        mujoco.mj_forward(m, d)
        self.pose0 = pose
        self._normals_key = None
        return pose

    def _root_pose(self, p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the root body that put the platform body at (p, R) [m],
        world, at the joint values in ``data.qpos`` (the root itself when it is the platform)."""
        mp, m, d = self.map, self.model, self.data
        if mp.platform_body == mp.root_body:
            return p, R
        fq = mp.free_qpos
        d.qpos[fq : fq + 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        mujoco.mj_kinematics(m, d)
        R_rp = d.xmat[mp.platform_body].reshape(3, 3)  # the platform in the root frame
        p_rp = d.xpos[mp.platform_body].copy()
        R_root = R @ R_rp.T
        return p - R_root @ p_rp, R_root

    def check_within_limits(self, q: np.ndarray, what: str) -> None:
        """Raise :class:`~hylos.errors.UnreachablePostureError` if a joint of ``q`` (n_legs,
        n_joints) is outside its limits: the vehicle's and the compiled model's (the tighter)."""
        v, m = self.vehicle, self.model
        for i, j in np.argwhere(self._valid):
            k = int(m.dof_jntid[self.map.joint_dof[i, j]])
            lo, hi = float(v.q_lower[i, j]), float(v.q_upper[i, j])
            if m.jnt_limited[k]:
                lo, hi = max(lo, float(m.jnt_range[k, 0])), min(hi, float(m.jnt_range[k, 1]))
            value = float(q[i, j])
            if lo - 1e-9 <= value <= hi + 1e-9:
                continue
            if m.jnt_type[k] == mujoco.mjtJoint.mjJNT_SLIDE:
                text = f"{value:.4f} m outside its limits [{lo:.4f}, {hi:.4f}] m"
            else:
                text = (
                    f"{value:.4f} rad ({math.degrees(value):.2f} deg) outside its limits "
                    f"[{lo:.4f}, {hi:.4f}] rad"
                )
            raise UnreachablePostureError(
                f"{what} of {v.name!r}: leg {v.leg_names[i]} joint {v.joint_names[i][j]!r} = "
                f"{text}; MuJoCo would push it to the limit. Give joint values within the limits"
            )

    def _apply_command(self, cmd: np.ndarray, faults_on: bool) -> None:
        d = self.data
        cmd = np.array(cmd, dtype=float)
        if cmd.shape != self._rate.shape or not np.all(np.isfinite(cmd[self._valid])):
            raise SimulationError(
                f"controller {self.controller.name!r} returned a command of shape {cmd.shape} "
                f"or with NaN; expected finite values of shape {self._rate.shape}"
            )
        lim = self._rate_lim
        if faults_on and (self._faulty_actuators):
            cmd = np.where(self._rate, cmd * self._slow, cmd)
            lim = lim * self._slow
            cmd[self._stuck & self._rate] = 0.0
            stuck_steer = self._stuck & self._steer_act
            if np.any(stuck_steer):
                cmd[stuck_steer] = d.qpos[self.map.joint_qpos[stuck_steer]]
        np.clip(cmd, -lim, lim, out=cmd)
        d.ctrl[self._act_ids] = cmd[self._has_act]

    def _prepare_rollout(self, max_steps: int) -> None:
        """Buffers for :meth:`_rollout` stretches of up to ``max_steps`` physics steps."""
        m = self.model
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        ns = mujoco.mj_stateSize(m, full)
        b = self._rollout_buffers
        if b.get("max_steps", 0) < max_steps or b.get("nstate") != ns:
            b.update(
                max_steps=max_steps,
                nstate=ns,
                state0=np.empty((1, ns)),
                warmstart0=np.empty((1, m.nv)),
                control=np.empty((1, max_steps, m.nu)),
                state=np.empty((1, max_steps, ns)),
                sensordata=np.empty((1, max_steps, m.nsensordata)),
                # the wheel-load sums (run loop): the contiguous block of the force sensors
                acc=np.empty((max_steps + 1, int(np.ptp(self._force_idx)) + 1)),
            )
        if self._roller is None:
            self._roller = mujoco.rollout.Rollout(nthread=0)  # on this thread, no pool

    def _rollout(
        self, nstep: int, span: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Advance ``nstep`` physics steps under the current ``ctrl`` with one
        ``mujoco.rollout`` call, on this simulation's own mjData (so it ends exactly where
        ``mj_step(..., nstep)`` would: same state and warm start, bitwise).

        Returns (states (nstep, nstate) as mjSTATE_FULLPHYSICS after each step, sensordata
        (nstep, nsensordata) of each step), views valid until the next call; ``None`` if MuJoCo
        raised a capacity warning (the rollout stops at any warning): the state is then put back
        and the caller steps the stretch itself. A divergence raises :class:`SimulationError`.
        """
        m, d, b = self.model, self.data, self._rollout_buffers
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        state0, warm0 = b["state0"], b["warmstart0"]
        mujoco.mj_getState(m, d, state0[0], full)
        warm0[0] = d.qacc_warmstart
        control = b["control"][:, :nstep]
        control[0] = d.ctrl
        states = b["state"][:, :nstep]
        sens = b["sensordata"][:, :nstep]
        counts = self._warnings_view()
        saved = counts.copy()
        if saved.any():
            self._check_warnings(span)  # flagged since the last stretch
        self._roller.rollout(
            [m],
            [d],
            state0,
            control,
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            skip_checks=True,
            nstep=nstep,
            initial_warmstart=warm0,
            state=states,
            sensordata=sens,
        )
        # the rollout clears mjData's warning counters before it starts: add the run's back
        fresh = counts.copy()
        counts[:] = saved + fresh
        if fresh.any():
            self._check_warnings(span)  # a divergence raises
            mujoco.mj_setState(m, d, state0[0], full)  # a capacity warning: undo the stretch
            d.qacc_warmstart[:] = warm0[0]
            counts[:] = saved
            return None
        if not np.isfinite(states).all():
            raise SimulationError(
                f"MuJoCo state is not finite between t = {span[0]:.4f} and {span[1]:.4f} s"
            )
        return states[0], sens[0]

    def _warnings_view(self) -> np.ndarray:
        """mjData's warning counters (a live view)."""
        if self._warn_counts is None:
            self._warn_counts = self.data.warning.number
        return self._warn_counts

    def _check_warnings(self, span: tuple[float, float] | None = None) -> None:
        """Raise :class:`SimulationError` if MuJoCo reported a divergence in the last chunk.

        ``span`` = (start, end) [s] of that chunk on the run's clock (MuJoCo resets the state,
        time included, when it diverges, so ``data.time`` no longer says when it happened).
        """
        counts = self._warnings_view()
        if not (counts[_DIV0] or counts[_DIV1] or counts[_DIV2]):
            return
        w = self.data.warning
        for kind in _DIVERGENCE:
            if w[kind].number > 0:
                when = (
                    f"between t = {span[0]:.4f} and {span[1]:.4f} s"
                    if span is not None
                    else f"at t = {self.data.time:.4f} s"
                )
                raise SimulationError(
                    f"MuJoCo diverged {when} "
                    f"({mujoco.mjtWarning(kind).name} at DOF {w[kind].lastinfo}); "
                    "reduce the time step or the contact stiffness, or check the model"
                )

    # --- running ------------------------------------------------------------------------------
    def run(
        self,
        *,
        video: VideoConfig | None = None,
        progress: Callable[[float, float], None] | None = None,
        gravity_tilt: Callable[[float], tuple[float, float]] | None = None,
        q0: np.ndarray | None = None,
    ) -> SimResult:
        """Run ``config.duration`` seconds after a braked settling period.

        Parameters
        ----------
        video : write a headless MP4.
        progress : called with (t, duration) at every control instant.
        gravity_tilt : t -> (slope, downhill azimuth) [rad]: tilt gravity instead of the terrain
            (a tilting table: on flat ground equivalent to a planar slope), evaluated at the
            control rate; ``None`` keeps gravity vertical.
        q0 : initial joint values (default nominal).
        """
        from hylos.sim.mujoco.run_loop import run_simulation

        return run_simulation(
            self, video=video, progress=progress, gravity_tilt=gravity_tilt, q0=q0
        )


def simulate(
    vehicle: Vehicle,
    xml: str,
    terrain: Terrain,
    config: SimConfig | None = None,
    controller: Controller | str = "none",
    **run_kwargs,
) -> SimResult:
    """Build a :class:`MujocoSimulation` and run it once (convenience)."""
    return MujocoSimulation(vehicle, xml, terrain, config, controller).run(**run_kwargs)


def hylos_simulation(
    terrain: Terrain,
    config: SimConfig | None = None,
    controller: Controller | str = "none",
    params=None,
) -> MujocoSimulation:
    """Hylos (closed-form kinematics for the controller, generated MJCF for MuJoCo)."""
    from hylos.model.hylos_closed_form import HylosClosedForm
    from hylos.model.mjcf_hylos import hylos_mjcf
    from hylos.model.params import HylosParams

    p = params if params is not None else HylosParams()
    return MujocoSimulation(HylosClosedForm(p), hylos_mjcf(p), terrain, config, controller)
