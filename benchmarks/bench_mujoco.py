"""Benchmark: the MuJoCo engine on paper-sim-irregular (0.30 m/s, 2 ms, 10 Hz loop) and more.

Rows: the closed loop with each controller ("none" = rigid nominal, "suboptimal" = the
library's PostureController, "suboptimal-simple" = the engine's compact stand-in) on the
``asymmetric_irregular`` heightfield; then the built-in scenarios as ``hylos simulate`` runs them
(scenario adapter, sensors incl. the wheel-load filter, load balancing): "scenario" rows are
``paper-sim-irregular`` (the benchmark of the goals), the last two the experiments' scenarios
(``"mean"`` wheel-load filter). A run that tips over stops early, so its sim time is shorter.
``rtf`` = simulated time / wall time (goal >= 30 for paper-sim-irregular with sub-optimal
control). Every timed run is the fastest of ``ROUNDS`` (5) identical runs. Last line: time per
rendered video frame (320x240, EGL).

Physics baselines, in the same process on the same compiled model (same terrain, actuators,
contacts and sensors):

``replay`` (the goal's "raw mj_step on the same model without the controller"): the actuator
commands the loop applied (recorded at every control tick) are replayed from the same start
with nothing but ``mj_step(..., nstep=k)`` between ticks, which reproduces the run's final state
exactly (``replay_dq`` = max |qpos difference|, 0 expected): the physics of that very run.
``replay/loop`` = replay wall time / loop wall time = the fraction of the loop's wall time that
is physics (goal >= 0.85). Each loop run alternates with its replay, so that both see the same
state of the shared machine.

``raw``: constant rigid commands from the same start for the same number of steps. It does not
follow the closed loop's trajectory (the rigid robot lifts wheels, tips over and lies still), and
MuJoCo's cost per step depends on the contacts, so ``raw/loop`` mixes physics differences into
the overhead; it is printed for reference only.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import mujoco
from _common import parse_out, table, write

from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf
from hylos.sim.mujoco import MujocoSimulation, SimConfig, VideoConfig, make_controller
from hylos.terrain.heightfield import asymmetric_irregular

DURATION = 20.0
SPEED = 0.30


def _record_commands(sim) -> list[tuple[float, object]]:
    """Record (time, ctrl) after every command the loop applies (settling hold included)."""
    events: list[tuple[float, object]] = []
    apply = sim._apply_command

    def recording(cmd, faults_on):
        apply(cmd, faults_on)
        events.append((sim.data.time, sim.data.ctrl.copy()))

    sim._apply_command = recording
    return events


def _replay(sim, events, total_steps: int) -> tuple[float, float]:
    """Replay the recorded commands with nstep chunks; (wall [s], max |qpos - run's qpos|)."""
    final = sim.data.qpos.copy()
    sim.reset()
    d, m = sim.data, sim.model
    dt = m.opt.timestep
    t_first = events[0][0]
    steps = [int(round((t - t_first) / dt)) for t, _ in events] + [total_steps]
    t0 = time.perf_counter()
    for (_, ctrl), a, b in zip(events, steps[:-1], steps[1:], strict=True):
        d.ctrl[:] = ctrl
        if b > a:
            mujoco.mj_step(m, d, nstep=b - a)
    wall = time.perf_counter() - t0
    return wall, float(abs(d.qpos - final).max())


#: each timed run is repeated ROUNDS times and the fastest kept (a shared machine's noise is
#: one-sided: other jobs only ever slow a run down); runs are deterministic, so every round
#: simulates exactly the same thing. A loop run and its replay alternate, so that both see the
#: same conditions of the machine (it drifts by +-10 % over a minute).
ROUNDS = 5


def _runs_and_replays(sim, events) -> tuple:
    """ROUNDS times: a run, then the replay of its commands; (the fastest run's result,
    the fastest replay's wall time [s], the largest replay |dq|)."""
    best, replay, dq = None, math.inf, 0.0
    for _ in range(ROUNDS):
        events.clear()
        res = sim.run()
        if best is None or res.wall_time < best.wall_time:
            best = res
        wall, err = _replay(sim, list(events), res.physics_steps)
        replay, dq = min(replay, wall), max(dq, err)
    return best, replay, dq


def _measure(case: str, sim, speed: float) -> dict:
    """The closed loop (fastest of ROUNDS), its replay, and raw ``mj_step`` for the same number
    of steps from the same start under constant rigid commands, as one table row."""
    events = _record_commands(sim)
    res, wall, dq = _runs_and_replays(sim, events)
    replay = {
        "replay_rtf": res.physics_steps * sim.model.opt.timestep / wall,
        "replay_ratio": wall / res.wall_time,
        "replay_dq": dq,
    }
    sim.reset()
    rigid = make_controller("none", sim.vehicle)
    sim._apply_command(rigid.command(sim.measure(0, speed, False)), False)
    n = res.physics_steps
    raw = math.inf
    start = mujoco.MjData(sim.model)
    mujoco.mj_copyData(start, sim.model, sim.data)
    for _ in range(ROUNDS):
        mujoco.mj_copyData(sim.data, sim.model, start)
        t0 = time.perf_counter()
        mujoco.mj_step(sim.model, sim.data, nstep=n)
        raw = min(raw, time.perf_counter() - t0)
    return {
        "case": case,
        "sim_s": res.sim_time,
        "steps": n,
        "wall_s": res.wall_time,
        "rtf": res.real_time_factor,
        "raw_steps_per_s": n / raw,
        "raw_rtf": n * sim.model.opt.timestep / raw,
        "ratio": raw / res.wall_time,
        **replay,
        "tipped": res.tipped_over,
    }


def loop_row(name: str, controller) -> dict:
    vehicle = HylosClosedForm()
    sim = MujocoSimulation(
        vehicle,
        hylos_mjcf(),
        asymmetric_irregular(),
        SimConfig(duration=DURATION, speed=SPEED),
        controller,
    )
    return _measure(name, sim, SPEED)


def scenario_row(controller: str, name: str = "paper-sim-irregular") -> dict:
    """A built-in scenario as ``hylos simulate`` runs it (scenario adapter, wheel-load filter,
    load balancing), against raw ``mj_step`` on its compiled model."""
    from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation
    from hylos.sim.scenario import load_scenario

    sc = load_scenario(name).with_overrides(controller=controller)
    sim, adapter, _ = build_mujoco_simulation(sc)
    label = "scenario" if name == "paper-sim-irregular" else name
    return _measure(f"{label} {controller}", sim, sc.speed)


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
        # the two experiments' scenarios: the "mean" wheel-load filter, 0.08-0.1 m/s
        scenario_row("suboptimal", "paper-exp-slopes"),
        scenario_row("suboptimal", "paper-exp-irregular"),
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
                ("replay_rtf", "replay RTF", ".1f"),
                ("replay_ratio", "replay/loop", ".2f"),
                ("replay_dq", "replay dq", ".1e"),
            ],
        )
    )
    vid = video_row()
    print(f"\nvideo: {vid['frames']} frames at 320x240, {vid['ms_per_frame']:.1f} ms per frame")
    path = write(out, "mujoco", rows, {"video": vid, "goals": {"ratio": 0.85, "rtf": 30}})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
