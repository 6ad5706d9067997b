"""What a worker (a pool process or a Ray task) does with one variant: :func:`execute`.

A task is a plain dict (picklable, no open files): the study, the base scenario's table and
source, the variant's settings, its run folder and the single command recorded in its
manifest. The answer is a plain dict too: ``status`` (``ok``, ``invalid``: the run went to its
end but is not valid, ``failed``: with ``error``, the one-line reason, ``interrupted``), the
``summary``, the worker's wall time for the variant, and with ``ship = True`` (a Ray cluster
whose workers do not share the driver's disk) the variant's files as bytes.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any


def error_line(exc: BaseException) -> str:
    """The one-line reason of a failed variant (a bug is named as such)."""
    from hylos.cli.main import user_error_message

    message = user_error_message(exc)
    if message is not None:
        return message
    text = " ".join(str(exc).split())
    return f"internal error: {type(exc).__name__}: {text} (a bug in hylos; please report it)"


def execute(task: dict[str, Any]) -> dict[str, Any]:
    """Run one variant; never raises for the variant's own errors (they become its row)."""
    t0 = time.perf_counter()
    answer: dict[str, Any] = {"id": task["id"], "status": "ok", "error": "", "summary": {}}
    ship = bool(task.get("ship"))
    if ship:  # a cluster worker: its own temporary folder, the files sent back
        out = Path(tempfile.mkdtemp(prefix="hylos-variant-")) / task["id"]
    else:
        out = Path(task["out"])
    try:
        if task["study"] == "simulate":
            from hylos.campaign.simulate_study import run_variant
        else:
            from hylos.campaign.slope_study import run_variant
        summary = run_variant(
            task["base_data"], task["base_source"], task["settings"], out, task["command"]
        )
        answer["summary"] = summary
        if not summary.get("valid", True):
            answer["status"] = "invalid"
            answer["error"] = str(summary.get("tipped_over_reason", "not valid"))
    except KeyboardInterrupt:
        answer["status"] = "interrupted"
        answer["error"] = "interrupted"
    except Exception as exc:  # the variant's failure is its row, never the campaign's end
        answer["status"] = "failed"
        answer["error"] = error_line(exc)
    finally:
        if ship:
            answer["files"] = _collect(out)
            answer["worker_out"] = str(out)
            with contextlib.suppress(OSError):
                shutil.rmtree(out.parent)
    answer["wall_time_s"] = time.perf_counter() - t0
    return answer


def _collect(folder: Path) -> dict[str, bytes]:
    """The files of a finished run folder (relative name -> bytes), hidden ones left out."""
    files: dict[str, bytes] = {}
    if not folder.is_dir():
        return files
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if path.is_file() and not any(part.startswith(".") for part in rel.parts):
            files[str(rel)] = path.read_bytes()
    return files
