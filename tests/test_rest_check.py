"""The kinematic engine's samples with m_s < 0 on a four-wheeler, re-rested on its tripods
(hylos.sim.rest_check): a resolution artefact of the support on rough ground is not reported
as a tip-over; a vehicle whose centre of mass is outside every support still is."""

from __future__ import annotations

import math

import numpy as np

from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.placement import place_on_terrain
from hylos.sim.kinematic import quasi_static_criteria
from hylos.sim.rest_check import rested_margins
from hylos.sim.scenario import run_kinematic, scenario_from_dict
from hylos.sim.summary import summarize
from hylos.terrain.plane import PlaneTerrain

#: [rad] how far the controlled run's m_s minimum may fall below the rigid run's
NEVER_WORSE_TOLERANCE = 1e-3


def _rough_quadruped(controller: str):
    data = {
        "name": f"rough_quadruped_{controller}",
        "duration": 10.0,
        "vehicle": {"name": "quadruped"},
        "terrain": {
            "type": "random-rough",
            "seed": 3,
            "rms": 0.03,
            "extent": [[-1, 3], [-1.5, 1.5]],
        },
        "motion": {"speed": 0.15, "heading_deg": 0.0, "start": [0.0, 0.0]},
        "controller": {"type": controller, "rate_hz": 10.0},
        "sim": {"engine": "kinematic", "dt": 0.01, "log_hz": 20.0},
    }
    return summarize(run_kinematic(scenario_from_dict(data)))


def test_posture_control_on_rough_ground_is_never_worse_than_the_rigid_posture():
    """The quadruped on random-rough ground (rms 3 cm, 4 cm cells), 10 s at 0.15 m/s: the rigid
    posture rests on tripods most of the time (m_s near 0 where its centre of mass is over the
    rocking diagonal). The sub-optimal run logged m_s -0.0018 rad at t = 8.90 s, a pose one
    Gauss-Newton step after a tripod switch on a cell-edge ridge; resting on the other tripod
    it has m_s +0.0075 rad. Neither run tips over, and the controlled run's (re-rested) m_s
    minimum is not below the rigid one's by more than NEVER_WORSE_TOLERANCE."""
    rigid = _rough_quadruped("none")
    controlled = _rough_quadruped("suboptimal")
    assert not rigid["tipped_over"] and not controlled["tipped_over"]
    worst = [
        s["rest_check"]["margin_rested_min_rad"] if s.get("rest_check") else s["margin_min_rad"]
        for s in (rigid, controlled)
    ]
    assert worst[1] >= worst[0] - NEVER_WORSE_TOLERANCE
    assert controlled["margin_mean_rad"] > rigid["margin_mean_rad"]  # the point of the control
    assert controlled["wheel_lift_fraction"] > 0.3  # it does rest on tripods


def test_a_centre_of_mass_outside_every_support_stays_a_tip_over():
    """Hylos placed across a 70 deg plane (past its tip-over slope): m_s < 0 on four wheels,
    and every tripod it could rest on has m_s < 0 too."""
    v = HylosClosedForm()
    ter = PlaneTerrain(math.radians(70.0), math.pi / 2)
    pose = place_on_terrain(v, v.q_nominal, ter, (0.0, 0.0), 0.0)
    q = v.q_nominal[None]
    pos, R = pose.position[None], pose.rotation[None]
    logged = quasi_static_criteria(v, q, pos, R, ter, np.ones((1, 4), dtype=bool))["margin"]
    assert logged[0] < 0
    rested, lifted = rested_margins(
        v, ter, q, pos, pose.yaw[None], pose.pitch[None], pose.roll[None]
    )
    assert rested[0] < 0 and lifted[0] >= 0


def test_a_level_sample_rests_on_a_tripod_with_the_four_wheel_pose():
    """On flat ground every tripod's rest is the four-wheel pose (the dropped wheel's gap 0):
    the re-rested m_s is that of the best tripod, > 0 and not above the four-wheel m_s."""
    v = HylosClosedForm()
    ter = PlaneTerrain(0.0, 0.0)
    pose = place_on_terrain(v, v.q_nominal, ter, (0.3, -0.2), 0.4)
    q = v.q_nominal[None]
    pos, R = pose.position[None], pose.rotation[None]
    four = quasi_static_criteria(v, q, pos, R, ter, np.ones((1, 4), dtype=bool))["margin"]
    rested, _ = rested_margins(v, ter, q, pos, pose.yaw[None], pose.pitch[None], pose.roll[None])
    assert 0 < rested[0] <= four[0] + 1e-12
