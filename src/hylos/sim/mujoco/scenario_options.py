"""The scenario section ``[mujoco]``: its keys, defaults and checks.

All keys are optional (defaults in brackets)::


    [mujoco]
    timestep = 0.002          # [s] physics step
    settle_time = 0.3         # [s] braked rest before t = 0 (not logged)
    speed_ramp = 0.5          # [s] time to reach the commanded speed
    wheel_collision = "sphere" # or "cylinder"
    actuators = "auto"        # "model": the file's own actuators where it has them (rate
                              # commands on posture and wheel joints: <velocity> or
                              # <intvelocity>; angles on steering: <position>), the tuned
                              # servos elsewhere; "tuned": the tuned servos everywhere; "auto":
                              # "tuned" for the built-in vehicles, "model" for a file
                              # (hylos.sim.mujoco.actuators)
    implementation = "library" # "library": hylos.control.PostureController; "simple": the
                               # engine's SimpleSuboptimalController stand-in
    twist_gain = 0.003        # [m/s] load-balancing gain: PostureController's ``twist_gain``
                              # or the stand-in's ``k_twist``; overrides ``[controller]
                              # twist_gain``; both omitted: with tyres the library controller
                              # gets the gain of the stability rule, g = k_w n k_c T / sum f
                              # = twist_loop_gain with k_c the measured servo + tyre stiffness
                              # (hylos.sim.mujoco.settings.stable_twist_gain); without tyres
                              # and for the stand-in each controller's own default
    twist_loop_gain = 0.5     # g of that rule, in (0, 2)
    wheel_load_filter = "mean" # contact-force sensors averaged over the control period
                              # ("mean") or sampled at the tick ("instant")
    tyre_stiffness = 0.0      # [N/m] compliant tyres (hylos.sim.mujoco.settings.TyreSettings);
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
    wheel_drive = "speed"     # "speed": rate servos on the wheels; "torque": torque motors,
                              # the torques of a contact-force distribution (Eq. 9) from the
                              # measured state plus a speed loop (hylos.sim.mujoco.wheel_torque)
    torque_forces = "traction-optimal" # that distribution: or "min-norm" (Eq. 13)
    wheel_torque_limit = 3.0  # [N m] per wheel motor
    wheel_speed_loop_gain = 0.5 # g of the speed loop K = g m_eff / T, in (0, 2)
    wheel_speed_integral_time = 1.0 # [s] its integral time (0: none)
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
    width = 640  height = 480  fps = 25.0  distance = 1.8  azimuth = 135.0  elevation = -25.0
    overlay = true            # time, pitch, roll and m_s drawn on each frame
"""

from __future__ import annotations

from typing import Any

from hylos.errors import ScenarioError
from hylos.sim import scenario_checks as checks

ENGINE_NAME = "mujoco"
IMPLEMENTATIONS = ("library", "simple")


_TOP = {
    "timestep": 0.002,
    "settle_time": 0.3,
    "speed_ramp": 0.5,
    "wheel_collision": "sphere",
    "actuators": "auto",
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
    "wheel_drive": "speed",
    "torque_forces": "traction-optimal",
    "wheel_torque_limit": 3.0,
    "wheel_speed_loop_gain": 0.5,
    "wheel_speed_integral_time": 1.0,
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
    "width": 640,
    "height": 480,
    "fps": 25.0,
    "distance": 1.8,
    "azimuth": 135.0,
    "elevation": -25.0,
    "overlay": True,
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
    """``mujoco.<key>`` as a finite float within ``[lo, hi]`` (``(lo, hi]`` if ``strict``)."""
    return checks.number(source, f"mujoco.{key}", v, lo=lo, hi=hi, lo_open=strict)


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
    from hylos.sim.mujoco.settings import ContactSettings  # noqa: F401  (import check only)

    if out["wheel_collision"] not in ("sphere", "cylinder"):
        raise _err(
            source, "wheel_collision", f"{out['wheel_collision']!r}; choose one of sphere, cylinder"
        )
    from hylos.sim.mujoco.actuators import ACTUATOR_SOURCES

    if out["actuators"] not in ACTUATOR_SOURCES:
        raise _err(
            source,
            "actuators",
            f"{out['actuators']!r}; choose one of {', '.join(ACTUATOR_SOURCES)} (auto: the "
            "file's own where it has them, the tuned servos elsewhere and for built-in vehicles)",
        )
    if out["implementation"] not in IMPLEMENTATIONS:
        raise _err(
            source,
            "implementation",
            f"{out['implementation']!r} unknown; choose one of {', '.join(IMPLEMENTATIONS)}",
        )
    if out["twist_gain"] is not None:
        out["twist_gain"] = _num(source, "twist_gain", out["twist_gain"], lo=0.0)
    from hylos.sim.mujoco.settings import TYRE_STIFFNESS_RANGE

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
    from hylos.sim.mujoco.config import WHEEL_LOAD_FILTERS

    if out["wheel_load_filter"] not in WHEEL_LOAD_FILTERS:
        raise _err(
            source,
            "wheel_load_filter",
            f"{out['wheel_load_filter']!r}; choose one of {', '.join(WHEEL_LOAD_FILTERS)}",
        )
    from hylos.sim.mujoco.wheel_torque import TORQUE_FORCES, WHEEL_DRIVES

    if out["wheel_drive"] not in WHEEL_DRIVES:
        raise _err(
            source,
            "wheel_drive",
            f"{out['wheel_drive']!r}; choose one of {', '.join(WHEEL_DRIVES)} (speed: rate "
            "servos; torque: motors with the torques of a force distribution)",
        )
    if out["torque_forces"] not in TORQUE_FORCES:
        raise _err(
            source,
            "torque_forces",
            f"{out['torque_forces']!r}; choose one of {', '.join(TORQUE_FORCES)}",
        )
    out["wheel_torque_limit"] = _num(
        source, "wheel_torque_limit", out["wheel_torque_limit"], lo=0.0, strict=True, hi=1e4
    )
    g_v = _num(source, "wheel_speed_loop_gain", out["wheel_speed_loop_gain"], lo=0.0)
    if g_v >= 2:
        raise _err(source, "wheel_speed_loop_gain", f"{g_v} must be < 2 (the loop's stability)")
    out["wheel_speed_loop_gain"] = g_v
    out["wheel_speed_integral_time"] = _num(
        source, "wheel_speed_integral_time", out["wheel_speed_integral_time"], lo=0.0, hi=1e3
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
    from hylos.sim.mujoco.config import MAX_FAULT_DISTANCE, MAX_PAYLOAD_MASS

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
    if not isinstance(v["overlay"], bool):
        raise _err(source, "video.overlay", f"{v['overlay']!r}: true or false")
    return out


def mujoco_options(sc) -> dict[str, Any]:
    """The scenario's ``[mujoco]`` table, defaults filled (also when the section is absent)."""
    table = sc.extra.get(ENGINE_NAME)
    return table if table is not None else validate_mujoco_section({}, sc.source)
