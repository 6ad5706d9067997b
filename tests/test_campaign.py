"""Campaigns (hylos sweep): planning, pool and in-process runs, resume, failures, figures."""

from __future__ import annotations

import json
import math

import pytest

from hylos.campaign import campaign_from_dict, run_campaign
from hylos.campaign.results import read_csv
from hylos.campaign.spec import derived_seed
from hylos.cli.main import main
from hylos.errors import CampaignError

#: numbers that are wall-clock times (they differ run to run)
TIMES = {"variant_wall_time_s", "wall_time_s", "real_time_factor"}
#: timings of the process (a `hylos simulate` summary's) and of the kernels loaded during a run
TIMES |= {"process_time_s", "process_real_time_factor", "compile_time_s", "kernel_time_s"}


def six_variants(duration: float = 1.0, **extra) -> dict:
    """2 controllers x 3 headings of a short kinematic run."""
    return {
        "scenario": "paper-exp-slopes",
        "seed": 3,
        "set": {"duration": duration, "sim": {"engine": "kinematic"}},
        "grid": {
            "controller.type": ["none", "suboptimal"],
            "motion.heading_deg": [0.0, 38.0, 90.0],
        },
        **extra,
    }


def numbers(rows):
    """{id: {column: text}} without the wall times."""
    return {r["id"]: {k: v for k, v in r.items() if k not in TIMES} for r in rows}


def test_plan_is_the_product_in_file_order_with_seeds_from_the_settings():
    c = campaign_from_dict(six_variants())
    assert len(c.variants) == 6
    assert [v.swept["controller.type"] for v in c.variants] == ["none"] * 3 + ["suboptimal"] * 3
    assert [v.swept["motion.heading_deg"] for v in c.variants[:3]] == [0.0, 38.0, 90.0]
    # the same variant in a campaign listing the values in another order: same id and seed
    other = six_variants()
    other["grid"] = dict(reversed(list(other["grid"].items())))
    other["grid"]["motion.heading_deg"] = [90.0, 0.0, 38.0]
    by_id = {v.id: v for v in campaign_from_dict(other).variants}
    for v in c.variants:
        assert by_id[v.id].seed == v.seed == v.settings["seed"]
    assert len({v.seed for v in c.variants}) == 6
    # a seed depends on the campaign seed
    changed = campaign_from_dict({**six_variants(), "seed": 4})
    assert {v.id for v in changed.variants}.isdisjoint(by_id)
    assert derived_seed(3, {"a": 1}) != derived_seed(4, {"a": 1})


def test_random_draws_are_seeded_uniform_and_crossed_with_the_grid():
    data = six_variants(random={"n": 4, "seed": 7, "vehicle.l_y": [0.10, 0.25]})
    a, b = campaign_from_dict(data), campaign_from_dict(data)
    assert len(a.variants) == 24
    draws = [v.swept["vehicle.l_y"] for v in a.variants]
    assert draws == [v.swept["vehicle.l_y"] for v in b.variants]
    assert all(0.10 <= x <= 0.25 for x in draws) and len(set(draws)) == 4
    other = campaign_from_dict({**data, "random": {**data["random"], "seed": 8}})
    assert {v.swept["vehicle.l_y"] for v in other.variants}.isdisjoint(draws)


def test_cases_are_variants_too():
    data = {
        "scenario": "paper-exp-slopes",
        "case": [{"motion.heading_deg": 45.0}, {"duration": 2.0}],
    }
    c = campaign_from_dict(data)
    assert [v.swept for v in c.variants] == [{"motion.heading_deg": 45.0}, {"duration": 2.0}]
    assert c.swept_keys == ("motion.heading_deg", "duration")


