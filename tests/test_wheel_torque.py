"""Torque-driven wheels in the MuJoCo engine (``[mujoco] wheel_drive = "torque"``,
:mod:`hylos.sim.mujoco.wheel_torque`): options, motors, no NaN, the commanded torques against
the analysis' Eq. 9 torques, and what the distribution changes on a 30 deg slope."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hylos.analysis import evaluate
from hylos.cli.main import main
from hylos.errors import HylosError, InvalidParameterError, ScenarioError
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import WHEEL
from hylos.sim.mujoco import MujocoSimulation, SimConfig
from hylos.sim.mujoco.actuators import actuator_kind
from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation, run_mujoco
from hylos.sim.mujoco.wheel_torque import WheelDriveConfig, static_wheel_torques
from hylos.sim.scenario import load_plugins, scenario_from_dict
from hylos.terrain.plane import PlaneTerrain

load_plugins()
ZOO = Path(__file__).parent.parent / "examples" / "vehicles"


def _scenario(slope_deg=0.0, heading_deg=0.0, speed=0.0, duration=1.0, **mujoco_keys):
    d = {
        "name": "torque",
        "duration": duration,
        "terrain": {"type": "plane", "slope_deg": slope_deg},
        "motion": {"speed": speed, "heading_deg": heading_deg},
        "controller": {"type": "none", "normals": "known"},
        "sim": {"engine": "mujoco"},
        "sensors": {"inclinometer_noise_deg": 0.0},
        "mujoco": {"wheel_drive": "torque", **mujoco_keys},
    }
    return scenario_from_dict(d, "test")


@pytest.mark.parametrize(
    "key, value, hint",
    [
        ("wheel_drive", "servo", "speed, torque"),
        ("torque_forces", "equal", "min-norm, traction-optimal"),
        ("wheel_speed_loop_gain", 2.5, "< 2"),
        ("wheel_torque_limit", 0.0, "wheel_torque_limit"),
    ],
)
def test_bad_wheel_drive_options_name_the_key(key, value, hint):
    with pytest.raises(ScenarioError, match=f"mujoco.{key}") as err:
        _scenario(**{key: value})
    assert hint in str(err.value)


def test_bad_wheel_drive_on_the_command_line_is_one_line(capsys):
    code = main(
        ["simulate", "paper-sim-irregular", "--set", "mujoco.wheel_drive=torques", "--no-figure"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "mujoco.wheel_drive" in err[0], err


def test_wheel_drive_config_refuses_bad_values():
    with pytest.raises(InvalidParameterError, match="wheel_drive"):
        WheelDriveConfig(drive="torq")
    with pytest.raises(InvalidParameterError, match="torque_forces"):
        WheelDriveConfig(drive="torque", forces="max")


def test_torque_drive_follows_the_speed_on_a_plane_without_nan():
    """Flat ground, 0.2 m/s for 2 s: the wheels are motors, the torques finite, the speed loop
    covers the planned distance (0.5 s ramp), no tick falls back."""
    sc = _scenario(speed=0.2, duration=2.0)
    sim, _, _ = build_mujoco_simulation(sc)
    wheels = sim.map.actuator[sim.vehicle.role_mask(WHEEL)]
    motor = mujoco.MjSpec.from_string(sim.spec.to_xml()).actuators
    kinds = {a.name: actuator_kind(a) for a in motor}
    assert all(kinds[sim.model.actuator(int(a)).name] == "motor" for a in wheels)
    log = run_mujoco(sc, prepared=(sim, sim.controller, None))
    tau = np.asarray(log["wheel_torque"])
    assert np.all(np.isfinite(tau))
    extra = log.meta["summary_extra"]
    assert extra["wheel_drive"] == "torque" and extra["torque_forces"] == "traction-optimal"
    assert extra["wheel_torque_fallback_ticks"] == 0
    assert any("0 of" in n and "fell back" in n for n in extra["notes"]), extra["notes"]
    x = np.asarray(log["position"])[:, 0]
    planned = 0.2 * (2.0 - 0.25)  # the 0.5 s linear ramp costs 0.25 s of travel
    assert x[-1] - x[0] == pytest.approx(planned, rel=0.05)
    assert extra["wheel_slip_speed_mean_m_per_s"] < 1e-3


@pytest.mark.parametrize("forces", ["min-norm", "traction-optimal"])
def test_commanded_torques_at_rest_are_those_of_the_analysis(forces):
    """Rigid Hylos at rest on 15 deg at heading 45 deg (1 s; the two distributions' wheel
    torques differ by up to 0.11 N m there, and no wheel is asked more than the friction):
    the torques sent to the wheels
    at the last tick equal r_w f_t of the chosen distribution computed independently by
    hylos.analysis.evaluate at MuJoCo's true pose (terrain normals, Eq. 9's wheel torques),
    within 0.02 N m (the speed loop's share at rest)."""
    sc = _scenario(slope_deg=15.0, heading_deg=45.0, duration=1.0, torque_forces=forces)
    sim, adapter, _ = build_mujoco_simulation(sc)
    log = run_mujoco(sc, prepared=(sim, adapter, None))
    v, d = sim.vehicle, sim.data
    pb = sim.map.platform_body
    q = sim._encoders()
    ev = evaluate(
        v,
        q,
        d.xpos[pb].copy(),
        d.xmat[pb].reshape(3, 3).copy(),
        sim.terrain,
        forces=forces,
        allow_off_ground=True,
    )
    slot = np.argmax(v.role_mask(WHEEL), axis=1)
    legs = np.arange(v.n_legs)
    tau_eq9 = ev.torques[legs, slot]
    np.testing.assert_allclose(tau_eq9, v.wheel_radius * ev.forces[:, 0], atol=1e-9)
    sent = np.asarray(log["wheel_torque"])[-1]
    np.testing.assert_allclose(sent, tau_eq9, atol=0.02)
    # the law's statics from the measured state (inclinometer, encoders, platform normals)
    R = d.xmat[pb].reshape(3, 3)
    mm = sim.measure(0.0, 0.0, False)
    st = static_wheel_torques(v, q, mm.roll, mm.pitch, sim.wheel_terrain_normals() @ R, forces)
    np.testing.assert_allclose(st.torques, tau_eq9, atol=1e-6)
    assert np.all(np.isfinite(np.asarray(log["rho"])[np.asarray(log["in_contact"])]))


def test_traction_optimal_torques_hold_where_min_norm_slides():
    """Rigid Hylos braked on 30 deg at heading 45 deg for 2 s. Eq. 13 asks rho = 3.8 of the
    uphill rear wheel (friction 0.8): with those torques the wheels slip and the vehicle slides
    downhill; with the traction-optimal torques (rho = tan 30 deg for every wheel in the
    statics) it holds. The measured max rho_i is 0.8 in both runs (the front-left wheel at the
    friction limit): MuJoCo's normal forces differ from the statics' by the diagonal twist,
    which the legs' servos set and the wheel torques cannot, so the comparison is the slip."""
    out = {}
    for forces in ("min-norm", "traction-optimal"):
        log = run_mujoco(_scenario(30.0, 45.0, duration=2.0, torque_forces=forces))
        p = np.asarray(log["position"])
        out[forces] = (np.linalg.norm(p[-1] - p[0]), log.meta["summary_extra"])
    moved_mn, mn = out["min-norm"]
    moved_to, to = out["traction-optimal"]
    assert moved_to < 0.005 and to["wheel_slip_speed_mean_m_per_s"] < 1e-3
    assert moved_mn > 0.05
    assert mn["wheel_slip_speed_mean_m_per_s"] > 20 * to["wheel_slip_speed_mean_m_per_s"]


def test_a_files_wheel_rate_servo_is_refused_and_its_motor_kept(tmp_path):
    xml = (ZOO / "quad_steer.xml").read_text()
    torque = SimConfig(duration=0.2, wheel_drive=WheelDriveConfig(drive="torque"))
    mine = get_vehicle(str(ZOO / "quad_steer.xml"), backend="mujoco")
    with pytest.raises(HylosError, match="FL_wheel.*torque"):
        MujocoSimulation(mine, xml, PlaneTerrain(), torque)
    geared = xml
    for leg in ("FL", "FR", "RL", "RR"):
        geared = geared.replace(
            f'<velocity name="{leg}_wheel_motor" joint="{leg}_wheel" kv="2" ctrlrange="-20 20"/>',
            f'<motor name="{leg}_wheel_motor" joint="{leg}_wheel" gear="2"/>',
        )
    assert geared.count("<motor") == 4
    sim = MujocoSimulation(mine, geared, PlaneTerrain(), torque)
    a = sim.model.actuator("FL_wheel_motor")
    assert a.gear[0] == pytest.approx(2.0)
    sim.apply_wheel_torques(np.array([1.0, -1.0, 0.5, 0.0]))
    assert sim.data.ctrl[a.id] == pytest.approx(0.5)  # 1 N m through a gear of 2
    res = sim.run()
    assert np.all(np.isfinite(res.wheel_torque)) and not math.isnan(res.sim_time)


def test_report_section_compares_the_three_drives_from_its_runs(tmp_path, monkeypatch):
    """The optional report section (hylos reproduce --wheel-drives), on the slope case cut to
    1 s: every number of its rows is looked up in the runs' results, the verdicts are "not in
    the paper", and the files it writes are the ones output_names lists."""
    from hylos.report import wheel_drives as wd
    from hylos.report.document import NOT_IN_PAPER, Report, Section

    case = next(c for c in wd.CASES if c[0] == "slope30_diagonal")
    monkeypatch.setattr(wd, "CASES", ((case[0], case[1], case[2], 1.0),))
    labels = []
    results, timings = wd.run_wheel_drives(tmp_path, quick=True, step=labels.append)
    assert len(labels) == 3 and len(timings) == 3
    runs = results["slope30_diagonal"]
    assert runs["speed"]["wheel_torque_fallback_ticks"] is None
    assert runs["torque_traction_optimal"]["wheel_torque_fallback_ticks"] == 0
    for drive in ("speed", "torque_min_norm", "torque_traction_optimal"):
        assert runs[drive]["simulated_time_s"] == pytest.approx(1.0)
    report = Report("t", {wd.SECTION_KEY: results}, comparisons=wd.comparison_rows())
    report.sections.append(Section(wd.SECTION_TITLE, wd.SECTION_KEY, notes=wd.notes({})))
    assert report.check_provenance() == []
    assert report.verdict_counts(wd.SECTION_KEY)[NOT_IN_PAPER] == len(report.comparisons)
    text = report.to_markdown(tmp_path)
    assert wd.SECTION_TITLE in text and "torque, traction-optimal" in text
    for name in wd.output_names():
        assert (tmp_path / name).is_file(), name


def test_reproduce_with_wheel_drives_adds_the_section(tmp_path, monkeypatch):
    """hylos reproduce --quick --wheel-drives, the paper's simulations left out and the slope
    case cut to 1 s: the report has the section, its runs' files are the listed outputs."""
    from hylos.report import wheel_drives as wd
    from hylos.report.reproduce import output_names, reproduce

    case = next(c for c in wd.CASES if c[0] == "slope30_diagonal")
    monkeypatch.setattr(wd, "CASES", ((case[0], case[1], case[2], 1.0),))
    results = reproduce(
        tmp_path, quick=True, progress_stream=None, cases=(), controllers=(), wheel_drives=True
    )
    assert set(results[wd.SECTION_KEY]["slope30_diagonal"]) >= {"speed", "torque_min_norm"}
    text = (tmp_path / "report.md").read_text()
    assert f"## {wd.SECTION_TITLE}" in text
    names = output_names(cases=(), controllers=(), wheel_drives=True)
    assert all((tmp_path / n).is_file() for n in names), names


def test_reproduce_help_names_the_wheel_drives_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--help"])
    assert exc.value.code == 0
    assert "--wheel-drives" in capsys.readouterr().out
