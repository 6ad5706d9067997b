"""Terrains: the height/normal interface and its implementations."""

from hylos.terrain.base import Terrain, normal_from_gradient
from hylos.terrain.plane import PlaneTerrain

__all__ = ["PlaneTerrain", "Terrain", "normal_from_gradient"]
