"""``hylos warmup``: compile every kernel into the cache ahead of the first run."""

from __future__ import annotations

import argparse
import os
import sys
import time


def add_warmup_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "warmup",
        help="compile every kernel into the cache ahead of the first run (a few minutes, once)",
        description="Compile the numba kernels of every command (kinematic and MuJoCo "
        "simulation, analysis, optimisation) by running each on a tiny problem, so that the "
        "first real run loads them from the cache instead of compiling them. `make` runs it "
        "after installing; run it again after upgrading hylos or numba. The cache folder is "
        "$HYLOS_CACHE_DIR/numba, else $XDG_CACHE_HOME/hylos/numba or ~/.cache/hylos/numba.",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument(
        "--step",
        action="append",
        default=None,
        metavar="NAME",
        help="compile only this step (a label of hylos.warmup.STEPS, or module:function, "
        "called); repeatable; the first-run stamp is then not written",
    )
    p.add_argument(
        "--first",
        action="append",
        default=None,
        metavar="NAME",
        help="compile this step first, then every other (a first run at a terminal asks for "
        "its command's steps); repeatable",
    )
    p.set_defaults(func=run_warmup)


def run_warmup(args: argparse.Namespace) -> int:
    from hylos._compile_cache import configure_numba_cache, numba_cache_dir
    from hylos._jit import (
        BACKGROUND_ENV,
        compile_seconds,
        disable_compile_note,
        jit_enabled,
        warmup_stamp,
    )
    from hylos.warmup import STEPS, ordered_steps, select_steps, warm_kernels

    if not jit_enabled():
        print("hylos warmup: HYLOS_JIT=0, nothing to compile", file=sys.stderr)
        return 0
    if args.step is not None:
        chosen = select_steps(args.step)  # unknown: refused
    else:
        chosen = ordered_steps(args.first) if args.first else STEPS
    disable_compile_note(for_good=True)  # this command is the compiling (its steps are commands)
    os.environ[BACKGROUND_ENV] = "0"  # its steps compile here, not in yet another process

    def report(label: str, seconds: float) -> None:
        if not args.quiet:
            print(f"  {label}: {seconds:.1f} s", file=sys.stderr, flush=True)

    if not args.quiet:
        print(f"hylos warmup: compiling kernels into {numba_cache_dir()} ...", file=sys.stderr)
    t0 = time.perf_counter()
    steps = warm_kernels(chosen, report=report)
    cached = configure_numba_cache()
    if cached and args.step is None:  # first runs of these sources need not compile (_jit)
        stamp = warmup_stamp()
        stamp.write_text(f"{len(steps)} paths\n")
    if not args.quiet:
        where = "cached" if cached else "NOT cached (the cache folder is not writable)"
        print(
            f"hylos warmup: {len(steps)} paths in {time.perf_counter() - t0:.1f} s "
            f"({compile_seconds():.1f} s compiling); kernels {where}",
            file=sys.stderr,
        )
    return 0 if cached else 1
