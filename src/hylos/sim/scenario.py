"""Scenario files (TOML): what to simulate, validated, and the registries behind them.

Layout (every key optional except ``[terrain] type``; defaults in brackets)::

    name = "my-run"            description = "..."
    duration = 30.0            # [s]                      seed = 0
    [vehicle]     name = "hylos" (built-in name or model file), backend = "closed-form";
                  Hylos dimensions l_1 = 0.25 etc. (hylos.sim.scenario_overrides)
    [terrain]     type = "two-slopes" | "plane" | "profile" | any registered type, + its keys
    [motion]      speed [0.15 m/s], lateral [0 m/s], heading_deg [0], yaw_rate_deg [0 deg/s],
                  start [[0, 0] m], heading_gain [0 1/s]
    [controller]  type = "suboptimal" | "none" | "fixed" | "optimal"; rate_hz [10];
                  gain [2.0] or gains [3 + n numbers];
                  normals ["average-plane" | "known" | "estimated"];
                  zg_model ["exact" | "paper"]; z_g [m], pitch_deg [0] (suboptimal);
                  posture [3 + n numbers: roll, pitch (rad), z_g, x_i (m)] (fixed);
                  twist_gain [m/s] (load balancing k_w of hylos.control.load_balance, both
                  engines; omitted: the library default on the kinematic engine, the
                  stability-rule gain on MuJoCo, see hylos.sim.mujoco.scenario_controller);
                  twist_integral_time [s] (integral action of the load balancing, 0: off),
                  twist_integral_limit [m/s] (its clamp);
                  joint_margin_deg [10 deg] (hinges), joint_margin_m [0.01 m] (slides): the
                  optimal target's distance from the posture-joint limits (type "optimal")
    [sim]         engine ["kinematic"], dt [0.01 s], log_hz [20], contact_tolerance [0.001 m]
    [sensors]     inclinometer_noise_deg [0]
    [outputs]     formats [["csv"]] (csv, parquet), figure [true]

Terrain types live in :data:`TERRAIN_TYPES` (name -> :class:`TerrainType`: a factory and its
keys with defaults, and an optional ``prepare`` hook run at load time, e.g. to resolve a
heightmap path relative to the scenario file); add one with :func:`register_terrain`. Engines
live in :data:`ENGINES` (name -> runner ``(scenario) -> SimLog``). Engine-specific sections
(e.g. ``[mujoco]``) are declared with :func:`register_section` (with a validator) and kept,
validated, in :attr:`Scenario.extra`. The modules of :data:`PLUGINS`
(:mod:`hylos.sim.mujoco.scenario_engine`: engine ``mujoco``, heightfield terrain types,
``[mujoco]``)
are imported before the first scenario is parsed (:func:`load_plugins`).

Built-in scenarios (:data:`BUILTIN_SCENARIOS`) are the TOML files of ``hylos/sim/data``:
``paper-exp-slopes`` (Figs. 13-14), ``paper-sim-irregular`` (Figs. 9-12) and
``paper-exp-irregular`` (Figs. 15-16).

Every problem raises :class:`~hylos.errors.ScenarioError` naming the file, the key and the
valid choices. Types, ranges and resource limits (steps, log size, fixed postures in the
workspace, faults that can act): :mod:`hylos.sim.scenario_checks`, :mod:`hylos.limits`.

Overrides by dotted key (``hylos simulate --set motion.heading_deg=90``, campaign variants):
``load_scenario(name, settings={...})``, applied to the TOML table before it is validated
(:mod:`hylos.sim.scenario_overrides`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from hylos import limits
from hylos.errors import HylosError, ScenarioError
from hylos.sim import scenario_checks as checks
from hylos.sim.scenario_checks import bad as _bad
from hylos.sim.scenario_checks import coordinate as _coordinate
from hylos.sim.scenario_checks import number as _number
from hylos.sim.scenario_checks import text as _text
from hylos.sim.scenario_overrides import VEHICLE_PARAM_KEYS, apply_settings, vehicle_params
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import TWO_SLOPES_DEFAULTS, ProfileTerrain, two_slopes

CONTROLLER_TYPES = ("none", "suboptimal", "fixed", "optimal")


def _builtin_names() -> tuple[str, ...]:
    """The TOML files shipped in ``hylos/sim/data`` (their stems), sorted."""
    data = resources.files("hylos.sim").joinpath("data")
    return tuple(sorted(f.name[:-5] for f in data.iterdir() if f.name.endswith(".toml")))


#: names of the built-in scenarios: every ``hylos/sim/data/*.toml`` (e.g. paper-exp-slopes,
#: paper-exp-irregular, paper-sim-irregular).
BUILTIN_SCENARIOS = _builtin_names()


@dataclass(frozen=True)
class TerrainType:
    """A terrain factory and its keys: ``defaults`` maps key -> default (None: required).

    ``prepare(params, base_dir, source) -> params``, if given, runs when the scenario is loaded:
    it may check the keys and resolve paths relative to ``base_dir`` (the scenario file's
    folder), raising :class:`~hylos.errors.ScenarioError` naming the key.
    """

    factory: Callable[..., Terrain]
    defaults: dict[str, Any]
    description: str = ""
    prepare: Callable[[dict[str, Any], Path, str], dict[str, Any]] | None = None


def _plane(slope_deg: float, downhill_azimuth_deg: float, z0: float) -> Terrain:
    return PlaneTerrain(math.radians(slope_deg), math.radians(downhill_azimuth_deg), z0)


def _profile(
    breakpoints: list, slopes_deg: list, blend: float, azimuth_deg: float, h0: float
) -> Terrain:
    return ProfileTerrain(
        breakpoints,
        [math.tan(math.radians(a)) for a in slopes_deg],
        blend,
        math.radians(azimuth_deg),
        h0,
    )


#: terrain type name -> TerrainType.
TERRAIN_TYPES: dict[str, TerrainType] = {
    "plane": TerrainType(
        _plane,
        {"slope_deg": 0.0, "downhill_azimuth_deg": 0.0, "z0": 0.0},
        "planar slope descending towards downhill_azimuth",
    ),
    "two-slopes": TerrainType(
        two_slopes, dict(TWO_SLOPES_DEFAULTS), "the paper's first experiment (Fig. 13)"
    ),
    "profile": TerrainType(
        _profile,
        {"breakpoints": None, "slopes_deg": None, "blend": 0.0, "azimuth_deg": 0.0, "h0": 0.0},
        "piecewise-linear height profile along azimuth (signed slopes, < 0 descends)",
    ),
}

#: engine name -> runner(scenario) -> SimLog (filled below and by other engines).
ENGINES: dict[str, Callable[[Scenario], Any]] = {}
#: extra (engine-specific) sections accepted in scenario files.
EXTRA_SECTIONS: set[str] = set()
#: validators of extra sections: name -> (table, source) -> validated table.
SECTION_VALIDATORS: dict[str, Callable[[dict[str, Any], str], dict[str, Any]]] = {}
#: modules imported (if importable) before a scenario is parsed: they register engines,
#: terrain types and sections.
PLUGINS = ("hylos.sim.mujoco.scenario_engine",)
_plugins_loaded = False


def load_plugins() -> None:
    """Import the :data:`PLUGINS` once (a missing optional dependency is skipped)."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    import importlib

    for name in PLUGINS:
        try:
            importlib.import_module(name)
        except ImportError:  # pragma: no cover - optional engine not installed
            pass


