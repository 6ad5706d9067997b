"""Run every benchmark in this folder (``make bench``): quick by default, ``--full`` for all.

``python benchmarks/run_all.py [--out DIR] [--full] [--timeout S]``: each ``bench_*.py`` runs
in its own process, with ``--quick`` unless ``--full`` (shorter runs, fewer sizes; measured:
``bench_control.py --quick`` 207 s CPU, the set as a whole not timed yet; the full set takes
far longer). A benchmark that fails or passes ``--timeout`` seconds (default 1800 quick, none
full) is listed at the end and the exit status is 1.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench", help="folder for the JSON results")
    ap.add_argument("--full", action="store_true", help="the long version of every benchmark")
    ap.add_argument("--timeout", type=float, default=None, help="seconds per benchmark")
    args = ap.parse_args(argv)
    timeout = args.timeout if args.timeout is not None else (None if args.full else 1800.0)
    extra = ["--out", args.out] + ([] if args.full else ["--quick"])
    failed = []
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"\n=== {script.name} ===", flush=True)
        t0 = time.perf_counter()
        try:
            code = subprocess.call([sys.executable, str(script), *extra], timeout=timeout)
        except subprocess.TimeoutExpired:
            code = f"timed out after {timeout:.0f} s"
        print(f"=== {script.name}: {time.perf_counter() - t0:.0f} s", flush=True)
        if code != 0:
            failed.append(f"{script.name} ({code})")
    if failed:
        print("failed:", ", ".join(failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
