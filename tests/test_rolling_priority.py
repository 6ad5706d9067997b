"""The wheel carries the rolling (hylos.control.leg_inverse): legs whose posture joints have
more freedom than Eq. (21)'s n and x rows need must not roll the contact with the shank.

Before, the minimum-norm pseudo-inverse of J*_i shared the rolling between the wheel and the
hip + knee motion that turns the shank about the wheel centre: on a four-wheeler with abduction
+ hip + knee legs the wheel turned at 0.83 of v / r_w (rigid runs covered 83 % of their course,
on flat ground too) and posture control wound the legs until the knees flipped.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.control.inverse_velocity import inverse_velocity
from hylos.control.leg_inverse import rolling_priority_inverse
from hylos.model.registry import get_vehicle
from vehicle_files import three_joint_mjcf


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("rolling")
    out = {}
    for name, (hfe, kfe) in {"bent": (0.5, -1.0), "straight": (0.0, 0.0)}.items():
        path = root / f"threejoint_{name}.xml"
        path.write_text(three_joint_mjcf(hfe, kfe))
        out[name] = path
    return out


def _rates(vehicle, speed=0.1):
    normals = np.tile([0.0, 0.0, 1.0], (vehicle.n_legs, 1))
    v_p = np.array([speed, 0.0, 0.0, 0.0, 0.0, 0.0])
    return inverse_velocity(
        vehicle, vehicle.q_nominal, v_p, np.zeros(vehicle.n_legs), normals, singular="damped"
    )


@pytest.mark.parametrize("which", ["bent", "straight", "quadruped", "quad_steer"])
def test_driving_straight_turns_the_wheels_only(which, files):
    if which in files:
        vehicle = get_vehicle(str(files[which]))
    elif which == "quad_steer":
        from pathlib import Path

        zoo = Path(__file__).parent.parent / "examples" / "vehicles"
        vehicle = get_vehicle(str(zoo / "quad_steer.xml"))
    else:
        vehicle = get_vehicle(which)
    inv = _rates(vehicle)
    wheel = vehicle.role_mask("wheel")
    posture = vehicle.role_mask("posture")
    np.testing.assert_allclose(inv.qdot[wheel], 0.1 / vehicle.wheel_radius, rtol=1e-9)
    np.testing.assert_allclose(inv.qdot[posture], 0.0, atol=1e-9)


def test_hylos_square_legs_keep_the_papers_inverse():
    """Where J*_i is square and regular the leg inverse is (J*_i)^-1 (Eq. 22)."""
    vehicle = get_vehicle("hylos")
    rng = np.random.default_rng(3)
    inv = _rates(vehicle)
    G = rolling_priority_inverse(
        inv.J_star,
        vehicle.role_mask("posture"),
        vehicle.role_mask("wheel"),
        np.zeros(vehicle.n_legs, dtype=bool),
        np.zeros(vehicle.n_legs),
    )
    act = vehicle.role_mask("posture") | vehicle.role_mask("wheel")
    for i in range(vehicle.n_legs):
        Ji = inv.J_star[i][:, act[i]]
        np.testing.assert_allclose(G[i][act[i]], np.linalg.inv(Ji), atol=1e-12)
    # and on random legs of any shape, G is a right inverse where the posture block is regular
    J = rng.normal(size=(5, 3, 4))
    J[:, 1:, 3] = 0.0  # column 3: a wheel, in the t row only
    posture = np.array([True, True, True, False])
    wheel = ~posture
    G = rolling_priority_inverse(J, posture, wheel, np.zeros(5, dtype=bool), np.zeros(5))
    np.testing.assert_allclose(J @ G, np.broadcast_to(np.eye(3), (5, 3, 3)), atol=1e-10)


def test_damped_rows_without_damping_at_a_singular_leg_warn_nothing():
    """A damped leg with lam = 0 and a zero singular value (a leg at a singular configuration,
    joint limits freeing columns) gets no motion in that direction, and no 0/0 on the way: the
    NumPy warning reached users as "hylos: warning: invalid value encountered in divide"."""
    J = np.zeros((2, 3, 3))
    J[:, 0, 2] = 1.0  # the wheel: t row only
    J[:, 1, 0] = 1.0  # one posture joint moves the n row; the x row has no joint at all
    posture = np.array([True, True, False])
    wheel = ~posture
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        G = rolling_priority_inverse(J, posture, wheel, np.ones(2, dtype=bool), np.zeros(2))
    assert np.all(np.isfinite(G))
    np.testing.assert_allclose(G[:, 0, 1], 1.0)  # the n row's joint
    np.testing.assert_allclose(G[:, :, 2], 0.0)  # the x row: no joint moves it, none asked


def _scenario(tmp_path, robot, controller: str, slope_deg: float) -> str:
    path = tmp_path / f"{controller}_{slope_deg:g}.toml"
    path.write_text(
        f"""name = "rolling"
duration = 5.0
[vehicle]
name = "{robot.as_posix()}"
[terrain]
type = "plane"
slope_deg = {slope_deg}
[motion]
speed = 0.1
heading_deg = 90.0
[controller]
type = "{controller}"
[sim]
engine = "kinematic"
"""
    )
    return str(path)


@pytest.mark.parametrize(("shape", "slope_deg"), [("straight", 0.0), ("bent", 8.0)])
def test_rigid_and_controlled_runs_cover_their_course(tmp_path, files, capsys, shape, slope_deg):
    summaries = {}
    for controller in ("none", "suboptimal"):
        out = tmp_path / f"out_{controller}"
        scenario = _scenario(tmp_path, files[shape], controller, slope_deg)
        code = main(["simulate", scenario, "--out", str(out), "--no-figure", "--no-progress"])
        assert code == 0, capsys.readouterr()
        summaries[controller] = json.loads((out / "summary.json").read_text())
    rigid, ctrl = summaries["none"], summaries["suboptimal"]
    assert rigid["distance_fraction"] == pytest.approx(1.0, abs=0.01)
    # the platform's path also has the sideways shift of levelling (about 2 cm here)
    assert ctrl["distance_fraction"] == pytest.approx(1.0, abs=0.05)
    # never worse than the rigid posture, and the legs do not wind (the knees stay bent)
    assert ctrl["margin_min_rad"] >= rigid["margin_min_rad"] - 1e-6
    assert not ctrl["tipped_over"]
    assert math.isfinite(ctrl["margin_mean_rad"])
