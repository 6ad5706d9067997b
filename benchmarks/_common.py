"""Small helpers shared by the benchmarks: timing, tables, JSON output."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")


def parse_out(description: str) -> Path:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default="out/bench", help="folder for the JSON results")
    # run_all.py passes --quick to every benchmark; these short ones have no longer version
    parser.add_argument("--quick", action="store_true", help="accepted, no effect here")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def best_time(fn: Callable[[], object], repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls [s per call] over ``repeat`` tries."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def machine() -> dict:
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }


def write(out: Path, name: str, rows: list[dict], extra: dict | None = None) -> Path:
    path = out / f"{name}.json"
    path.write_text(json.dumps({"machine": machine(), "rows": rows, **(extra or {})}, indent=2))
    return path


def table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """columns: (key, header, format)."""
    head = "  ".join(f"{h:>16}" for _, h, _ in columns)
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            "  ".join(f"{format(r[k], f):>16}" if k in r else f"{'-':>16}" for k, _, f in columns)
        )
    return "\n".join(lines)
