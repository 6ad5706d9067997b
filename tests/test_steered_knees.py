"""Steered knee legs never worse than the rigid posture (issue 11; control/steering_margin.py,
posture/steering_tilt.py and the guard's rule in control/guard.py).

Two defects of the same class, vehicles whose steering joint is carried by the shank (the zoo's
quad_steer: offset wheel, axis vertical at the nominal posture; tests/data/shank_steer4.xml:
axis along the shank, tilted 23 deg):

* the optimal target folds the knees until the steering axes lie nearly parallel to the ground
  (quad_steer on 12 deg: rear axes 80 deg from the ground normal), where Eq. (19) asks for
  large steering angles that camber the wheels and lift one (kinematic engine: m_s 0.169
  against the rigid posture's 0.304 at 7.5 s);
* levelling on a side slope steers every wheel the same way, and the steering alone moves the
  contacts across the slope (m_s 0.296 against 0.304 at 0.35 s; shank_steer4 0.203 against
  0.214 at 0.25 s) before the levelling gives it back.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.control.controller import PostureController, SensorReading
from hylos.control.ground_plane import plane_of_normal
from hylos.control.targets import FixedTarget
from hylos.posture.steering_tilt import STEER_TILT_MAX, tilted_steering
from hylos.sim.scenario import load_scenario, run_kinematic

ROOT = Path(__file__).resolve().parents[1]
QUAD_STEER = ROOT / "examples" / "vehicles" / "quad_steer.toml"
SHANK_STEER = ROOT / "tests" / "data" / "shank_steer4.toml"
#: [rad] m_s the controlled run may lose against the rigid one (rounding of the look-ahead's
#: plane against the true terrain; the look-ahead itself allows 0.002)
TOL = 3e-3


def _min_margin(sc, controller: str, engine: str = "kinematic") -> float:
    sc = sc.with_overrides(controller=controller, engine=engine)
    if engine == "kinematic":
        log = run_kinematic(sc)
    else:
        from hylos.sim.scenario import ENGINES

        log = ENGINES[engine](sc)
    return float(np.min(np.asarray(log["margin"])))


def _rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_tilted_steering_names_the_axes_near_the_ground() -> None:
    v = load_scenario(QUAD_STEER).build_vehicle()
    flat = np.array([0.0, 0.0, 1.0])
    nominal = v.chain(v.q_nominal).joint_axis
    assert tilted_steering(v, nominal, np.eye(3), nominal, np.eye(3), flat) == []
    q = v.q_nominal.copy()
    flex, knee = v.joint_names[0].index("FL_flex"), v.joint_names[0].index("FL_knee")
    q[2:, flex], q[2:, knee] = 1.579, -0.275  # the rear legs of the optimum on 12 deg
    tilted = tilted_steering(v, v.chain(q).joint_axis, np.eye(3), nominal, np.eye(3), flat)
    assert sorted(name for name, _, _ in tilted) == ["RL_steer", "RR_steer"]
    # the fork turns the axis by 0.6 rad from the shank: 1.904 rad from the normal, 1.238 off
    np.testing.assert_allclose([t for _, t, _ in tilted], math.pi - 1.904, atol=1e-9)
    assert all(r == pytest.approx(0.0, abs=1e-9) for _, _, r in tilted)
    # a vehicle built with tilted axes is judged against its own rigid posture
    R = _rotation_y(1.2)  # both postures 1.2 rad from the normal: beyond the limit, as rigid
    assert 1.2 > STEER_TILT_MAX
    assert tilted_steering(v, nominal, R, nominal, R, flat) == []
    assert tilted_steering(v, nominal, _rotation_y(1.3), nominal, R, flat) != []


def test_the_guard_keeps_the_rigid_posture_for_an_optimum_that_lays_the_steering_down(
    monkeypatch,
) -> None:
    """quad_steer's optimum on a 12 deg side slope without the optimiser's steering-tilt rows
    (m_s 0.644 against the rigid 0.304) puts the rear steering axes 80 deg from the ground
    normal: the guard keeps the rigid posture. (With the rows the optimum keeps them within
    the limit: tests/test_steering_tilt_rows.py.)"""
    from hylos.posture import optimal_problem
    from hylos.posture.optimal import optimal_posture

    v = load_scenario(QUAD_STEER).build_vehicle()
    roll = math.radians(12.0)
    plane = plane_of_normal(np.array([0.0, -math.sin(roll), math.cos(roll)]))
    monkeypatch.setattr(optimal_problem, "STEER_TILT_ROWS", False)
    res = optimal_posture(v, plane, 0.0, joint_margin=(math.radians(10.0), 0.01))
    assert res.admissible and res.margin > 0.5  # better than rigid by m_s: the old guard took it
    ctl = PostureController(v, target=FixedTarget(res.p))
    reading = SensorReading(pitch=0.0, roll=roll, q=v.q_nominal, time=0.0)
    with pytest.warns(RuntimeWarning, match="steering axis"):
        ctl.step(reading, np.array([0.1, 0.0, 0.0]))
    guard = ctl.target
    assert guard.guarded_ticks == 1
    assert "'RL_steer'" in guard.last_reason or "'RR_steer'" in guard.last_reason
    np.testing.assert_allclose(guard.configuration, v.q_nominal)  # the rigid posture kept


@pytest.mark.parametrize("path", [QUAD_STEER, SHANK_STEER], ids=["quad_steer", "shank_steer4"])
def test_levelling_steers_no_margin_away_kinematic(path) -> None:
    """Sub-optimal levelling from a side slope: m_s never below the rigid run's (kinematic)."""
    sc = load_scenario(path).with_overrides(duration=1.0)
    rigid = _min_margin(sc, "none")
    controlled = _min_margin(sc, "suboptimal")
    assert controlled >= rigid - TOL, (controlled, rigid)  # was 0.296 vs 0.304, 0.203 vs 0.214


@pytest.mark.slow
@pytest.mark.parametrize("path", [QUAD_STEER, SHANK_STEER], ids=["quad_steer", "shank_steer4"])
@pytest.mark.parametrize("engine", ["kinematic", "mujoco"])
def test_optimal_control_on_steered_knees_is_never_worse_than_rigid(path, engine) -> None:
    """The on-line optimal target: quad_steer's kinematic run lifted a wheel at 7.5 s (m_s
    0.169 against 0.304); the steering rule and the look-ahead keep it at the rigid m_s."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    sc = load_scenario(path).with_overrides(duration=8.0)
    rigid = _min_margin(sc, "none", engine)
    controlled = _min_margin(sc, "optimal", engine)
    tol = TOL if engine == "kinematic" else 5e-3
    assert controlled >= rigid - tol, (controlled, rigid)


@pytest.mark.slow
@pytest.mark.parametrize("path", [QUAD_STEER, SHANK_STEER], ids=["quad_steer", "shank_steer4"])
def test_levelling_steers_no_margin_away_mujoco(path) -> None:
    pytest.importorskip("mujoco")
    sc = load_scenario(path).with_overrides(duration=3.0)
    rigid = _min_margin(sc, "none", "mujoco")
    controlled = _min_margin(sc, "suboptimal", "mujoco")
    assert controlled >= rigid - 5e-3, (controlled, rigid)
