"""Postures: placing a vehicle on a terrain, nominal / sub-optimal / optimal postures."""

from hylos.posture.placement import GAP_TOLERANCE, Pose, attitude_on_normal, place_on_terrain

__all__ = ["GAP_TOLERANCE", "Pose", "attitude_on_normal", "place_on_terrain"]
