"""``hylos optimize`` / ``hylos slope-map`` through a local argparse parser, and posture_for."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.cli.posture_commands import (
    SlopeMapProgress,
    add_optimize_parser,
    add_slope_map_parser,
    posture_for,
)
from hylos.errors import InvalidParameterError, UnknownRobotError, UnreachablePostureError
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.optimal import optimal_posture

V = HylosClosedForm()


def run(argv):
    parser = argparse.ArgumentParser(prog="hylos")
    sub = parser.add_subparsers()
    add_optimize_parser(sub)
    add_slope_map_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_optimize_json_matches_the_library(capsys):
    from hylos.posture.phi_kernel import compiled_jacobian

    compiled_jacobian()  # compiled (or loaded) now, so the solve uses the exact kernel
    assert run(["optimize", "--slope", "20", "--heading", "38", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    ref = optimal_posture(V, slope_terrain(math.radians(20)), math.radians(38))
    assert data["status"] == "converged"
    assert data["slope_deg"] == 20 and data["heading_deg"] == 38
    assert np.allclose(list(data["posture"].values()), ref.p, atol=1e-12)
    assert data["phi"] == pytest.approx(ref.phi)
    assert data["gradient"] == ref.gradient == "exact (complex step)"


def test_optimize_table_and_cg(capsys):
    assert run(["optimize", "--slope", "10", "--heading", "0", "--method", "cg"]) == 0
    out = capsys.readouterr().out
    assert "method: cg" in out and "posture p*:" in out and "x_FL" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["optimize", "--slope", "95", "--heading", "0"],
        ["optimize", "--slope", "10"],
        ["optimize", "--slope", "10", "--heading", "0", "--method", "newton"],
        ["slope-map", "--postures", "nominal,rigid", "--out", "x"],
        ["slope-map", "--resolution", "-1", "--out", "x"],
        ["slope-map"],
    ],
)
def test_bad_arguments_exit(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        run(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_impossible_requests_raise_named_errors(tmp_path):
    with pytest.raises(InvalidParameterError, match="divide 360"):
        run(["slope-map", "--heading-resolution", "7", "--out", str(tmp_path)])
    with pytest.raises(UnknownRobotError):
        run(["optimize", "--slope", "10", "--heading", "0", "--robot", "no-such-robot"])


def test_slope_map_writes_its_files(tmp_path, capsys):
    argv = ["slope-map", "--postures", "nominal,suboptimal", "--resolution", "2",
            "--heading-resolution", "30", "--max-slope", "50", "--out", str(tmp_path)]  # fmt: skip
    assert run(argv) == 0
    cap = capsys.readouterr()
    for name in ("slope_limits.csv", "slope_grid.csv", "slope_map.json", "slope_map.png"):
        assert (tmp_path / name).is_file()
        assert name in cap.out
    assert "100%" in cap.err  # the progress bar (hylos.progress)
    rows = list(csv.DictReader((tmp_path / "slope_limits.csv").open()))
    assert len(rows) == 2 * 12
    sub = [r for r in rows if r["posture"] == "suboptimal"]
    # isotropic controllability at atan(0.8) = 38.66 deg, to the 2 deg resolution
    assert all(abs(float(r["controllability_limit_deg"]) - 38.66) <= 2 for r in sub)


def test_progress_bar_format():
    s = io.StringIO()
    bar = SlopeMapProgress(s)
    bar("optimal", 5, 10)
    bar("optimal", 10, 10)
    bar.close()
    last = s.getvalue().splitlines()[-1]
    assert last.startswith("optimal") and "100%" in last and "10/10" in last
    assert s.getvalue().endswith("\n")


@pytest.mark.parametrize("name", ["nominal", "suboptimal", "optimal"])
def test_posture_for_puts_every_wheel_on_the_ground(name):
    q, pose, terrain = posture_for(name, V, math.radians(12), math.radians(30), 0.8)
    c = contact_geometry(pose.position, pose.rotation, V.chain(q), V.wheel_radius, terrain)
    assert np.max(np.abs(c.gap)) < 1e-9
    V.check_limits(q)
    if name == "suboptimal":  # roll and pitch zero: the platform is level (Section 5)
        assert pose.roll == 0.0 and pose.pitch == 0.0


def test_posture_for_errors():
    with pytest.raises(InvalidParameterError, match="posture 'rigid' unknown"):
        posture_for("rigid", V, 0.1, 0.0)
    with pytest.raises(UnreachablePostureError, match="leg"):
        posture_for("suboptimal", V, math.radians(30), 0.0)
    with pytest.raises(InvalidParameterError, match="slope"):
        posture_for("optimal", V, math.radians(95), 0.0)
