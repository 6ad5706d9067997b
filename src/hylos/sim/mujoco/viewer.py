"""Pictures of a MuJoCo scenario: a still frame rendered headless (:func:`render_still`) and the
interactive viewer (:func:`open_viewer`), refused with one line when there is no display."""

from __future__ import annotations

from pathlib import Path

from hylos.errors import HylosError


def render_still(
    sc,
    path: str | Path,
    *,
    at_time: float | None = None,
    width: int = 640,
    height: int = 480,
    distance: float = 2.0,
    azimuth: float = 150.0,
    elevation: float = -22.0,
) -> Path:
    """Run ``sc`` for ``at_time`` seconds (default its duration) and save one rendered frame
    (PNG, headless) of the robot at that instant."""
    import imageio.v3 as iio
    import mujoco

    from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation
    from hylos.sim.mujoco.video import ensure_headless_gl, tracking_camera

    if at_time is not None:
        sc = sc.with_overrides(duration=float(at_time))
    sim, adapter, options = build_mujoco_simulation(sc)
    sim.run()
    ensure_headless_gl()
    m = sim.model
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    renderer = mujoco.Renderer(m, height, width)
    try:
        cam = tracking_camera(sim.map.platform_body, distance, azimuth, elevation)
        renderer.update_scene(sim.data, camera=cam)
        img = renderer.render()
    finally:
        renderer.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, img, optimize=True)
    return path


def display_available() -> bool:
    """True when an interactive window can be opened (X11/Wayland display, macOS, Windows)."""
    import os
    import sys

    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(sim):
    """An interactive passive ``mujoco.viewer`` on the simulation, its camera tracking the
    platform (:func:`track_platform`); a clear HylosError when no display is available (never
    a traceback)."""
    if not display_available():
        raise HylosError(
            "--viewer needs a display, and none is available (DISPLAY and WAYLAND_DISPLAY are "
            "unset); run without --viewer, or use --video to render an MP4 headless"
        )
    import threading

    before = set(threading.enumerate())
    try:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(sim.model, sim.data)
    except Exception as exc:  # GLFW/display failures come in many types
        raise HylosError(
            f"--viewer could not open a window ({type(exc).__name__}: {exc}); use --video "
            "to render an MP4 headless"
        ) from None
    track_platform(handle, sim.map.platform_body)
    started = set(threading.enumerate()) - before
    # the thread running MuJoCo's render loop (Thread._target: CPython's name for its function)
    render = [
        t
        for t in started
        if getattr(getattr(t, "_target", None), "__module__", "") == "mujoco.viewer"
    ]
    return PassiveViewer(handle, tuple(render))


class PassiveViewer:
    """MuJoCo's passive viewer handle, closed cleanly: :meth:`close` asks the window to close
    and then waits for the viewer's render thread to end. Without the wait, the interpreter's
    exit runs ``glfw.terminate`` (registered by ``mujoco.viewer``) while that thread still
    swaps buffers, and the process dies of a segmentation fault (X error GLXBadDrawable)
    after the run's outputs are written."""

    #: [s] longest wait for the viewer's thread at close
    CLOSE_TIMEOUT = 10.0

    def __init__(self, handle, threads: tuple) -> None:
        self.handle = handle
        self._threads = threads

    def is_running(self) -> bool:
        return self.handle.is_running()

    def sync(self) -> None:
        self.handle.sync()

    def close(self) -> None:
        self.handle.close()
        for thread in self._threads:
            thread.join(self.CLOSE_TIMEOUT)


def track_platform(
    handle, body: int, distance: float = 1.8, azimuth: float = 135.0, elevation: float = -25.0
) -> None:
    """Point the viewer's camera at ``body`` and make it follow it (MuJoCo's tracking camera,
    as the video's); the user can still rotate and zoom it."""
    import mujoco

    with handle.lock():
        cam = handle.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = int(body)
        cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