@pytest.mark.parametrize(
    "change,fragment",
    [
        ({"grid": {"motion.headingdeg": [0.0]}}, "motion.headingdeg: unknown key"),
        ({"grid": {"controller.type": ["none", "nope"]}}, 'variant 1 (controller.type="nope")'),
        ({"grid": {"duration": 3.0}}, "must be a non-empty list"),
        ({"random": {"n": 2, "vehicle.l_y": [0.3, 0.1]}}, "lo <= hi"),
        ({"study": "optimise"}, "study: 'optimise' unknown"),
        ({"bogus": 1}, "bogus: unknown key"),
        ({"plot": {"x": "vehicle.l_1"}}, "plot.x: 'vehicle.l_1' is not a swept key"),
        ({"grid": {"vehicle.l_1": [0.2, -0.2]}}, "must be > 0"),
    ],
)
def test_bad_campaigns_are_refused_naming_the_key(change, fragment):
    with pytest.raises(CampaignError) as info:
        campaign_from_dict({"scenario": "paper-exp-slopes", **change})
    assert fragment in str(info.value)


def test_in_process_run_equals_single_runs_and_a_rerun_is_a_no_op(tmp_path, capsys):
    c = campaign_from_dict(six_variants())
    out = tmp_path / "camp"
    outcome = run_campaign(c, out, workers=1)
    assert outcome.ran == 6 and outcome.counts["ok"] == 6
    rows = read_csv(out / "results.csv")
    assert [int(r["variant"]) for r in rows] == list(range(6))
    # a variant's row equals its single `hylos simulate --set ...` (bit for bit: repr floats)
    v = c.variants[4]
    single = tmp_path / "single"
    cmd = c.command(v)
    assert main([*cmd[1:], "--out", str(single), "--no-progress"]) == 0
    summary = json.loads((single / "summary.json").read_text())
    row = next(r for r in rows if r["id"] == v.id)
    compared = 0
    for key, value in summary.items():
        if isinstance(value, float) and key not in TIMES:
            assert float(row[key]) == value, key
            compared += 1
    assert compared > 10
    assert (single / "log.csv").read_bytes() == (out / "runs" / v.id / "log.csv").read_bytes()
    # rerun: nothing runs, the table is the same bytes
    before = (out / "results.csv").read_bytes()
    again = run_campaign(c, out, workers=1)
    assert again.ran == 0 and again.already_done == 6
    assert (out / "results.csv").read_bytes() == before
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


def test_pool_gives_the_same_table_as_one_worker(tmp_path):
    c = campaign_from_dict(six_variants())
    run_campaign(c, tmp_path / "one", workers=1)
    pooled = run_campaign(c, tmp_path / "two", workers=2)
    assert pooled.ran == 6
    assert numbers(read_csv(tmp_path / "two" / "results.csv")) == numbers(
        read_csv(tmp_path / "one" / "results.csv")
    )


def test_a_failed_variant_is_a_row_and_a_changed_campaign_runs_only_new_variants(
    tmp_path, monkeypatch
):
    from hylos.campaign import simulate_study

    real = simulate_study.run_variant

    def flaky(base, source, settings, out, command):
        if settings["motion.heading_deg"] == 38.0 and settings["controller.type"] == "none":
            raise FloatingPointError("boom")  # a bug-like failure
        return real(base, source, settings, out, command)

    monkeypatch.setattr(simulate_study, "run_variant", flaky)
    c = campaign_from_dict(six_variants())
    out = tmp_path / "camp"
    first = run_campaign(c, out, workers=1)
    assert first.counts == {"ok": 5, "invalid": 0, "failed": 1}
    failed = [r for r in read_csv(out / "results.csv") if r["status"] == "failed"]
    assert len(failed) == 1 and "internal error: FloatingPointError: boom" in failed[0]["error"]
    assert failed[0]["margin_min_rad"] == ""  # no number for a failed run
    # one more heading: only its two variants run; the failed one is kept unless retried
    grown = six_variants()
    grown["grid"]["motion.heading_deg"].append(120.0)
    notes = []
    second = run_campaign(campaign_from_dict(grown), out, workers=1, note=notes.append)
    assert second.ran == 2 and second.already_done == 6 and len(second.rows) == 8
    assert len(notes) == 1 and "re-planned, 6 of 8 variants already done" in notes[0]
    monkeypatch.setattr(simulate_study, "run_variant", real)
    third = run_campaign(campaign_from_dict(grown), out, workers=1, retry_failed=True)
    assert third.ran == 1 and third.all_ok


