"""Draw two of the README's pictures into docs/img/ (the others come from hylos slope-map,
hylos reproduce and kinematic_two_slopes.py):

- ``analyze_slope.png``: m_s (Eq. 10) and rho_max (Eq. 11) of Hylos' rigid nominal posture
  against the slope, heading 90 deg (what ``hylos analyze`` computes at one slope);
- ``rover6_mujoco.png``: the zoo's URDF rover on its 12 deg side slope in MuJoCo, the last
  frame of ``hylos simulate examples/vehicles/rover6.toml --engine mujoco --video``.

Run from the repository root: ``MUJOCO_GL=egl python examples/readme_pictures.py``.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
from pathlib import Path

import imageio.v2 as iio2
import imageio.v3 as iio
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import hylos  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"


def analyze_picture(path: Path) -> Path:
    vehicle = hylos.HylosClosedForm()
    slopes = np.radians(np.arange(0.0, 40.1, 0.5))
    margin, rho_max = [], []
    for slope in slopes:
        q, pose, terrain = hylos.nominal_on_slope(vehicle, float(slope), math.radians(90))
        ev = hylos.evaluate(vehicle, q, pose.position, pose.rotation, terrain)
        margin.append(math.degrees(float(ev.margin)))
        rho_max.append(float(np.max(ev.rho)))
    fig, ax = plt.subplots(figsize=(5.0, 2.6), dpi=100)
    ax.plot(np.degrees(slopes), margin, color="C0", label="m_s [deg] (Eq. 10)")
    ax.set_xlabel("side slope η_s [deg] (heading 90°)")
    ax.set_ylabel("m_s [deg]", color="C0")
    ax.axhline(0.0, color="k", lw=0.7)
    ax2 = ax.twinx()
    ax2.plot(np.degrees(slopes), rho_max, color="C3", label="ρ_max (Eq. 11)")
    ax2.axhline(vehicle.friction, color="C3", ls="--", lw=0.8)
    ax2.set_ylabel("ρ_max (dashed: f_s)", color="C3")
    ax2.set_ylim(0.0, 1.5)  # rho_max grows without bound as the uphill wheels unload
    ax.set_title("Hylos, rigid nominal posture: hylos analyze --slope S --heading 90", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def rover_picture(path: Path) -> Path:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "hylos",
            "simulate",
            str(ROOT / "examples" / "vehicles" / "rover6.toml"),
            "--engine",
            "mujoco",
            "--video",
            "--duration",
            "3",
            "--no-figure",
            "--no-progress",
            "--out",
            str(Path(tmp) / "run"),
        ]
        subprocess.run(cmd, check=True)
        with iio2.get_reader(str(Path(tmp) / "run" / "video.mp4"), format="FFMPEG") as reader:
            last = [frame for frame in reader][-1]
    iio.imwrite(path, last)
    return path


if __name__ == "__main__":
    print(analyze_picture(IMG / "analyze_slope.png"))
    print(rover_picture(IMG / "rover6_mujoco.png"))
