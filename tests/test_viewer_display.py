"""``hylos simulate --viewer`` opens MuJoCo's interactive viewer on a real (virtual) display:
run under Xvfb where ``xvfb-run`` exists (``apt-get install xvfb``), skipped elsewhere."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest


@pytest.mark.skipif(
    shutil.which("xvfb-run") is None, reason="needs xvfb-run (apt-get install xvfb)"
)
def test_viewer_runs_a_scenario_on_a_virtual_display(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = tmp_path / "run"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 800x600x24", sys.executable, "-m", "hylos"]
    cmd += ["simulate", "paper-exp-slopes", "--engine", "mujoco", "--viewer", "--duration", "1"]
    cmd += ["--no-figure", "--no-progress", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["simulated_time_s"] == pytest.approx(1.0, abs=0.01)
    assert "error" not in done.stderr.lower()
