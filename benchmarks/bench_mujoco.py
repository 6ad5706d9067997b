"""Benchmark: the MuJoCo engine on a paper-sim-irregular-like run (0.30 m/s, 2 ms, 10 Hz loop).

Rows: the closed loop with each controller ("none" = rigid nominal, "suboptimal" = the
library's PostureController, "suboptimal-simple" = the engine's compact stand-in), against raw
``mj_step`` on the same compiled model (same terrain, actuators and contacts, constant commands,
no sensors, controller or logging) for the same number of steps. ``rtf`` = simulated time / wall
time; ``ratio`` = raw wall time / closed-loop wall time (goal >= 0.85); goal rtf >= 30. Last row:
time per rendered video frame (320x240, EGL). The "scenario" rows run the built-in
``paper-sim-irregular`` through the scenario engine (sensors incl. the period-averaged wheel
loads, load balancing); a run that tips over stops early, so its sim time is shorter.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import mujoco
from _common import parse_out, table, write

from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf
from hylos.sim.mujoco_sim import MujocoSimulation, SimConfig, VideoConfig, make_controller
from hylos.terrain.heightfield import asymmetric_irregular

DURATION = 20.0
SPEED = 0.30


def loop_row(name: str, controller) -> dict:
    vehicle = HylosClosedForm()
    sim = MujocoSimulation(
        vehicle,
        hylos_mjcf(),
        asymmetric_irregular(),
        SimConfig(duration=DURATION, speed=SPEED),
        controller,
    )
    res = sim.run()
    # raw stepping on the same model, from the same start, same number of steps
    sim.reset()
    sim._apply_command(
        make_controller("none", vehicle).command(sim.measure(0, SPEED, False)), False
    )
    n = res.physics_steps
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=n)
    raw = time.perf_counter() - t0
    return {
        "case": name,
        "sim_s": res.sim_time,
        "steps": n,
        "wall_s": res.wall_time,
        "rtf": res.real_time_factor,
        "raw_steps_per_s": n / raw,
        "raw_rtf": n * sim.model.opt.timestep / raw,
        "ratio": raw / res.wall_time,
        "tipped": res.tipped_over,
    }


def scenario_row(controller: str) -> dict:
    """``paper-sim-irregular`` as ``hylos simulate`` runs it (scenario adapter, wheel-load
    filter, load balancing), against raw ``mj_step`` on its compiled model."""
    from hylos.sim.mujoco_engine import build_mujoco_simulation
    from hylos.sim.scenario import load_scenario

    sc = load_scenario("paper-sim-irregular").with_overrides(controller=controller)
    sim, adapter, _ = build_mujoco_simulation(sc)
    res = sim.run()
    sim.reset()
    rigid = make_controller("none", sim.vehicle)
    sim._apply_command(rigid.command(sim.measure(0, sc.speed, False)), False)
    n = res.physics_steps
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=n)
    raw = time.perf_counter() - t0
    return {
        "case": f"scenario {controller}",
        "sim_s": res.sim_time,
        "steps": n,
        "wall_s": res.wall_time,
        "rtf": res.real_time_factor,
        "raw_steps_per_s": n / raw,
        "raw_rtf": n * sim.model.opt.timestep / raw,
        "ratio": raw / res.wall_time,
        "tipped": res.tipped_over,
    }


def video_row() -> dict:
    sim = MujocoSimulation(
        HylosClosedForm(),
        hylos_mjcf(),
        asymmetric_irregular(),
        SimConfig(duration=2.0, speed=SPEED),
        "none",
    )
    base = sim.run().wall_time
    with tempfile.TemporaryDirectory() as tmp:
        res = sim.run(video=VideoConfig(Path(tmp) / "v.mp4", width=320, height=240, fps=25))
    per_frame = (res.wall_time - base) / res.video_frames
    return {"case": "video 320x240", "frames": res.video_frames, "ms_per_frame": 1e3 * per_frame}


def main() -> None:
    out = parse_out(__doc__)
    vehicle = HylosClosedForm()
    rows = [
        loop_row("none", "none"),
        loop_row("suboptimal", make_controller("suboptimal", vehicle)),
        loop_row(
            "suboptimal-simple", make_controller("suboptimal", vehicle, implementation="simple")
        ),
        scenario_row("none"),
        scenario_row("suboptimal"),
    ]
    print(
        table(
            rows,
            [
                ("case", "case", "s"),
                ("sim_s", "sim time [s]", ".1f"),
                ("wall_s", "wall [s]", ".3f"),
                ("rtf", "RTF", ".1f"),
                ("raw_rtf", "raw RTF", ".1f"),
                ("raw_steps_per_s", "raw steps/s", ".0f"),
                ("ratio", "raw/loop", ".2f"),
            ],
        )
    )
    vid = video_row()
    print(f"\nvideo: {vid['frames']} frames at 320x240, {vid['ms_per_frame']:.1f} ms per frame")
    path = write(out, "mujoco", rows, {"video": vid, "goals": {"ratio": 0.85, "rtf": 30}})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
