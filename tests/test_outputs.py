"""Outputs you can trust (issue 12, item 5): atomic files, one run per folder, a manifest.

hylos.outputs on its own, then `hylos simulate` / `slope-map` end to end on short kinematic
runs: bad --out refused before anything is created, Ctrl-C mid-save, a folder in use.
"""

import importlib
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.errors import OutputError
from hylos.outputs import (
    LOCK_NAME,
    MANIFEST_NAME,
    MARKER_NAME,
    FolderInUseError,
    RunFolder,
    atomic_open,
    atomic_path,
    check_output_dir,
    check_output_file,
    is_partial,
    write_json,
)

SHORT = 'name = "short"\nduration = 0.2\n[terrain]\ntype = "plane"\nslope_deg = 5.0\n'


def leftovers(folder):
    """Temporary files left in ``folder`` (there must be none)."""
    return [p.name for p in folder.rglob("*") if is_partial(p)]


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hylos: error: ") and "Traceback" not in err
    return lines[0]


# --- atomic files --------------------------------------------------------------------------
def test_an_interrupted_write_leaves_the_old_file_whole_and_no_temporary(tmp_path):
    target = tmp_path / "log.csv"
    target.write_text("old, complete\n")
    with pytest.raises(KeyboardInterrupt), atomic_open(target) as fh:
        fh.write("new, half")
        raise KeyboardInterrupt
    assert target.read_text() == "old, complete\n"
    assert leftovers(tmp_path) == []
    with atomic_open(target) as fh:
        fh.write("new\n")
    assert target.read_text() == "new\n" and leftovers(tmp_path) == []


def test_the_temporary_name_keeps_the_extension_and_is_hidden(tmp_path):
    with atomic_path(tmp_path / "fig.png") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(".")
        assert is_partial(tmp)
        tmp.write_bytes(b"x")
    assert (tmp_path / "fig.png").read_bytes() == b"x"


def test_json_outputs_are_strict_json_with_null_for_non_finite(tmp_path):
    path = write_json(tmp_path / "s.json", {"a": float("nan"), "b": [1.0, float("inf")], "c": 2})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": 2}
    data = {"x": np.float64("nan"), "y": np.array([1.0, np.inf])}
    assert json.loads(write_json(tmp_path / "n.json", data).read_text()) == {
        "x": None,
        "y": [1.0, None],
    }


# --- checks before anything is created -----------------------------------------------------
@pytest.mark.parametrize(
    "make,fragment",
    [
        (lambda t: "", "empty"),
        (lambda t: "   ", "empty"),
        (lambda t: str(t / "file.txt"), "is not a folder"),
        (lambda t: str(t / "file.txt" / "sub"), "is a file"),
        (lambda t: "/proc/hylos-out", "/proc"),
        (lambda t: "/sys/hylos-out", "pseudo-filesystem"),
    ],
)
def test_bad_output_folders_are_refused(tmp_path, make, fragment):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(OutputError, match=fragment):
        check_output_dir(make(tmp_path))


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable"):
            check_output_dir(ro / "new")
    finally:
        ro.chmod(0o700)


def test_an_unwritable_folder_is_refused_even_for_root(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(OutputError, match="not writable"):
        check_output_dir(tmp_path / "new")
    with pytest.raises(OutputError, match="not writable"):
        check_output_file(tmp_path / "m.xml")


def test_output_files_need_force_to_overwrite(tmp_path):
    existing = tmp_path / "m.xml"
    existing.write_text("mine")
    with pytest.raises(OutputError, match="--force"):
        check_output_file(existing)
    assert check_output_file(existing, force=True) == existing
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path, force=True)
    with pytest.raises(OutputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "m.xml")


# --- one run per folder --------------------------------------------------------------------
def test_a_folder_in_use_is_refused_with_the_holder_pid(tmp_path):
    out = tmp_path / "run"
    with RunFolder(out, ["hylos", "first"], ["a.txt"]):
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        with pytest.raises(FolderInUseError, match=rf"in use .*pid {os.getpid()}"):
            RunFolder(out, ["hylos", "second"], ["a.txt"]).__enter__()
    # released: the next run gets it, and the lock file is gone once it ends
    with RunFolder(out, ["hylos", "third"], ["a.txt"]) as run:
        (out / "a.txt").write_text("3")
        run.complete()
    assert not (out / LOCK_NAME).exists()


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).write_text("999999999\n")  # a pid that cannot be alive, no flock held
    with RunFolder(out, ["hylos", "x"], ["a.txt"]) as run:
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        run.complete()


