"""Terrains: the height/normal interface, planes, profiles, heightfields and heightmap files."""

from hylos.terrain.base import Terrain, normal_from_gradient
from hylos.terrain.heightfield import (
    ASYMMETRIC_BUMPS,
    UNDULATIONS,
    UNDULATIONS_BUDGET,
    HeightfieldTerrain,
    asymmetric_irregular,
    asymmetric_undulations,
    random_rough,
    undulation_profiles,
    with_hole,
)
from hylos.terrain.heightmap_io import load_heightmap, save_heightmap
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import TWO_SLOPES_DEFAULTS, ProfileTerrain, two_slopes

__all__ = [
    "ASYMMETRIC_BUMPS",
    "UNDULATIONS",
    "UNDULATIONS_BUDGET",
    "TWO_SLOPES_DEFAULTS",
    "HeightfieldTerrain",
    "PlaneTerrain",
    "ProfileTerrain",
    "Terrain",
    "asymmetric_irregular",
    "asymmetric_undulations",
    "load_heightmap",
    "normal_from_gradient",
    "random_rough",
    "save_heightmap",
    "two_slopes",
    "undulation_profiles",
    "with_hole",
]
