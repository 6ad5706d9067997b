"""Compile every kernel into the cache ahead of the first run (``hylos warmup``, ``make``).

A kernel compiled by numba is cached per source file and per argument types
(:mod:`hylos._compile_cache`); compiling all of them takes one to two minutes of CPU, once. This
module runs each command's compiled paths on tiny problems (the same entry points and argument
types as a real run, so the cached kernels are the ones a real run loads): after it, the first
run of any command loads its kernels from the cache (about a second) instead of compiling them.

Add a step to :data:`STEPS` with each new compiled path (the rules: :mod:`hylos._jit`).
:func:`compile_in_background` is the one way hylos compiles kernels in another process (a
first run at a terminal, :func:`hylos._jit.interpret_while_compiling`; the optimal posture's
kernel, :func:`hylos.posture.phi_kernel.compile_in_background`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

#: (label, command line of a tiny run, or ("module:function",) to call): each compiles and
#: caches the kernels of one path
STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "kinematic simulation, Hylos, sub-optimal posture control",
        ("simulate", "paper-exp-slopes", "--engine", "kinematic", "--duration", "0.3"),
    ),
    (
        "kinematic simulation, Hylos, rigid nominal posture",
        (
            "simulate",
            "paper-exp-slopes",
            "--engine",
            "kinematic",
            "--controller",
            "none",
            "--duration",
            "0.3",
        ),
    ),
    (
        "kinematic simulation, Hylos, irregular ground",
        ("simulate", "paper-sim-irregular", "--engine", "kinematic", "--duration", "0.3"),
    ),
    (
        "MuJoCo simulation, Hylos, sub-optimal posture control",
        ("simulate", "paper-exp-slopes", "--engine", "mujoco", "--duration", "0.3"),
    ),
    # the kinematic loop of every kinematic-tree vehicle (MJCF, URDF: one set of kernels for
    # all; without it the first kinematic run of a zoo vehicle compiled them, ~30 s CPU)
    (
        "kinematic simulation, tree vehicle (quadruped), sub-optimal posture control",
        (
            "simulate",
            "paper-exp-slopes",
            "--set",
            "vehicle.name=quadruped",
            "--engine",
            "kinematic",
            "--duration",
            "0.3",
        ),
    ),
    # a kernel that no tiny command compiles in this process (optimize would compile it in a
    # background process of its own): "module:function", called
    ("posture objective kernel", ("hylos.posture.phi_kernel:compiled_jacobian",)),
    ("compiled SQP of the optimal posture", ("hylos.posture.sqp:compiled_solver",)),
    ("generic vehicles' inverse posture and evaluation", ("hylos.posture.newton_jit:warm_up",)),
    ("the posture controller's guard (placements)", ("hylos.control.guard_jit:warm_up",)),
    ("posture analysis", ("analyze", "--slope", "20", "--heading", "90")),
    ("optimal posture", ("optimize", "--slope", "20", "--heading", "90")),
)


#: the warm-up steps whose kernels each command's usual run loads (the first run of a command
#: has them compiled first, see :func:`hylos._jit.interpret_while_compiling`); a command not
#: here (sweep, reproduce) counts as compiled only once every step is
_KINEMATIC = (
    "kinematic simulation, Hylos, sub-optimal posture control",
    "kinematic simulation, Hylos, rigid nominal posture",
    "kinematic simulation, Hylos, irregular ground",
)
_MUJOCO = ("MuJoCo simulation, Hylos, sub-optimal posture control",)
_OPTIMAL = ("posture objective kernel", "compiled SQP of the optimal posture")
COMMAND_STEPS: dict[str, tuple[str, ...]] = {
    "simulate": _KINEMATIC + _MUJOCO,
    "analyze": ("posture analysis",),
    "optimize": _OPTIMAL + ("optimal posture",),
    "slope-map": ("posture analysis",) + _OPTIMAL,
}


def command_steps(command: str | None, engine: str | None = None) -> tuple[str, ...]:
    """The warm-up steps of ``command`` (:data:`COMMAND_STEPS`); for ``simulate`` with an
    ``engine`` given (``--engine``), that engine's only."""
    if command == "simulate" and engine in ("kinematic", "mujoco"):
        return _KINEMATIC if engine == "kinematic" else _MUJOCO
    return COMMAND_STEPS.get(command or "", ())


def compile_in_background(steps: tuple[str, ...] = (), first: tuple[str, ...] = ()) -> int | None:
    """Start a detached ``hylos warmup`` (only ``steps``, labels of :data:`STEPS` or
    ``"module:function"`` names, when given; else every step, ``first`` first) that compiles
    kernels into the cache while this process goes on; its output goes to ``warmup.log`` in
    the cache folder. One at a time per cache folder (``warmup.pid`` holds its pid): while one
    runs, nothing is started. Returns the pid of the warm-up running, or None when caching is
    off."""
    from hylos import _jit

    stamp = _jit.warmup_stamp()
    if stamp is None:
        return None
    lock = stamp.parent / "warmup.pid"
    pid = _jit._live_pid(lock)
    if pid is not None:
        return pid
    env = {k: v for k, v in os.environ.items() if k != "HYLOS_JIT"}
    env[_jit.BACKGROUND_ENV] = "0"  # it compiles itself, not in yet another process
    cmd = [sys.executable, "-m", "hylos", "warmup"]
    for step in steps:
        cmd += ["--step", step]
    for step in () if steps else first:
        cmd += ["--first", step]
    with open(stamp.parent / "warmup.log", "w") as out:
        child = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=out,
            env=env,
            start_new_session=True,  # not killed by this terminal's Ctrl-C
        )
    lower_priority(child.pid)  # the run waiting for it (interpreted) goes first
    lock.write_text(str(child.pid))
    return child.pid


