"""Heightfield terrain types of scenarios (registered by :mod:`hylos.sim.mujoco.scenario_engine`):
``asymmetric-irregular``, ``asymmetric-undulations``, ``random-rough``, ``heightmap``; they work on
both engines."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hylos.errors import ScenarioError
from hylos.sim.scenario import TerrainType
from hylos.terrain.base import Terrain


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