def test_a_lock_held_by_another_process_is_refused(tmp_path):
    out = tmp_path / "run"
    script = textwrap.dedent(
        f"""
        import sys, time
        from hylos.outputs import RunFolder
        with RunFolder({str(out)!r}, ["holder"], ["a.txt"]):
            print("locked", flush=True)
            sys.stdin.readline()
        """
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", script],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(FolderInUseError, match=rf"pid {holder.pid}\b"):
            with RunFolder(out, ["second"], ["a.txt"]):
                pass
    finally:
        holder.communicate("\n", timeout=60)
    assert holder.returncode == 0
    with RunFolder(out, ["third"], ["a.txt"]) as run:  # free again
        run.complete()


def test_a_failed_run_that_wrote_nothing_leaves_nothing(tmp_path):
    out = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError), RunFolder(out, ["hylos"], ["x/log.csv"]):
        (out / "x").mkdir()
        raise RuntimeError("boom")
    assert not (tmp_path / "a").exists()


def test_an_interrupted_run_marks_what_it_wrote(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt), RunFolder(out, ["hylos", "cmd"], ["a.txt", "b.txt"]):
        (out / "a.txt").write_text("half of the outputs")
        raise KeyboardInterrupt
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "interrupted" and manifest["outputs"] == ["a.txt"]
    assert manifest["command"] == ["hylos", "cmd"] and manifest["finished_utc"]
    assert "INCOMPLETE" in (out / MARKER_NAME).read_text()
    assert not (out / LOCK_NAME).exists()


def test_a_previous_runs_files_are_removed_before_a_run_starts(tmp_path):
    out = tmp_path / "run"
    with RunFolder(out, ["first"], ["a.txt", "b.txt"]) as run:
        (out / "a.txt").write_text("1")
        (out / "b.txt").write_text("1")
        run.complete()
    (out / "notes.txt").write_text("the user's own file")
    with RunFolder(out, ["second"], ["a.txt"]) as run:
        # b.txt is not among this run's names, but the previous manifest listed it
        assert not (out / "a.txt").exists() and not (out / "b.txt").exists()
        assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "running"
        assert (out / MARKER_NAME).exists()
        (out / "a.txt").write_text("2")
        run.complete()
    assert (out / "notes.txt").read_text() == "the user's own file"
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "complete" and manifest["outputs"] == ["a.txt"]
    assert not (out / MARKER_NAME).exists()


# --- the CLI end to end --------------------------------------------------------------------
@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def simulate(scenario, out, *extra):
    return main(["simulate", str(scenario), "--out", str(out), "--no-progress", *extra])


@pytest.mark.parametrize(
    "out,fragment",
    [("{tmp}/short.toml", "is not a folder"), ("/proc/hylos-out", "/proc")],
)
def test_simulate_refuses_a_bad_out_before_running(tmp_path, scenario, capsys, out, fragment):
    out = out.format(tmp=tmp_path)
    assert simulate(scenario, out) == 2
    line = one_error_line(capsys.readouterr().err)
    assert fragment in line and repr(out) in line


def test_simulate_empty_out_is_a_one_line_usage_error(scenario, capsys):
    with pytest.raises(SystemExit) as exc:
        simulate(scenario, "")
    assert exc.value.code == 2
    assert "empty" in one_error_line(capsys.readouterr().err)


def test_a_bad_scenario_creates_no_out_folder(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[terrain]\ntype = "no-such-terrain"\n')
    out = tmp_path / "new" / "out"
    assert simulate(bad, out) == 2
    one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "new").exists()
    # a robot that does not exist: refused before --out is created too
    bad.write_text('[vehicle]\nname = "nosuchbot"\n[terrain]\ntype = "plane"\n')
    assert simulate(bad, out) == 2
    one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "new").exists()


