"""A lift-and-swing vehicle the repo has never seen (an MJCF written here, not one of
examples/vehicles/): four legs of a lift slide along z, then a swing hinge about x, then the
wheel; names ``fl_lift`` ... (short leg prefixes), no sidecar. Like rover6 (hip about x + lift
slide, in the other order) no posture joint moves a wheel fore-aft, so the wheelbases x_i of
Eq. (15) are not the legs' to choose: the inverse posture model must solve the rest and report
the x_i the contact geometry gives (it used to refuse every such posture by a residual of
r_w sin(tilt))."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hylos.model.registry import get_vehicle

R_WHEEL = 0.09
LEGS = {"fl": (0.22, 0.2), "fr": (0.22, -0.2), "rl": (-0.22, 0.2), "rr": (-0.22, -0.2)}


def write_mjcf(path: Path) -> Path:
    """18 kg body, per leg 0.6 kg carriage, 0.4 kg swing arm, 0.5 kg wheel (24 kg in all);
    lift range +-0.07 m, swing range +-0.4 rad; wheel radius 0.09 m."""
    out = [
        '<mujoco model="liftswing4">',
        '<compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
        "<worldbody>",
        '<geom name="ground" type="plane" size="0 0 0.05"/>',
        '<body name="deck" pos="0 0 0.32">',
        '<inertial pos="0 0 0" mass="18" diaginertia="0.3 0.5 0.7"/>',
        '<geom type="box" size="0.28 0.18 0.04" contype="1" conaffinity="0"/>',
    ]
    for leg, (x, y) in LEGS.items():
        out += [
            f'<body name="{leg}_carriage" pos="{x} {y} -0.04">',
            '<inertial pos="0 0 0" mass="0.6" diaginertia="0.0006 0.0006 0.0006"/>',
            f'<joint name="{leg}_lift" type="slide" axis="0 0 1" range="-0.07 0.07"/>',
            '<body pos="0 0 -0.06">',
            '<inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.0008 0.0008 0.0002"/>',
            f'<joint name="{leg}_swing" type="hinge" axis="1 0 0" range="-0.4 0.4"/>',
            '<body pos="0 0 -0.11">',
            '<inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.002 0.001"/>',
            f'<joint name="{leg}_wheel" type="hinge" axis="0 1 0"/>',
            f'<geom type="cylinder" size="{R_WHEEL} 0.03" zaxis="0 1 0" contype="1" '
            'conaffinity="0"/>',
            "</body></body></body>",
        ]
    out += ["</body>", "</worldbody>", "</mujoco>"]
    path.write_text("\n".join(out))
    return path


@pytest.fixture(scope="module")
def mjcf(tmp_path_factory) -> Path:
    return write_mjcf(tmp_path_factory.mktemp("unseen_lift") / "liftswing4.xml")


def test_no_leg_chooses_its_wheelbase(mjcf):
    from hylos.posture.newton import fore_aft_freedom

    v = get_vehicle(mjcf)
    assert v.n_legs == 4 and v.total_mass == pytest.approx(24.0)
    assert not np.any(fore_aft_freedom(v))
    assert np.all(fore_aft_freedom(get_vehicle(Path("examples/vehicles/slider4.xml"))))


def test_inverse_reports_the_wheelbases_the_contacts_give(mjcf):
    """Levelled (roll = pitch = 0) facing down a 10 deg slope, each contact sits
    r_w sin(10 deg) uphill (-x) of its wheel centre, which no joint moves fore-aft: x_i =
    x_nominal - r_w sin(10 deg) whatever x_i is asked (computed here from the geometry)."""
    from hylos.analysis import slope_terrain
    from hylos.errors import UnreachablePostureError
    from hylos.posture.inverse import configuration_to_posture, posture_to_configuration

    v = get_vehicle(mjcf)
    x_n = np.array([LEGS[leg.lower()][0] for leg in v.leg_names])
    terrain = slope_terrain(math.radians(10.0))
    p = np.concatenate([[0.0, 0.0, -(0.04 + 0.06 + 0.11 + R_WHEEL)], x_n])  # nominal z_g
    sol = posture_to_configuration(v, p, terrain, (0.0, 0.0), 0.0)
    assert np.all(sol.residual <= 1e-11) and np.all(sol.fixed_wheelbase)
    assert np.allclose(sol.p[3:], x_n - R_WHEEL * math.sin(math.radians(10.0)), atol=1e-9)
    assert np.allclose(sol.p[:3], p[:3], atol=1e-12)
    back = configuration_to_posture(v, sol.q, sol.pose, terrain, tolerance=1e-9)
    assert np.allclose(back, sol.p, atol=1e-9)  # wheels on the ground, the posture reached
    with pytest.raises(UnreachablePostureError, match=r"leg \w+ .*no posture joint that moves"):
        posture_to_configuration(v, p, terrain, (0.0, 0.0), 0.0, fixed_wheelbases="refuse")
    asked = sol.p.copy()  # asking for the wheelbases it reaches is accepted by "refuse"
    again = posture_to_configuration(v, asked, terrain, (0.0, 0.0), 0.0, fixed_wheelbases="refuse")
    assert np.allclose(again.q, sol.q, atol=1e-9)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0])
def test_suboptimal_posture_is_no_worse_than_nominal(mjcf, capsys, heading_deg):
    from hylos.cli.main import main

    out = {}
    for posture in ("nominal", "suboptimal"):
        argv = ["analyze", "--robot", str(mjcf), "--slope", "12", "--heading", str(heading_deg)]
        assert main([*argv, "--posture", posture, "--json"]) == 0
        out[posture] = json.loads(capsys.readouterr().out)
    assert out["suboptimal"]["stability_margin_rad"] >= out["nominal"]["stability_margin_rad"]
    assert out["suboptimal"]["rho_max"] <= out["nominal"]["rho_max"] + 1e-9


def test_controlled_run_levels_and_is_no_worse_than_rigid(mjcf, tmp_path):
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = tmp_path / "liftswing4.toml"
    sc.write_text(
        f'name = "liftswing4"\nduration = 3.0\n[vehicle]\nname = "{mjcf.as_posix()}"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 12.0\n[motion]\nspeed = 0.1\n'
        'heading_deg = 90.0\n[controller]\ntype = "suboptimal"\nrate_hz = 10.0\n'
        '[sim]\nengine = "kinematic"\n'
    )
    scenario = load_scenario(sc)
    rigid = run_kinematic(scenario.with_overrides(controller="none"))
    ctrl = run_kinematic(scenario)
    assert ctrl.meta["guarded_ticks"] <= 1  # the target is used (it was refused every tick)
    assert np.min(ctrl["margin"]) >= np.min(rigid["margin"]) - 1e-6
    assert np.max(ctrl["rho"]) <= np.max(rigid["rho"]) + 1e-6
    assert abs(math.degrees(ctrl["roll"][-1])) < 1.0  # levelled from the slope's 12 deg
    assert abs(math.degrees(rigid["roll"][-1])) > 11.0
    assert np.all(ctrl["in_contact"])