#: how much the background warm-up's scheduling priority is lowered (``nice``)
BACKGROUND_NICE = 10


def lower_priority(pid: int) -> None:
    """Lower the CPU priority of the background warm-up ``pid`` (just started, in a session of
    its own) by :data:`BACKGROUND_NICE`, so that on a busy machine the command that started
    it (a first run, interpreted meanwhile) keeps its share of the CPU. On Linux with
    autogroups (``/proc/sys/kernel/sched_autogroup_enabled``) the CPU is shared between
    sessions first and a nice value counts only within its session, so the warm-up's session
    is lowered too (``/proc/PID/autogroup``; without it a niced warm-up took a full share
    beside the run waiting for it). Done from this process once the child started: lowered
    before its start (``preexec_fn``), the child waited for the CPU to start at all while
    ``Popen`` waits for that start (a first ``analyze`` took 8 s of wall time for 0.3 s of
    CPU at load 12). Nothing where either is missing or refused."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, os.getpriority(os.PRIO_PROCESS, pid) + BACKGROUND_NICE)
    except (AttributeError, OSError):
        pass
    try:
        if os.getsid(pid) == os.getsid(0):  # never this process's own session (the caller's)
            return
        with open(f"/proc/{pid}/autogroup", "w") as f:
            f.write(str(BACKGROUND_NICE))
    except (AttributeError, OSError):
        pass


def select_steps(names: list[str]) -> list[tuple[str, tuple[str, ...]]]:
    """The steps named (labels of :data:`STEPS`, or ``"module:function"``: called); raises
    :class:`~hylos.errors.InvalidParameterError` naming an unknown label."""
    from hylos.errors import InvalidParameterError

    labels = dict(STEPS)
    out = []
    for name in names:
        if ":" in name:
            out.append((name, (name,)))
        elif name in labels:
            out.append((name, labels[name]))
        else:
            raise InvalidParameterError(
                f"unknown warm-up step {name!r}: use a label of hylos.warmup.STEPS "
                f"({', '.join(map(repr, labels))}) or 'module:function'"
            )
    return out


def ordered_steps(first: list[str]) -> list[tuple[str, tuple[str, ...]]]:
    """Every step of :data:`STEPS`, the ones named in ``first`` first (in that order);
    unknown names refused as :func:`select_steps` does."""
    head = select_steps(first)
    named = {label for label, _ in head}
    return head + [(label, argv) for label, argv in STEPS if label not in named]


def warm_kernels(
    steps=STEPS, report: Callable[[str, float], None] | None = None
) -> list[tuple[str, float]]:
    """Run ``steps`` (default :data:`STEPS`) in this process; [(label, wall seconds)]. Each
    step done leaves its stamp (:func:`hylos._jit.step_stamp`) in the cache folder.

    Outputs go to a temporary folder, deleted after. Raises what a step raises (a failing
    step is a bug, not a user error)."""
    from hylos._jit import numba_or_none, step_stamp
    from hylos.cli.main import main

    if numba_or_none() is None:
        return []
    done = []
    with tempfile.TemporaryDirectory(prefix="hylos-warmup-") as tmp:
        for i, (label, argv) in enumerate(steps):
            if ":" in argv[0]:  # a function that compiles its kernels
                import importlib

                module, name = argv[0].split(":")
                t0 = time.perf_counter()
                getattr(importlib.import_module(module), name)()
                done.append((label, time.perf_counter() - t0))
                _stamp(step_stamp(label))
                if report is not None:
                    report(label, done[-1][1])
                continue
            out = Path(tmp) / f"step{i}"
            extra = ["--out", str(out)] if argv[0] == "simulate" else []
            if argv[0] == "simulate":
                extra += ["--no-figure", "--no-progress"]
            t0 = time.perf_counter()
            with _quiet():
                code = main([*argv, *extra])
            if code != 0:
                raise RuntimeError(f"warm-up step {label!r} ({' '.join(argv)}) exited {code}")
            done.append((label, time.perf_counter() - t0))
            _stamp(step_stamp(label))
            if report is not None:
                report(label, done[-1][1])
    return done


def _stamp(path) -> None:
    if path is not None:
        path.write_text("cached\n")


class _quiet:
    """stdout of the steps to nowhere (their summaries are not the user's)."""

    def __enter__(self):
        import contextlib
        import io

        self._cm = contextlib.redirect_stdout(io.StringIO())
        self._cm.__enter__()

    def __exit__(self, *exc):
        return self._cm.__exit__(*exc)
