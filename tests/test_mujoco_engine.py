"""Scenarios on the MuJoCo engine: loading, running, [mujoco] validation, CLI outputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.errors import ScenarioError
from hylos.sim.log import STANDARD_CHANNELS
from hylos.sim.mujoco.scenario_engine import run_mujoco
from hylos.sim.scenario import (
    BUILTIN_SCENARIOS,
    ENGINES,
    TERRAIN_TYPES,
    load_scenario,
    scenario_from_dict,
)
from hylos.sim.summary import summarize

SUMMARY_KEYS = (
    "roll_error_max_deg",
    "pitch_error_max_deg",
    "normal_std_max_N",
    "normal_std_mean_N",
    "min_normal_over_mean",
    "margin_mean_rad",
    "margin_min_rad",
    "tipped_over",
    "tipped_over_reason",
    "faults_active",
    "simulated_time_s",
    "wall_time_s",
)


def _short(name: str, duration: float = 1.0, **kw):
    return load_scenario(name).with_overrides(duration=duration, engine="mujoco", **kw)


def test_engine_terrains_and_builtins_are_registered():
    assert "mujoco" in ENGINES and "kinematic" in ENGINES
    for t in ("asymmetric-irregular", "random-rough", "heightmap"):
        assert t in TERRAIN_TYPES
    for name in ("paper-sim-irregular", "paper-exp-slopes", "paper-exp-irregular"):
        assert name in BUILTIN_SCENARIOS
    sc = load_scenario("paper-sim-irregular")
    assert sc.engine == "mujoco" and sc.speed == 0.30 and sc.heading == 0.0
    assert load_scenario("paper-exp-irregular").speed == 0.08


@pytest.mark.parametrize("name", ["paper-sim-irregular", "paper-exp-slopes", "paper-exp-irregular"])
def test_builtin_scenarios_run_on_mujoco_with_the_standard_channels(name):
    log = run_mujoco(_short(name, 1.0))
    for ch in STANDARD_CHANNELS:
        assert ch in log, ch
    assert log.meta["engine"] == "mujoco"
    assert log.time[-1] == pytest.approx(1.0)
    # at the start every wheel is on the ground and the contact forces carry the weight
    # (independent check of the contact-frame conversion: |f| is frame-invariant)
    f0 = np.asarray(log["force"])[:5]
    fw = np.asarray(log["force_world"])[:5]
    np.testing.assert_allclose(np.linalg.norm(f0, axis=-1), np.linalg.norm(fw, axis=-1))
    weight = 12.0 * 9.81
    assert fw.sum(axis=1)[:, 2].mean() == pytest.approx(weight, rel=0.03)
    s = summarize(log)
    assert math.isfinite(s["margin_min_rad"]) and s["margin_min_rad"] > 0


def _write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = '[terrain]\ntype = "plane"\n[sim]\nengine = "mujoco"\n'


@pytest.mark.parametrize(
    "section, key, hint",
    [
        ("[mujoco]\ntimestep = -1.0\n", "mujoco.timestep", "> 0"),
        ("[mujoco]\nwheelcollision = 'sphere'\n", "mujoco.wheelcollision", "wheel_collision"),
        ("[mujoco]\nimplementation = 'fast'\n", "mujoco.implementation", "library, simple"),
        ("[mujoco]\ntyre_onset = 0.5\n", "mujoco.tyre_onset", "[0, 0.01]"),
        ("[mujoco]\ntyre_onset = -1e-4\n", "mujoco.tyre_onset", ">= 0"),
        ("[mujoco.faults]\nhole = [1.0, 2.0]\n", "mujoco.faults.hole", "list of 4"),
        ("[mujoco.faults]\nslowed_joints = {FL_hip = 2.0}\n", "slowed_joints.FL_hip", "(0, 1)"),
        ("[mujoco.faults]\nbias = 1.0\n", "mujoco.faults.bias", "inclinometer_bias_deg"),
        ("[mujoco.safety]\nmax_roll_deg = 0\n", "mujoco.safety.max_roll_deg", "> 0"),
        ("[mujoco.video]\nwidth = 8\n", "mujoco.video.width", "[16, 4096]"),
    ],
)
def test_bad_mujoco_section_names_the_key(tmp_path, section, key, hint):
    path = _write(tmp_path, BASE + section)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and hint in msg


def test_unknown_fault_joint_is_a_scenario_error(tmp_path):
    path = _write(tmp_path, BASE + '[mujoco.faults]\nstuck_joints = ["XX_hip"]\n')
    with pytest.raises(ScenarioError, match="XX_hip.*joints are"):
        run_mujoco(load_scenario(path))


def test_heightmap_path_is_relative_to_the_scenario_and_checked(tmp_path):
    sub = tmp_path / "maps"
    sub.mkdir()
    np.save(sub / "flat.npy", np.zeros((30, 40)))
    text = (
        '[terrain]\ntype = "heightmap"\nfile = "maps/flat.npy"\ncell = 0.05\n'
        "[sim]\nengine = 'mujoco'\n"
    )
    sc = load_scenario(_write(tmp_path, text))
    assert sc.terrain_params["file"] == str(sub / "flat.npy")
    ter = sc.build_terrain()
    assert ter.shape == (30, 40) and ter.height([0.1, 0.2]) == 0.0
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, text.replace("flat.npy", "missing.npy"), "bad.toml"))
    assert "terrain.file" in str(err.value) and "missing.npy" in str(err.value)
    bad = np.zeros((30, 40))
    bad[3, 4] = np.nan
    np.save(sub / "nan.npy", bad)
    with pytest.raises(ScenarioError, match="NaN"):
        load_scenario(
            _write(tmp_path, text.replace("flat.npy", "nan.npy"), "n.toml")
        ).build_terrain()


def test_faults_from_the_scenario_are_active_and_recorded():
    sc = _short("paper-sim-irregular", 0.5)
    extra = {"mujoco": {**sc.extra["mujoco"]}}
    extra["mujoco"]["faults"] = {**extra["mujoco"]["faults"], "inclinometer_bias_deg": [2.0, 0.0]}
    log = run_mujoco(sc.with_overrides(extra=extra))
    faults = log.meta["summary_extra"]["faults_active"]
    assert len(faults) == 1 and "inclinometer bias roll +2.00 deg" in faults[0]
    # the controller sees the bias: measured roll = true roll + 2 deg (noise 0.1 deg)
    diff = np.degrees(np.asarray(log["roll_measured"]) - np.asarray(log["roll"]))[5:]
    assert np.median(diff) == pytest.approx(2.0, abs=0.3)


def test_runs_are_deterministic_for_a_seed():
    sc = _short("paper-sim-irregular", 1.0)  # inclinometer noise 0.1 deg, seeded
    a, b = run_mujoco(sc), run_mujoco(sc)
    np.testing.assert_array_equal(a["position"], b["position"])
    np.testing.assert_array_equal(a["roll_measured"], b["roll_measured"])
    c = run_mujoco(sc.with_overrides(seed=1))
    assert not np.array_equal(a["roll_measured"], c["roll_measured"])


def test_kinematic_and_mujoco_agree_on_a_planar_slope_with_the_rigid_posture():
    """Rigid nominal posture on a 15 deg plane at heading 45 deg, 0.1 m/s.

    The kinematic engine gives the exact attitude on the plane: roll = asin(sin 45 sin 15) =
    10.54 deg, pitch = atan(cos 45 tan 15) = 10.74 deg (Eq. 29, exact form). MuJoCo's attitude
    differs by the wheels' contact penetration (about 1 mm under 30 N, unequal between uphill
    and downhill wheels: 1 mm over the 0.30 m gauge is 0.2 deg) and the leg servos' compliance
    (about 6 N m on a 2000 N m/rad servo: 3 mrad = 0.17 deg); so 0.5 deg. The platform paths
    agree within 2 cm (the MuJoCo run ramps its speed up over 0.5 s: 2.5 cm less travel,
    compensated by comparing displacements over the last second).
    """
    data = {
        "duration": 2.0,
        "terrain": {"type": "plane", "slope_deg": 15.0},
        "motion": {"speed": 0.1, "heading_deg": 45.0},
        "controller": {"type": "none"},
        "sensors": {"inclinometer_noise_deg": 0.0},
    }
    sc = scenario_from_dict(data)
    kin = ENGINES["kinematic"](sc)
    mj = ENGINES["mujoco"](sc.with_overrides(engine="mujoco"))
    exact_roll = math.asin(math.sin(math.radians(45)) * math.sin(math.radians(15)))
    exact_pitch = math.atan(math.cos(math.radians(45)) * math.tan(math.radians(15)))
    assert kin["roll"][-1] == pytest.approx(exact_roll, abs=1e-6)
    assert kin["pitch"][-1] == pytest.approx(exact_pitch, abs=1e-6)
    tol = math.radians(0.5)
    sel = mj.time >= 1.0
    assert np.max(np.abs(mj["roll"][sel] - exact_roll)) < tol
    assert np.max(np.abs(mj["pitch"][sel] - exact_pitch)) < tol

    def displacement(log):
        t = log.time
        p = np.asarray(log["position"])
        return p[np.argmin(abs(t - 2.0))] - p[np.argmin(abs(t - 1.0))]

    np.testing.assert_allclose(displacement(mj), displacement(kin), atol=0.02)
    # both keep all four wheels on a plane and their summaries share the keys
    assert np.all(mj["in_contact"][sel])
    assert set(summarize(kin)) == set(summarize(mj))


def test_cli_mujoco_writes_summary_figures_and_video(tmp_path, capsys):
    text = (
        'name = "tiny"\nduration = 1.0\n[terrain]\ntype = "plane"\n'
        '[motion]\nspeed = 0.1\n[sim]\nengine = "mujoco"\nlog_hz = 20.0\n'
        "[mujoco.video]\nwidth = 32\nheight = 24\nfps = 10.0\n"
    )
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--video", "--figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["tipped_over"] is False and summary["tipped_over_reason"] == "completed"
    assert summary["faults_active"] == []
    assert summary["video_frames"] == 11  # t = 0, 0.1, ..., 1.0
    frames = _read_frames(out / "video.mp4")
    assert len(frames) == 11 and frames[0].shape == (24, 32, 3)
    for fig in ("pitch_roll", "attitude", "normal_forces", "stability_margin"):
        assert (out / f"{fig}.png").stat().st_size > 1000
    err = capsys.readouterr().err
    assert "tiny" in err and "100%" in err  # progress on stderr (not a terminal: deciles)


def test_cli_viewer_without_display_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = _write(tmp_path, BASE)
    assert main(["simulate", str(path), "--viewer", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs a display" in err[0] and "--video" in err[0]
    # --video on the kinematic engine is refused with the fix
    path2 = _write(tmp_path, '[terrain]\ntype = "plane"\n', "k.toml")
    assert main(["simulate", str(path2), "--video", "--out", str(tmp_path / "o")]) == 2
    assert "--engine mujoco" in capsys.readouterr().err


def test_kinematic_summary_has_the_outcome_keys(tmp_path):
    path = _write(tmp_path, 'duration = 0.5\n[terrain]\ntype = "plane"\n')
    out = tmp_path / "k"
    assert main(["simulate", str(path), "--out", str(out), "--no-figure", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key


def _read_frames(path):
    try:
        import imageio.v3 as iio

        return list(iio.imiter(path, plugin="pyav"))
    except ImportError:
        import imageio.v2 as iio2

        with iio2.get_reader(str(path), format="FFMPEG") as reader:
            return [f for f in reader]


@pytest.mark.slow
def test_paper_sim_irregular_rigid_tips_over_and_controlled_holds():
    """Full length (18 s): the paper's claim on its simulated terrain (Section 5.2): without
    posture control the robot tips over; with sub-optimal control (here the engine's
    load-balancing stand-in, see the lead's report) it crosses the whole terrain."""
    sc = load_scenario("paper-sim-irregular")
    rigid = run_mujoco(sc.with_overrides(controller="none"))
    assert rigid.meta["summary_extra"]["tipped_over"]
    assert rigid.time[-1] < sc.duration
    opts = {**sc.extra["mujoco"], "implementation": "simple"}
    held = run_mujoco(sc.with_overrides(extra={"mujoco": opts}))
    extra = held.meta["summary_extra"]
    assert not extra["tipped_over"], extra["tipped_over_reason"]
    assert held.time[-1] == pytest.approx(sc.duration)
    assert float(np.min(held["margin"])) > 0.3


def test_scenario_run_logs_the_same_as_the_reference_loop():
    """paper-sim-irregular (shortened) through the scenario adapter: the optimised loop
    (nstep chunks between log/control events) gives the log of the one-step-per-call loop."""
    from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation, result_to_log

    sc = _short("paper-sim-irregular", 1.2)
    logs = []
    for reference in (True, False):
        sim, adapter, _ = build_mujoco_simulation(sc)
        sim._reference_loop = reference
        logs.append(result_to_log(sim.run(), sim, adapter, sc))
    ref, new = logs
    assert len(ref.time) == len(new.time) > 50
    for name in STANDARD_CHANNELS:
        a, b = np.asarray(ref[name]), np.asarray(new[name])
        if a.dtype.kind in "fc":
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, equal_nan=True, err_msg=name)
        else:
            np.testing.assert_array_equal(b, a, err_msg=name)


