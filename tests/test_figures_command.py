"""``hylos simulate`` draws its five figures only when asked (``--figures`` or the scenario's
``[outputs] figure = true``; otherwise a line on stderr says how to get them) and ``hylos
figures RUN`` draws the same PNGs later from the finished run's log."""

from __future__ import annotations

import json

import pytest

from hylos.cli.figures import FIGURES
from hylos.cli.main import main

NAMES = [name for _, name in FIGURES]
SCENARIO = (
    'name = "short"\nduration = 1.0\n[terrain]\ntype = "plane"\nslope_deg = 8.0\n'
    "[motion]\nspeed = 0.1\nheading_deg = 30.0\n"
)


def _simulate(tmp_path, out, *flags, outputs=""):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SCENARIO + outputs)
    argv = ["simulate", str(scenario), "--engine", "kinematic", "--out", str(out)]
    return main([*argv, "--no-progress", *flags])


def test_no_figures_unless_asked_and_the_note_says_how(tmp_path, capsys):
    out = tmp_path / "plain"
    assert _simulate(tmp_path, out) == 0
    assert not [n for n in NAMES if (out / n).exists()]
    err = capsys.readouterr().err
    assert "--figures" in err and f"hylos figures {out}" in err
    assert _simulate(tmp_path, tmp_path / "told", "--no-figure") == 0
    assert "hylos figures" not in capsys.readouterr().err  # told so: no note


def test_the_scenario_asks_and_no_figure_overrides(tmp_path, capsys):
    asked = "[outputs]\nfigure = true\n"
    assert _simulate(tmp_path, tmp_path / "a", outputs=asked) == 0
    assert all((tmp_path / "a" / n).is_file() for n in NAMES)
    assert "hylos figures" not in capsys.readouterr().err
    assert _simulate(tmp_path, tmp_path / "b", "--no-figure", outputs=asked) == 0
    assert not [n for n in NAMES if (tmp_path / "b" / n).exists()]


def test_figures_from_the_log_are_the_runs_own(tmp_path, capsys):
    drawn, later = tmp_path / "drawn", tmp_path / "later"
    assert _simulate(tmp_path, drawn, "--figures") == 0
    assert _simulate(tmp_path, later) == 0
    assert main(["figures", str(later)]) == 0
    for name in NAMES:  # the same PNG bytes from the written log (%.10g) as from the run's
        assert (later / name).read_bytes() == (drawn / name).read_bytes(), name
    manifest = json.loads((later / "run.json").read_text())
    assert manifest["status"] == "complete" and set(NAMES) <= set(manifest["outputs"])
    assert {"log.csv", "summary.json"} <= set(manifest["outputs"])
    # a later simulate into the folder sets the drawn figures aside (they are not its own)
    capsys.readouterr()
    assert _simulate(tmp_path, later, "--no-figure") == 0
    assert not [n for n in NAMES if (later / n).exists()]


@pytest.mark.parametrize("what", ["missing", "empty", "running"])
def test_figures_refuses_what_is_not_a_finished_run(tmp_path, capsys, what):
    run = tmp_path / "run"
    if what != "missing":
        run.mkdir()
    if what == "running":
        (run / "run.json").write_text(json.dumps({"status": "running", "outputs": []}))
    code = main(["figures", str(run)])
    err = capsys.readouterr().err
    assert code != 0 and "Traceback" not in err and str(run) in err
    assert not list(run.glob("*.png")) if run.exists() else True