def test_ctrl_c_while_saving_the_log_leaves_no_truncated_log(tmp_path, scenario, monkeypatch):
    out = tmp_path / "out"
    assert simulate(scenario, out, "--no-figure") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real_savetxt = np.savetxt

    def savetxt_then_ctrl_c(fname, *args, **kwargs):
        real_savetxt(fname, *args, **kwargs)
        with open(fname, "r+") as fh:  # truncated as if the process died mid-write
            fh.truncate(len(before["log.csv"]) // 2)
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savetxt", savetxt_then_ctrl_c)
    assert simulate(scenario, out, "--no-figure") == 130
    # nothing written: the folder is as it was (the previous run's files, its manifest)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert json.loads(before[MANIFEST_NAME])["status"] == "complete"


def test_a_refused_run_never_loses_the_previous_outputs(tmp_path, capsys):
    out = tmp_path / "map"
    argv = ["slope-map", "--out", str(out), "--no-progress", "--postures", "nominal"]
    argv += ["--heading-resolution", "45", "--max-slope", "40"]
    assert main([*argv, "--resolution", "10"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main([*argv, "--resolution", "1e-9"]) == 2  # refused by the grid's bounds
    one_error_line(capsys.readouterr().err)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_killed_runs_leftovers_are_cleared(tmp_path):
    out = tmp_path / "run"
    backup = out / ".hylos-previous-999999999"
    backup.mkdir(parents=True)
    (backup / "a.txt").write_text("from a run killed with SIGKILL")
    (out / ".a.partial-999999999-0.txt").write_text("half")
    with RunFolder(out, ["x"], ["a.txt"]) as run:
        (out / "a.txt").write_text("new")
        run.complete()
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", MANIFEST_NAME]


def test_sigterm_marks_the_outputs_and_exits_143(tmp_path, scenario, monkeypatch, capsys):
    import signal

    import hylos.report.timeseries_figures as figs

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(figs, "plot_attitude", terminated)
    out = tmp_path / "out"
    assert simulate(scenario, out, "--figures") == 143  # stopped while drawing
    assert "terminated" in capsys.readouterr().err
    assert json.loads((out / MANIFEST_NAME).read_text())["status"] == "interrupted"
    assert (out / MARKER_NAME).is_file() and (out / "log.csv").is_file()
    assert signal.getsignal(signal.SIGTERM) is not None  # restored (default or pytest's)


def test_ctrl_c_after_the_log_marks_the_run_interrupted(tmp_path, scenario, monkeypatch, capsys):
    import hylos.report.timeseries_figures as figs

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "out"
    assert simulate(scenario, out, "--format", "parquet", "--no-figure") == 0  # a previous run
    monkeypatch.setattr(figs, "plot_attitude", interrupted)
    assert simulate(scenario, out, "--figures") == 130
    assert "interrupted" in capsys.readouterr().err
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "interrupted"
    assert "log.csv" in manifest["outputs"] and "summary.json" not in manifest["outputs"]
    assert (out / "log.csv").is_file() and (out / MARKER_NAME).is_file()
    assert not (out / "summary.json").exists() and leftovers(out) == []
    # the previous run's files are gone (not mixed with this run's), and so is their backup
    assert not (out / "log.parquet").exists() and not list(out.glob(".hylos-previous-*"))


def test_a_complete_run_has_a_manifest(tmp_path, scenario):
    out = tmp_path / "out"
    assert simulate(scenario, out, "--no-figure") == 0
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "complete" and manifest["pid"] == os.getpid()
    assert manifest["command"][:2] == ["hylos", "simulate"]
    assert sorted(manifest["outputs"]) == ["log.csv", "summary.json"]
    assert not (out / MARKER_NAME).exists() and not (out / LOCK_NAME).exists()
    json.loads((out / "summary.json").read_text(), parse_constant=pytest.fail)  # strict JSON


def test_simulate_into_a_folder_in_use_is_refused(tmp_path, scenario, capsys):
    out = tmp_path / "out"
    with RunFolder(out, ["hylos", "other"], ["log.csv"]):
        assert simulate(scenario, out, "--no-figure") == 2
    line = one_error_line(capsys.readouterr().err)
    assert "in use" in line and str(out) in line and f"pid {os.getpid()}" in line


def test_slope_map_writes_atomically_and_marks_complete(tmp_path, monkeypatch, capsys):
    out = tmp_path / "map"
    argv = ["slope-map", "--out", str(out), "--no-progress", "--postures", "nominal"]
    argv += ["--resolution", "10", "--heading-resolution", "45", "--max-slope", "40"]
    import hylos.cli.posture_commands as pc

    def fail_in_figure(*args, **kwargs):
        raise OSError(28, "No space left on device", str(out / "slope_map.png"))

    monkeypatch.setattr(pc, "write_slope_map", fail_in_figure)
    assert main(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "No space left on device" in line and "slope_map.png" in line
    assert not out.exists()  # nothing was written: the folder it created is gone
    monkeypatch.undo()
    assert main(argv) == 0
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "complete"
    assert sorted(manifest["outputs"]) == sorted(pc.SLOPE_MAP_FILES)
    assert leftovers(out) == []


def test_reproduce_interrupted_midway_is_marked(tmp_path, monkeypatch, capsys):
    rep = importlib.import_module("hylos.report.reproduce")  # the package exports a function

    def half_a_reproduce(out, **kwargs):
        (out / "fig8").mkdir()
        write_json(out / "fig8" / "slope_map.json", {"partial": True})
        raise KeyboardInterrupt

    monkeypatch.setattr(rep, "reproduce", half_a_reproduce)
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 130
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["status"] == "interrupted" and manifest["outputs"] == ["fig8/slope_map.json"]
    assert (out / MARKER_NAME).is_file()
