"""Posture control of the built-in quadruped (hip abduction): it must not do worse than rigid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hylos.control.controller import PostureController, SensorReading
from hylos.model.registry import get_vehicle
from hylos.sim.scenario import load_scenario, run_kinematic

SCENARIO = Path(__file__).parent / "data" / "quadruped_side_slope.toml"


def test_quadruped_side_slope_with_posture_control_does_not_tip():
    # tipped at 9.45-11.3 s: the downhill legs' abduction drifted to its limit (Eq. 22 leaves
    # the wheels' lateral motion to the minimum-norm solution)
    sc = load_scenario(SCENARIO)
    assert sc.controller == "suboptimal" and sc.duration >= 20.0
    log = run_kinematic(sc)
    margin = np.asarray(log.channels["margin"])
    assert np.all(margin > 0), float(margin.min())


def test_lateral_drift_is_corrected_in_the_null_space():
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad)
    q = quad.q_nominal.copy()
    q[:, 0] = -0.2  # every leg abducted the same way: wheels shifted sideways
    cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=q), [0.0, 0.0, 0.0])
    # the abduction rates bring the wheels back towards their nominal lateral positions
    assert np.all(cmd.qdot[:, 0] > 0), cmd.qdot[:, 0]
