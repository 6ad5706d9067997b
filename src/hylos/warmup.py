"""Compile every kernel into the cache ahead of the first run (``hylos warmup``, ``make``).

A kernel compiled by numba is cached per source file and per argument types
(:mod:`hylos._compile_cache`); compiling all of them takes one to two minutes of CPU, once. This
module runs each command's compiled paths on tiny problems (the same entry points and argument
types as a real run, so the cached kernels are the ones a real run loads): after it, the first
run of any command loads its kernels from the cache (about a second) instead of compiling them.

Add a step to :data:`STEPS` with each new compiled path (the rules: :mod:`hylos._jit`).
"""

from __future__ import annotations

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
    # a kernel that no tiny command compiles in this process (optimize would compile it in a
    # background process of its own): "module:function", called
    ("posture objective kernel", ("hylos.posture.phi_kernel:compiled_jacobian",)),
    ("compiled SQP of the optimal posture", ("hylos.posture.sqp:compiled_solver",)),
    ("generic vehicles' inverse posture and evaluation", ("hylos.posture.newton_jit:warm_up",)),
    ("the posture controller's guard (placements)", ("hylos.control.guard_jit:warm_up",)),
    ("posture analysis", ("analyze", "--slope", "20", "--heading", "90")),
    ("optimal posture", ("optimize", "--slope", "20", "--heading", "90")),
)


def warm_kernels(
    steps=STEPS, report: Callable[[str, float], None] | None = None
) -> list[tuple[str, float]]:
    """Run ``steps`` (default :data:`STEPS`) in this process; [(label, wall seconds)].

    Outputs go to a temporary folder, deleted after. Raises what a step raises (a failing
    step is a bug, not a user error)."""
    from hylos._jit import numba_or_none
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
            if report is not None:
                report(label, done[-1][1])
    return done


class _quiet:
    """stdout of the steps to nowhere (their summaries are not the user's)."""

    def __enter__(self):
        import contextlib
        import io

        self._cm = contextlib.redirect_stdout(io.StringIO())
        self._cm.__enter__()

    def __exit__(self, *exc):
        return self._cm.__exit__(*exc)