def register_terrain(name: str, terrain_type: TerrainType) -> None:
    """Make ``[terrain] type = name`` available in scenario files."""
    TERRAIN_TYPES[name] = terrain_type


def register_engine(name: str, runner: Callable[[Scenario], Any]) -> None:
    """Make ``--engine name`` / ``[sim] engine = name`` available."""
    ENGINES[name] = runner


def register_section(
    name: str, validate: Callable[[dict[str, Any], str], dict[str, Any]] | None = None
) -> None:
    """Accept an engine-specific top-level section ``[name]`` (kept in Scenario.extra).

    ``validate(table, source)`` checks the table when the scenario is loaded and returns the
    table kept (raising :class:`~hylos.errors.ScenarioError` naming the key).
    """
    EXTRA_SECTIONS.add(name)
    if validate is not None:
        SECTION_VALIDATORS[name] = validate


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; angles converted to radians, see the module docstring."""

    name: str
    description: str
    duration: float
    seed: int
    vehicle: str
    backend: str
    terrain_type: str
    terrain_params: dict[str, Any]
    speed: float
    lateral: float
    heading: float
    yaw_rate: float
    start: tuple[float, float]
    heading_gain: float
    controller: str
    rate_hz: float
    gains: tuple[float, ...] | float
    normals: str
    zg_model: str
    z_g: float | None
    pitch: float
    posture: tuple[float, ...] | None
    engine: str
    dt: float
    log_hz: float
    contact_tolerance: float
    inclinometer_noise: float
    formats: tuple[str, ...]
    figure: bool
    source: str = "<dict>"
    extra: dict[str, Any] = field(default_factory=dict)
    twist_gain: float | None = None
    twist_integral_time: float | None = None
    twist_integral_limit: float | None = None
    joint_margin: tuple[float | None, float | None] = (None, None)  #: hinge [rad], slide [m]
    #: Hylos dimensions of ``[vehicle]`` (parameter-TOML units), applied to the vehicle's
    #: parameter file (:func:`hylos.sim.scenario_overrides.vehicle_params`)
    vehicle_params: dict[str, Any] = field(default_factory=dict)

    def build_terrain(self) -> Terrain:
        """The terrain, from :data:`TERRAIN_TYPES`."""
        spec = TERRAIN_TYPES[self.terrain_type]
        try:
            return spec.factory(**self.terrain_params)
        except HylosError as exc:
            raise ScenarioError(f"{self.source}: [terrain] {exc}") from None
        except (TypeError, ValueError, OverflowError) as exc:  # a value of the wrong kind
            raise ScenarioError(
                f"{self.source}: [terrain] type {self.terrain_type!r}: bad value ({exc}); see "
                "docs/scenarios.md for its keys"
            ) from None

    def hylos_params(self):
        """The Hylos parameters with ``[vehicle]`` dimensions applied (None without any)."""
        if not self.vehicle_params:
            return None
        return vehicle_params(self.vehicle, self.vehicle_params, self.source)

    def vehicle_mjcf(self) -> str:
        """The MJCF text of the scenario's vehicle (its ``[vehicle]`` dimensions applied)."""
        params = self.hylos_params()
        if params is not None:
            from hylos.model.mjcf_hylos import hylos_mjcf

            return hylos_mjcf(params)
        from hylos.model.registry import vehicle_mjcf

        return vehicle_mjcf(self.vehicle)

    def build_vehicle(self):
        """The vehicle (``hylos.model.registry.get_vehicle`` when available)."""
        params = self.hylos_params()
        if params is not None:
            from hylos.model.registry import _check_backend

            _check_backend(self.backend)
            if self.backend == "mujoco":
                from hylos.model.mjcf_hylos import hylos_mujoco_vehicle

                return hylos_mujoco_vehicle(params)
            from hylos.model.hylos_closed_form import HylosClosedForm

            return HylosClosedForm(params)
        try:
            from hylos.model.registry import get_vehicle
        except ImportError:  # pragma: no cover - registry not there yet
            from hylos.model.hylos_closed_form import HylosClosedForm

            if self.vehicle != "hylos":
                raise ScenarioError(
                    f"{self.source}: vehicle {self.vehicle!r}: only 'hylos' is available"
                ) from None
            return HylosClosedForm()
        return get_vehicle(self.vehicle, backend=self.backend)

    def with_overrides(self, **kwargs: Any) -> Scenario:
        """A copy with fields replaced (validated again)."""
        data = dict(self.__dict__)
        data.update(kwargs)
        out = Scenario(**data)
        _validate(out)
        return out

    def __repr__(self) -> str:
        """One line: what runs on which engine, for how long (the fields: :meth:`to_dict`)."""
        return (
            f"Scenario({self.name!r}: {self.vehicle} on {self.terrain_type}, engine "
            f"{self.engine}, controller {self.controller}, {self.duration:g} s at "
            f"{self.speed:g} m/s; from {self.source})"
        )

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["heading_deg"] = math.degrees(self.heading)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


