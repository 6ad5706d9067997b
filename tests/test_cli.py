"""The CLI end to end: `hylos analyze`, `hylos robots`, `hylos model export-mjcf`, errors."""

import json
import math
import subprocess
import sys

import mujoco
import pytest

from hylos.cli.main import main
from hylos.model.params import HylosParams

P = HylosParams()
H_COM = P.l_2 + P.r_w + 4 * (0.3 * 0 + 0.3 * -0.1 + 0.4 * -0.2) / 12


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_table_on_a_side_slope(capsys):
    code, out, err = run(capsys, "analyze", "--slope", "20", "--heading", "90")
    assert code == 0 and err == ""
    for word in ("FL", "RR", "rho", "tip-over axis", "stability margin", "verdict: stable"):
        assert word in out
    margin = math.degrees(math.atan(P.l_y / H_COM)) - 20
    assert f"m_s = {margin:.2f} deg" in out


def test_analyze_json_content(capsys):
    code, out, _ = run(capsys, "analyze", "--slope", "10", "--heading", "0", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["total_mass_kg"] == pytest.approx(12.0)
    assert [w["leg"] for w in d["wheels"]] == ["FL", "FR", "RL", "RR"]
    total_normal = sum(w["normal_N"] for w in d["wheels"])
    assert total_normal == pytest.approx(12 * 9.81 * math.cos(math.radians(10)))
    for w in d["wheels"]:
        assert len(w["contact_point_world_m"]) == 3
        assert set(w["contact_frame_world"]) == {"t", "l", "n"}
    assert d["pose"]["pitch_deg"] == pytest.approx(10.0)
    assert d["stable"] and d["controllable"]
    assert d["stability_method"] == "force-angle"
    assert len(d["com_world_m"]) == 3


def test_analyze_reports_tipover_and_slip(capsys):
    code, out, _ = run(capsys, "analyze", "--slope", "40", "--heading", "90")
    assert code == 0
    assert "TIPS OVER" in out and "inf (not admissible)" in out
    code, out, _ = run(capsys, "analyze", "--slope", "30", "--heading", "0", "--friction", "0.3")
    assert "NOT controllable" in out and "YES" in out


def test_analyze_paper_options_change_the_result(capsys):
    _, a, _ = run(capsys, "analyze", "--slope", "15", "--heading", "30", "--json")
    _, b, _ = run(
        capsys,
        "analyze",
        "--slope",
        "15",
        "--heading",
        "30",
        "--json",
        "--lump-mass",
        "--stability",
        "axis-centre",
        "--contact",
        "paper",
    )
    a, b = json.loads(a), json.loads(b)
    assert b["stability_method"] == "axis-centre" and b["contact_model"] == "paper"
    assert a["stability_margin_rad"] != pytest.approx(b["stability_margin_rad"])


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["analyze", "--slope", "90"], "slope must be in [0, 90) degrees"),
        (["analyze", "--slope", "nan"], "slope must be a finite number"),
        (["analyze", "--slope", "abc"], "slope must be a number"),
        (["analyze", "--friction", "-0.1"], "friction must be >= 0"),
        (["analyze", "--posture", "wobbly"], "invalid choice"),
    ],
)
def test_bad_flags_exit_non_zero_with_one_message(capsys, argv, fragment):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_library_errors_print_one_line(capsys, tmp_path):
    code, out, err = run(capsys, "analyze", "--robot", "nosuchbot")
    assert code == 2 and out == ""
    assert err.startswith("hylos: error: unknown robot 'nosuchbot'") and err.count("\n") == 1
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='platform'>")
    code, _, err = run(capsys, "analyze", "--robot", str(bad))
    assert code == 2 and "hylos: error:" in err and "Traceback" not in err


def test_robots_lists_both_vehicles_with_mobility(capsys):
    code, out, _ = run(capsys, "robots", "--json")
    rows = {r["name"]: r for r in json.loads(out)}
    assert rows["hylos"]["mobility_index"] == 10 and rows["hylos"]["joints_total"] == 16
    assert "quadruped" in rows
    code, out, _ = run(capsys, "robots")
    assert code == 0 and "hylos" in out and "quadruped" in out


def test_export_mjcf_round_trips(capsys, tmp_path):
    path = tmp_path / "hylos.xml"
    code, out, _ = run(capsys, "model", "export-mjcf", str(path))
    assert code == 0 and path.is_file()
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 16
    sim = tmp_path / "hylos_sim.xml"
    code, _, _ = run(capsys, "model", "export-mjcf", str(sim), "--simulation")
    assert code == 0
    sim_model = mujoco.MjModel.from_xml_path(str(sim))
    assert sim_model.nsensor > 0 and sim_model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    code, _, err = run(capsys, "model", "export-mjcf", str(tmp_path / "no" / "dir" / "x.xml"))
    assert code == 2 and "does not exist" in err


