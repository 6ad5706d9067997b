"""The guard's target stays inside the leg workspace (posture.suboptimal_reach): off stretched
legs, with extension and folding reserve, and the controller follows the clearance it found.

Vehicle: an abduction + hip + knee four-wheeler (tests/vehicle_files.py). Levelled at its nominal
clearance on a 14 deg side slope, its downhill knees come within 4 deg of straight (reachable
only through abduction): before, the controller drove them through straight and back (knees
flipping, roll never settling). Also: the clearance the guard found was computed and dropped
(the controller followed the nominal clearance).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.model.registry import get_vehicle
from hylos.posture.slope_map import suboptimal_on_slope
from hylos.posture.suboptimal_reach import (
    EXTENSION_MARGIN,
    far_from_singular,
    reachable_posture,
)
from hylos.posture.vector import Z_G
from vehicle_files import three_joint_mjcf

SLOPE, HEADING = math.radians(14.0), math.radians(90.0)


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    path = tmp_path_factory.mktemp("reach") / "threejoint.xml"
    path.write_text(three_joint_mjcf(0.5, -1.0))
    return path


def test_a_target_next_to_a_stretched_leg_is_moved_inside(robot):
    vehicle = get_vehicle(str(robot))
    nominal, terrain = suboptimal_on_slope(vehicle, SLOPE, HEADING)
    knees = nominal.q[:, 2]
    assert np.min(np.abs(knees)) < 0.1  # a downhill knee nearly straight: reachable, but...
    assert not far_from_singular(vehicle, nominal.q)
    sol = reachable_posture(vehicle, nominal.p, terrain, (0.0, 0.0), HEADING)
    assert far_from_singular(vehicle, sol.q)
    assert sol.p[Z_G] > nominal.p[Z_G] + 0.005  # the body lower: the legs have reserve
    assert np.min(np.abs(sol.q[:, 2])) > 0.2
    np.testing.assert_allclose(sol.p[:2], 0.0, atol=1e-9)  # still level
    # the reserve: 1 cm higher and lower are realisable too
    for dz in (-EXTENSION_MARGIN, EXTENSION_MARGIN):
        p = sol.p.copy()
        p[Z_G] += dz
        reachable_posture(vehicle, p, terrain, (0.0, 0.0), HEADING)


def test_the_hylos_and_quadruped_targets_are_unchanged():
    for name in ("hylos", "quadruped"):
        vehicle = get_vehicle(name)
        nominal, terrain = suboptimal_on_slope(vehicle, math.radians(10), HEADING)
        sol = reachable_posture(vehicle, nominal.p, terrain, (0.0, 0.0), HEADING)
        np.testing.assert_allclose(sol.p, nominal.p, atol=1e-12)


def test_the_controller_follows_the_clearance_inside(robot, tmp_path, capsys):
    scenario = tmp_path / "side.toml"
    scenario.write_text(
        f"""name = "side"
duration = 5.0
[vehicle]
name = "{robot.as_posix()}"
[terrain]
type = "plane"
slope_deg = 14.0
[motion]
speed = 0.1
heading_deg = 90.0
[controller]
type = "suboptimal"
[sim]
engine = "kinematic"
[outputs]
formats = ["csv"]
"""
    )
    out = tmp_path / "out"
    code = main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"])
    assert code == 0, capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    log = np.genfromtxt(out / "log.csv", delimiter=",", names=True)
    vehicle = get_vehicle(str(robot))
    nominal, _ = suboptimal_on_slope(vehicle, SLOPE, HEADING)
    assert np.all(log["p_target_z_g"] > nominal.p[Z_G] + 0.005)  # followed, not dropped
    assert abs(math.degrees(log["roll"][-1])) < 1.0
    assert summary["settling_time_s"] is not None
    for leg in ("LF", "RF", "LH", "RH"):
        assert np.all(log[f"q_{leg}_KFE"] < 0.0), leg  # no knee passes through straight


def test_the_batched_guard_search_finds_the_same_clearance(robot):
    """control.guard_reach mirrors reachable_posture (the compiled guard's path)."""
    from hylos.control.guard_reach import reachable_on_plane
    from hylos.terrain.plane import PlaneTerrain

    vehicle = get_vehicle(str(robot))
    nominal, _ = suboptimal_on_slope(vehicle, SLOPE, HEADING)
    plane = PlaneTerrain(slope=SLOPE, downhill_azimuth=math.pi / 2)  # heading 90: uphill left
    ref = reachable_posture(vehicle, nominal.p, plane, (0.0, 0.0), 0.0)
    got = reachable_on_plane(vehicle, nominal.p, plane)
    if got is None:
        pytest.skip("no compiled Newton (HYLOS_JIT=0)")
    q, _, z = got
    assert z == pytest.approx(ref.p[Z_G], abs=1e-12)
    assert z > nominal.p[Z_G] + 0.005
    np.testing.assert_allclose(q, ref.q, atol=1e-9)