# --- parsing --------------------------------------------------------------------------------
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
    "outputs": {"formats": ["csv"], "figure": True},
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


def _validate(sc: Scenario) -> None:
    src = sc.source
    from hylos.control import NORMAL_ESTIMATORS
    from hylos.control.inverse_velocity import ZG_MODELS

    choices = {
        "controller.type": (sc.controller, CONTROLLER_TYPES),
        "controller.normals": (sc.normals, NORMAL_ESTIMATORS),
        "controller.zg_model": (sc.zg_model, ZG_MODELS),
    }
    for key, (value, valid) in choices.items():
        if value not in valid:
            raise _bad(src, key, f"{value!r} unknown; choose one of {', '.join(valid)}")
    if sc.engine not in ENGINES:
        raise _bad(src, "sim.engine", f"{sc.engine!r} unknown; choose one of {', '.join(ENGINES)}")
    for f in sc.formats:
        if f not in ("csv", "parquet"):
            raise _bad(src, "outputs.formats", f"{f!r} unknown; choose among csv, parquet")
    if sc.controller == "fixed" and sc.posture is None:
        raise _bad(src, "controller.posture", "required for type 'fixed' (roll, pitch, z_g, x_i)")
    if sc.dt > 0.1:
        raise _bad(src, "sim.dt", f"{sc.dt} s is too coarse; use <= 0.1 s")
    ratio = 1.0 / (sc.rate_hz * sc.dt)
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise _bad(
            src,
            "controller.rate_hz",
            f"{sc.rate_hz} Hz is not a divisor of the sim rate {1 / sc.dt:g} Hz",
        )
    if not math.isfinite(sc.duration) or sc.duration <= 0:
        raise _bad(src, "duration", f"{sc.duration!r} must be > 0 s")
    checks.check_run(sc)
    if sc.controller == "fixed":
        checks.check_fixed_posture(sc, sc.build_vehicle())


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


# --- building the controller and running (hylos.sim.scenario_run) ---------------------------
from hylos.sim.scenario_run import (  # noqa: E402, F401  (re-exported)
    build_controller,
    optimal_target,
    run_kinematic,
)

register_engine("kinematic", run_kinematic)