def test_ctrl_c_keeps_the_finished_rows(tmp_path, monkeypatch):
    from hylos.campaign import worker

    real = worker.execute
    calls = []

    def interrupting(task):
        calls.append(task["id"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(worker, "execute", interrupting)
    c = campaign_from_dict(six_variants())
    out = tmp_path / "camp"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(c, out, workers=1)
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    assert len(read_csv(out / "results.csv")) == 2
    monkeypatch.setattr(worker, "execute", real)
    resumed = run_campaign(c, out, workers=1)
    assert resumed.ran == 4 and resumed.already_done == 2 and resumed.all_ok


def test_figures_heat_map_and_line(tmp_path):
    c = campaign_from_dict(six_variants(plot={"metrics": ["margin_min_rad", "no_such"]}))
    outcome = run_campaign(c, tmp_path / "camp", workers=1)
    png = tmp_path / "camp" / "margin_min_rad.png"
    assert png in outcome.files and png.stat().st_size > 1000
    assert any("no_such" in n for n in outcome.notes)
    line = six_variants(plot={"metrics": ["margin_min_rad"], "by": "controller.type"})
    line["grid"]["motion.heading_deg"] = [0.0, 90.0]
    outcome = run_campaign(campaign_from_dict(line), tmp_path / "line", workers=1)
    assert (tmp_path / "line" / "margin_min_rad.png").stat().st_size > 1000


def test_figure_points_leave_out_failed_rows_and_cases_of_other_keys():
    from hylos.campaign.figures import plot_points, plot_spec

    data = {
        "study": "slope-map",
        "grid": {"vehicle.l_y": [0.1, 0.2], "vehicle.l_1": [0.2]},
        "case": [{"vehicle.l_x": 0.05}],
        "plot": {"metrics": ["m"]},
    }
    c = campaign_from_dict(data)
    spec = plot_spec(c)
    assert (spec["x"], spec["y"]) == ("vehicle.l_y", "vehicle.l_1")
    rows = [
        {"status": "ok", "vehicle.l_y": 0.1, "vehicle.l_1": 0.2, "m": 1.0},
        {"status": "failed", "vehicle.l_y": 0.2, "vehicle.l_1": 0.2, "m": None},
        {"status": "ok", "vehicle.l_y": 0.2, "vehicle.l_1": 0.2, "m": float("nan")},
        {"status": "ok", "vehicle.l_x": 0.05, "m": 5.0},  # the case: not on the l_y x l_1 map
    ]
    assert [v for _, v in plot_points(rows, spec, "m")] == [1.0]


def test_parquet_has_the_rows_of_the_csv(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    c = campaign_from_dict(six_variants())
    run_campaign(c, tmp_path / "camp", workers=1)
    table = pq.read_table(tmp_path / "camp" / "results.parquet").to_pylist()
    rows = read_csv(tmp_path / "camp" / "results.csv")
    assert [r["id"] for r in table] == [r["id"] for r in rows]
    assert [r["margin_min_rad"] for r in table] == [float(r["margin_min_rad"]) for r in rows]


def test_cli_sweep_refuses_a_bad_campaign_before_creating_the_folder(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text('scenario = "paper-exp-slopes"\n[grid]\n"motion.speeed" = [0.1]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "motion.speeed" in err[0] and not out.exists()
    with pytest.raises(SystemExit) as info:  # argparse: one line, exit 2
        main(["sweep", str(path), "--out", str(out), "--workers", "0"])
    assert info.value.code == 2 and "--workers" in capsys.readouterr().err


def test_cli_sweep_runs_and_exits_3_when_a_variant_is_not_ok(tmp_path, capsys, monkeypatch):
    path = tmp_path / "c.toml"
    path.write_text(
        'scenario = "paper-exp-slopes"\n[set]\nduration = 1.0\n'
        '[grid]\n"motion.heading_deg" = [0.0, 90.0]\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr()
    assert "2 ok, 0 failed" in text.out and "sweep" not in text.err.lower().split()[:1]
    from hylos.campaign import worker

    monkeypatch.setattr(worker, "execute", lambda task: {**task, "status": "failed",
                        "error": "x", "summary": {}, "wall_time_s": 0.0})  # fmt: skip
    out = tmp_path / "out2"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 3
    assert "2 of 2 variants failed" in capsys.readouterr().err


def test_slope_map_study_limits_grow_with_the_half_gauge(tmp_path):
    data = {
        "study": "slope-map",
        "set": {
            "slope_map.resolution_deg": 1.0,
            "slope_map.heading_resolution_deg": 90.0,
            "slope_map.postures": ["nominal", "suboptimal"],
        },
        "grid": {"vehicle.l_y": [0.12, 0.15, 0.2]},
    }
    outcome = run_campaign(campaign_from_dict(data), tmp_path / "map", workers=1)
    assert outcome.all_ok
    rows = read_csv(tmp_path / "map" / "results.csv")
    limits = [float(r["nominal.stability_at_90_deg"]) for r in rows]
    assert limits[0] < limits[1] < limits[2]
    for r in rows:  # usable: where the posture exists, holds and is controllable
        for p in ("nominal", "suboptimal"):
            worst = [float(r[f"{p}.{c}_worst_deg"]) for c in ("stability", "controllability")]
            worst.append(float(r[f"{p}.workspace_worst_deg"]))
            assert float(r[f"{p}.usable_worst_deg"]) <= min(worst) + 1e-9
        # the sub-optimal posture leaves its workspace before it tips (Fig. 8)
        assert float(r["suboptimal.usable_worst_deg"]) < float(r["suboptimal.stability_worst_deg"])
    # the default Hylos at heading 90: the flat-ground tip angle atan(l_y / h) (README: 35.11)
    import hylos
    from hylos.model.registry import get_vehicle

    q, pose, terrain = hylos.nominal_on_slope(get_vehicle("hylos"), 0.0, math.pi / 2)
    flat = math.degrees(
        float(hylos.analyze(get_vehicle("hylos"), q, pose, terrain).evaluation.margin)
    )
    assert limits[1] == pytest.approx(flat, abs=0.2)


def test_scenario_path_is_relative_to_the_campaign_file(tmp_path, monkeypatch):
    from hylos.campaign import load_campaign

    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "flat.toml").write_text(
        'name = "flat"\nduration = 1.0\n[terrain]\ntype = "plane"\nslope_deg = 5.0\n'
    )
    (folder / "c.toml").write_text(
        'scenario = "flat.toml"\n[grid]\n"terrain.slope_deg" = [5.0, 15.0]\n'
    )
    monkeypatch.chdir(tmp_path)  # not the campaign's folder
    c = load_campaign(folder / "c.toml")
    assert c.base == str(folder / "flat.toml")
    outcome = run_campaign(c, tmp_path / "out", workers=1)
    rows = read_csv(tmp_path / "out" / "results.csv")
    assert outcome.all_ok and [r["terrain.slope_deg"] for r in rows] == ["5.0", "15.0"]
    # the steeper plane: a larger ground angle in the summary
    assert float(rows[1]["ground_pitch_max_deg"]) + float(rows[1]["ground_roll_max_deg"]) > (
        float(rows[0]["ground_pitch_max_deg"]) + float(rows[0]["ground_roll_max_deg"])
    )
