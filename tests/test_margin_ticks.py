"""``margin_ticks`` in the run summaries: the controller ticks whose posture part the steering
look-ahead slowed (hylos.control.steering_margin), counted like ``guarded_ticks`` and
``range_ticks`` (the controller's count, the log's meta, the JSON summary)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hylos.sim.scenario import load_scenario, run_kinematic
from hylos.sim.summary import summarize

ROOT = Path(__file__).resolve().parents[1]


def test_a_levelling_run_on_steered_knees_counts_its_slowed_ticks() -> None:
    """shank_steer4 levelling from its 14 deg side slope: the look-ahead slows the posture on
    most of the first second's ticks (9 of 11 measured), each counted once."""
    sc = load_scenario(ROOT / "tests" / "data" / "shank_steer4.toml").with_overrides(duration=1.0)
    log = run_kinematic(sc)
    summary = summarize(log)
    assert 0 < log.meta["margin_ticks"] <= summary["target_ticks"]
    assert summary["margin_ticks"] == log.meta["margin_ticks"]


@pytest.mark.parametrize(
    "path,controller",
    [(ROOT / "examples" / "vehicles" / "rover6.toml", "suboptimal"),
     (ROOT / "tests" / "data" / "shank_steer4.toml", "none")],
    ids=["rover6 (steering through the contacts)", "shank_steer4 rigid"],
)  # fmt: skip
def test_runs_without_the_look_ahead_count_no_margin_ticks(path, controller) -> None:
    log = run_kinematic(load_scenario(path).with_overrides(duration=1.0, controller=controller))
    assert log.meta["margin_ticks"] == 0
    assert summarize(log)["margin_ticks"] == 0


@pytest.mark.slow
def test_mujoco_runs_record_margin_ticks() -> None:
    pytest.importorskip("mujoco")
    from hylos.sim.scenario import ENGINES

    sc = load_scenario(ROOT / "tests" / "data" / "shank_steer4.toml")
    log = ENGINES["mujoco"](sc.with_overrides(engine="mujoco", duration=1.0))
    assert log.meta["margin_ticks"] > 0
    assert summarize(log)["margin_ticks"] == log.meta["margin_ticks"]
