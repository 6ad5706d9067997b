"""Benchmark: one-off ``hylos`` processes, first run (empty kernel cache) and later runs.

Run ``python benchmarks/bench_coldstart.py [--out DIR] [--quick]``. Prints a table and writes
``bench_coldstart.json`` under DIR (default out/bench).

Each row is one whole process (``python -m hylos ...``: imports, kernel loading or compiling,
the run and its outputs included), timed from outside: wall time and CPU time (user + sys of
the child), with Python's bytecode cache on (as installed). Cases, each cache folder
(``HYLOS_CACHE_DIR``) new and empty at first:

- ``first run, background``: each command as the first of a machine whose kernels were
  never compiled, as at a terminal (``HYLOS_BACKGROUND_COMPILE=1``): it runs interpreted while
  ``hylos warmup`` compiles in the background (at a lower priority); that warm-up is stopped
  after the row (SIGTERM: a benchmark run as a background job has SIGINT ignored, and so do
  its children);
- ``warmup, cold``: ``hylos warmup`` in the foreground in an empty cache (what ``make`` does at
  install), wall and CPU, and each of its steps' wall time (``  step: ...`` rows); its cache
  is the next rows';
- ``after warmup``: each command's first run once the kernels are cached (after ``make``);
- ``interpreted``: ``HYLOS_JIT=0`` (no numba), the fallback's cost;
- without ``--quick`` also, per command in its own empty cache: ``cold`` (compiling in the
  process, ``HYLOS_BACKGROUND_COMPILE=0``, what a run that is not at a terminal does) and
  ``warm`` (the same command again).

A simulate row also gives the simulation's own time and real-time factor (``summary.json``
``wall_time_s``, ``real_time_factor``: without the kernels loaded during the run, its
``kernel_time_s``) beside the whole process's. The machine is shared: the CPU column is the
less load-dependent figure (the 1-minute load average as each row starts is in its row).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import table, write

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
#: (label, command line after ``hylos``; ``{out}`` is an output folder)
COMMANDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("analyze", ("analyze", "--slope", "20", "--heading", "90")),
    ("optimize", ("optimize", "--slope", "20", "--heading", "90")),
    (
        "slope-map (nominal, coarse)",
        (
            "slope-map",
            "--postures",
            "nominal",
            "--resolution",
            "5",
            "--heading-resolution",
            "45",
            "--out",
            "{out}",
            "--no-progress",
        ),
    ),
    (
        "simulate kinematic 50 s, no figures",
        ("simulate", "paper-exp-slopes", "--engine", "kinematic", "--no-figure", "--out", "{out}"),
    ),
    (
        "simulate kinematic 50 s, with figures",
        ("simulate", "paper-exp-slopes", "--engine", "kinematic", "--figures", "--out", "{out}"),
    ),
    (
        "simulate zoo quad_steer kinematic 20 s, no figures",
        (
            "simulate",
            str(ZOO / "quad_steer.toml"),
            "--engine",
            "kinematic",
            "--no-figure",
            "--out",
            "{out}",
        ),
    ),
    (
        "simulate mujoco 5 s",
        (
            "simulate",
            "paper-exp-slopes",
            "--engine",
            "mujoco",
            "--duration",
            "5",
            "--no-figure",
            "--out",
            "{out}",
        ),
    ),
)


def one_process(
    argv: tuple[str, ...], cache: Path, out: Path, jit: bool = True, background: bool = False
) -> dict:
    """Wall and CPU seconds of ``python -m hylos argv`` (a child process)."""
    # PYTHONDONTWRITEBYTECODE: an installed hylos has its bytecode cached (pip writes it);
    # with it set every process would compile hylos' sources to bytecode again
    drop = ("NUMBA_CACHE_DIR", "HYLOS_JIT", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(HYLOS_CACHE_DIR=str(cache), MPLBACKEND="Agg", MUJOCO_GL="egl")
    env["HYLOS_BACKGROUND_COMPILE"] = "1" if background else "0"
    if not jit:
        env["HYLOS_JIT"] = "0"
    args = [a.replace("{out}", str(out)) for a in argv]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "hylos", *args], env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise RuntimeError(f"hylos {' '.join(args)} exited {done.returncode}: {done.stderr}")
    noted = "compiling kernels" in done.stderr or "interpreted" in done.stderr
    answer = {"wall_s": wall, "cpu_s": cpu, "compile_note": noted, "stderr": done.stderr}
    summary = out / "summary.json"
    if summary.is_file():  # a simulate run: the simulation's own speed beside the process's
        s = json.loads(summary.read_text())
        for key, name in (("sim_s", "wall_time_s"), ("sim_rtf", "real_time_factor")):
            if s.get(name) is not None:
                answer[key] = s[name]
        if s.get("kernel_time_s") is not None:
            answer["kernels_s"] = s["kernel_time_s"]
    return answer


def stop_background_warmup(cache: Path) -> None:
    """End the background ``hylos warmup`` a first run started in ``cache`` (this benchmark's
    child's child; its pid file), so that it does not load the rows after it."""
    pid_file = cache / "numba" / "warmup.pid"
    try:
        pid = int(pid_file.read_text())
        # SIGTERM: hylos ends on it (exit 143); SIGINT is ignored in a background job's children
        os.kill(pid, signal.SIGTERM)
    except (OSError, ValueError):
        return
    for _ in range(300):  # Python handles the signal once numba's compiler call returns
        try:
            os.kill(pid, 0)
        except OSError:
            return
        time.sleep(0.1)
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench", help="folder for the JSON results")
    ap.add_argument("--quick", action="store_true", help="no cold case per command")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-coldstart-") as tmp:
        tmp = Path(tmp)

        def row(label: str, case: str, argv, cache: Path, **kw) -> None:
            load = os.getloadavg()[0]
            r = one_process(argv, cache, tmp / f"o{len(rows)}", **kw)
            rows.append({"command": label, "case": case, **r, "load": load})
            took = f"{r['wall_s']:.2f} s wall, {r['cpu_s']:.2f} s CPU"
            print(f"  {label}, {case}: {took}", flush=True)

        # each command as the first of a machine, at a terminal: interpreted while the
        # kernels compile in the background (stopped after the row)
        for i, (label, cmd) in enumerate(COMMANDS):
            row(label, "first run, background", cmd, tmp / f"first{i}", background=True)
            stop_background_warmup(tmp / f"first{i}")
        first = tmp / "first"
        row("warmup", "cold", ("warmup",), first)
        for line in rows[-1]["stderr"].splitlines():
            label, _, took = line.strip().rpartition(": ")  # "  <step>: 12.3 s" per step
            if line.startswith("  ") and took.endswith(" s"):
                rows.append({"command": f"  step: {label}", "case": "warmup, cold",
                             "wall_s": float(took[:-2])})  # fmt: skip
        for label, cmd in COMMANDS:
            row(label, "after warmup", cmd, first)
        for label, cmd in COMMANDS:
            row(label, "interpreted", cmd, tmp / "unused", jit=False)
        if not args.quick:
            for label, cmd in COMMANDS:
                cache = tmp / f"cache{len(rows)}"
                row(label, "cold", cmd, cache)
                row(label, "warm", cmd, cache)
    load1 = os.getloadavg()[0]
    cols = [
        ("command", "command", ""),
        ("case", "case", ""),
        ("wall_s", "wall [s]", ".2f"),
        ("cpu_s", "CPU [s]", ".2f"),
        ("compile_note", "note", ""),
        ("sim_s", "simulation [s]", ".2f"),
        ("sim_rtf", "its x real time", ".0f"),
        ("kernels_s", "kernels loaded [s]", ".2f"),
        ("load", "load (1 min)", ".1f"),
    ]
    print(table(rows, cols))
    print(f"load average (1 min) {load0:.1f} before, {load1:.1f} after")
    for r in rows:
        r.pop("stderr", None)
    print(f"wrote {write(out, 'bench_coldstart', rows, {'load_avg': [load0, load1]})}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
