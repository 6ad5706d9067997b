"""Video and stills: the scenery (sky, checker ground, floor), the tracking camera, the overlay,
the defaults. Small frames, headless (MUJOCO_GL=egl)."""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from hylos.sim.mujoco import SimConfig, VideoConfig, hylos_simulation  # noqa: E402
from hylos.sim.mujoco.overlay import draw_overlay, overlay_text  # noqa: E402
from hylos.sim.mujoco.scenery import GROUND_MATERIAL, NEAR_CLIP  # noqa: E402
from hylos.sim.mujoco.video import ensure_headless_gl, tracking_camera  # noqa: E402
from hylos.terrain.heightfield import HeightfieldTerrain  # noqa: E402
from hylos.terrain.plane import PlaneTerrain  # noqa: E402


def _bumpy() -> HeightfieldTerrain:
    x = np.arange(0.0, 3.0, 0.05)
    y = np.arange(-1.0, 1.0, 0.05)
    h = 0.03 * np.sin(3 * x)[None, :] * np.cos(2 * y)[:, None]
    return HeightfieldTerrain(h, origin=(x[0] - 1.0, y[0]), cell=(0.05, 0.05))


def _render(sim, width=96, height=72, elevation=-10.0) -> np.ndarray:
    ensure_headless_gl()
    m = sim.model
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
    m.vis.global_.offheight = max(m.vis.global_.offheight, height)
    renderer = mujoco.Renderer(m, height, width)
    try:
        mujoco.mj_forward(m, sim.data)
        cam = tracking_camera(sim.map.platform_body, 2.0, 135.0, elevation)
        renderer.update_scene(sim.data, camera=cam)
        return renderer.render()
    finally:
        renderer.close()


def test_defaults_are_640_by_480_with_the_overlay():
    v = VideoConfig("x.mp4")
    assert (v.width, v.height, v.overlay) == (640, 480, True)
    from hylos.sim.mujoco.scenario_options import validate_mujoco_section

    video = validate_mujoco_section({}, "test")["video"]
    assert (video["width"], video["height"], video["overlay"]) == (640, 480, True)


def test_heightfield_model_has_sky_checker_ground_floor_and_no_terrain_shadow():
    sim = hylos_simulation(_bumpy(), SimConfig(duration=0.1))
    m = sim.model
    sky = [i for i in range(m.ntex) if m.tex_type[i] == mujoco.mjtTexture.mjTEXTURE_SKYBOX]
    assert len(sky) == 1
    terrain = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
    mat = m.geom_matid[terrain]
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, mat) == GROUND_MATERIAL
    assert m.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB] >= 0
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "hylos_floor")
    assert floor >= 0 and m.geom_contype[floor] == 0 and m.geom_conaffinity[floor] == 0
    # the visual floor is below the heightfield's lowest node: it never shows through it
    assert m.geom_pos[floor, 2] < m.geom_pos[terrain, 2]
    # clip planes in metres, whatever the terrain's extent (the near plane was 1 % of it)
    assert m.vis.map.znear * m.stat.extent == pytest.approx(NEAR_CLIP)


def test_a_frame_shows_sky_above_and_a_checkered_ground_below():
    """At a low elevation the top rows are the sky (blue over red, never black), the bottom
    rows the checker (two clearly different shades)."""
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.1))
    img = _render(sim, elevation=-5.0).astype(float)
    top = img[:4].reshape(-1, 3).mean(axis=0)
    assert top.min() > 60 and top[2] > top[0]  # sky: bright and blue, not the black void
    bottom = img[-20:].reshape(-1, 3).mean(axis=1)
    assert np.percentile(bottom, 90) - np.percentile(bottom, 10) > 25  # checker squares


def test_the_camera_tracks_the_platform():
    """The platform stays at the frame's centre while the robot drives 0.3 m: the tracking
    camera's look-at point follows its body."""
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=1.5, speed=0.2))
    sim.run()
    cam = tracking_camera(sim.map.platform_body, 2.0, 135.0, -20.0)
    scene = mujoco.MjvScene(sim.model, maxgeom=1000)
    mujoco.mjv_updateScene(
        sim.model, sim.data, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene
    )
    assert sim.data.xpos[sim.map.platform_body][0] > 0.2
    np.testing.assert_allclose(cam.lookat[:2], sim.data.xpos[sim.map.platform_body][:2], atol=0.05)


def test_overlay_draws_time_attitude_and_margin_on_the_top_band_only():
    text = overlay_text(12.34, math.radians(-1.5), math.radians(2.25), 0.517)
    assert "12.34 s" in text and "-1.5°" in text and "+2.2°" in text and "0.52 rad" in text
    assert "n/a" in overlay_text(1.0, 0.0, 0.0, float("nan")) and "nan" not in text.lower()
    frame = np.full((120, 320, 3), 128, np.uint8)
    out = draw_overlay(frame, text)
    assert out.shape == frame.shape and out.dtype == np.uint8
    changed = np.any(out != frame, axis=-1)
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.size and rows.max() < 30  # a band at the top, the rest untouched
    assert (out[:30] > 170).all(axis=-1).sum() > 30  # light text on the dark band


def test_video_frames_carry_the_overlay(tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "run.mp4"
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.2, speed=0.2))
    sim.run(video=VideoConfig(path, width=160, height=120, fps=10))
    plain = tmp_path / "plain.mp4"
    sim2 = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.2, speed=0.2))
    sim2.run(video=VideoConfig(plain, width=160, height=120, fps=10, overlay=False))
    a = iio.imread(path, index=1).astype(int)
    b = iio.imread(plain, index=1).astype(int)
    assert a.shape == (120, 160, 3)
    band = np.abs(a[:12] - b[:12]).mean()
    rest = np.abs(a[40:] - b[40:]).mean()
    assert band > 10 * max(rest, 0.5)
