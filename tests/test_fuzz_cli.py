"""Fuzz: the ``hylos`` command line with generated flag values (issue 12, item 8).

Every run must end with exit status 0, 2 (user error: one ``hylos: error:`` line, no
traceback) or 3 (``optimize``: no admissible posture, shown and said), and a successful run
prints no NaN (``--json``: strictly parseable, no NaN/Infinity). See tests/fuzz_helpers.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fuzz_helpers import (
    argv_text,
    check_cli_run,
    check_run_folder,
    examples,
    flag_values,
    number_text,
    run_cli,
    strict_json,
)

ROBOTS = st.one_of(
    st.sampled_from(["hylos", "quadruped", "Hylos", "", ".", "/", "nosuchbot", "robot.xml"]),
    argv_text,
)
ANALYZE_FLAGS = {
    "--slope": number_text(0, 89),
    "--heading": number_text(-720, 720),
    "--friction": number_text(0, 2),
    "--robot": ROBOTS,
    "--posture": st.sampled_from(["nominal", "suboptimal", "optimal", "best", ""]),
    "--stability": st.sampled_from(["force-angle", "axis-centre", "x"]),
    "--contact": st.sampled_from(["exact", "paper", "y"]),
    "--lump-mass": None,
    "--json": None,
}


@settings(max_examples=examples(40))
@given(flag_values(ANALYZE_FLAGS))
@example(["--slope", "nan"])
@example(["--heading", "1e300", "--json"])
@example(["--slope", "89.999", "--json"])
@example(["--friction", "1e308", "--json", "--posture", "suboptimal"])
def test_analyze_flags(argv):
    argv = ["analyze", *argv]  # 3: --posture optimal found no admissible posture (said so)
    check_cli_run(run_cli(argv), ok_codes=(0, 2, 3), json_out="--json" in argv)


OPTIMIZE_FLAGS = {
    "--friction": number_text(0, 2),
    "--robot": st.sampled_from(["hylos", "quadruped", "nosuchbot"]),
    "--method": st.sampled_from(["slsqp", "cg", "newton"]),
    "--json": None,
}


@settings(max_examples=examples(10))
@given(
    number_text(0, 60),
    number_text(-720, 720),
    flag_values(OPTIMIZE_FLAGS),
)
@example("20", "1e300", ["--json"])
def test_optimize_flags(slope, heading, argv):
    argv = ["optimize", "--slope", slope, "--heading", heading, *argv]
    check_cli_run(run_cli(argv), ok_codes=(0, 2, 3), json_out="--json" in argv)


SLOPE_MAP_FLAGS = {
    "--friction": number_text(0, 2),
    "--max-slope": number_text(1, 88),
    "--resolution": number_text(5, 30),
    "--heading-resolution": number_text(5, 90),
    "--postures": st.sampled_from(["nominal", "nominal,suboptimal", "x", "", "nominal,nominal"]),
}


@settings(max_examples=examples(10))
@given(flag_values(SLOPE_MAP_FLAGS))
def test_slope_map_flags(argv):
    if "--postures" not in argv:
        argv = [*argv, "--postures", "nominal"]  # the optimal posture per cell is slow
    argv = [a for a in argv]
    if "--resolution" not in argv:
        argv += ["--resolution", "10"]
    if "--heading-resolution" not in argv:
        argv += ["--heading-resolution", "45"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp, "map")
        run = run_cli(["slope-map", "--out", str(out), "--no-progress", *argv])
        check_cli_run(run, ok_codes=(0, 2))
        if run.code == 0:
            strict_json(Path(out, "slope_map.json").read_text())
            for name in ("slope_limits.csv", "slope_grid.csv"):
                text = Path(out, name).read_text()
                assert "nan" not in text.lower(), f"NaN in {name}\n{run.argv}"


@settings(max_examples=examples(8))
@given(
    st.one_of(
        st.sampled_from(["", ".", "sub/dir/m.xml", "m.xml", "/proc/m.xml", "dir/"]), argv_text
    ),
    st.sampled_from(["hylos", "quadruped", "nosuchbot"]),
)
def test_export_mjcf_paths(name, robot):
    with tempfile.TemporaryDirectory() as tmp:
        path = name if name.startswith("/") else os.path.join(tmp, name)
        Path(tmp, "dir").mkdir()
        run = run_cli(["model", "export-mjcf", path, "--robot", robot])
        check_cli_run(run, ok_codes=(0, 2))


SIMULATE_FLAGS = {
    "--engine": st.sampled_from(["kinematic", "", "mujoko", "KINEMATIC"]),
    "--controller": st.sampled_from(["none", "suboptimal", "fixed", "optimal", "pid"]),
    "--duration": st.one_of(
        st.sampled_from(["nan", "inf", "0", "-1", "1e-9", "0.005", "abc", "1e400"]),
        st.floats(0.01, 0.6).map(lambda x: f"{x:.3f}"),
    ),
    "--format": st.sampled_from(["csv", "parquet", "json"]),
}


@settings(max_examples=examples(8))
@given(
    st.sampled_from(["paper-exp-slopes", "paper-sim-irregular", "nosuch", "", "."]),
    flag_values(SIMULATE_FLAGS),
)
def test_simulate_flags(scenario, argv):
    if "--duration" not in argv:
        argv = [*argv, "--duration", "0.3"]
    if "--engine" not in argv:
        argv = [*argv, "--engine", "kinematic"]  # the MuJoCo engine has its own tests
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp, "run")
        run = run_cli(
            ["simulate", scenario, "--out", str(out), "--no-figure", "--no-progress"] + argv
        )
        check_cli_run(run, ok_codes=(0, 2, 3))
        check_run_folder(run, out)


# --- resource bounds: a subprocess with a capped address space ----------------------------------
_MEMORY_CAP = 3 * 2**30  # [bytes] far below the machine; every refusal must come before this
_REFUSAL_TIMEOUT_S = 60  # [s] a refusal comes before any work: import time plus a wide margin


def _capped_cli(argv: list[str]) -> subprocess.CompletedProcess:
    code = (
        "import resource, sys\n"
        f"resource.setrlimit(resource.RLIMIT_AS, ({_MEMORY_CAP}, {_MEMORY_CAP}))\n"
        "from hylos.cli.main import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    env = dict(os.environ, HYLOS_JIT="0", NUMBA_DISABLE_JIT="1")
    return subprocess.run(
        [sys.executable, "-c", code, *argv],
        capture_output=True,
        text=True,
        timeout=_REFUSAL_TIMEOUT_S,
        env=env,
    )


TINY_STEPS = ["1e-6", "1e-4", "0.001", "1e-300", "5e-324"]


@pytest.mark.parametrize(
    "argv",
    [
        ["slope-map", "--postures", "nominal", "--heading-resolution", TINY_STEPS[0]],
        ["slope-map", "--postures", "nominal", "--resolution", TINY_STEPS[1]],
        ["slope-map", "--postures", "nominal", "--resolution", TINY_STEPS[3]],
        ["simulate", "paper-exp-slopes", "--engine", "kinematic", "--duration", "1e12"],
    ],
    ids=["heading-resolution", "resolution", "resolution-denormal", "duration"],
)
def test_no_unbounded_allocation(argv, tmp_path):
    """A tiny grid step or a huge duration is refused in one line before any allocation
    (the child's address space is capped at 3 GiB: a MemoryError or a kill means it tried)."""
    try:
        proc = _capped_cli([*argv, "--out", str(tmp_path / "o"), "--no-progress"])
    except subprocess.TimeoutExpired:
        pytest.fail(f"no refusal within {_REFUSAL_TIMEOUT_S} s: the command started working")
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hylos: error:"), proc.stderr[-2000:]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
