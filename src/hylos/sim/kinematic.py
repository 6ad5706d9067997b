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
   (:mod:`hylos.sim.kinematic_jit`). A vehicle with passive joints (rocker, bogie,
   oscillating axle) solves their angles in the same step, every wheel on the ground
   (:mod:`hylos.sim.passive_settle`; NumPy path);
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
engine for studies (modules: this one holds the configuration and the run loops,
:mod:`hylos.sim.kinematic_step` one NumPy step, :mod:`hylos.sim.kinematic_log` the records and
the logged criteria, :mod:`hylos.sim.kinematic_compiled_run` drives the compiled loop of
:mod:`hylos.sim.kinematic_jit`); it ignores inertia (no tip-over dynamics: a negative margin
is reported, the run goes on).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from hylos.control.controller import ControlCommand, PostureController, SensorReading
from hylos.errors import InvalidParameterError, SimulationError
from hylos.geometry.rotations import platform_to_world
from hylos.limits import check_run_size
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.vehicle import STEERING, Vehicle
from hylos.posture.placement import attitude_on_normal
from hylos.sim.kinematic_compiled_run import CompiledRunLoop
from hylos.sim.kinematic_log import (  # noqa: F401 - quasi_static_criteria: re-exported
    _RECORDED,
    KinematicLog,
    quasi_static_criteria,
)
from hylos.sim.kinematic_step import (  # noqa: F401 - _solve_sym3: tests use it here
    KinematicStep,
    _Contacts,
    _HylosStepChain,
    _solve_sym3,
    _State,
    _StepChain,
)
from hylos.sim.log import SimLog
from hylos.sim.normal_error import BatchNormalErrors
from hylos.sim.passive_settle import PassiveJoints
from hylos.terrain.base import MAX_COORDINATE, Terrain
from hylos.terrain.jit import _OFF_RECORD, HEIGHTFIELD, raise_if_off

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


