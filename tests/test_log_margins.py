"""The simulators' logs carry the static [m] and energy [J] margins, checked by hand.

On a plane the static margin of axis P_i -> P_i+1 is the horizontal (2-D) distance of the
COM's ground projection from the projected axis line, and the energy margin of a horizontal
axis is m g (sqrt(d^2 + h^2) - h), h the COM's height above the axis: formulas written here
independently of :mod:`hylos.criteria.margins`.
"""

from __future__ import annotations

import numpy as np
import pytest

import hylos
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.statics import GRAVITY
from hylos.model import get_vehicle
from hylos.sim.summary import summarize


def _hand_static(points: np.ndarray, com: np.ndarray, cycle) -> np.ndarray:
    """(T, n_axes) 2-D signed distances, > 0 left of each counter-clockwise axis."""
    out = []
    for i, a in enumerate(cycle):
        b = cycle[(i + 1) % len(cycle)]
        pa, pb = points[:, a, :2], points[:, b, :2]
        u = pb - pa
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        r = com[:, :2] - pa
        out.append(u[:, 0] * r[:, 1] - u[:, 1] * r[:, 0])
    return np.stack(out, axis=-1)


def _hand_energy_level(points, com, cycle, mass) -> np.ndarray:
    out = []
    d = _hand_static(points, com, cycle)
    for i, a in enumerate(cycle):
        b = cycle[(i + 1) % len(cycle)]
        h = com[:, 2] - 0.5 * (points[:, a, 2] + points[:, b, 2])
        rise = np.sqrt(d[:, i] ** 2 + h**2) - h
        out.append(np.sign(d[:, i]) * mass * GRAVITY * rise)
    return np.stack(out, axis=-1)


_PLANE = """
name = "margins-on-a-plane"
duration = {duration}
[vehicle]
name = "{robot}"
[terrain]
type = "plane"
slope_deg = {slope}
[motion]
speed = 0.1
heading_deg = {heading}
[controller]
type = "none"
[sim]
engine = "{engine}"
"""


def _level(tmp_path, engine, duration, robot="hylos", slope=0.0, heading=0.0):
    path = tmp_path / f"{engine}-{robot}-{slope}.toml"
    path.write_text(
        _PLANE.format(duration=duration, robot=robot, slope=slope, heading=heading, engine=engine)
    )
    return hylos.simulate(path)


@pytest.mark.parametrize("robot", ["hylos", "quadruped"])
def test_kinematic_log_margins_match_the_hand_formulas_on_a_level_plane(tmp_path, robot):
    log = _level(tmp_path, "kinematic", 1.0, robot=robot)
    v = get_vehicle(robot)
    pts = np.asarray(log["contact_point"])
    R = platform_to_world(log["yaw"], log["pitch"], log["roll"])
    chain = v.chain(np.asarray(log["q"]))
    com = np.asarray(log["position"]) + np.einsum("tij,tj->ti", R, chain.com)
    cyc = v.support_cycle
    d = _hand_static(pts, com, cyc)
    np.testing.assert_allclose(log["axis_static_margin"], d, atol=1e-9)
    np.testing.assert_allclose(log["static_margin"], d.min(axis=-1), atol=1e-9)
    e = _hand_energy_level(pts, com, cyc, float(np.ravel(chain.mass)[0]))
    np.testing.assert_allclose(log["axis_energy_margin"], e, rtol=1e-9, atol=1e-9)
    s = summarize(log)
    assert s["stability_margin_m_min"] == pytest.approx(float(d.min()), abs=1e-9)
    assert s["stability_margin_J_min"] == pytest.approx(float(e.min(axis=-1).min()), rel=1e-9)
    assert s["stability_margin_m_min"] > 0.05  # a level plane: the COM well inside


def test_kinematic_log_margins_shrink_on_the_downhill_side_of_a_side_slope(tmp_path):
    level = _level(tmp_path, "kinematic", 0.5)
    side = _level(tmp_path, "kinematic", 0.5, slope=20.0, heading=90.0)
    # gravity's projection moves the COM towards the downhill axis: both margins drop
    assert summarize(side)["stability_margin_m_min"] < summarize(level)["stability_margin_m_min"]
    assert summarize(side)["stability_margin_J_min"] < summarize(level)["stability_margin_J_min"]


def test_mujoco_log_has_the_static_margin_of_its_own_contacts(tmp_path):
    log = _level(tmp_path, "mujoco", 0.3)
    cyc = get_vehicle("hylos").support_cycle
    d = _hand_static(np.asarray(log["contact_point"]), np.asarray(log["com"]), cyc)
    np.testing.assert_allclose(log["axis_static_margin"], d, atol=1e-9)
    e = np.asarray(log["axis_energy_margin"])
    assert np.all(np.isfinite(e)) and np.all(np.sign(e) == np.sign(d))
    s = summarize(log)
    assert s["stability_margin_m_min"] == pytest.approx(float(d.min()), abs=1e-9)
    assert s["stability_margin_J_min"] > 0
