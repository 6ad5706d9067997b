"""Parsing scenario files: the TOML table of a built-in scenario or a file, its sections and
keys checked, into a :class:`~hylos.sim.scenario.Scenario` (:func:`scenario_from_dict`,
:func:`load_scenario`). The layout of the file is in :mod:`hylos.sim.scenario`'s docstring."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from hylos import limits
from hylos.errors import ScenarioError
from hylos.sim import scenario_checks as checks
from hylos.sim.scenario import (
    BUILTIN_SCENARIOS,
    EXTRA_SECTIONS,
    SECTION_VALIDATORS,
    TERRAIN_TYPES,
    Scenario,
    _validate,
    load_plugins,
)
from hylos.sim.scenario_checks import bad as _bad
from hylos.sim.scenario_checks import coordinate as _coordinate
from hylos.sim.scenario_checks import number as _number
from hylos.sim.scenario_checks import text as _text
from hylos.sim.scenario_overrides import VEHICLE_PARAM_KEYS, apply_settings, vehicle_params

# --- sections and keys -------------------------------------------------------------------
_TOP = {"name", "description", "duration", "seed"}
_SECTIONS: dict[str, dict[str, Any]] = {
    "vehicle": {"name": "hylos", "backend": "closed-form", **dict.fromkeys(VEHICLE_PARAM_KEYS)},
    "terrain": {},  # per type
    "motion": {
        "speed": 0.15,
        "lateral": 0.0,
        "heading_deg": 0.0,
        "yaw_rate_deg": 0.0,
        "start": [0.0, 0.0],
        "heading_gain": 0.0,
    },
    "controller": {
        "type": "suboptimal",
        "rate_hz": 10.0,
        "gain": None,
        "gains": None,
        "normals": "average-plane",
        "zg_model": "exact",
        "z_g": None,
        "pitch_deg": 0.0,
        "posture": None,
        "twist_gain": None,
        "twist_integral_time": None,
        "twist_integral_limit": None,
        "joint_margin_deg": None,
        "joint_margin_m": None,
    },
    "sim": {"engine": "kinematic", "dt": 0.01, "log_hz": 20.0, "contact_tolerance": 1e-3},
    "sensors": {"inclinometer_noise_deg": 0.0},
    "outputs": {"formats": ["csv"], "figure": False},
}


def _table(source: str, data: dict, section: str) -> dict:
    table = data.get(section, {})
    if not isinstance(table, dict):
        raise _bad(source, f"[{section}]", "must be a table")
    allowed = _SECTIONS[section]
    if section != "terrain":
        for key in table:
            if key not in allowed:
                raise _bad(
                    source,
                    f"{section}.{key}",
                    f"unknown key; valid keys are {', '.join(sorted(allowed))}",
                )
    return {**{k: v for k, v in allowed.items()}, **table}


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a parsed scenario table and build a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a TOML table")
    load_plugins()
    for key in data:
        if key in _TOP or key in _SECTIONS or key in EXTRA_SECTIONS:
            continue
        valid = sorted(_TOP | set(_SECTIONS) | EXTRA_SECTIONS)
        raise _bad(source, key, f"unknown key or section; valid ones are {', '.join(valid)}")
    name = _text(
        source, "name", data.get("name", Path(source).stem if source != "<dict>" else "scenario")
    )
    duration = _number(source, "duration", data.get("duration", 30.0), positive=True)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _bad(source, "seed", f"{seed!r} must be an integer >= 0")
    veh = _table(source, data, "vehicle")
    for key in ("name", "backend"):
        _text(source, f"vehicle.{key}", veh[key])
    dims = {k: veh[k] for k in VEHICLE_PARAM_KEYS if veh.get(k) is not None}
    vehicle_name = _vehicle_path(str(veh["name"]), source)
    if dims:
        vehicle_params(vehicle_name, dims, source)  # checked as the parameter file would be
    ter = data.get("terrain")
    if not isinstance(ter, dict) or "type" not in ter:
        raise _bad(
            source,
            "[terrain] type",
            f"missing; choose one of {', '.join(sorted(TERRAIN_TYPES))}",
        )
    ttype = ter["type"]
    if not isinstance(ttype, str) or ttype not in TERRAIN_TYPES:
        raise _bad(
            source,
            "terrain.type",
            f"{ttype!r} unknown; choose one of {', '.join(sorted(TERRAIN_TYPES))}",
        )
    spec = TERRAIN_TYPES[ttype]
    params = {}
    for key, value in ter.items():
        if key == "type":
            continue
        if key not in spec.defaults:
            raise _bad(
                source,
                f"terrain.{key}",
                f"unknown key for type {ttype!r}; valid keys are "
                + ", ".join(sorted(spec.defaults)),
            )
        params[key] = _terrain_value(source, key, value, spec.defaults[key])
    for key, default in spec.defaults.items():
        if key not in params:
            if default is None:
                raise _bad(source, f"terrain.{key}", f"required for terrain type {ttype!r}")
            params[key] = default
    if spec.prepare is not None:
        params = spec.prepare(dict(params), _base_dir(source), source)
    mot = _table(source, data, "motion")
    ctl = _table(source, data, "controller")
    sim = _table(source, data, "sim")
    sen = _table(source, data, "sensors")
    out = _table(source, data, "outputs")
    start = mot["start"]
    if not (isinstance(start, list) and len(start) == 2):
        raise _bad(source, "motion.start", f"{start!r} must be [x, y] in metres")
    start = (
        _coordinate(source, "motion.start", start[0]),
        _coordinate(source, "motion.start", start[1]),
    )
    v_max, heading_max = limits.MAX_SPEED, limits.MAX_HEADING_DEG
    speed = {
        key: _number(source, f"motion.{key}", mot[key], lo=-v_max, hi=v_max, unit="m/s")
        for key in ("speed", "lateral")
    }
    heading_deg = _number(
        source, "motion.heading_deg", mot["heading_deg"], lo=-heading_max, hi=heading_max,
        unit="deg (ten turns)",
    )  # fmt: skip
    yaw_rate_deg = _number(
        source, "motion.yaw_rate_deg", mot["yaw_rate_deg"], lo=-3600, hi=3600, unit="deg/s"
    )
    if ctl["gain"] is not None and ctl["gains"] is not None:
        raise _bad(source, "controller.gains", "give either gain (one number) or gains, not both")
    if ctl["gains"] is not None:
        if not isinstance(ctl["gains"], list):
            raise _bad(source, "controller.gains", "must be a list of numbers [1/s]")
        gains: tuple[float, ...] | float = tuple(
            _number(source, "controller.gains", g, nonneg=True) for g in ctl["gains"]
        )
    else:
        g = 2.0 if ctl["gain"] is None else ctl["gain"]
        gains = _number(source, "controller.gain", g, nonneg=True)
    posture = ctl["posture"]
    if posture is not None:
        if not isinstance(posture, list):
            raise _bad(source, "controller.posture", "must be a list (roll, pitch, z_g, x_i...)")
        posture = tuple(
            _number(source, "controller.posture", x, lo=-limits.MAX_COORDINATE,
                    hi=limits.MAX_COORDINATE)
            for x in posture
        )  # fmt: skip
        if len(posture) >= 3 and posture[2] >= 0:
            raise _bad(
                source,
                "controller.posture",
                f"z_g = {posture[2]!r} m must be < 0 (the contacts are below the platform origin)",
            )
    formats = out["formats"]
    if isinstance(formats, str):
        formats = [formats]
    if not isinstance(formats, list):
        raise _bad(source, "outputs.formats", "must be a list among csv, parquet")
    figure = out["figure"]
    if not isinstance(figure, bool):
        raise _bad(source, "outputs.figure", f"{figure!r} must be true or false")
    z_g = ctl["z_g"]
    if z_g is not None and _number(source, "controller.z_g", z_g) >= 0:
        raise _bad(
            source,
            "controller.z_g",
            f"{z_g!r} m must be < 0: z_g is the mean contact height below the platform origin "
            "(Hylos' nominal: -0.25 m)",
        )
    twist = ctl["twist_gain"]
    t_i, t_lim = ctl["twist_integral_time"], ctl["twist_integral_limit"]
    jm_deg, jm_m = ctl["joint_margin_deg"], ctl["joint_margin_m"]
    sc = Scenario(
        joint_margin=(
            None
            if jm_deg is None
            else math.radians(
                _number(source, "controller.joint_margin_deg", jm_deg, lo=0, hi=45, unit="deg")
            ),
            None
            if jm_m is None
            else _number(source, "controller.joint_margin_m", jm_m, lo=0, hi=1, unit="m"),
        ),
        twist_gain=None
        if twist is None
        else _number(source, "controller.twist_gain", twist, nonneg=True),
        twist_integral_time=None
        if t_i is None
        else _number(source, "controller.twist_integral_time", t_i, nonneg=True),
        twist_integral_limit=None
        if t_lim is None
        else _number(source, "controller.twist_integral_limit", t_lim, nonneg=True),
        name=name,
        description=str(data.get("description", "")),
        duration=duration,
        seed=int(seed),
        vehicle=vehicle_name,
        vehicle_params=dims,
        backend=str(veh["backend"]),
        terrain_type=ttype,
        terrain_params=params,
        speed=speed["speed"],
        lateral=speed["lateral"],
        heading=math.radians(heading_deg),
        yaw_rate=math.radians(yaw_rate_deg),
        start=start,
        heading_gain=_number(
            source, "motion.heading_gain", mot["heading_gain"], lo=0, hi=100, unit="1/s"
        ),
        controller=_text(source, "controller.type", ctl["type"]),
        rate_hz=_number(source, "controller.rate_hz", ctl["rate_hz"], positive=True),
        gains=gains,
        normals=str(ctl["normals"]),
        zg_model=str(ctl["zg_model"]),
        z_g=None if z_g is None else _coordinate(source, "controller.z_g", z_g),
        pitch=math.radians(
            _number(source, "controller.pitch_deg", ctl["pitch_deg"], lo=-89.9, hi=89.9, unit="deg")
        ),
        posture=posture,
        engine=_text(source, "sim.engine", sim["engine"]),
        dt=_number(source, "sim.dt", sim["dt"], positive=True),
        log_hz=_number(source, "sim.log_hz", sim["log_hz"], positive=True),
        contact_tolerance=_number(
            source,
            "sim.contact_tolerance",
            sim["contact_tolerance"],
            positive=True,
            hi=0.1,
            unit="m",
        ),  # fmt: skip
        inclinometer_noise=math.radians(
            _number(
                source,
                "sensors.inclinometer_noise_deg",
                sen["inclinometer_noise_deg"],
                lo=0,
                hi=90,
                unit="deg",
            )  # fmt: skip
        ),
        formats=tuple(str(f) for f in formats),
        figure=figure,
        source=source,
        extra={k: _extra_section(data, k, source) for k in EXTRA_SECTIONS if k in data},
    )
    _validate(sc)
    sc.build_terrain()  # the terrain's own checks, at load time
    return sc


def _terrain_value(source: str, key: str, value: Any, default: Any) -> Any:
    """A ``[terrain]`` value of the kind of its default (number, list, string, bool)."""
    dotted = f"terrain.{key}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _bad(source, dotted, f"{value!r} must be true or false")
    elif isinstance(default, (int, float)):
        number = _number(source, dotted, value)
        return value if isinstance(default, int) and isinstance(value, int) else number
    elif isinstance(default, list) and not isinstance(value, list):
        raise _bad(source, dotted, f"{value!r} must be a list like {default!r}")
    return value


def _vehicle_path(name: str, source: str) -> str:
    """A vehicle file named relative to the scenario file, else the name as given."""
    if Path(name).suffix.lower() in (".xml", ".mjcf", ".urdf", ".toml"):
        candidate = _base_dir(source) / name
        if not Path(name).is_absolute() and candidate.is_file():
            return str(candidate)
    return name


def _base_dir(source: str) -> Path:
    """Folder that relative paths of a scenario refer to: the file's, or the built-in data."""
    prefix = "built-in scenario "
    if source.startswith(prefix):
        return Path(str(resources.files("hylos.sim").joinpath("data")))
    if source == "<dict>":
        return Path.cwd()
    return Path(source).resolve().parent