class KinematicSimulator(KinematicStep, KinematicLog, CompiledRunLoop):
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
        self._passive = PassiveJoints.of(vehicle)  # settled by the support (passive_settle)
        self._compiled = self._compiled_steps()

    def _compiled_steps(self) -> tuple | None:
        """(constant inputs, terrain spec, compiled kernels) when the run can go compiled (a
        plane, profile or heightfield terrain; Hylos' closed form or any vehicle whose legs are
        a tree of hinges and slides, :mod:`hylos.model.kinematic_tree`; hylos.sim.kinematic_jit),
        else None. Built once per (vehicle, terrain, config) objects: a run with the same ones
        reuses them (~0.1 ms per run)."""
        key = (self.vehicle, self.terrain, self.config)
        cached = getattr(self, "_compiled_for", None)
        if cached is not None and all(a is b for a, b in zip(cached[0], key, strict=True)):
            spec = cached[1][
                1
            ]  # the same objects: the same inputs (a run's first call builds them)
            if spec[0] == HEIGHTFIELD:
                spec[1][_OFF_RECORD] = 0.0  # a fresh off-grid record (hylos.terrain.jit)
            return cached[1]
        compiled = self._build_compiled_steps()
        self._compiled_for = (key, compiled) if compiled is not None else None
        return compiled

    def _build_compiled_steps(self) -> tuple | None:
        """:meth:`_compiled_steps` built anew."""
        from hylos.model.kinematic_tree import kinematic_tree
        from hylos.sim.kinematic_jit import compiled_kernels, terrain_spec

        v = self.vehicle
        n = v.n_legs
        spec = terrain_spec(self.terrain)
        if spec is None or self._passive is not None:  # passive joints: the NumPy support
            return None
        no_int, no_float = np.zeros((0, 3), dtype=np.int64), np.zeros((0, 7))
        if type(v) is HylosClosedForm:
            ch = self._chain_numpy
            chain = (0, np.ascontiguousarray(ch.M), np.ascontiguousarray(ch.hinge, dtype=float))
            chain += (float(ch.leg_mass), float(ch.total), no_int, np.zeros((0, 17)), no_int)
            chain += (no_float, np.zeros((0, 3), dtype=np.int64))
            total = float(ch.total)
        else:
            tree = kinematic_tree(v)
            if tree is None:
                return None
            chain = (1, np.zeros((n, 5, 15)), np.zeros((n, 3)), 0.0, 0.0, *tree[:4])
            chain += (spin_free_wheels(tree),)
            total = float(tree[1][0, 16])
        kernels = compiled_kernels()
        if kernels is None:
            return None
        # C-contiguous writable copies: the same argument types for every vehicle (one compile)
        chain = tuple(np.array(a, order="C") if isinstance(a, np.ndarray) else a for a in chain)
        legs = np.arange(n)
        has = self._steer.any(axis=-1)
        slot = np.where(has, self._steer_slot, -1).astype(np.int64)
        rate = np.where(has, v.qdot_max[legs, self._steer_slot], 0.0)
        consts = {
            "chain": chain,
            "rw": np.array(self._rw, dtype=float, order="C"),
            "steer_rate": np.ascontiguousarray(rate, dtype=float),
            "steer_slot": slot,
            "slide": self._slide_mask(),
            "q_lower": np.array(v.q_lower, dtype=float, order="C"),
            "q_upper": np.array(v.q_upper, dtype=float, order="C"),
            "tol": float(self.config.contact_tolerance),
            "paper": self.config.contact_model == "paper",
            "total": total,
        }
        return consts, spec, kernels

    def _slide_mask(self) -> np.ndarray:
        """(n, k) bool: which joints are slides (computed once: a chain costs ~1 ms)."""
        if getattr(self, "_slide", None) is None:
            v = self.vehicle
            self._slide = np.ascontiguousarray(v.chain(v.q_nominal).joint_is_slide, dtype=bool)
        return self._slide

    def _placement_chain(self, q: np.ndarray):
        """The chain of :meth:`initial_state` (wheel centres, axes, COM): compiled
        (``kinematic_jit.chain_batch``) when the run goes compiled, else the vehicle's."""
        if self._compiled is None:
            return self.vehicle.chain(q)
        B, n, k = q.shape
        out = [np.empty((B, n, 3)), np.empty((B, n, 3)), np.empty((B, n, k, 3))]
        out += [np.empty((B, n, k, 3)), np.empty((B, 3))]
        self._compiled[2]["chain_batch"](np.ascontiguousarray(q), self._compiled[0]["chain"], *out)
        mass = float(self._compiled[0]["total"])
        return _StepChain(out[0], out[1], out[2], out[3], self._slide_mask(), out[4], mass)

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
        if (
            self._compiled is not None
            and "place_initial" in self._compiled[2]
            and np.all(np.abs(xy) <= MAX_COORDINATE)  # else the terrain's query says what is wrong
        ):
            return self._place_initial_compiled(xy, yaw, q)
        pitch, roll = attitude_on_normal(self.terrain.normal(xy), yaw)
        R = platform_to_world(yaw, pitch, roll)
        chain = self._placement_chain(q)
        depth = np.einsum("bij,bnj->bni", R, chain.wheel_center)[..., 2].mean(axis=-1)
        z = self.terrain.height(xy) - depth + self._rw.mean()
        s = _State(q=q, pos=np.column_stack([xy, z]), yaw=yaw, pitch=pitch, roll=roll)
        if self._compiled is not None and "place_batch" in self._compiled[2]:
            return self._place_compiled(s, chain, R)
        for _ in range(30):
            contact, R = self._contacts(s, chain)
            delta, _, _ = self._support(s, chain, contact, R)
            if self._passive is not None:
                s.q = self._passive.apply(s.q, delta[:, 3:])
                chain = v.chain(s.q)
            s.pos[:, 2] += delta[:, 0]
            s.pitch = s.pitch + delta[:, 1]
            s.roll = s.roll + delta[:, 2]
            if np.max(np.abs(delta)) < 1e-13:
                break
        return s

    def _place_initial_compiled(self, xy: np.ndarray, yaw: np.ndarray, q: np.ndarray) -> _State:
        """:meth:`initial_state` in one compiled call (``kinematic_jit_loop.place_initial``: the
        same attitude, height, warm start and placement rounds as the NumPy lines)."""
        consts, spec, kernels = self._compiled
        B, n_w, k = q.shape
        paper = bool(consts["paper"])
        pos, pitch, roll, last = np.empty((B, 3)), np.empty(B), np.empty(B), np.empty((B, n_w, 3))
        chain = [np.empty((B, n_w, 3)), np.empty((B, n_w, 3)), np.empty((B, n_w, k, 3))]
        chain += [np.empty((B, n_w, k, 3)), np.empty((B, 3))]
        out = [np.empty((B, 3, 3))] + [np.empty((B, n_w, 3)) for _ in range(2)]
        out += [np.empty((B, n_w)), np.empty((B, n_w, 3)), np.empty((B, n_w, 3))]
        out += [np.empty((B, 3)), np.empty((B, n_w)), np.empty((B, n_w))]
        kernels["place_initial"](
            np.ascontiguousarray(xy, dtype=float), yaw, np.ascontiguousarray(q, dtype=float),
            consts["chain"], consts["rw"], paper, *spec, float(consts["tol"]), 30,
            pos, pitch, roll, last, *chain, *out,
        )  # fmt: skip
        raise_if_off(self.terrain, spec)
        if not paper:
            self._last_normal = last
        return _State(q=q, pos=pos, yaw=yaw, pitch=pitch, roll=roll)

    def _place_compiled(self, s: _State, chain, R: np.ndarray) -> _State:
        """The placement loop of :meth:`initial_state` in one compiled call
        (``kinematic_jit_loop.place_batch``, the same rounds), warm-started like the NumPy
        loop's first round (exact model: the normals below the wheel centres)."""
        consts, spec, kernels = self._compiled
        B, n_w = s.pos.shape[0], self.vehicle.n_legs
        paper = bool(consts["paper"])
        if paper:
            last = np.zeros((B, n_w, 3))
        else:
            center = s.pos[:, None, :] + np.einsum("bij,bnj->bni", R, chain.wheel_center)
            last = np.ascontiguousarray(self.terrain.normal(center), dtype=float)
        pos, yaw, pitch, roll = (
            np.array(a, dtype=float) for a in (s.pos, s.yaw, s.pitch, s.roll)
        )  # fmt: skip
        out = [np.empty((B, 3, 3))] + [np.empty((B, n_w, 3)) for _ in range(2)]
        out += [np.empty((B, n_w)), np.empty((B, n_w, 3)), np.empty((B, n_w, 3))]
        out += [np.empty((B, 3)), np.empty((B, n_w)), np.empty((B, n_w))]
        kernels["place_batch"](
            pos, yaw, pitch, roll, np.ascontiguousarray(chain.wheel_center, dtype=float),
            np.ascontiguousarray(chain.wheel_axis, dtype=float),
            np.ascontiguousarray(chain.com, dtype=float), last, consts["rw"], paper, *spec,
            float(consts["tol"]), 30, *out,
        )  # fmt: skip
        raise_if_off(self.terrain, spec)
        if not paper:
            self._last_normal = last
        return _State(q=s.q, pos=pos, yaw=yaw, pitch=pitch, roll=roll)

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
                    q=s.q if self._passive is None else self._passive.apply(s.q, delta[:, 3:]),
                    pos=s.pos + np.column_stack([np.zeros((B, 2)), delta[:, 0]]),
                    yaw=s.yaw,
                    pitch=s.pitch + delta[:, 1],
                    roll=s.roll + delta[:, 2],
                )
                if self._passive is not None:  # the settled passive joints' chain
                    chain = self._chain(s_log.q)
                c_log, _ = self._contacts(s_log, chain)  # the chain of s_log.q
                self._record(rec, t, s_log, c_log, in_contact, pred, qdot, cmd)
            s = s_new
            if not np.isfinite(s.pos).all():
                raise SimulationError(
                    f"the kinematic simulation diverged at t = {t:.3f} s (non-finite pose); "
                    "check the terrain and the commands"
                )
        logs = self._finish(rec, B, dict(meta or {}, heading_gain=heading_gain), wall0)
        return logs


