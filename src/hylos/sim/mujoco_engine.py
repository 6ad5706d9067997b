"""Scenarios on the MuJoCo engine: engine ``"mujoco"``, heightfield terrain types, ``[mujoco]``.

Importing this module registers (see :mod:`hylos.sim.scenario`; it is one of its
:data:`~hylos.sim.scenario.PLUGINS`, imported before any scenario is parsed):

* the engine ``"mujoco"`` (:func:`run_mujoco`): the scenario's vehicle, terrain, motion and
  controller in :class:`~hylos.sim.mujoco_sim.MujocoSimulation`, returned as a
  :class:`~hylos.sim.log.SimLog` with the same standard channels as the kinematic engine
  (:data:`~hylos.sim.log.STANDARD_CHANNELS`) plus MuJoCo's own (measured attitude, world
  forces, COM), and the outcome (tip-over and its reason, active faults, warnings) in
  ``log.meta["summary_extra"]``;
* the terrain types ``asymmetric-irregular`` (:func:`~hylos.terrain.heightfield.
  asymmetric_irregular`, optionally with seeded roughness on top), ``asymmetric-undulations``
  (:func:`~hylos.terrain.heightfield.asymmetric_undulations`, ``paper-sim-irregular``),
  ``random-rough``
  (:func:`~hylos.terrain.heightfield.random_rough`) and ``heightmap`` (a 16-bit PNG, NPY or CSV
  file, :func:`~hylos.terrain.heightmap_io.load_heightmap`; its path is relative to the scenario
  file). They work on both engines. Analytic terrains other than planes (``two-slopes``,
  ``profile``) are sampled into a heightfield for MuJoCo (``[mujoco] terrain_cell``, triangle
  interpolation so the analysis sees exactly MuJoCo's surface); a ``plane`` stays a MuJoCo
  plane;
* the section ``[mujoco]`` (all keys optional, defaults in brackets)::

    [mujoco]
    timestep = 0.002          # [s] physics step
    settle_time = 0.3         # [s] braked rest before t = 0 (not logged)
    speed_ramp = 0.5          # [s] time to reach the commanded speed
    wheel_collision = "sphere" # or "cylinder"
    implementation = "library" # "library": hylos.control.PostureController; "simple": the
                               # engine's SimpleSuboptimalController stand-in
    twist_gain = 0.003        # [m/s] load-balancing gain: PostureController's ``twist_gain``
                              # or the stand-in's ``k_twist``; overrides ``[controller]
                              # twist_gain``; both omitted: with tyres the library controller
                              # gets the gain of the stability rule, g = k_w n k_c T / sum f
                              # = twist_loop_gain with k_c the measured servo + tyre stiffness
                              # (hylos.sim.mujoco_settings.stable_twist_gain); without tyres
                              # and for the stand-in each controller's own default
    twist_loop_gain = 0.5     # g of that rule, in (0, 2)
    wheel_load_filter = "mean" # contact-force sensors averaged over the control period
                              # ("mean") or sampled at the tick ("instant")
    tyre_stiffness = 0.0      # [N/m] compliant tyres (hylos.sim.mujoco_settings.TyreSettings);
                              # 0 (default) = MuJoCo's stiff contacts (~1.6e6 N/m). The paper
                              # scenarios use 1e5 (stiff rubber, 0.3-0.6 mm of sink) with
                              # settle_time = 1.0 (the tyre mode settles in ~0.5 s); 1e4 and
                              # softer tip the braked robot sideways on a 34 deg slope
    tyre_damping_ratio = 1.0  # of the tyre on a quarter of the vehicle's mass
    tyre_impedance = 0.9      # MuJoCo impedance d of the tyre rows, in (0, 1)
    tyre_onset = 1e-4         # [m] penetration over which that impedance ramps up from 0.01
                              # (the force grows from 0 at first touch; 0 = constant d, which
                              # lifted a wheel for single 2 ms steps on heightfield creases)
    terrain_cell = 0.04       # [m] grid of sampled analytic terrains
    terrain_margin = 2.0      # [m] around the planned path of sampled terrains
    encoder_resolution = 0.0  # [rad]
    [mujoco.faults]
    inclinometer_noise_deg = 0.0
    inclinometer_bias_deg = [0.0, 0.0]   # roll, pitch
    stuck_joints = []                     # e.g. ["FL_hip"]
    slowed_joints = {}                    # e.g. {FL_knee = 0.3}
    hole = [0.55, 0.15, 0.08, 0.3]        # x, y, radius, depth [m] (heightfield terrains)
    payload_mass = 0.0                    # [kg] unknown to the controller
    payload_offset = [0.0, 0.0, 0.0]      # [m] platform frame
    start_time = 0.0                      # [s] faults on from then
    [mujoco.safety]
    max_roll_deg = 60.0       max_pitch_deg = 60.0
    tipover_hold = 0.2        # [s] true m_s < 0 that long = tipped over
    stop_on_tipover = true
    ground_contact_hold = 0.5 # [s] fewer than min_wheels_on_ground wheels loaded that long
    min_wheels_on_ground = 3  # (while not tipped over): the run stops and is marked invalid
    [mujoco.video]
    width = 320  height = 240  fps = 25.0  distance = 1.8  azimuth = 135.0  elevation = -25.0

Controllers: ``[controller] type`` as on the kinematic engine, built by
:func:`hylos.sim.scenario.build_controller` (``none`` is :class:`PostureController` with
``mode="none"``: legs locked, wheels and steering follow the trajectory), run by
:class:`ScenarioControllerAdapter` on the simulated sensors (inclinometer, encoders, contact
force sensors; the trajectory input ``v_t`` with the scenario's lateral speed, yaw rate and
heading hold, yaw from the platform's odometry).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hylos.errors import HylosError, InvalidParameterError, ScenarioError
from hylos.sim.log import SimLog, standard_labels
from hylos.sim.scenario import (
    TerrainType,
    build_controller,
    register_engine,
    register_section,
    register_terrain,
)
from hylos.sim.summary import fired_faults
from hylos.terrain.base import Terrain

ENGINE_NAME = "mujoco"
IMPLEMENTATIONS = ("library", "simple")
#: a wheel whose sensed normal force is below this [N] counts as off the ground in the log.
CONTACT_FORCE_THRESHOLD = 0.5


# --- terrain types ------------------------------------------------------------------------------
def _asymmetric(
    scale: float,
    length: float,
    width: float,
    cell: float,
    half_gauge: float,
    start: float,
    roughness_rms: float,
    seed: int,
) -> Terrain:
    from hylos.terrain.heightfield import asymmetric_irregular, random_rough

    base = asymmetric_irregular(scale, length, width, cell, half_gauge, start)
    h = base.heights
    desc = dict(base.describe())
    if roughness_rms > 0:
        (xa, xb), (ya, yb) = base.extent
        rough = random_rough(int(seed), ((xa, xb), (ya, yb)), cell, rms=roughness_rms)
        h = h + rough.heights[: base.shape[0], : base.shape[1]]
        desc.update(roughness_rms_m=roughness_rms, roughness_seed=seed)
    return _clamped(base, h, desc)


def _clamped(base, heights, desc: dict) -> Terrain:
    """The same grid with ``outside="clamp"``: a vehicle driving past the end of a scenario's
    terrain ends its run in MuJoCo (it falls off the edge) instead of raising in the analysis."""
    from hylos.terrain.heightfield import HeightfieldTerrain

    extra = {k: v for k, v in desc.items() if k not in _DESCRIBE_KEYS}
    return HeightfieldTerrain(
        heights, base.cell, base.origin, outside="clamp", name=base.name, description=extra
    )


_DESCRIBE_KEYS = (
    "type",
    "name",
    "shape",
    "cell_m",
    "origin_m",
    "extent_m",
    "height_range_m",
    "interpolation",
    "outside",
)


def _undulations(length: float, width: float, cell: float, half_gauge: float, start: float):
    from hylos.terrain.heightfield import asymmetric_undulations

    base = asymmetric_undulations(length, width, cell, half_gauge, start)
    return _clamped(base, base.heights, base.describe())


def _random_rough(
    seed: int, extent: list, cell: float, rms: float, correlation_length: float, hurst: float
) -> Terrain:
    from hylos.terrain.heightfield import random_rough

    base = random_rough(int(seed), extent, cell, rms, correlation_length, hurst)
    return _clamped(base, base.heights, base.describe())


def _heightmap(
    file: str,
    cell: float | list,
    height_scale: float,
    origin: str | list,
    z_offset: float,
    interpolation: str,
) -> Terrain:
    from hylos.terrain.heightmap_io import load_heightmap

    return load_heightmap(
        file,
        cell,
        height_scale,
        origin=None if origin == "centered" else origin,
        z_offset=z_offset,
        interpolation=interpolation,
    )


def _prepare_heightmap(params: dict[str, Any], base_dir: Path, source: str) -> dict[str, Any]:
    """Resolve ``file`` relative to the scenario's folder; it must exist."""
    f = params["file"]
    if not isinstance(f, str) or not f:
        raise ScenarioError(f"{source}: terrain.file: {f!r} must be a path to a heightmap")
    path = Path(f).expanduser()
    if not path.is_absolute():
        path = base_dir / path
    if not path.is_file():
        raise ScenarioError(
            f"{source}: terrain.file: heightmap {str(path)!r} does not exist (relative paths "
            "are taken from the scenario file's folder); give a .png, .npy or .csv file"
        )
    origin = params["origin"]
    if origin != "centered" and not (isinstance(origin, list) and len(origin) == 2):
        raise ScenarioError(
            f'{source}: terrain.origin: {origin!r} must be [x, y] in metres or "centered"'
        )
    params["file"] = str(path)
    return params


