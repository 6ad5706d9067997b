"""Reproducers of the failure classes the fuzz suite (tests/test_fuzz_*.py) found.

One small test per class, with the generated input shrunk to its essence. A class whose fix
belongs to work in progress elsewhere is marked ``xfail(strict=True)``: when the fix lands the
test passes, strict-xfail turns that into a failure, and the marker must go (with the matching
entry of :data:`fuzz_helpers.PENDING`, which keeps the generators off that input meanwhile).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hylos
from fuzz_helpers import check_cli_run, run_cli
from hylos.analysis import evaluate
from hylos.errors import InvalidParameterError, ModelFileError, ScenarioError
from hylos.model.registry import get_vehicle
from hylos.posture import place_on_terrain, suboptimal_posture
from hylos.sim.scenario import load_scenario
from hylos.terrain import PlaneTerrain

MIN_SCENARIO = 'name = "s"\nduration = 1.0\n[terrain]\ntype = "plane"\n'
CART_URDF = (
    '<robot name="cart"><link name="base"><inertial><mass value="5"/>'
    '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    + "".join(
        f'<link name="{leg}_tyre"><inertial><mass value="0.2"/>'
        '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>'
        '<collision><origin rpy="1.5707963267948966 0 0"/><geometry>'
        '<cylinder radius="0.07" length="0.04"/></geometry></collision></link>'
        f'<joint name="{leg}_wheel" type="continuous"><parent link="base"/>'
        f'<child link="{leg}_tyre"/><origin xyz="{x} {y} -0.2"/><axis xyz="0 1 0"/></joint>'
        for leg, x, y in (("FL", 0.2, 0.15), ("FR", 0.2, -0.15), ("RL", -0.2, 0.15),
                          ("RR", -0.2, -0.15))
    )
    + "</robot>"
)  # fmt: skip


# --- fixed on this branch (placement, contact geometry) ----------------------------------------
@pytest.mark.parametrize(
    "xy, yaw",
    [((0.0, 0.0, 0.0), 0.0), ((0.0, 0.0), math.nan), ((math.inf, 0.0), 0.0), ("ab", 0.0)],
)
def test_place_on_terrain_refuses_bad_xy_yaw(xy, yaw):
    """Was: a NumPy broadcasting ValueError, or LinAlgError 'SVD did not converge'."""
    vehicle = hylos.HylosClosedForm()
    with pytest.raises(InvalidParameterError, match="xy"):
        place_on_terrain(vehicle, vehicle.q_nominal, PlaneTerrain(), xy, yaw)


def test_place_on_terrain_far_away_is_refused():
    """Was: a 'placed' pose at 1e300 m, where no gap can be resolved to the tolerance."""
    vehicle = hylos.HylosClosedForm()
    with pytest.raises(InvalidParameterError, match="1e\\+06 m"):
        place_on_terrain(vehicle, vehicle.q_nominal, PlaneTerrain(1.0), (1e300, 1e300), 0.3)


class _HoleyTerrain(PlaneTerrain):
    """A plane whose height is NaN everywhere (a user's terrain with a bug, or no data)."""

    def height(self, xy):
        return np.full(np.shape(xy)[:-1], math.nan)


def test_place_on_terrain_nan_terrain_is_named():
    """Was: LinAlgError 'SVD did not converge in Linear Least Squares'."""
    vehicle = hylos.HylosClosedForm()
    with pytest.raises(hylos.WheelsOffGroundError, match="not finite"):
        place_on_terrain(vehicle, vehicle.q_nominal, _HoleyTerrain())


@pytest.mark.parametrize(
    "position, R",
    [(np.zeros(2), np.eye(3)), (np.zeros(3), np.zeros(3)), (np.zeros(3), np.zeros((3, 2))),
     (np.zeros((2, 3)), np.zeros((3, 3, 3)))],
)  # fmt: skip
def test_evaluate_refuses_pose_shapes(position, R):
    """Was: 'einstein sum subscripts string contains too many subscripts' and the like."""
    vehicle = hylos.HylosClosedForm()
    with pytest.raises(InvalidParameterError, match="shape"):
        evaluate(vehicle, vehicle.q_nominal, position, R, PlaneTerrain())


# --- pending in other branches ------------------------------
@pytest.mark.parametrize("kind", ["scenario", "params", "sidecar"])
def test_non_utf8_toml_is_a_named_error(kind, tmp_path: Path):
    bad = b'\xff\xfename = "x"\n'
    if kind == "scenario":
        path = tmp_path / "s.toml"
        path.write_bytes(bad)
        with pytest.raises(ScenarioError, match="s.toml"):
            load_scenario(str(path))
    elif kind == "params":
        path = tmp_path / "h.toml"
        path.write_bytes(bad)
        with pytest.raises(ModelFileError, match="h.toml"):
            get_vehicle(str(path))
    else:
        (tmp_path / "c.urdf").write_text(CART_URDF)
        (tmp_path / "c.hylos.toml").write_bytes(bad)
        with pytest.raises(ModelFileError, match="c.hylos.toml"):
            get_vehicle(str(tmp_path / "c.urdf"))


def test_scenario_terrain_type_of_wrong_type(tmp_path: Path):
    path = tmp_path / "s.toml"
    path.write_text(MIN_SCENARIO.replace('type = "plane"', "type = []"))
    with pytest.raises(ScenarioError, match="terrain.type"):
        load_scenario(str(path))


def test_params_limits_of_wrong_type(tmp_path: Path):
    path = tmp_path / "h.toml"
    path.write_text('[limits]\nalpha = ["", 50.0]\n')
    with pytest.raises(ModelFileError, match="alpha"):
        get_vehicle(str(path))


def test_params_absurd_geometry(tmp_path: Path):
    """l_x = 1.8e8 m loaded, and analyze balanced the weight only to 1.7e-6 N."""
    path = tmp_path / "h.toml"
    path.write_text("[geometry]\nl_x = 177787078.0\n")
    with pytest.raises(ModelFileError, match="l_x"):
        get_vehicle(str(path))


def test_sidecar_empty_speed_limits(tmp_path: Path):
    (tmp_path / "c.urdf").write_text(CART_URDF)
    legs = "".join(
        f'[[legs]]\nname = "{leg}"\njoints = ["{leg}_wheel"]\nroles = ["wheel"]\n'
        "speed_limits = []\n"
        for leg in ("FL", "FR", "RL", "RR")
    )
    (tmp_path / "c.hylos.toml").write_text(f'platform = "base"\n{legs}')
    with pytest.raises(ModelFileError, match="speed_limits"):
        get_vehicle(str(tmp_path / "c.urdf"))


def test_suboptimal_posture_scalar_wheelbase():
    with pytest.raises(InvalidParameterError):
        suboptimal_posture(np.array(0.0), -0.25)


_BAD_EVALUATE_INPUTS = {
    "force-shape": {"external_force": np.zeros(2)},
    "force-nan": {"external_force": np.array([math.nan, 0.0, 0.0])},
    "position-nan": {"position": np.array([math.nan, 0.0, 0.3])},
    "R-nan": {"R": np.full((3, 3), math.nan)},
    "g-nan": {"gravity": math.nan},
    "R-scaled": {"R": 2.0 * np.eye(3)},
    "R-reflection": {"R": np.diag([1.0, 1.0, -1.0])},
    "force-batch": {"external_force": np.zeros((1, 3)), "stability_method": "axis-centre"},
}


def _evaluate_placed(**kw):
    """evaluate() of Hylos' nominal posture placed on flat ground, with ``kw`` changed."""
    vehicle = hylos.HylosClosedForm()
    q, pose, terrain = hylos.nominal_on_slope(vehicle, 0.0, 0.0)
    position = kw.pop("position", pose.position)
    R = kw.pop("R", pose.rotation)
    return evaluate(vehicle, q, position, R, terrain, **kw)


@pytest.mark.parametrize("case", sorted(_BAD_EVALUATE_INPUTS))
def test_evaluate_refuses_bad_inputs(case):
    """Was: a broadcasting ValueError, 'fewer than three non-collinear contacts?' for NaN
    inputs, inf forces returned for a huge force, a scaled 'rotation' analysed silently."""
    _evaluate_placed()  # the unchanged call is fine
    with pytest.raises(InvalidParameterError):
        _evaluate_placed(**_BAD_EVALUATE_INPUTS[case])


def test_evaluate_huge_force_is_finite_or_refused():
    """A 1e308 N force: the forces (2e307 N) are finite and the posture tips (m_s = -pi/2)."""
    try:
        ev = _evaluate_placed(external_force=np.array([1e308, 0.0, 0.0]))
    except InvalidParameterError:
        return
    assert np.all(np.isfinite(ev.forces)) and ev.margin < 0 and not np.isnan(ev.phi)


@pytest.mark.parametrize("xy", [np.array(1.0), np.zeros(4), "ab"])
def test_terrain_query_refuses_bad_points(xy):
    """Was: IndexError and a bare ValueError. (A NaN point gives a NaN height, as documented in
    Terrain._xy: batches may carry masked entries.)"""
    with pytest.raises(InvalidParameterError):
        PlaneTerrain().height(xy)


def test_phi_never_nan_for_nan_weights():
    vehicle = hylos.HylosClosedForm()
    try:
        ev = evaluate(
            vehicle, vehicle.q_nominal, [0, 0, 0.3], np.eye(3), PlaneTerrain(), k_s=math.nan
        )
    except InvalidParameterError:
        return
    assert not np.isnan(ev.phi)


@pytest.mark.parametrize("target", ["dir", "/proc/m.xml"])
def test_export_mjcf_bad_target(target, tmp_path: Path):
    (tmp_path / "dir").mkdir()
    path = str(tmp_path / target) if not target.startswith("/") else target
    check_cli_run(run_cli(["model", "export-mjcf", path]), ok_codes=(2,))


def test_usage_errors_are_one_hylos_error_line():
    """argparse prints 'usage: ...' and 'hylos analyze: error: ...' (two lines, another prefix)."""
    run = run_cli(["analyze", "--slope", "nan"])
    lines = run.err.strip().splitlines()
    assert run.code == 2 and len(lines) == 1 and lines[0].startswith("hylos: error:"), run.err
