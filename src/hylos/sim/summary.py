"""The summary of a simulation run, as a JSON-friendly dict (engine-independent)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hylos.sim.log import SimLog


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


#: [s] window of the moving average of ``min_normal_over_mean_filtered``.
FILTER_WINDOW = 0.2

#: [deg] settling band: the start-up transient ends when both attitude errors |p* - p| (pitch
#: and roll) are within this band ...
SETTLING_BAND_DEG = 1.0
#: [s] ... and stay within it for this long (or to the end of the run, if it is shorter).
SETTLING_HOLD_S = 1.0
#: share of the planned distance (commanded speed x planned duration) below which a run is said
#: not to have covered its course (``course_complete`` false).
COURSE_FRACTION = 0.95
#: the smallest commanded turn over a run that the course checks [rad] (~3 deg).
MIN_PLANNED_TURN = 0.05


def fired_faults(faults, sim_time: float) -> tuple[list[str], list[str]]:
    """(acted, never acted): the descriptions (``FaultConfig.active()``) of a run's faults split
    by whether they acted before the run ended at ``sim_time`` [s]. Inclinometer noise and bias
    and stuck or slowed actuators act from ``faults.start_time`` on; the hole and the payload
    from t = 0."""
    import dataclasses

    listed = list(faults.active())
    if sim_time >= faults.start_time:
        return listed, []
    untimed = dataclasses.replace(
        faults, inclinometer_noise=0.0, inclinometer_bias=(0.0, 0.0), stuck_joints=(),
        slowed_joints=(),
    ).active()  # fmt: skip
    return untimed, [f for f in listed if f not in untimed]


def moving_average(x: np.ndarray, t: np.ndarray, window: float = FILTER_WINDOW) -> np.ndarray:
    """(k - w + 1, ...) means of ``x`` (k, ...) over ``w = round(window / dt)`` consecutive
    samples (dt = the median log step [s]); empty when k < w."""
    x = np.asarray(x, dtype=float)
    if len(t) < 2:
        return x[:0]
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(window / dt)))
    if len(x) < w:
        return x[:0]
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    return (c[w:] - c[:-w]) / w


def settling_time(
    t: np.ndarray,
    error: np.ndarray,
    band: float = math.radians(SETTLING_BAND_DEG),
    hold: float = SETTLING_HOLD_S,
) -> float | None:
    """[s] since the first sample: the first time from which every column of ``error``
    (k, ...) [rad] stays within ``band`` for ``hold`` seconds (to the end of the run when fewer
    remain); None when that never happens. A NaN error counts as outside the band."""
    t = np.asarray(t, dtype=float)
    err = np.abs(np.asarray(error, dtype=float)).reshape(len(t), -1)
    inside = np.all(err <= band, axis=-1)  # NaN compares False: outside
    if not len(t):
        return None
    # next_out[i]: time of the first sample at or after i outside the band (inf: none)
    out_times = np.where(inside, np.inf, t)
    next_out = np.minimum.accumulate(out_times[::-1])[::-1]
    ok = inside & ((next_out - t >= hold) | ~np.isfinite(next_out))
    first = np.flatnonzero(ok)
    return float(t[first[0]] - t[0]) if len(first) else None


def course(
    log: SimLog, sim_time: float, distance: float, turned: float | None = None
) -> dict[str, Any]:
    """Distance covered and turn made against the planned course: the log's ``meta`` keys
    ``planned_duration_s`` [s], ``commanded_speed_m_s`` [m/s] and ``commanded_yaw_rate_rad_s``
    [rad/s] (written by both engines' scenario runners; all None when absent). ``turned`` is
    the yaw change of the run [rad] (unwrapped); an open-loop turn (``heading_gain_1_s`` 0:
    no heading hold) of at least :data:`MIN_PLANNED_TURN` counts only if
    :data:`COURSE_FRACTION` of it was made."""
    planned_t = log.meta.get("planned_duration_s")
    speed = log.meta.get("commanded_speed_m_s")
    out: dict[str, Any] = {
        "planned_duration_s": None,
        "planned_distance_m": None,
        "distance_fraction": None,
        "planned_turn_deg": None,
        "turned_deg": None if turned is None else math.degrees(turned),
        "turn_fraction": None,
        "ended_early": None,
        "course_complete": None,
        "course_note": None,
    }
    if planned_t is None or speed is None:
        return out
    planned_t, speed = float(planned_t), float(speed)
    planned_d = speed * planned_t
    dt = float(log.meta.get("dt") or 0.0)
    early = sim_time < planned_t - max(dt, 1e-6) - 0.05  # the last log sample may fall short
    fraction = distance / planned_d if planned_d > 0 else None
    planned_turn = float(log.meta.get("commanded_yaw_rate_rad_s") or 0.0) * planned_t
    held = float(log.meta.get("heading_gain_1_s") or 0.0) > 0  # the initial heading is held
    turn_fraction = None
    if turned is not None and not held and abs(planned_turn) >= MIN_PLANNED_TURN:
        turn_fraction = turned / planned_turn
    covered = fraction is None or fraction >= COURSE_FRACTION
    turned_enough = turn_fraction is None or turn_fraction >= COURSE_FRACTION
    complete = not early and covered and turned_enough
    if early:
        note = f"ended early: {sim_time:.2f} s of {planned_t:.2f} s planned"
    elif not covered:
        note = "slowed (speed limits or blocked)"
    elif not turned_enough:
        note = "turned less than commanded (wheels slipping or blocked)"
    else:
        note = "complete"
    if fraction is not None:
        note += f"; covered {distance:.2f} m of {planned_d:.2f} m planned ({100 * fraction:.0f} %)"
    if turn_fraction is not None:
        note += (
            f"; turned {math.degrees(turned):.1f} deg of {math.degrees(planned_turn):.1f} deg "
            f"planned ({100 * turn_fraction:.0f} %)"
        )
    out.update(
        planned_duration_s=planned_t,
        planned_distance_m=planned_d,
        distance_fraction=_num(fraction) if fraction is not None else None,
        planned_turn_deg=None if held else math.degrees(planned_turn),
        turn_fraction=_num(turn_fraction) if turn_fraction is not None else None,
        ended_early=bool(early),
        course_complete=bool(complete),
        course_note=note,
    )
    return out


def _classical_margin_figures(log: SimLog) -> dict[str, float | None]:
    """Mean and minimum of the static [m] and energy [J] margins over the run."""
    out: dict[str, float | None] = {}
    for channel, unit in (("static_margin", "m"), ("energy_margin", "J")):
        values = np.asarray(log[channel]) if channel in log else None
        ok = values is not None and values.size and np.all(np.isfinite(values))
        out[f"stability_margin_{unit}_mean"] = float(np.mean(values)) if ok else None
        out[f"stability_margin_{unit}_min"] = float(np.min(values)) if ok else None
    return out


def summarize(log: SimLog, wall_time: float | None = None) -> dict[str, Any]:
    """Key figures of a run (the targets of Figs. 9-16).

    Keys: ``pitch_error_max_deg`` / ``roll_error_max_deg`` (max |p* - p| in pitch and roll;
    the target is the logged ``p_target``), ``pitch_range_deg`` / ``roll_range_deg`` (min, max),
    ``ground_pitch_max_deg`` / ``ground_roll_max_deg`` (the equivalent slope angles of Fig. 14),
    ``margin_mean_rad`` / ``margin_min_rad`` (m_s, Eq. 10), ``stability_margin_m_mean`` /
    ``stability_margin_m_min`` (the static margin [m]) and ``stability_margin_J_mean`` /
    ``stability_margin_J_min`` (the energy margin [J], :mod:`hylos.criteria.margins`; None
    for a log without them), ``min_normal_over_mean`` (the
    smallest normal force over the mean normal force, all wheels and samples),
    ``min_normal_over_mean_filtered`` (the same with each wheel's normal force first averaged
    over a sliding window of :data:`FILTER_WINDOW` = 0.2 s of log samples: the impacts and
    the contact solver's step-to-step chatter removed, a wheel that really left the ground
    still counts; None when the run is shorter than the window),
    ``normal_std_max_N`` / ``normal_std_mean_N`` (std of the four normal forces at each sample),
    ``tipped_over`` (m_s < 0 at some sample; on the kinematic engine for a four-wheeler: at a
    sample where no tripod it can rest on holds its centre of mass, ``rest_check``, see
    :mod:`hylos.sim.rest_check`, None otherwise; ``margin_rested_min_rad`` its m_s minimum with
    the negative samples re-rested), ``wheel_lift_fraction`` (share of samples with a
    wheel in the air), ``speed_saturated_fraction``, ``joint_limited_fraction``,
    ``simulated_time_s``, ``wall_time_s``, ``real_time_factor``, ``distance_m``,
    ``guarded_ticks`` / ``guard_reason`` / ``target_ticks`` (the controller's guard: ticks
    where it kept the rigid posture, the last reason, ticks it judged; None without one),
    ``escape_ticks`` (controller ticks with a leg singular where it stood, e.g. a straight
    knee, on the joint-space feedback of :mod:`hylos.control.singular_escape`),
    ``range_ticks`` (ticks with the posture slowed for the steering range,
    :mod:`hylos.control.steering_range`), ``margin_ticks`` (ticks with the posture slowed by
    the steering look-ahead, :mod:`hylos.control.steering_margin`: the steering it asked for
    would have cost m_s below the rigid posture's one period ahead; 0 where it does not
    apply, None: not recorded),
    ``normals`` (the controller's normals mode), ``normal_error_mean_deg`` /
    ``normal_error_max_deg`` (angle between the controller's contact normals and the true ones
    at the control ticks, wheels on the ground: :mod:`hylos.sim.normal_error`),
    ``normal_error_in_plane_mean_deg`` / ``normal_error_sideways_mean_deg`` (that error split
    about each wheel's axis; MuJoCo engine, None elsewhere).

    The start-up transient (e.g. a start on a slope that the controller levels) is separated:
    ``settling_time_s`` is the first time both attitude errors are within
    :data:`SETTLING_BAND_DEG` (``settling_band_deg``) for :data:`SETTLING_HOLD_S`
    (``settling_hold_s``), see :func:`settling_time`; ``pitch_error_max_after_settling_deg`` /
    ``roll_error_max_after_settling_deg`` are the max errors from then on. All three are None
    when the errors never settle (e.g. the rigid posture, ``controller = "none"``, whose target
    it does not follow). The whole-run ``pitch_error_max_deg`` / ``roll_error_max_deg`` keep
    the transient.

    The course (:func:`course`): ``planned_duration_s``, ``planned_distance_m`` (commanded speed
    x planned duration), ``distance_fraction`` (``distance_m`` over it), ``ended_early`` (the
    run stopped before its planned duration, e.g. a tip-over), ``course_complete`` (not ended
    early and at least :data:`COURSE_FRACTION` of the distance) and ``course_note`` (one line).
    """
    pitch = np.asarray(log["pitch"])
    roll = np.asarray(log["roll"])
    yaw = np.asarray(log.channels.get("yaw", []), dtype=float)
    target = np.asarray(log["p_target"])
    fn = np.asarray(log["force"])[..., 2]
    margin = np.asarray(log["margin"])
    in_contact = np.asarray(log["in_contact"])
    t = np.asarray(log.time)
    sim_time = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    if wall_time is None:
        wall_time = float(log.meta.get("wall_time_per_run_s", float("nan")))
    mean_fn = float(np.mean(fn))
    pos = np.asarray(log["position"])
    fn_filtered = moving_average(fn, t)
    err = np.stack([target[:, 1] - pitch, target[:, 0] - roll], axis=-1)  # (k, 2) pitch, roll
    t_settle = settling_time(t, err)
    after = None if t_settle is None else np.abs(err[t - t[0] >= t_settle])
    distance = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=-1)))
    rest = log.meta.get("rest_check")
    return {
        "scenario": log.meta.get("scenario"),
        "engine": log.meta.get("engine"),
        "vehicle": log.meta.get("vehicle"),
        "controller": log.meta.get("controller_mode"),
        "target": str(log.meta.get("target")),
        "pitch_error_max_deg": math.degrees(float(np.max(np.abs(target[:, 1] - pitch)))),
        "roll_error_max_deg": math.degrees(float(np.max(np.abs(target[:, 0] - roll)))),
        "settling_time_s": t_settle,
        "settling_band_deg": SETTLING_BAND_DEG,
        "settling_hold_s": SETTLING_HOLD_S,
        "pitch_error_max_after_settling_deg": None
        if after is None
        else _num(math.degrees(float(np.max(after[:, 0])))),
        "roll_error_max_after_settling_deg": None
        if after is None
        else _num(math.degrees(float(np.max(after[:, 1])))),
        "pitch_range_deg": [math.degrees(float(pitch.min())), math.degrees(float(pitch.max()))],
        "roll_range_deg": [math.degrees(float(roll.min())), math.degrees(float(roll.max()))],
        "ground_pitch_max_deg": math.degrees(float(np.max(np.abs(log["ground_pitch"])))),
        "ground_roll_max_deg": math.degrees(float(np.max(np.abs(log["ground_roll"])))),
        "margin_mean_rad": float(np.mean(margin)),
        "margin_min_rad": float(np.min(margin)),
        **_classical_margin_figures(log),
        "min_normal_over_mean": _num(np.min(fn) / mean_fn) if mean_fn > 0 else None,
        "min_normal_over_mean_filtered": _num(np.min(fn_filtered) / mean_fn)
        if mean_fn > 0 and fn_filtered.size
        else None,
        "normal_filter_window_s": FILTER_WINDOW,
        "normal_std_max_N": float(np.max(np.std(fn, axis=-1))),
        "normal_std_mean_N": float(np.mean(np.std(fn, axis=-1))),
        # a four-wheeler's samples with m_s < 0 re-rested on its tripods (hylos.sim.rest_check)
        "tipped_over": bool(np.any(margin < 0)) if rest is None else rest["tipped_samples"] > 0,
        "margin_rested_min_rad": None if rest is None else rest["margin_rested_min_rad"],
        "rest_check": rest,
        "wheel_lift_fraction": float(np.mean(~np.all(in_contact, axis=-1))),
        "speed_saturated_fraction": float(np.mean(log["speed_saturated"])),
        "joint_limited_fraction": float(
            np.mean(np.any(np.asarray(log["joint_limited"]).reshape(len(t), -1), axis=-1))
        ),
        "distance_m": distance,
        **course(log, sim_time, distance, float(np.unwrap(yaw)[-1] - yaw[0]) if len(yaw) else None),
        "simulated_time_s": sim_time,
        "wall_time_s": _num(wall_time),
        "real_time_factor": _num(sim_time / wall_time) if wall_time and wall_time > 0 else None,
        "stability_method": log.meta.get("stability_method"),
        # control ticks where the target was worse than the rigid posture and was replaced
        # by it (hylos.control.guard.GuardedTarget; None: no guard)
        "guarded_ticks": log.meta.get("guarded_ticks"),
        "target_ticks": log.meta.get("target_ticks"),  # the guard's ticks (runs x ticks)
        "guard_reason": log.meta.get("guard_reason"),
        # ticks with a leg singular where it stood on joint-space feedback toward the
        # target configuration (hylos.control.singular_escape; None: not recorded)
        "escape_ticks": log.meta.get("escape_ticks"),
        # ticks with the posture part slowed so that the steered wheels can follow their
        # Eq. (19) lines within the steering range (hylos.control.steering_range)
        "range_ticks": log.meta.get("range_ticks"),
        # ticks with the posture part slowed by the steering look-ahead, whose steering would
        # have cost m_s below the rigid posture's one period ahead (hylos.control.steering_margin)
        "margin_ticks": log.meta.get("margin_ticks"),
        # the controller's contact normals against the terrain's, wheels on the ground
        # (hylos.sim.normal_error; None when nothing was measured)
        "normals": log.meta.get("normals"),
        "normal_error_mean_deg": log.meta.get("normal_error_mean_deg"),
        "normal_error_max_deg": log.meta.get("normal_error_max_deg"),
        # the same error split about each wheel: its contact angle in the wheel's plane (what
        # rolling observes) and its sideways tilt (MuJoCo engine; None elsewhere)
        "normal_error_in_plane_mean_deg": log.meta.get("normal_error_in_plane_mean_deg"),
        "normal_error_sideways_mean_deg": log.meta.get("normal_error_sideways_mean_deg"),
    }