def _extra_section(data: dict, name: str, source: str) -> Any:
    table = data[name]
    if not isinstance(table, dict):
        raise _bad(source, f"[{name}]", "must be a table")
    validate = SECTION_VALIDATORS.get(name)
    return validate(table, source) if validate is not None else table


def load_scenario(name_or_path: str | Path, settings: dict[str, Any] | None = None) -> Scenario:
    """A built-in scenario by name (:data:`BUILTIN_SCENARIOS`) or a TOML file path, with the
    dotted-key ``settings`` (``{"motion.heading_deg": 90}``) applied to its table before it is
    validated (:mod:`hylos.sim.scenario_overrides`)."""
    data, source = load_scenario_table(name_or_path)
    if not settings:
        return scenario_from_dict(data, source)
    try:
        return scenario_from_dict(apply_settings(data, settings), source)
    except ScenarioError as exc:
        text = str(exc)
        named = [k for k in settings if k in text or k.split(".")[-1] in text]
        shown = ", ".join(f"{k}={settings[k]!r}" for k in (named or settings))
        raise ScenarioError(f"{text} (set by {shown})") from None


def load_scenario_table(name_or_path: str | Path) -> tuple[dict, str]:
    """(the parsed TOML table, its source name) of a built-in scenario or a TOML file."""
    load_plugins()
    text_name = str(name_or_path)
    if text_name in BUILTIN_SCENARIOS and not isinstance(name_or_path, Path):
        text = resources.files("hylos.sim").joinpath("data", f"{text_name}.toml").read_text("utf-8")
        source = f"built-in scenario {text_name}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                f"scenario {text_name!r} is neither a built-in scenario "
                f"({', '.join(BUILTIN_SCENARIOS)}) nor an existing TOML file"
            )
        text = checks.read_toml_text(path, ScenarioError)
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    return data, source
