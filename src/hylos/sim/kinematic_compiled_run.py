"""The kinematic simulator's run loop on the compiled path: inputs, calls, hand-back.

:class:`CompiledRunLoop` is a mixin of :class:`hylos.sim.kinematic.KinematicSimulator`: its
``_run_periods`` runs ``KinematicSimulator.run_batch``'s loop with the compiled kernels of
:mod:`hylos.sim.kinematic_jit` (the whole loop in ``kinematic_jit_loop.run_full`` while the
controller's compiled tick applies, else a control period per call around
``PostureController.step``), the same operations in the same order as the NumPy loop, and
returns the recorded channels for ``_finish``.
"""

from __future__ import annotations

import numpy as np

from hylos.control.controller import SensorReading
from hylos.control.guard import GuardedTarget
from hylos.errors import SimulationError
from hylos.kinetostatics.statics import GRAVITY
from hylos.sim import kinematic_guard_sync as guard_sync
from hylos.terrain.jit import raise_if_off


class CompiledRunLoop:
    """The compiled run loop of :class:`~hylos.sim.kinematic.KinematicSimulator` (a mixin: it
    reads the simulator's ``_compiled``, config, controller and normal-error meters)."""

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
        full = self._full_loop_inputs(B, sense, v_t, heading, heading_gain, n_ticks)
        # the normals of the compiled ticks (used, true; NaN rows: ticks not run there)
        tick_normals = (np.full((n_ticks, B, nw, 3), np.nan), np.zeros((n_ticks, B, nw, 3)))
        tick_normals += (np.zeros((n_ticks, B, nw), dtype=bool),)
        j, k = 0, 0
        in_full = full is not None
        while True:
            t = k * dt
            if in_full and k % ce == 0:  # ticks and periods compiled until a tick declines
                if full["guarded"]:  # the guard's state as its own ticks left it
                    full["guard_rec"][0][:] = guard_sync.judge_state(self.controller.target, B)
                status, k, j = kj["run_full"](
                    k, n_steps, ce, le, dt, q, pos, yaw, pitch, roll, last, qdot_cmd,
                    steer_cmd, full["heading"], full["v_t"], float(heading_gain), draws,
                    *(P[key] for key in pre),
                    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper,
                    kind, tp, tk, tb, tdm, sense, float(total), GRAVITY, float(k_tyre),
                    *full["controller"], full["acc"], full["tree"], full["post"],
                    full["guard_rec"],
                    *(c[key] for key in cmd_keys),
                    *(L[key] for key in shapes), *tick_normals, j,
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
                    full["acc"][:] = np.reshape(self.controller._twist_int, (B, nw))
            if k == n_steps:
                if k % le == 0:  # the final sample: this state and its own contacts
                    kj["log_row"](
                        j, t, pos, yaw, pitch, roll, q, qdot_cmd, P["in_c"], P["gap"],
                        P["pred"], P["r"], P["point"], tuple(c[key] for key in cmd_keys),
                        tuple(L[key] for key in shapes),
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
            used, truth, on = tick_normals
            for b, meter in enumerate(self._normal_errors.meters):  # every compiled tick
                meter.add(used[:, b], truth[:, b], on[:, b])
        return {key: L[key][:j] for key in shapes}

    def _full_loop_inputs(self, B, sense, v_t, heading, heading_gain, n_ticks) -> dict | None:
        """The controller's compiled-tick inputs for ``kinematic_jit.run_full`` when a compiled
        tick applies, else None: Hylos' closed form (``PostureController._jit``; a constant
        target), or a tree vehicle in rigid mode or under posture control
        (:func:`_tree_tick_applies`)."""
        ctl = self.controller
        if "run_full" not in self._compiled[2]:
            return None
        tree = self._compiled[0]["chain"][0] == 1
        if tree:
            if not _tree_tick_applies(ctl):
                return None
        else:
            k = getattr(ctl, "_jit", None)
            if k is None or ctl._jit_for != ctl._jit_key():
                return None
        from hylos.control.controller import TargetInput
        from hylos.control.inverse_velocity import COND_MAX, STEERING_TOL

        nw = self.vehicle.n_legs
        guarded = tree and ctl.mode == "posture" and isinstance(ctl.target, GuardedTarget)
        constant = ctl.target.target if guarded else ctl.target  # the guard judges per tick
        p_star = np.asarray(
            constant(TargetInput(0.0, np.zeros((B, 3 + nw)), None, None, None, None, None, None)),
            dtype=float,
        )
        if p_star.shape != (B, 3 + nw) or not np.all(np.isfinite(p_star)):
            return None
        use_forces = bool(sense and ctl.twist_gain > 0 and ctl.mode == "posture")
        acc = ctl._twist_int
        acc = np.zeros((B, nw)) if acc is None or acc.shape != (B, nw) else np.array(acc)

        def c(x, dtype=float):  # C-contiguous, writable: one compiled run_full for all
            return np.array(x, dtype=dtype, order="C")

        if tree:
            t = ctl._tree  # hylos.control.tree_solver.TreeInverseVelocity
            geom = sign_x = sign_y = np.zeros(4)
            tree_ctl = (
                c(t.active, np.bool_), c(t.posture, np.bool_), c(t.steer_slot, np.int64),
                c(t.has_steer, np.bool_), ctl._lateral is not None, 1e-3,
                ctl.singular == "raise",
            )  # fmt: skip
            post_ctl = _posture_constants(ctl, guarded)
            conf_shape = (B, nw, self.vehicle.n_joints)
        else:
            geom, sign_x, sign_y = k["geom"], k["sign_x"], k["sign_y"]
            no_mask = np.zeros((1, 1), dtype=np.bool_)
            tree_ctl = (no_mask, no_mask.copy(), np.zeros(1, dtype=np.int64))
            tree_ctl += (np.zeros(1, dtype=np.bool_), False, 1e-3, False)
            post_ctl = (np.zeros(1, dtype=np.bool_), np.zeros(1), 0.0, False)
            post_ctl += (np.zeros(1, dtype=np.int64), guard_sync.placeholder_constants())
            conf_shape = (B, nw, 4)
        controller = (
            c(p_star), c(ctl.K), ctl.mode == "posture", ctl.normals == "known", use_forces,
            c(geom), c(sign_x), c(sign_y), c(ctl._inv_qmax), c(self.vehicle.qdot_max),
            c(ctl._lo_s), c(ctl._hi_s), float(ctl.period), ctl.zg_model != "paper",
            int(ctl.iterations), STEERING_TOL, COND_MAX, float(ctl.twist_gain),
            float(ctl.twist_integral_time), float(ctl.twist_integral_limit),
        )  # fmt: skip
        return {
            "controller": controller,
            "acc": acc,
            "tree": tree_ctl,
            "post": post_ctl,
            "guarded": guarded,
            "guard_rec": guard_sync.records(B, n_ticks, conf_shape),
            "guard_next": 0,  # the first tick whose records are not yet handed to the guard
            "use_forces": use_forces,
            "heading": np.ascontiguousarray(heading, dtype=float),
            "v_t": np.ascontiguousarray(v_t, dtype=float),
        }

    def _sync_controller(self, full: dict, k: int, steering=None) -> None:
        """Hand the compiled loop's controller state (integral term, last steering) back to
        the controller, as its own ticks would have left it; the guard's judgements of the
        compiled ticks before step k replayed into it (:mod:`hylos.sim.kinematic_guard_sync`)."""
        ctl = self.controller
        if full["guarded"]:
            ce, dt = self.control_every, self.config.dt
            last = k // ce + 1  # (the rows of ticks the kernel did not judge are skipped)
            guard_sync.replay(ctl.target, full["guard_rec"], full["guard_next"], last, ce * dt)
            full["guard_next"] = last
        if full["use_forces"] and ctl.twist_integral_time > 0 and k > 0:
            ctl._twist_int = full["acc"].copy()
        if steering is not None and k > 0:
            ctl._last_steering = np.array(steering, dtype=float)


#: the guard's own call (a subclass with another one keeps the general path)
_GUARD_CALL = GuardedTarget.__call__


def _constant(target) -> bool:
    """A target p* that does not change during a run: the sub-optimal one at the target pitch,
    or a fixed one."""
    from hylos.control.targets import FixedTarget, SuboptimalTarget

    return type(target) is FixedTarget or (
        type(target) is SuboptimalTarget and not target.use_measured_pitch
    )


def _tree_tick_applies(ctl) -> bool:
    """Whether a compiled tree tick computes ``ctl``'s tick: the compiled paths on, a tree
    vehicle (``ctl._tree``), the average-plane or known normals, the generic steering, and

    - the rigid mode and a constant target (:func:`hylos.control.jit_tree_tick.tree_tick_kernel`),
    - or posture control (:func:`hylos.control.jit_tree_posture.tree_posture_kernel`) of a
      vehicle without steering joints (no steering compensation, range or look-ahead) whose
      legs are not singular at the nominal posture (the escape's track), toward a constant
      target, unguarded or guarded once the guard's compiled judge is bound, with the
      proportional twist law.

    What ``PostureController.step`` then runs on the same kernels."""
    if not (
        ctl.fast
        and getattr(ctl, "_tree", None) is not None
        and ctl.normals in ("average-plane", "known")
        and ctl.steering in ("auto", "generic")
    ):
        return False
    if ctl.mode == "none":
        return _constant(ctl.target)
    from hylos.control.singular_escape import singular_at_nominal

    target = ctl.target
    if isinstance(target, GuardedTarget):
        if type(target).__call__ is not _GUARD_CALL:
            return False
        target = target.target
    return bool(
        guard_sync.judge_applies(ctl)
        and _constant(target)
        and ctl.twist_law == "proportional"
        and not ctl._has.any()
        and not singular_at_nominal(ctl)
    )


def _posture_constants(ctl, guarded: bool) -> tuple:
    """``post_ctl`` of :func:`hylos.control.jit_tree_posture.tree_posture_kernel`: the legs on
    the lateral hold, their nominal track, the hold's gain (the mean wheelbase gain), whether
    the target is guarded, the legs' full rank, the guard's judge constants."""
    from hylos.control.singular_escape import full_leg_rank
    from hylos.posture.vector import X_FIRST

    n = ctl.vehicle.n_legs
    lateral = np.zeros(n, dtype=np.bool_) if ctl._lateral is None else ctl._lateral
    return (
        np.array(lateral, dtype=np.bool_), np.array(ctl._y_ref, dtype=float),
        float(np.mean(ctl.K[X_FIRST:])), bool(guarded),
        np.array(full_leg_rank(ctl.vehicle), dtype=np.int64),
        guard_sync.judge_constants(ctl.target) if guarded else guard_sync.placeholder_constants(),
    )  # fmt: skip
