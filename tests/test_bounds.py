"""Resource bounds (issue 12, item 4): sizes checked before any allocation, one clear error."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from hylos import limits
from hylos.control.controller import PostureController
from hylos.errors import InvalidParameterError, ResourceLimitError, ScenarioError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.slope_map import slope_map


def _fast(fn, *args, **kwargs):
    """Run fn expecting ResourceLimitError within a second (nothing allocated first)."""
    t0 = time.perf_counter()
    with pytest.raises(ResourceLimitError) as info:
        fn(*args, **kwargs)
    assert time.perf_counter() - t0 < 1.0
    return str(info.value)


@pytest.mark.parametrize(
    "kwargs,fix",
    [
        ({"heading_resolution": math.radians(1e-6)}, "heading step >="),
        ({"resolution": math.radians(1e-9)}, "slope step >="),
        ({"resolution": 1e-300}, "slope step >="),
        ({"resolution": math.radians(0.01), "heading_resolution": math.radians(0.5)}, ">="),
    ],
)
def test_slope_map_grid_refused_before_allocation(kwargs, fix):
    msg = _fast(slope_map, HylosClosedForm(), postures=("nominal",), **kwargs)
    assert "memory" in msg and "GiB budget" in msg and fix in msg


def test_slope_map_optimisation_count_is_bounded():
    msg = _fast(
        slope_map, HylosClosedForm(), postures=("optimal",), heading_resolution=math.radians(0.2)
    )
    assert "optimisations" in msg and "leave out the optimal posture" in msg


def test_suggested_steps_fit(monkeypatch):
    """The heading step the message suggests is accepted (the estimate is consistent)."""
    from hylos.posture.slope_map import check_grid

    monkeypatch.setenv(limits.MEMORY_ENV, "0.01")  # 10 MiB: small grids only
    v = HylosClosedForm()
    with pytest.raises(ResourceLimitError) as info:
        check_grid(v, ("nominal",), math.radians(1), math.radians(1), math.radians(60), True)
    step = float(str(info.value).split("heading step >= ")[1].split(" deg")[0])
    check_grid(v, ("nominal",), math.radians(1), math.radians(step * 1.01), math.radians(60), True)


def test_memory_budget_env(monkeypatch):
    monkeypatch.delenv(limits.MEMORY_ENV, raising=False)
    assert limits.memory_budget() == 2 * 1024**3
    monkeypatch.setenv(limits.MEMORY_ENV, "0.5")
    assert limits.memory_budget() == 512 * 1024**2
    for bad in ("nan", "-1", "lots"):
        monkeypatch.setenv(limits.MEMORY_ENV, bad)
        with pytest.raises(ResourceLimitError, match=limits.MEMORY_ENV):
            limits.memory_budget()


def test_kinematic_api_refuses_huge_duration():
    from hylos.sim.kinematic import KinematicSimulator
    from hylos.terrain.plane import PlaneTerrain

    v = HylosClosedForm()
    sim = KinematicSimulator(v, PlaneTerrain(), PostureController(v))
    msg = _fast(sim.run, 1e12, [0.1, 0.0, 0.0])
    assert "physics steps" in msg and "at most" in msg


def test_kinematic_api_refuses_a_log_beyond_the_budget(monkeypatch):
    from hylos.sim.kinematic import KinematicConfig, KinematicSimulator
    from hylos.terrain.plane import PlaneTerrain

    monkeypatch.setenv(limits.MEMORY_ENV, "0.001")  # 1 MiB: 256 log rows
    v = HylosClosedForm()
    sim = KinematicSimulator(v, PlaneTerrain(), PostureController(v), KinematicConfig(log_hz=100))
    msg = _fast(sim.run, 10.0, [0.1, 0.0, 0.0])
    assert "log of" in msg and "shorten the run" in msg


def test_mujoco_config_refuses_huge_runs():
    from hylos.sim.mujoco import SimConfig

    for kwargs in ({"duration": 1e12}, {"duration": 1e5, "log_rate": 500.0}, {"settle_time": 1e6}):
        with pytest.raises(ResourceLimitError):
            SimConfig(**kwargs)
    SimConfig(duration=5.0)  # the default run is fine


@pytest.mark.parametrize(
    "make",
    [
        lambda: __import__("hylos.terrain.heightfield").terrain.heightfield.asymmetric_irregular(
            cell=1e-300
        ),
        lambda: __import__("hylos.terrain.heightfield").terrain.heightfield.random_rough(
            0, cell=1e-9
        ),
        lambda: __import__("hylos.terrain.heightfield").terrain.heightfield.random_rough(
            0, extent=[[0, 1e300], [0, 1]]
        ),
    ],
)
def test_terrain_grids_refused_before_allocation(make):
    t0 = time.perf_counter()
    with pytest.raises(InvalidParameterError):
        make()
    assert time.perf_counter() - t0 < 1.0


def test_sampling_a_terrain_with_a_tiny_cell_is_refused():
    from hylos.terrain.heightfield import HeightfieldTerrain
    from hylos.terrain.plane import PlaneTerrain

    with pytest.raises(InvalidParameterError, match="nodes per side"):
        HeightfieldTerrain.from_terrain(PlaneTerrain(), [[0, 1], [0, 1]], 1e-320)


def test_huge_heightmaps_refused_from_their_header(tmp_path):
    from hylos.terrain.heightmap_io import load_heightmap

    big = np.lib.format.open_memmap(
        tmp_path / "big.npy", mode="w+", dtype=np.uint8, shape=(2, 5000)
    )
    del big
    with pytest.raises(ScenarioError, match="exceeds 4096"):
        load_heightmap(tmp_path / "big.npy", 0.04)
    from PIL import Image

    Image.new("L", (5000, 2)).save(tmp_path / "big.png")
    with pytest.raises(ScenarioError, match="exceeds 4096"):
        load_heightmap(tmp_path / "big.png", 0.04)


def test_cli_slope_map_tiny_heading_resolution_one_line(tmp_path):
    out = tmp_path / "sm"
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-m", "hylos.cli.main", "slope-map", "--out", str(out),
         "--heading-resolution", "1e-6"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert time.perf_counter() - t0 < 60
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hylos: error:") and "memory" in lines[0]