def test_console_script_version_and_no_traceback():
    exe = [sys.executable, "-m", "hylos.cli.main"]
    r = subprocess.run(exe + ["--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("hylos ")
    r = subprocess.run(exe + ["analyze", "--robot", "x"], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_optimize_on_an_impossible_slope_exits_non_zero(capsys):
    code, out, err = run(capsys, "optimize", "--slope", "89", "--heading", "0")
    assert code == 3
    assert "status: infeasible" in out and "no posture within the leg workspace" in err


def test_analyze_with_an_unreachable_posture_exits_3_as_optimize(capsys):
    """A sub-optimal posture outside the leg workspace is a result ("no reachable posture
    here", 3 as optimize's "no admissible posture"), not bad input (2); it exited 2."""
    # Hylos' sub-optimal workspace limit at heading 0 is 19.2 deg (README's Fig. 8 table)
    code, out, err = run(capsys, "analyze", "--slope", "30", "--heading", "0", "--posture",
                         "suboptimal")  # fmt: skip
    assert code == 3 and out == ""
    assert "outside" in err and "exit status 3" in err and err.count("\n") == 1
    code, _, err = run(capsys, "analyze", "--robot", "no_such_robot", "--slope", "10",
                       "--posture", "suboptimal")  # fmt: skip
    assert code == 2 and "no_such_robot" in err  # bad input stays 2


def test_slope_map_errors_speak_degrees(capsys, tmp_path):
    code, _, err = run(capsys, "slope-map", "--resolution", "100", "--out", str(tmp_path))
    assert code == 2 and "resolution = 100 deg" in err


def test_export_mjcf_never_overwrites_without_force(capsys, tmp_path):
    path = tmp_path / "mine.xml"
    path.write_text("the user's own file")
    code, _, err = run(capsys, "model", "export-mjcf", str(path))
    assert code == 2 and "--force" in err and err.count("\n") == 1
    assert path.read_text() == "the user's own file"
    code, _, _ = run(capsys, "model", "export-mjcf", str(path), "--force")
    assert code == 0 and mujoco.MjModel.from_xml_path(str(path)).nu == 16
    assert [p.name for p in tmp_path.iterdir()] == ["mine.xml"]  # no temporary left


@pytest.mark.parametrize("target", ["{tmp}", "/proc/hylos.xml", ""])
def test_export_mjcf_to_a_folder_or_pseudo_file_is_one_line(capsys, tmp_path, target):
    code, _, err = run(capsys, "model", "export-mjcf", target.format(tmp=tmp_path))
    assert code == 2 and err.startswith("hylos: error: ") and err.count("\n") == 1


def _failing_command(monkeypatch, exc):
    import hylos.cli.robots as robots

    def fail(args):
        raise exc

    monkeypatch.setattr(robots, "run_robots", fail)


@pytest.mark.parametrize(
    "exc,fragments",
    [
        (PermissionError(13, "Permission denied", "/data/x.csv"), ["'/data/x.csv'", "denied"]),
        (OSError(28, "No space left on device", "out/log.csv"), ["'out/log.csv'", "space"]),
        (FileNotFoundError(2, "No such file", "a", None, "b"), ["'a' -> 'b'"]),
        (MemoryError(), ["out of memory"]),
        (UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"), ["not UTF-8"]),
    ],
)
def test_os_memory_and_decoding_errors_are_one_line(capsys, monkeypatch, exc, fragments):
    _failing_command(monkeypatch, exc)
    code, _, err = run(capsys, "robots")
    assert code == 2 and err.startswith("hylos: error: ") and err.count("\n") == 1
    for fragment in fragments:
        assert fragment in err


def test_a_bug_shows_its_traceback_and_exit_1(capsys, monkeypatch):
    _failing_command(monkeypatch, ZeroDivisionError("division by zero"))
    code, _, err = run(capsys, "robots")
    assert code == 1
    assert "Traceback" in err and "hylos: internal error: ZeroDivisionError" in err
    assert "please report" in err.strip().splitlines()[-1]


def test_ctrl_c_exits_130(capsys, monkeypatch):
    _failing_command(monkeypatch, KeyboardInterrupt())
    code, _, err = run(capsys, "robots")
    assert code == 130 and err == "hylos: interrupted\n"


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("hylos: error: hylos simulate: ") and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv, command",
    [
        (["slope-map", "--out", "o", "--postures", "nominal", "suboptimal"], "hylos slope-map"),
        (["model", "export-mjcf", "x.xml", "--bogus"], "hylos model export-mjcf"),
        (["--bogus"], "hylos"),
    ],
)
def test_an_unknown_argument_is_reported_with_its_command(capsys, argv, command):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "hylos: error: hylos:" not in err
    assert "unrecognized arguments: " + argv[-1] in err and f"(see '{command} --help')" in err


def test_hylos_warnings_are_one_line_and_others_keep_their_format(capsys, monkeypatch):
    """A warning raised in hylos's own code reaches a CLI user as ``hylos: warning: ...`` (no
    source path and line); another package's warning keeps Python's format."""
    import warnings

    import hylos.analysis
    import hylos.cli.analyze as cli_analyze

    real = cli_analyze.run_analyze

    def warning_run(args):
        warnings.warn_explicit("target not realisable", RuntimeWarning, hylos.analysis.__file__, 7)
        warnings.warn_explicit("odd thing", UserWarning, "/elsewhere/pkg.py", 3)
        return real(args)

    monkeypatch.setattr(cli_analyze, "run_analyze", warning_run)
    assert main(["analyze", "--slope", "10"]) == 0
    err = capsys.readouterr().err
    assert "hylos: warning: target not realisable\n" in err
    assert hylos.analysis.__file__ not in err and "RuntimeWarning" not in err
    assert "/elsewhere/pkg.py:3: UserWarning: odd thing" in err
