"""A MuJoCo run as a scenario log: :class:`~hylos.sim.mujoco.result.SimResult` turned into the
standard channels of :data:`~hylos.sim.log.STANDARD_CHANNELS` (:func:`result_to_log`)."""

from __future__ import annotations

import numpy as np

from hylos.sim.log import SimLog, standard_labels
from hylos.sim.mujoco.scenario_controller import ScenarioControllerAdapter
from hylos.sim.mujoco.scenario_options import ENGINE_NAME
from hylos.sim.summary import fired_faults

#: a wheel whose sensed normal force is below this [N] counts as off the ground in the log.
CONTACT_FORCE_THRESHOLD = 0.5


def _plane_normal(points: np.ndarray) -> np.ndarray:
    c = points - points.mean(axis=-2, keepdims=True)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    n = vt[..., -1, :]
    return n * np.where(n[..., 2:3] < 0, -1.0, 1.0)


#: [m] a wheel this far above the ground at the start is named in the run's notes
START_GAP_NOTE = 1e-5


def run_notes(res, sim) -> list[str]:
    """What the run used that the user did not necessarily choose: the friction and its
    source, which actuators drove the joints (one line each)."""
    notes = [f"friction {res.friction:g} ({res.friction_source})"]
    choice = sim.map.actuators
    if choice is not None:
        notes.append(choice.describe())
    replaced = getattr(sim.map, "replaced_world_geoms", ())
    if replaced:
        names = ", ".join(repr(n) for n in replaced)
        notes.append(f"the model file's world geoms {names} removed: the terrain is the ground")
    gaps = np.asarray(getattr(sim, "start_gaps", ()), dtype=float)
    if gaps.size and np.any(gaps > START_GAP_NOTE):
        named = [(leg, g) for leg, g in zip(sim.vehicle.leg_names, gaps, strict=True)]
        off = ", ".join(f"{leg} {1000 * g:.1f} mm" for leg, g in named if g > START_GAP_NOTE)
        notes.append(
            "start: the wheels cannot all touch this ground in the initial configuration; "
            f"placed with {off} above it and dropped onto the others during the settle time"
        )
    drive = res.drive or {}
    if drive.get("wheel_drive") == "torque":
        reasons = drive.get("wheel_torque_fallback_reasons") or {}
        why = f" ({', '.join(f'{k}: {v}' for k, v in reasons.items())})" if reasons else ""
        fell, ticks = (
            drive.get("wheel_torque_fallback_ticks", 0),
            drive.get("wheel_torque_ticks", 0),
        )
        notes.append(
            f"wheel torques ({drive.get('torque_forces')} forces): {fell} of {ticks} ticks fell "
            f"back to the safe law{why}"
        )
    return notes


def drive_summary(res, rho: np.ndarray, slip_speed: np.ndarray | None, in_contact) -> dict:
    """summary.json keys of the wheel drive: which drive (``wheel_drive``, ``torque_forces``,
    the law's counters: ticks that fell back), the measured traction ratio (max over the wheels
    on the ground at each sample, Eq. 11 from MuJoCo's contact forces: its mean and 95th
    percentile over time) and the wheel slip speed (the tangential velocity of each wheel's
    material point at its contact point [m/s], wheels on the ground: mean and 95th percentile
    over samples and wheels)."""
    out = dict(res.drive)
    on = np.asarray(in_contact, dtype=bool)
    r = np.where(on, rho, -np.inf)
    per_sample = np.max(r, axis=1) if r.size else np.zeros(0)
    per_sample = per_sample[np.isfinite(per_sample)]
    out["traction_ratio_max_mean"] = float(np.mean(per_sample)) if per_sample.size else None
    out["traction_ratio_max_p95"] = (
        float(np.percentile(per_sample, 95)) if per_sample.size else None
    )
    if slip_speed is not None and np.any(on):
        s = slip_speed[on]
        out["wheel_slip_speed_mean_m_per_s"] = float(np.mean(s))
        out["wheel_slip_speed_p95_m_per_s"] = float(np.percentile(s, 95))
    else:
        out["wheel_slip_speed_mean_m_per_s"] = out["wheel_slip_speed_p95_m_per_s"] = None
    return out


