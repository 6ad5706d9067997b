"""Run metadata for a report: versions, machine, time, the source's git revision."""

from __future__ import annotations

import os
import platform
import subprocess
from datetime import UTC, datetime
from importlib import metadata as importlib_metadata
from pathlib import Path

#: distributions whose versions the report names
PACKAGES = ("hylos", "numpy", "scipy", "mujoco", "numba", "matplotlib", "clarabel")


def package_version(name: str) -> str:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"


def git_revision(path: Path | None = None) -> str:
    """The commit of the git checkout holding ``path`` (default: this package's source), with
    "+changes" when its tracked files differ; "not a git checkout" when there is none (an
    installed wheel) or git is missing."""
    where = Path(path or Path(__file__).resolve().parent)
    try:
        rev = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    return rev + ("+changes" if dirty else "") if rev else "not a git checkout"


def run_metadata(started: datetime | None = None) -> dict[str, str]:
    """Key -> text: start and end time (UTC), git revision, package versions, Python, machine
    (OS, architecture, processor count). No host or user names."""
    now = datetime.now(UTC)
    out = {
        "started (UTC)": (started or now).strftime("%Y-%m-%d %H:%M:%S"),
        "finished (UTC)": now.strftime("%Y-%m-%d %H:%M:%S"),
        "git revision": git_revision(),
        "versions": ", ".join(f"{p} {package_version(p)}" for p in PACKAGES),
        "Python": platform.python_version(),
        "machine": f"{platform.system()} {platform.release()}, {platform.machine()}, "
        f"{os.cpu_count()} logical CPUs",
    }
    return out