def spin_free_wheels(tree: tuple) -> np.ndarray:
    """The tree's ``wheel`` (n, 2) (:func:`hylos.model.kinematic_tree.kinematic_tree`) with a
    third column: 1 where the leg's chain (wheel centre and axis, joint axes and anchors, centre
    of mass) does not depend on its wheel joint, so that the compiled loop recomputes it only
    when another joint moved (``kinematic_jit_batch.chain_moved``): the wheel joint a hinge,
    the last joint of its body, that body a leaf whose origin and centre of mass lie on the
    joint's axis (within 1e-12 m; rotating a point on the axis about it leaves it in place)."""
    t_i, t_f, j_i, j_f, wheel = tree
    out = np.zeros((wheel.shape[0], 3), dtype=np.int64)
    out[:, :2] = wheel
    parents = set(int(p) for p in t_i[1:, 0])
    for i, (wb, slot) in enumerate(wheel):
        first, count = int(t_i[wb, 1]), int(t_i[wb, 2])
        jj = first + count - 1
        if count < 1 or j_i[jj, 0] != 0 or j_i[jj, 1] != i or j_i[jj, 2] != slot:
            continue  # HINGE = 0 (kinematic_tree); the wheel joint is not the body's last
        if int(wb) in parents:
            continue  # the wheel body carries other bodies
        a, p = j_f[jj, 0:3] / np.linalg.norm(j_f[jj, 0:3]), j_f[jj, 3:6]
        on_axis = all(
            np.linalg.norm(np.cross(x - p, a)) <= 1e-12 for x in (np.zeros(3), t_f[wb, 13:16])
        )
        out[i, 2] = int(on_axis)
    return out


def replace_config(config: KinematicConfig, **kwargs: Any) -> KinematicConfig:
    """A copy of ``config`` with some fields changed (validated)."""
    return replace(config, **kwargs)
