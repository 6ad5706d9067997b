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
    [outputs]     formats [["csv"]] (csv, parquet), figure [false] (the five figures; hylos
                  simulate --figures draws them too, hylos figures OUT from a run's log)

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

Parsing (the sections and keys, :func:`scenario_from_dict`, :func:`load_scenario`) lives in
:mod:`hylos.sim.scenario_parse`, re-exported here. Every problem raises
:class:`~hylos.errors.ScenarioError` naming the file, the key and the valid choices. Types,
ranges and resource limits (steps, log size, fixed postures in the workspace, faults that can
act): :mod:`hylos.sim.scenario_checks`, :mod:`hylos.limits`.

Overrides by dotted key (``hylos simulate --set motion.heading_deg=90``, campaign variants):
``load_scenario(name, settings={...})``, applied to the TOML table before it is validated
(:mod:`hylos.sim.scenario_overrides`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from hylos.errors import HylosError, ScenarioError
from hylos.sim import scenario_checks as checks
from hylos.sim.scenario_checks import bad as _bad
from hylos.sim.scenario_overrides import vehicle_params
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


# --- parsing (hylos.sim.scenario_parse) -----------------------------------------------------
from hylos.sim.scenario_parse import (  # noqa: E402, F401  (re-exported)
    _SECTIONS,
    _TOP,
    load_scenario,
    load_scenario_table,
    scenario_from_dict,
)

# --- building the controller and running (hylos.sim.scenario_run) ---------------------------
from hylos.sim.scenario_run import (  # noqa: E402, F401  (re-exported)
    build_controller,
    optimal_target,
    run_kinematic,
)

register_engine("kinematic", run_kinematic)
