"""Checks of scenario values: types, finiteness and documented ranges, with the dotted key.

Used by :mod:`hylos.sim.scenario` (and the engines' section validators). Every failure is a
:class:`~hylos.errors.ScenarioError` ``"<file>: <section.key>: <what was wrong and what would
be right>"``. The plausibility bounds come from :mod:`hylos.limits`.
"""

from __future__ import annotations

import math
from typing import Any

from hylos import limits
from hylos._textfiles import read_toml_text  # noqa: F401  (re-exported)
from hylos.errors import HylosError, ScenarioError


def bad(source: str, key: str, msg: str) -> ScenarioError:
    """The error for ``key`` (dotted name) of the scenario ``source``."""
    return ScenarioError(f"{source}: {key}: {msg}")


def number(
    source: str,
    key: str,
    value: Any,
    *,
    positive: bool = False,
    nonneg: bool = False,
    lo: float | None = None,
    hi: float | None = None,
    unit: str = "",
    lo_open: bool = False,
) -> float:
    """``value`` as a float: a finite number (not a bool), optionally > 0, >= 0, or within
    ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``; absolute plausibility bounds, named in the
    message)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise bad(source, key, f"{value!r} must be a finite number{unit and ' [' + unit + ']'}")
    if positive and value <= 0:
        raise bad(source, key, f"{value!r} must be > 0")
    if nonneg and value < 0:
        raise bad(source, key, f"{value!r} must be >= 0")
    below = lo is not None and (value < lo or (lo_open and value == lo))
    if below and hi is None:
        raise bad(source, key, f"{value!r} must be {'>' if lo_open else '>='} {lo:g}")
    if below or (hi is not None and value > hi):
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        bracket = "(" if lo_open else "["
        raise bad(
            source, key, f"{value!r} is outside {bracket}{lo_s}, {hi_s}]{unit and ' ' + unit}"
        )
    return float(value)


def coordinate(source: str, key: str, value: Any) -> float:
    """A position or offset [m] within +-:data:`hylos.limits.MAX_COORDINATE`."""
    c = limits.MAX_COORDINATE
    return number(source, key, value, lo=-c, hi=c, unit="m")


def text(source: str, key: str, value: Any) -> str:
    """A string value (a number or a list where a name belongs is refused)."""
    if not isinstance(value, str):
        raise bad(source, key, f"{value!r} must be a string")
    return value


def check_run(sc) -> None:
    """The run's steps, log and settling (both engines): something is simulated, the log is
    not denser than the steps, and the resource limits of :mod:`hylos.limits` hold."""
    src = sc.source
    if sc.duration < sc.dt:
        raise bad(
            src,
            "duration",
            f"{sc.duration:g} s is shorter than one step (sim.dt = {sc.dt:g} s): nothing would "
            "be simulated",
        )
    dt, settle, step_key = sc.dt, 0.0, "sim.dt"
    if sc.engine == "mujoco":  # MuJoCo steps at its own timestep
        options = sc.extra.get("mujoco") or {}
        dt = float(options.get("timestep", 0.002))
        settle = float(options.get("settle_time", 0.3))
        step_key = "mujoco.timestep"
    if sc.log_hz > 1.0 / dt + 1e-9:
        raise bad(
            src,
            "sim.log_hz",
            f"{sc.log_hz:g} Hz is above the simulation rate {1 / dt:g} Hz ({step_key}); use "
            f"<= {1 / dt:g} Hz",
        )
    if sc.duration * sc.log_hz < 1.0 - 1e-9:
        raise bad(
            src,
            "duration",
            f"{sc.duration:g} s is shorter than one log period (sim.log_hz = {sc.log_hz:g} Hz): "
            "the log would hold only t = 0",
        )
    try:
        limits.check_run_size(sc.duration, dt, sc.log_hz, settle_time=settle)
    except HylosError as exc:
        raise bad(src, "duration", str(exc)) from None
    _check_fault_times(sc)


def timed_faults(faults: dict) -> list[str]:
    """The keys of a validated ``[mujoco.faults]`` table that are set and act from
    ``start_time`` on (the hole and the payload act from t = 0)."""
    out = []
    if faults.get("inclinometer_noise_deg", 0.0) > 0:
        out.append("inclinometer_noise_deg")
    if any(b != 0 for b in faults.get("inclinometer_bias_deg", ())):
        out.append("inclinometer_bias_deg")
    out += [k for k in ("stuck_joints", "slowed_joints") if faults.get(k)]
    return out


def set_faults(sc) -> list[str]:
    """The keys of the scenario's ``[mujoco.faults]`` table that would act on the MuJoCo
    engine (timed faults, a hole, a payload); [] without that table."""
    faults = (sc.extra.get("mujoco") or {}).get("faults") or {}
    out = timed_faults(faults)
    if faults.get("hole") is not None:
        out.append("hole")
    if faults.get("payload_mass", 0.0):
        out.append("payload_mass")
    return out


def _check_fault_times(sc) -> None:
    faults = (sc.extra.get("mujoco") or {}).get("faults") or {}
    start = faults.get("start_time", 0.0)
    timed = timed_faults(faults)
    if timed and start >= sc.duration:
        raise bad(
            sc.source,
            "mujoco.faults.start_time",
            f"{start:g} s is not before the end of the run (duration {sc.duration:g} s): the "
            f"faults {', '.join(timed)} would never act; start them earlier or remove them",
        )


def check_fixed_posture(sc, vehicle) -> None:
    """A fixed posture target (``controller.posture``) has 3 + n_legs numbers and lies in the
    leg workspace: its joints on flat ground (the posture is relative to the contact plane) are
    within the vehicle's limits; the error names the leg, joint and limit."""
    import numpy as np

    from hylos.posture.inverse import posture_to_configuration
    from hylos.terrain.plane import PlaneTerrain

    key = "controller.posture"
    n = 3 + vehicle.n_legs
    if len(sc.posture) != n:
        raise bad(sc.source, key, f"needs {n} numbers (roll, pitch, z_g, x_i) for {vehicle.name!r}")
    roll, pitch = sc.posture[0], sc.posture[1]
    if abs(roll) >= math.pi / 2 or abs(pitch) >= math.pi / 2:
        raise bad(sc.source, key, f"roll {roll!r}, pitch {pitch!r} rad must be within +-pi/2")
    try:
        posture_to_configuration(vehicle, np.asarray(sc.posture, dtype=float), PlaneTerrain())
    except HylosError as exc:
        raise bad(sc.source, key, f"outside the leg workspace: {exc}") from None