def result_to_log(res, sim, adapter: ScenarioControllerAdapter, sc=None) -> SimLog:
    """The standard channels of a MuJoCo run (see :data:`~hylos.sim.log.STANDARD_CHANNELS`).

    From the run's samples: contact forces of the ground on each wheel in the contact frames
    (t_i = sigma_i x n_i / |sigma_i x n_i|, l_i = n_i x t_i, n_i the terrain normal below the
    wheel, sigma_i the wheel axis from the joints and the platform attitude); traction ratios
    (Eq. 11), tip-over angles (Eq. 10, true contact points and COM, gravity) and Phi (Eq. 12);
    the static [m] and energy [J] margins of the same axes (:mod:`hylos.criteria.margins`);
    the posture vector (Eq. 15) from the true contacts; the ground's equivalent attitude (the
    average plane of the contacts, Fig. 14); controller outputs held from their tick.
    """
    from hylos.analysis import axis_names
    from hylos.criteria.margins import classical_margins
    from hylos.criteria.objective import objective
    from hylos.criteria.stability import tipover_angles
    from hylos.criteria.traction import traction_ratios
    from hylos.geometry.rotations import platform_to_world
    from hylos.kinetostatics.statics import GRAVITY
    from hylos.model.vehicle import POSTURE, STEERING, WHEEL
    from hylos.posture.placement import attitude_on_normal
    from hylos.posture.vector import posture_from_contacts, posture_names

    v = sim.vehicle
    k = len(res.t)
    R = platform_to_world(res.yaw, res.pitch, res.roll)  # (k, 3, 3), gravity is vertical
    chain = v.chain(res.q)
    sigma = np.einsum("kij,knj->kni", R, chain.wheel_axis)
    pts = res.contact_points
    normals = sim.terrain.normal(pts[..., :2])
    t_dir = np.cross(sigma, normals)
    t_dir /= np.linalg.norm(t_dir, axis=-1, keepdims=True)
    l_dir = np.cross(normals, t_dir)
    F = res.wheel_force
    force = np.stack(
        [np.sum(F * t_dir, -1), np.sum(F * l_dir, -1), np.sum(F * normals, -1)], axis=-1
    )
    rho = traction_ratios(force)
    mass = float(sim._mass)
    g = np.array([0.0, 0.0, -GRAVITY * mass])
    theta = tipover_angles(pts, res.com, np.broadcast_to(g, (k, 3)), v.support_cycle)
    classical = classical_margins(pts, res.com, np.broadcast_to(g, (k, 3)), v.support_cycle)
    phi = objective(theta, rho)
    r = np.einsum("kji,knj->kni", R, pts - res.position[:, None, :])
    p = posture_from_contacts(res.roll, res.pitch, _R(r))
    gp, gr = attitude_on_normal(_plane_normal(pts), res.yaw)
    gap = normals[..., 2] * (pts[..., 2] - sim.terrain.height(pts[..., :2]))
    in_contact = force[..., 2] > CONTACT_FORCE_THRESHOLD
    slip_speed = None
    if res.wheel_slip is not None:  # tangential part of the material point's velocity
        sv = res.wheel_slip
        slip_speed = np.linalg.norm(sv - np.sum(sv * normals, -1, keepdims=True) * normals, axis=-1)
    steer = v.role_mask(STEERING)
    rate = v.role_mask(POSTURE) | v.role_mask(WHEEL)
    qdot = np.where(rate, res.command, 0.0)
    if k > 1:
        qdot = np.where(steer, np.gradient(res.q, res.t, axis=0), qdot)
    steering_cmd = np.stack(
        [res.command[:, i, int(np.argmax(steer[i]))] for i in range(v.n_legs)], axis=-1
    )
    # controller outputs, held from the last tick at or before each sample
    ticks = adapter.ticks
    m = 3 + v.n_legs
    if ticks:
        tt = np.array([tk.t for tk in ticks])
        idx = np.clip(np.searchsorted(tt, res.t, side="right") - 1, 0, len(ticks) - 1)
        # a sample logged at a tick's instant precedes that tick's command
        p_target = np.stack([ticks[i].p_target for i in idx])
        scale = np.array([ticks[i].scale for i in idx])
        sat = np.array([ticks[i].speed_saturated for i in idx])
        jl = np.stack([ticks[i].joint_limited for i in idx])
        sl = np.stack([ticks[i].steering_limited for i in idx])
    else:
        p_target = np.zeros((k, m))
        scale, sat = np.ones(k), np.zeros(k, dtype=bool)
        jl = np.zeros((k,) + v.joint_roles.shape, dtype=bool)
        sl = np.zeros((k, v.n_legs), dtype=bool)
    legs = tuple(v.leg_names)
    joints = tuple(name for leg in v.joint_names for name in leg)
    channels = {
        "time": res.t,
        "position": res.position,
        "yaw": res.yaw,
        "pitch": res.pitch,
        "roll": res.roll,
        "ground_pitch": gp,
        "ground_roll": gr,
        "q": res.q,
        "qdot": qdot,
        "steering_cmd": steering_cmd,
        "p": p,
        "p_target": p_target,
        "in_contact": in_contact,
        "gap": gap,
        "force": force,
        "rho": rho,
        "theta": theta,
        "margin": res.margin,
        **classical,  # static [m] and energy [J] margins, per axis and their minima
        "phi": phi,
        "speed_scale": scale,
        "speed_saturated": sat,
        "joint_limited": jl,
        "steering_limited": sl,
        # MuJoCo's own
        "roll_measured": res.roll_measured,
        "pitch_measured": res.pitch_measured,
        "force_world": res.wheel_force,
        "contact_point": pts,
        "com": res.com,
    }
    if slip_speed is not None:
        channels["wheel_slip_speed"] = slip_speed
    if res.wheel_torque is not None:
        channels["wheel_torque"] = res.wheel_torque
    labels = {
        **standard_labels(v),
        "force_world": (legs, ("x", "y", "z")),
        "contact_point": (legs, ("x", "y", "z")),
        "com": (("x", "y", "z"),),
        **{name: (legs,) for name in ("wheel_slip_speed", "wheel_torque") if name in channels},
    }
    inner = adapter.inner
    summary_extra = {
        "tipped_over": bool(res.tipped_over),
        "tipped_over_reason": res.reason,
        "ground_contact_lost": bool(res.ground_contact_lost),
        "valid": not res.ground_contact_lost,
        # faults that acted before the run ended (a tip-over before start_time: none of the timed)
        "faults_active": fired_faults(sim.config.faults, res.sim_time)[0],
        "faults_never_acted": fired_faults(sim.config.faults, res.sim_time)[1],
        "warnings": list(res.warnings),
        "loop_wall_time_s": res.wall_time,
        "loop_real_time_factor": res.real_time_factor,
        "physics_steps": res.physics_steps,
        "timestep_s": res.timestep,
        "video_frames": res.video_frames,
        "controller_implementation": "library" if adapter._library else "simple",
        "twist_gain_m_per_s": getattr(adapter, "twist_gain", None),
        "twist_gain_source": getattr(adapter, "twist_gain_source", None),
        "wheel_load_filter": sim.config.sensors.wheel_load_filter,
        "friction": res.friction,
        "friction_source": res.friction_source,
        "actuators": res.actuators,
        **drive_summary(res, rho, slip_speed, in_contact),
        # lines the CLI prints after the run's summary line
        "notes": run_notes(res, sim),
    }
    meta = {
        "engine": ENGINE_NAME,
        "vehicle": v.name,
        "backend": v.backend,
        "terrain": sim.terrain.describe(),
        "dt": res.timestep,
        "control_rate_hz": sim.config.control_rate,
        "controller_mode": getattr(inner, "mode", "posture")
        if adapter._library
        else res.controller,
        "target": adapter.name,
        "leg_names": list(legs),
        "joint_names": list(joints),
        "axis_names": list(axis_names(v)),
        "posture_names": list(posture_names(legs)),
        "stability_method": "force-angle",
        "contact_model": f"MuJoCo {sim.config.wheel_collision} wheels",
        "wall_time_s": res.wall_time,
        "wall_time_per_run_s": res.wall_time,
        "summary_extra": summary_extra,
    }
    if adapter._library:
        meta["controller_mode"] = inner.mode
        meta["gains"] = inner.K.tolist()
        meta["normals"] = inner.normals
        meta.update(adapter.normal_errors.result())  # hylos.sim.normal_error
        # the controller's never-worse guard (hylos.control.guard), as the kinematic engine
        meta["guarded_ticks"] = getattr(inner.target, "guarded_ticks", None)
        meta["target_ticks"] = getattr(inner.target, "ticks", None)
        meta["guard_reason"] = getattr(inner.target, "last_reason", None) or None
        meta["escape_ticks"] = getattr(inner, "escape_ticks", None)  # singular_escape
        meta["range_ticks"] = getattr(inner, "range_ticks", None)  # steering_range
        meta["margin_ticks"] = getattr(inner, "margin_ticks", None)  # steering_margin
    else:
        meta["controller_mode"] = "posture" if res.controller != "none" else "none"
    if sc is not None:
        from hylos.sim.scenario_run import planned_course

        meta.update(scenario=sc.name, scenario_source=sc.source, seed=sc.seed)
        meta.update(planned_course(sc))
    return SimLog(channels=channels, labels=labels, meta=meta)


class _R:
    """Minimal stand-in for ContactGeometry in :func:`posture_from_contacts` (only ``r``)."""

    def __init__(self, r: np.ndarray) -> None:
        self.r = r