def _prepare_seed(params: dict[str, Any], base_dir: Path, source: str) -> dict[str, Any]:
    seed = params.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{source}: terrain.seed: {seed!r} must be an integer >= 0")
    return params


TERRAINS: dict[str, TerrainType] = {
    "asymmetric-irregular": TerrainType(
        _asymmetric,
        {
            "scale": 1.0,
            "length": 7.0,
            "width": 1.2,
            "cell": 0.04,
            "half_gauge": 0.15,
            "start": -0.8,
            "roughness_rms": 0.0,
            "seed": 0,
        },
        "asymmetric irregular terrain (Figs 9, 15): different bump profiles under the left "
        "and right wheels, x scale; optional seeded roughness of roughness_rms [m]",
        _prepare_seed,
    ),
    "asymmetric-undulations": TerrainType(
        _undulations,
        {"length": 8.2, "width": 1.2, "cell": 0.04, "half_gauge": 0.15, "start": -0.8},
        "the fixed terrain of paper-sim-irregular (Fig. 9): a broad left ridge and right "
        "hollow holding a left-right difference beyond the rigid posture's tip angle, with "
        "smaller bumps, within the legs' stroke and speed at 0.30 m/s",
    ),
    "random-rough": TerrainType(
        _random_rough,
        {
            "seed": 0,
            "extent": [[-1.0, 6.0], [-1.0, 1.0]],
            "cell": 0.04,
            "rms": 0.03,
            "correlation_length": 0.4,
            "hurst": 0.8,
        },
        "seeded random rough heightfield (filtered Gaussian noise)",
        _prepare_seed,
    ),
    "heightmap": TerrainType(
        _heightmap,
        {
            "file": None,
            "cell": 0.04,
            "height_scale": 1.0,
            "origin": "centered",
            "z_offset": 0.0,
            "interpolation": "triangles",
        },
        "heightmap file (16-bit PNG, NPY or CSV; path relative to the scenario file)",
        _prepare_heightmap,
    ),
}


