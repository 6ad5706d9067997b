"""Headless video of a MuJoCo run: the frame settings and the off-screen renderer + MP4 writer.

Frames are 640 x 480 by default, seen by a camera that tracks the platform
(:func:`tracking_camera`), over the sky and checker ground of :mod:`hylos.sim.mujoco.scenery`,
with the time, pitch, roll and m_s drawn on each (:mod:`hylos.sim.mujoco.overlay`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco

from hylos.errors import InvalidParameterError


@dataclass(frozen=True)
class VideoConfig:
    """Headless MP4 output: ``path``, frame size [px], frames per second, camera distance [m],
    azimuth and elevation [deg], ``overlay`` (time, pitch, roll, m_s on each frame)."""

    path: str | Path
    width: int = 640
    height: int = 480
    fps: float = 25.0
    distance: float = 1.8
    azimuth: float = 135.0
    elevation: float = -25.0
    overlay: bool = True


def tracking_camera(
    body: int, distance: float, azimuth: float, elevation: float
) -> mujoco.MjvCamera:
    """A camera that follows ``body`` (MuJoCo's tracking camera: it keeps its distance and
    angles [m, deg] and moves with the body, smoothed)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = int(body)
    cam.distance = distance
    cam.azimuth = azimuth
    cam.elevation = elevation
    return cam


def ensure_headless_gl() -> None:
    """Use EGL for off-screen rendering when no backend was chosen (MUJOCO_GL unset at import)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from mujoco.rendering.classic import gl_context

    if getattr(gl_context, "_MUJOCO_GL", "egl") == "" and not os.environ.get("DISPLAY"):
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext

        gl_context.GLContext = GLContext


def open_video(model: mujoco.MjModel, video: VideoConfig, track_body: int = -1):
    """(renderer, MP4 writer, camera) for ``video``; the camera tracks ``track_body`` (a free
    camera when -1)."""
    import imageio.v2 as iio

    for label in ("width", "height"):
        value = getattr(video, label)
        if not (isinstance(value, int) and 16 <= value <= 4096):
            raise InvalidParameterError(f"video {label} = {value!r}: need an integer in [16, 4096]")
    if not (math.isfinite(video.fps) and video.fps > 0):
        raise InvalidParameterError(f"video fps = {video.fps!r}: must be > 0")
    ensure_headless_gl()
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, video.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, video.height)
    renderer = mujoco.Renderer(model, video.height, video.width)
    path = Path(video.path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = iio.get_writer(
        str(path),
        fps=video.fps,
        codec="libx264",
        quality=7,
        macro_block_size=1,
        ffmpeg_log_level="error",
    )
    if track_body >= 0:
        cam = tracking_camera(track_body, video.distance, video.azimuth, video.elevation)
    else:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.azimuth, cam.elevation = video.distance, video.azimuth, video.elevation
    return renderer, writer, cam