def test_tyre_impedance_ramp_removes_single_step_wheel_lifts():
    """paper-sim-irregular on MuJoCo, every 2 ms step: with a constant tyre impedance
    (``tyre_onset = 0``) MuJoCo carries most of a wheel's load at any penetration, and where a
    wheel meets several heightfield triangles it is kicked off the ground for single steps
    (measured: ~3 % of the steps); with the default 0.1 mm ramp the force grows from zero and
    no step has a wheel at <= 0.5 N."""
    from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation

    lifted = {}
    for onset in (0.0, 1e-4):
        sc = load_scenario("paper-sim-irregular")
        opts = {**sc.extra["mujoco"], "tyre_onset": onset}  # the scenario's tyres, this ramp
        sc = sc.with_overrides(duration=16.0, extra={**sc.extra, "mujoco": opts})
        sim, _, _ = build_mujoco_simulation(sc)
        assert sim.model.pair_solimp[0, 2] == (0.001 if onset == 0 else onset)
        rows = []
        roll_out = sim._rollout

        def recording(nstep, span, roll_out=roll_out, rows=rows):
            out = roll_out(nstep, span)
            if out is not None and span[0] >= 1.0:  # after settling and the speed ramp
                rows.append(out[1][:, sim._force_idx].copy())
            return out

        sim._rollout = recording
        res = sim.run()
        assert not res.tipped_over
        steps = np.concatenate(rows).reshape(-1, 4, 3)
        fz = -steps[..., 2]  # vertical load of each wheel [N] (the terrain is near level)
        lifted[onset] = int(np.sum(np.any(fz <= 0.5, axis=1)))
        assert len(steps) > 7000
    assert lifted[0.0] > 100  # the constant impedance: single-step lifts
    assert lifted[1e-4] == 0
