"""Rigid-body geometry helpers: rotations, skew matrices, Euler-angle rates (Appendix A)."""

from hylos.geometry.rotations import (
    check_rotation,
    cross,
    euler_rate_matrix,
    platform_to_world,
    rotation_matrix_a1,
    rpy_from_matrix,
    skew,
    skew_paper,
)

__all__ = [
    "check_rotation",
    "cross",
    "euler_rate_matrix",
    "platform_to_world",
    "rotation_matrix_a1",
    "rpy_from_matrix",
    "skew",
    "skew_paper",
]
