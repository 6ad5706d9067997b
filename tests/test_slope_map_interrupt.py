"""A slope map stopped by SIGTERM (or Ctrl-C) ends its pool's workers with it.

The optimal posture map runs its headings on a pool of forked processes; a heading can take
minutes. Stopped while they ran, the parent used to wait for the headings still running
(``shutdown(wait=True)``), so it did not exit and its workers kept burning CPU.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigterm_ends_the_pool_workers(tmp_path) -> None:
    env = dict(os.environ, HYLOS_JIT="0")  # no compiling: the pool starts within seconds
    cmd = [sys.executable, "-m", "hylos", "slope-map", "--robot", "quadruped"]
    cmd += ["--postures", "optimal", "--out", str(tmp_path / "map"), "--no-progress"]
    parent = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and parent.poll() is None:
            workers = _children(parent.pid)
            if len(workers) >= 2:
                break
            time.sleep(0.2)
        assert parent.poll() is None, parent.stderr.read().decode()[-2000:]
        assert len(workers) >= 2, "the map's pool did not start within 120 s"
        time.sleep(1.0)  # the workers are into their headings
        parent.send_signal(signal.SIGTERM)
        try:
            code = parent.wait(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail("the parent did not exit within 60 s of SIGTERM (waiting for its pool)")
        assert code == 143, parent.stderr.read().decode()[-2000:]
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "pool workers still running"
    finally:
        if parent.poll() is None:
            parent.kill()
        for w in _children(parent.pid):
            os.kill(w, signal.SIGKILL)