# --- the [mujoco] section -----------------------------------------------------------------------
_TOP = {
    "timestep": 0.002,
    "settle_time": 0.3,
    "speed_ramp": 0.5,
    "wheel_collision": "sphere",
    "implementation": "library",
    "twist_gain": None,
    "twist_loop_gain": 0.5,
    "wheel_load_filter": "mean",
    "tyre_stiffness": 0.0,
    "tyre_damping_ratio": 1.0,
    "tyre_impedance": 0.9,
    "tyre_onset": 1.0e-4,
    "terrain_cell": 0.04,
    "terrain_margin": 2.0,
    "encoder_resolution": 0.0,
}
_FAULTS = {
    "inclinometer_noise_deg": 0.0,
    "inclinometer_bias_deg": [0.0, 0.0],
    "stuck_joints": [],
    "slowed_joints": {},
    "hole": None,
    "payload_mass": 0.0,
    "payload_offset": [0.0, 0.0, 0.0],
    "start_time": 0.0,
}
_SAFETY = {
    "max_roll_deg": 60.0,
    "max_pitch_deg": 60.0,
    "tipover_hold": 0.2,
    "stop_on_tipover": True,
    "ground_contact_hold": 0.5,
    "min_wheels_on_ground": 3,
}
_VIDEO = {
    "width": 320,
    "height": 240,
    "fps": 25.0,
    "distance": 1.8,
    "azimuth": 135.0,
    "elevation": -25.0,
}
_SUBTABLES = {"faults": _FAULTS, "safety": _SAFETY, "video": _VIDEO}


