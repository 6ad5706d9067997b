"""What the pictures show around the robot: a sky, a textured ground, light and render
settings (MjSpec textures, materials and ``visual``), for the video, stills and the viewer.

Nothing here changes the physics: textures, materials, lights and ``visual`` settings are not
read by the solver. The ground (a plane or a heightfield, :mod:`hylos.sim.mujoco.terrain`) gets
a checker material of :data:`CHECKER_CELL` m squares in world units (``texuniform``), so motion
and slope read at a glance; the sky is a vertical gradient. Heightfields rendered with shadows
speckle ("shadow acne": the shadow map's depth compared against the surface it was rendered
from, over many small triangles at grazing light), so the heightfield geom does not cast
shadows (the robot still does, onto it) and the shadow map is larger; the near clip plane is
set in metres instead of the model extent, which a large terrain inflates. Measured on software
EGL (loaded machine, 640 x 480): about 1.5 x the render time of the untextured scene.
"""

from __future__ import annotations

import mujoco

#: [m] side of one square of the ground's checker
CHECKER_CELL = 0.25
#: the checker's two colours (RGB in [0, 1]) and the sky gradient (zenith, horizon)
GROUND_RGB = ((0.60, 0.55, 0.45), (0.40, 0.37, 0.31))
SKY_RGB = ((0.32, 0.52, 0.80), (0.86, 0.91, 0.97))
#: shadow map size [px] (MuJoCo's default; a larger one costs much on software rendering)
SHADOW_SIZE = 4096
#: [m] near clip plane (MuJoCo: ``visual.map.znear`` x model extent)
NEAR_CLIP = 0.02
#: [m] far clip plane
FAR_CLIP = 60.0
GROUND_MATERIAL = "hylos_ground"
#: [m] the visual-only floor around a heightfield, below its lowest node
FLOOR_DROP = 0.01


def _checker_material(
    spec: mujoco.MjSpec, name: str, repeat: tuple[float, float], uniform: bool, dim: float = 1.0
) -> str:
    """A material of the checker texture (``dim`` scales its colours); returns its name."""
    mat = spec.add_material(name=name)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "hylos_checker"
    mat.texuniform = uniform
    mat.texrepeat = list(repeat)
    mat.rgba = [dim, dim, dim, 1.0]
    mat.reflectance = 0.0
    mat.specular = 0.1
    return name


def add_scenery(spec: mujoco.MjSpec, terrain_geom: str = "terrain") -> None:
    """Add the sky, the ground's checker material (on ``terrain_geom`` when present), a
    visual-only floor around a heightfield and the render settings to ``spec`` (before
    ``spec.compile()``). The vehicle's own light casts the shadows (a second shadow-casting
    light doubled the render time on software EGL)."""
    spec.add_texture(
        name="hylos_sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=list(SKY_RGB[0]),
        rgb2=list(SKY_RGB[1]),
        width=512,
        height=3072,
    )
    spec.add_texture(
        name="hylos_checker",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=list(GROUND_RGB[0]),
        rgb2=list(GROUND_RGB[1]),
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.35, 0.33, 0.29],
        width=256,
        height=256,
    )
    hfields = {h.name: h for h in spec.hfields}
    for g in spec.geoms:
        if g.name != terrain_geom:
            continue
        g.rgba = [1.0, 1.0, 1.0, 1.0]  # the material's colours
        if g.type == mujoco.mjtGeom.mjGEOM_HFIELD and g.hfieldname in hfields:
            # a heightfield's texture spans the whole grid once per repeat
            rx, ry = hfields[g.hfieldname].size[:2]
            g.material = _checker_material(
                spec, GROUND_MATERIAL, (rx / CHECKER_CELL, ry / CHECKER_CELL), uniform=False
            )
            g.castshadow = False  # no shadow acne on its many small triangles
            # the world around it: a visual-only floor just below its lowest node
            floor = spec.worldbody.add_geom(
                name="hylos_floor",
                type=mujoco.mjtGeom.mjGEOM_PLANE,
                size=[0.0, 0.0, 1.0],
                pos=[g.pos[0], g.pos[1], g.pos[2] - FLOOR_DROP],
            )
            floor.contype = floor.conaffinity = 0
            floor.group = 2  # visual only; hylos.sim.mujoco.terrain.mujoco_ground_height skips it
            floor.material = _checker_material(
                spec, "hylos_floor", (1.0 / (2 * CHECKER_CELL),) * 2, uniform=True, dim=0.8
            )
            floor.rgba = [1.0, 1.0, 1.0, 1.0]
        else:
            g.material = _checker_material(
                spec, GROUND_MATERIAL, (1.0 / (2 * CHECKER_CELL),) * 2, uniform=True
            )
    vis = spec.visual
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.4, 0.4, 0.4]
    vis.quality.shadowsize = SHADOW_SIZE


def set_clip_planes(model: mujoco.MjModel) -> None:
    """Near and far clip planes of ``model`` in metres (:data:`NEAR_CLIP`, :data:`FAR_CLIP`):
    MuJoCo scales ``visual.map.znear / zfar`` by the model extent."""
    extent = max(float(model.stat.extent), 1e-6)
    model.vis.map.znear = NEAR_CLIP / extent
    model.vis.map.zfar = FAR_CLIP / extent
