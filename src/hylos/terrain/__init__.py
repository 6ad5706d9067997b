"""Terrains: the height/normal interface, planes, profiles, heightfields and heightmap files."""

from hylos._lazy import lazy_exports

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "Terrain": ("hylos.terrain.base", "Terrain"),
    "normal_from_gradient": ("hylos.terrain.base", "normal_from_gradient"),
    "ASYMMETRIC_BUMPS": ("hylos.terrain.generators", "ASYMMETRIC_BUMPS"),
    "UNDULATIONS": ("hylos.terrain.generators", "UNDULATIONS"),
    "UNDULATIONS_BUDGET": ("hylos.terrain.generators", "UNDULATIONS_BUDGET"),
    "HeightfieldTerrain": ("hylos.terrain.heightfield", "HeightfieldTerrain"),
    "asymmetric_irregular": ("hylos.terrain.generators", "asymmetric_irregular"),
    "asymmetric_undulations": ("hylos.terrain.generators", "asymmetric_undulations"),
    "random_rough": ("hylos.terrain.generators", "random_rough"),
    "undulation_profiles": ("hylos.terrain.generators", "undulation_profiles"),
    "with_hole": ("hylos.terrain.generators", "with_hole"),
    "load_heightmap": ("hylos.terrain.heightmap_io", "load_heightmap"),
    "save_heightmap": ("hylos.terrain.heightmap_io", "save_heightmap"),
    "PlaneTerrain": ("hylos.terrain.plane", "PlaneTerrain"),
    "TWO_SLOPES_DEFAULTS": ("hylos.terrain.profile", "TWO_SLOPES_DEFAULTS"),
    "ProfileTerrain": ("hylos.terrain.profile", "ProfileTerrain"),
    "two_slopes": ("hylos.terrain.profile", "two_slopes"),
}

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