def _err(source: str, key: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{source}: mujoco.{key}: {msg}")


def _num(
    source: str,
    key: str,
    v: Any,
    *,
    lo: float | None = None,
    strict: bool = False,
    hi: float | None = None,
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(source, key, f"{v!r} must be a finite number")
    if lo is not None and (v < lo or (strict and v == lo)):
        raise _err(source, key, f"{v!r} must be {'>' if strict else '>='} {lo:g}")
    if hi is not None and v > hi:
        low = f"{'>' if strict else '>='} {lo:g} and " if lo is not None else ""
        raise _err(source, key, f"{v!r} must be {low}<= {hi:g}")
    return float(v)


def _vec(source: str, key: str, v: Any, n: int) -> list[float]:
    if not isinstance(v, list) or len(v) != n:
        raise _err(source, key, f"{v!r} must be a list of {n} numbers")
    return [_num(source, key, x) for x in v]


def validate_mujoco_section(table: dict[str, Any], source: str) -> dict[str, Any]:
    """Check a ``[mujoco]`` table (module docstring); returns it with every default filled.

    Raises :class:`~hylos.errors.ScenarioError` naming the file, the key (``mujoco.faults.hole``
    ...) and what would be right.
    """
    out: dict[str, Any] = dict(_TOP)
    for key, value in table.items():
        if key in _SUBTABLES:
            if not isinstance(value, dict):
                raise _err(source, key, "must be a table")
            continue
        if key not in _TOP:
            valid = sorted(set(_TOP) | set(_SUBTABLES))
            raise _err(source, key, f"unknown key; valid keys are {', '.join(valid)}")
        out[key] = value
    for name, defaults in _SUBTABLES.items():
        sub = table.get(name, {})
        for key in sub:
            if key not in defaults:
                raise _err(
                    source, f"{name}.{key}", f"unknown key; valid keys are {', '.join(defaults)}"
                )
        out[name] = {**{k: (list(v) if isinstance(v, list) else v) for k, v in defaults.items()}}
        out[name].update(sub)
    # top level
    dt = _num(source, "timestep", out["timestep"], lo=0.0, strict=True)
    if dt > 0.01:
        raise _err(source, "timestep", f"{dt} s is too coarse for wheel contacts; use <= 0.01 s")
    if dt < 1e-5:
        raise _err(source, "timestep", f"{dt} s: use >= 1e-5 s (a finer step never ends a run)")
    out["timestep"] = dt
    out["settle_time"] = _num(source, "settle_time", out["settle_time"], lo=0.0, hi=60.0)
    out["speed_ramp"] = _num(source, "speed_ramp", out["speed_ramp"], lo=0.0, hi=1e4)
    out["encoder_resolution"] = _num(
        source, "encoder_resolution", out["encoder_resolution"], lo=0.0, hi=0.1
    )
    out["terrain_cell"] = _num(source, "terrain_cell", out["terrain_cell"], lo=1e-3, hi=1.0)
    out["terrain_margin"] = _num(
        source, "terrain_margin", out["terrain_margin"], lo=0.0, strict=True, hi=100.0
    )
    from hylos.sim.mujoco_settings import ContactSettings  # noqa: F401  (import check only)

    if out["wheel_collision"] not in ("sphere", "cylinder"):
        raise _err(
            source, "wheel_collision", f"{out['wheel_collision']!r}; choose one of sphere, cylinder"
        )
    if out["implementation"] not in IMPLEMENTATIONS:
        raise _err(
            source,
            "implementation",
            f"{out['implementation']!r} unknown; choose one of {', '.join(IMPLEMENTATIONS)}",
        )
    if out["twist_gain"] is not None:
        out["twist_gain"] = _num(source, "twist_gain", out["twist_gain"], lo=0.0)
    from hylos.sim.mujoco_settings import TYRE_STIFFNESS_RANGE

    k_tyre = _num(source, "tyre_stiffness", out["tyre_stiffness"], lo=0.0)
    k_lo, k_hi = TYRE_STIFFNESS_RANGE
    if k_tyre != 0 and not k_lo <= k_tyre <= k_hi:
        raise _err(
            source,
            "tyre_stiffness",
            f"{k_tyre:g} N/m: 0 (MuJoCo's stiff contacts) or in [{k_lo:g}, {k_hi:g}] N/m; the "
            "vehicle and time step narrow it further (checked when the model is built)",
        )
    out["tyre_stiffness"] = k_tyre
    out["tyre_damping_ratio"] = _num(
        source, "tyre_damping_ratio", out["tyre_damping_ratio"], lo=0.0, hi=10.0
    )
    d_imp = _num(source, "tyre_impedance", out["tyre_impedance"], lo=0.01, hi=0.99)
    out["tyre_impedance"] = d_imp
    onset = _num(source, "tyre_onset", out["tyre_onset"], lo=0.0)
    if onset > 0.01:
        raise _err(source, "tyre_onset", f"{onset} m must be in [0, 0.01] (default 1e-4)")
    out["tyre_onset"] = onset
    g = _num(source, "twist_loop_gain", out["twist_loop_gain"], lo=0.0, strict=True)
    if g >= 2:
        raise _err(source, "twist_loop_gain", f"{g} must be < 2 (the twist loop's stability)")
    out["twist_loop_gain"] = g
    from hylos.sim.mujoco_sim import WHEEL_LOAD_FILTERS

    if out["wheel_load_filter"] not in WHEEL_LOAD_FILTERS:
        raise _err(
            source,
            "wheel_load_filter",
            f"{out['wheel_load_filter']!r}; choose one of {', '.join(WHEEL_LOAD_FILTERS)}",
        )
    # faults
    f = out["faults"]
    f["inclinometer_noise_deg"] = _num(
        source, "faults.inclinometer_noise_deg", f["inclinometer_noise_deg"], lo=0.0, hi=90.0
    )
    f["inclinometer_bias_deg"] = _vec(
        source, "faults.inclinometer_bias_deg", f["inclinometer_bias_deg"], 2
    )
    stuck = f["stuck_joints"]
    if not (isinstance(stuck, list) and all(isinstance(j, str) for j in stuck)):
        raise _err(source, "faults.stuck_joints", f"{stuck!r} must be a list of joint names")
    slowed = f["slowed_joints"]
    if not isinstance(slowed, dict):
        raise _err(
            source, "faults.slowed_joints", f"{slowed!r} must be a table joint name = factor"
        )
    for j, factor in slowed.items():
        v = _num(source, f"faults.slowed_joints.{j}", factor)
        if not 0 < v < 1:
            raise _err(source, f"faults.slowed_joints.{j}", f"factor {v} must be in (0, 1)")
    if f["hole"] is not None:
        hole = _vec(source, "faults.hole", f["hole"], 4)
        if hole[2] <= 0 or hole[3] <= 0:
            raise _err(source, "faults.hole", "[x, y, radius, depth]: radius and depth > 0 m")
        f["hole"] = hole
    from hylos.sim.mujoco_sim import MAX_FAULT_DISTANCE, MAX_PAYLOAD_MASS

    f["payload_mass"] = _num(
        source, "faults.payload_mass", f["payload_mass"], lo=0.0, hi=MAX_PAYLOAD_MASS
    )
    f["payload_offset"] = _vec(source, "faults.payload_offset", f["payload_offset"], 3)
    if max(abs(x) for x in f["payload_offset"]) > MAX_FAULT_DISTANCE:
        raise _err(
            source,
            "faults.payload_offset",
            f"{f['payload_offset']!r} m: each coordinate within +-{MAX_FAULT_DISTANCE:g} m of "
            "the platform origin",
        )
    f["start_time"] = _num(source, "faults.start_time", f["start_time"], lo=0.0)
    # safety
    s = out["safety"]
    for key in ("max_roll_deg", "max_pitch_deg"):
        v = _num(source, f"safety.{key}", s[key], lo=0.0, strict=True)
        if v > 180:
            raise _err(source, f"safety.{key}", f"{v} deg must be <= 180")
        s[key] = v
    s["tipover_hold"] = _num(source, "safety.tipover_hold", s["tipover_hold"], lo=0.0, hi=60.0)
    s["ground_contact_hold"] = _num(
        source, "safety.ground_contact_hold", s["ground_contact_hold"], lo=0.0, hi=60.0
    )
    n_min = s["min_wheels_on_ground"]
    if isinstance(n_min, bool) or not isinstance(n_min, int) or not 1 <= n_min <= 64:
        raise _err(
            source, "safety.min_wheels_on_ground", f"{n_min!r} must be an integer in [1, 64]"
        )
    if not isinstance(s["stop_on_tipover"], bool):
        raise _err(source, "safety.stop_on_tipover", f"{s['stop_on_tipover']!r}: true or false")
    # video
    v = out["video"]
    for key in ("width", "height"):
        if isinstance(v[key], bool) or not isinstance(v[key], int) or not 16 <= v[key] <= 4096:
            raise _err(source, f"video.{key}", f"{v[key]!r} must be an integer in [16, 4096] px")
    v["fps"] = _num(source, "video.fps", v["fps"], lo=0.0, strict=True, hi=240.0)
    v["distance"] = _num(source, "video.distance", v["distance"], lo=0.0, strict=True, hi=1e3)
    v["azimuth"] = _num(source, "video.azimuth", v["azimuth"])
    v["elevation"] = _num(source, "video.elevation", v["elevation"])
    return out


def mujoco_options(sc) -> dict[str, Any]:
    """The scenario's ``[mujoco]`` table, defaults filled (also when the section is absent)."""
    table = sc.extra.get(ENGINE_NAME)
    return table if table is not None else validate_mujoco_section({}, sc.source)


# --- the controller adapter -------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TickRecord:
    """What one control tick decided (for the log): time [s], posture p and target p*
    (3 + n,), speed scale, saturation and limit flags."""

    t: float
    p: np.ndarray
    p_target: np.ndarray
    scale: float
    speed_saturated: bool
    joint_limited: np.ndarray
    steering_limited: np.ndarray


class ScenarioControllerAdapter:
    """Runs a :class:`~hylos.control.controller.PostureController` (or the engine's stand-in)
    on MuJoCo's simulated sensors, with the scenario's trajectory inputs.

    Inputs per tick: inclinometer pitch/roll and encoders (:class:`~hylos.sim.mujoco_sim.
    Measurement`); the sensed wheel normal forces (contact sensors, along the platform z axis,
    clipped at 0) as ``SensorReading.wheel_forces`` when the controller's ``SensorReading`` has
    that field; the true terrain normals (platform frame) when the controller asks for
    ``normals="known"``. Trajectory: ``v_t = (v_x, v_y, yaw_rate)`` with v_x the engine's ramped
    speed, v_y and the yaw rate ramped alike, plus the heading hold of the kinematic engine,
    ``yaw_rate += heading_gain * (heading - yaw)`` (yaw from the platform's odometry).
    Every tick is kept in :attr:`ticks` (for the log's p, p_target and limit flags).
    """

    def __init__(
        self,
        controller,
        *,
        speed: float,
        lateral: float = 0.0,
        yaw_rate: float = 0.0,
        heading: float = 0.0,
        heading_gain: float = 0.0,
    ) -> None:
        from hylos.control.controller import PostureController, SensorReading

        self.inner = controller
        self.vehicle = controller.vehicle
        self._library = isinstance(controller, PostureController)
        self._reading = SensorReading
        fields = {f.name for f in dataclasses.fields(SensorReading)}
        self._has_forces = "wheel_forces" in fields
        from hylos.model.vehicle import STEERING

        self._steer = self.vehicle.role_mask(STEERING)
        self._steer_rows = np.any(self._steer, axis=1)
        if self._library:
            self.name = controller.mode if controller.mode == "none" else controller.target.name
            self.pitch_target = float(getattr(controller.target, "pitch", 0.0))
        else:
            self.name = controller.name
            self.pitch_target = float(getattr(controller, "pitch_target", 0.0))
        self.speed = float(speed)
        self.lateral = float(lateral)
        self.yaw_rate = float(yaw_rate)
        self.heading = float(heading)
        self.heading_gain = float(heading_gain)
        self.ticks: list[TickRecord] = []
        self.sim = None  # set by attach()
        self.last = None

    def reset(self) -> None:
        """Start a new run: clear the tick records and the controller's state."""
        self.ticks = []
        self.last = None
        reset = getattr(self.inner, "reset", None)
        if callable(reset):
            reset()

    def attach(self, sim) -> None:
        """Give the adapter the simulation it runs in (odometry yaw, known normals)."""
        self.sim = sim
        if self._library:
            self.inner.reset()

    def _yaw(self) -> float:
        if self.sim is None:
            return self.heading
        R = self.sim.data.xmat[self.sim.map.platform_body].reshape(3, 3)
        return math.atan2(R[1, 0], R[0, 0])

    def _known_normals(self) -> np.ndarray:
        sim = self.sim
        d = sim.data
        R = d.xmat[sim.map.platform_body].reshape(3, 3)
        n = sim.wheel_terrain_normals()
        return n @ R  # rows: R^T n, platform frame

    def command(self, m) -> np.ndarray:
        ramp = m.speed / self.speed if self.speed != 0 else 1.0
        if not self._library:
            out = self.inner.command(m)
            self._record_simple(m)
            return out
        yaw_rate = self.yaw_rate * ramp
        if self.heading_gain > 0:
            err = (self.heading - self._yaw() + math.pi) % (2 * math.pi) - math.pi
            yaw_rate += self.heading_gain * err
        v_t = np.array([m.speed, self.lateral * ramp, yaw_rate])
        kw: dict[str, Any] = {}
        if self._has_forces and m.wheel_load is not None:
            kw["wheel_forces"] = np.maximum(np.asarray(m.wheel_load, dtype=float), 0.0)
        if self.inner.normals == "known":
            kw["normals"] = self._known_normals()
        reading = self._reading(
            pitch=np.asarray(m.pitch), roll=np.asarray(m.roll), q=m.q, time=m.t, **kw
        )
        cmd = self.inner.step(reading, v_t)
        self.last = cmd
        self.ticks.append(
            TickRecord(
                t=m.t,
                p=np.array(cmd.p, dtype=float),
                p_target=np.array(cmd.p_target, dtype=float),
                scale=float(cmd.scale),
                speed_saturated=bool(cmd.speed_saturated),
                joint_limited=np.array(cmd.joint_limited, dtype=bool),
                steering_limited=np.array(cmd.steering_limited, dtype=bool),
            )
        )
        out = np.array(cmd.qdot, dtype=float)
        out[self._steer] = np.asarray(cmd.steering)[self._steer_rows]
        return out

    def _record_simple(self, m) -> None:
        c = self.inner
        n = self.vehicle.n_legs
        target = np.concatenate([[0.0, c.pitch_target, c.z_g_target], c.x_target])
        self.ticks.append(
            TickRecord(
                t=m.t,
                p=np.full(3 + n, np.nan),
                p_target=target,
                scale=1.0,
                speed_saturated=False,
                joint_limited=np.zeros(self.vehicle.joint_roles.shape, dtype=bool),
                steering_limited=np.zeros(n, dtype=bool),
            )
        )


def twist_gain_for(sc, vehicle, options: dict[str, Any]) -> tuple[float | None, str]:
    """The load-balancing gain k_w [m/s] of a MuJoCo run and where it comes from.

    ``[mujoco] twist_gain``, else ``[controller] twist_gain``, else (None, "stand-in default")
    for ``implementation = "simple"``, else without tyres (``tyre_stiffness = 0``) None (the
    library's default, 0.01 m/s), else the stability rule
    (:func:`~hylos.sim.mujoco_settings.stable_twist_gain`): ``k_w = g sum f / (n k_c T)``
    with g = ``twist_loop_gain``, sum f the weight, T the control period and k_c
    (:func:`~hylos.sim.mujoco_settings.twist_stiffness`) the legs' servo stiffness in series
    with the tyres'.
    """
    from hylos.kinetostatics.statics import GRAVITY
    from hylos.sim.mujoco_settings import ActuatorSettings, stable_twist_gain, twist_stiffness

    if options.get("twist_gain") is not None:
        return float(options["twist_gain"]), "[mujoco] twist_gain"
    if getattr(sc, "twist_gain", None) is not None:
        return float(sc.twist_gain), "[controller] twist_gain"
    if options["implementation"] == "simple":
        return None, "stand-in default"
    if not options.get("tyre_stiffness"):
        # stiff contacts: the rule would give ~0.003 m/s, too slow to follow the terrain's
        # twist once a wheel has lifted (measured: paper-exp-irregular roll error 25 deg
        # against 1.5 deg with the library's 0.01 m/s, loop gain 1.6 < 2)
        return None, "library default (stiff contacts)"
    k_c = twist_stiffness(vehicle, ActuatorSettings(), options["tyre_stiffness"])
    g = options["twist_loop_gain"]
    k_w = stable_twist_gain(k_c, vehicle.total_mass * GRAVITY, 1.0 / sc.rate_hz, vehicle.n_legs, g)
    return k_w, f"stability rule: loop gain {g:g}, k_c = {k_c:.3g} N/m"


def build_scenario_controller(sc, vehicle, options: dict[str, Any]) -> ScenarioControllerAdapter:
    """The adapter running the scenario's controller (``[mujoco] implementation``); the
    load-balancing gain from :func:`twist_gain_for`."""
    twist, twist_source = twist_gain_for(sc, vehicle, options)
    if options["implementation"] == "simple":
        if sc.controller not in ("none", "suboptimal"):
            raise ScenarioError(
                f"{sc.source}: mujoco.implementation: 'simple' is a sub-optimal controller; "
                f"controller type {sc.controller!r} needs implementation = 'library'"
            )
        if sc.controller == "suboptimal":
            from hylos.sim.mujoco_sim import SimpleSuboptimalController

            kw = {} if twist is None else {"k_twist": twist}
            inner = SimpleSuboptimalController(
                vehicle, pitch_target=sc.pitch, z_g_target=sc.z_g, **kw
            )
            return ScenarioControllerAdapter(inner, speed=sc.speed)
    inner = build_controller(sc, vehicle)
    if twist is not None:
        names = {f.name for f in dataclasses.fields(inner)}
        if "twist_gain" in names:
            inner = dataclasses.replace(inner, twist_gain=twist)
        else:
            raise ScenarioError(
                f"{sc.source}: mujoco.twist_gain: this PostureController has no load-balancing "
                "term (no 'twist_gain' option); remove the key or use implementation = 'simple'"
            )
    adapter = ScenarioControllerAdapter(
        inner,
        speed=sc.speed,
        lateral=sc.lateral,
        yaw_rate=sc.yaw_rate,
        heading=sc.heading,
        heading_gain=sc.heading_gain,
    )
    adapter.twist_gain = getattr(inner, "twist_gain", None)
    adapter.twist_gain_source = twist_source
    return adapter


# --- building the simulation ------------------------------------------------------------------
def mujoco_terrain(sc, terrain: Terrain, options: dict[str, Any]) -> Terrain:
    """The terrain as MuJoCo can take it: heightfields and planes as they are (a plane with a
    hole fault is sampled), anything else sampled on a grid of ``terrain_cell`` covering the
    planned path (start, heading, speed x duration) plus ``terrain_margin`` on every side."""
    from hylos.terrain.heightfield import HeightfieldTerrain
    from hylos.terrain.plane import PlaneTerrain

    if isinstance(terrain, HeightfieldTerrain):
        return terrain
    if isinstance(terrain, PlaneTerrain) and options["faults"]["hole"] is None:
        return terrain
    x0, y0 = sc.start
    dist = math.hypot(sc.speed, sc.lateral) * sc.duration
    x1, y1 = x0 + dist * math.cos(sc.heading), y0 + dist * math.sin(sc.heading)
    m = options["terrain_margin"]
    extent = ((min(x0, x1) - m, max(x0, x1) + m), (min(y0, y1) - m, max(y0, y1) + m))
    try:
        return HeightfieldTerrain.from_terrain(
            terrain,
            extent,
            options["terrain_cell"],
            interpolation="triangles",
            outside="clamp",
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: mujoco.terrain_cell: {exc}") from None


def sim_config(sc, options: dict[str, Any]):
    """The :class:`~hylos.sim.mujoco_sim.SimConfig` of a scenario."""
    from hylos.sim.mujoco_settings import ContactSettings, TyreSettings
    from hylos.sim.mujoco_sim import FaultConfig, SafetyLimits, SensorConfig, SimConfig

    f, s = options["faults"], options["safety"]
    dt = options["timestep"]
    faults = FaultConfig(
        inclinometer_noise=math.radians(f["inclinometer_noise_deg"]),
        inclinometer_bias=tuple(math.radians(b) for b in f["inclinometer_bias_deg"]),
        stuck_joints=tuple(f["stuck_joints"]),
        slowed_joints=tuple((j, float(v)) for j, v in f["slowed_joints"].items()),
        hole=None if f["hole"] is None else tuple(f["hole"]),
        payload_mass=f["payload_mass"],
        payload_offset=tuple(f["payload_offset"]),
        start_time=f["start_time"],
    )
    try:
        return SimConfig(
            duration=sc.duration,
            speed=sc.speed,
            control_rate=sc.rate_hz,
            log_rate=sc.log_hz,
            start_xy=tuple(sc.start),
            yaw=sc.heading,
            settle_time=options["settle_time"],
            speed_ramp=options["speed_ramp"],
            seed=sc.seed,
            sensors=SensorConfig(
                inclinometer_noise=sc.inclinometer_noise,
                encoder_resolution=options["encoder_resolution"],
                wheel_load_filter=options["wheel_load_filter"],
            ),
            faults=faults,
            safety=SafetyLimits(
                max_roll=math.radians(s["max_roll_deg"]),
                max_pitch=math.radians(s["max_pitch_deg"]),
                tipover_hold=s["tipover_hold"],
                stop_on_tipover=s["stop_on_tipover"],
                ground_contact_hold=s["ground_contact_hold"],
                min_wheels_on_ground=s["min_wheels_on_ground"],
            ),
            contact=ContactSettings(timestep=dt, solref=(max(0.004, 2 * dt), 1.0)),
            wheel_collision=options["wheel_collision"],
            tyre=TyreSettings(
                stiffness=options["tyre_stiffness"],
                damping_ratio=options["tyre_damping_ratio"],
                impedance=options["tyre_impedance"],
                onset=options["tyre_onset"],
            )
            if options["tyre_stiffness"] > 0
            else None,
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: [mujoco] {exc}") from None


def build_mujoco_simulation(sc):
    """(simulation, adapter, options) for a scenario, ready to ``run``."""
    from hylos.model.registry import vehicle_mjcf
    from hylos.sim.mujoco_sim import MujocoSimulation

    options = mujoco_options(sc)
    vehicle = sc.build_vehicle()
    terrain = mujoco_terrain(sc, sc.build_terrain(), options)
    adapter = build_scenario_controller(sc, vehicle, options)
    config = sim_config(sc, options)
    try:
        sim = MujocoSimulation(vehicle, vehicle_mjcf(sc.vehicle), terrain, config, adapter)
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: [mujoco] {exc}") from None
    adapter.attach(sim)
    return sim, adapter, options


def video_config(sc, path: str | Path, options: dict[str, Any] | None = None, **overrides):
    """The :class:`~hylos.sim.mujoco_sim.VideoConfig` of ``[mujoco.video]`` writing ``path``."""
    from hylos.sim.mujoco_sim import VideoConfig

    v = dict((options or mujoco_options(sc))["video"])
    v.update({k: val for k, val in overrides.items() if val is not None})
    return VideoConfig(path=Path(path), **v)


def run_mujoco(
    sc,
    *,
    video=None,
    progress: Callable[[float, float], None] | None = None,
    prepared=None,
) -> SimLog:
    """Run a scenario on MuJoCo; returns its :class:`SimLog` (module docstring).

    Parameters
    ----------
    sc : the :class:`~hylos.sim.scenario.Scenario`.
    video : a :class:`~hylos.sim.mujoco_sim.VideoConfig` (headless MP4), or None.
    progress : called with (t, duration) [s] at every control tick.
    prepared : the result of :func:`build_mujoco_simulation` (e.g. with a viewer attached).
    """
    from hylos.errors import SimulationError

    sim, adapter, options = prepared if prepared is not None else build_mujoco_simulation(sc)
    try:
        res = sim.run(video=video, progress=progress)
    except InvalidParameterError as exc:
        # e.g. the vehicle left a heightfield (outside='raise')
        raise SimulationError(f"{sc.source}: the MuJoCo run stopped: {exc}") from None
    return result_to_log(res, sim, adapter, sc)


# --- SimResult -> SimLog ------------------------------------------------------------------------
def _plane_normal(points: np.ndarray) -> np.ndarray:
    c = points - points.mean(axis=-2, keepdims=True)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    n = vt[..., -1, :]
    return n * np.where(n[..., 2:3] < 0, -1.0, 1.0)


def result_to_log(res, sim, adapter: ScenarioControllerAdapter, sc=None) -> SimLog:
    """The standard channels of a MuJoCo run (see :data:`~hylos.sim.log.STANDARD_CHANNELS`).

    From the run's samples: contact forces of the ground on each wheel in the contact frames
    (t_i = sigma_i x n_i / |sigma_i x n_i|, l_i = n_i x t_i, n_i the terrain normal below the
    wheel, sigma_i the wheel axis from the joints and the platform attitude); traction ratios
    (Eq. 11), tip-over angles (Eq. 10, true contact points and COM, gravity) and Phi (Eq. 12);
    the posture vector (Eq. 15) from the true contacts; the ground's equivalent attitude (the
    average plane of the contacts, Fig. 14); controller outputs held from their tick.
    """
    from hylos.analysis import axis_names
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
    phi = objective(theta, rho)
    r = np.einsum("kji,knj->kni", R, pts - res.position[:, None, :])
    p = posture_from_contacts(res.roll, res.pitch, _R(r))
    gp, gr = attitude_on_normal(_plane_normal(pts), res.yaw)
    gap = normals[..., 2] * (pts[..., 2] - sim.terrain.height(pts[..., :2]))
    in_contact = force[..., 2] > CONTACT_FORCE_THRESHOLD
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
    labels = {
        **standard_labels(v),
        "force_world": (legs, ("x", "y", "z")),
        "contact_point": (legs, ("x", "y", "z")),
        "com": (("x", "y", "z"),),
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
    else:
        meta["controller_mode"] = "posture" if res.controller != "none" else "none"
    if sc is not None:
        meta.update(scenario=sc.name, scenario_source=sc.source, seed=sc.seed)
    return SimLog(channels=channels, labels=labels, meta=meta)


class _R:
    """Minimal stand-in for ContactGeometry in :func:`posture_from_contacts` (only ``r``)."""

    def __init__(self, r: np.ndarray) -> None:
        self.r = r


# --- still frames -------------------------------------------------------------------------------
def render_still(
    sc,
    path: str | Path,
    *,
    at_time: float | None = None,
    width: int = 480,
    height: int = 320,
    distance: float = 2.0,
    azimuth: float = 150.0,
    elevation: float = -22.0,
) -> Path:
    """Run ``sc`` for ``at_time`` seconds (default its duration) and save one rendered frame
    (PNG, headless) of the robot at that instant."""
    import imageio.v3 as iio
    import mujoco

    from hylos.sim.mujoco_sim import ensure_headless_gl

    if at_time is not None:
        sc = sc.with_overrides(duration=float(at_time))
    sim, adapter, options = build_mujoco_simulation(sc)
    sim.run()
    ensure_headless_gl()
    m = sim.model
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    renderer = mujoco.Renderer(m, height, width)
    try:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
        cam.lookat[:] = sim.data.xpos[sim.map.platform_body]
        renderer.update_scene(sim.data, camera=cam)
        img = renderer.render()
    finally:
        renderer.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, img, optimize=True)
    return path


def display_available() -> bool:
    """True when an interactive window can be opened (X11/Wayland display, macOS, Windows)."""
    import os
    import sys

    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(sim):
    """An interactive passive ``mujoco.viewer`` on the simulation; a clear HylosError when no
    display is available (never a traceback)."""
    if not display_available():
        raise HylosError(
            "--viewer needs a display, and none is available (DISPLAY and WAYLAND_DISPLAY are "
            "unset); run without --viewer, or use --video to render an MP4 headless"
        )
    try:
        import mujoco.viewer

        return mujoco.viewer.launch_passive(sim.model, sim.data)
    except Exception as exc:  # GLFW/display failures come in many types
        raise HylosError(
            f"--viewer could not open a window ({type(exc).__name__}: {exc}); use --video "
            "to render an MP4 headless"
        ) from None


register_engine(ENGINE_NAME, run_mujoco)
register_section(ENGINE_NAME, validate_mujoco_section)
for _name, _tt in TERRAINS.items():
    register_terrain(_name, _tt)

__all__ = [
    "CONTACT_FORCE_THRESHOLD",
    "ENGINE_NAME",
    "IMPLEMENTATIONS",
    "ScenarioControllerAdapter",
    "TERRAINS",
    "TickRecord",
    "build_mujoco_simulation",
    "build_scenario_controller",
    "twist_gain_for",
    "display_available",
    "mujoco_options",
    "mujoco_terrain",
    "open_viewer",
    "render_still",
    "result_to_log",
    "run_mujoco",
    "sim_config",
    "validate_mujoco_section",
    "video_config",
]
