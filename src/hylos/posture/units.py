"""Joint types and units for the posture tools: hinges in rad (shown in deg), slides in m.

:class:`JointMargin` is the distance kept from the posture-joint limits, one value per joint
type. The joint types come from the vehicle (``Vehicle.joint_types``, else the kinematic
chain's ``joint_is_slide`` at the nominal configuration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hylos.errors import InvalidParameterError
from hylos.model.vehicle import POSTURE, Vehicle


def joint_is_slide(vehicle: Vehicle) -> np.ndarray:
    """(n_legs, n_joints) bool: True for prismatic (slide) joints, False for hinges."""
    types = getattr(vehicle, "joint_types", None)  # the model's own joint types, if exposed
    if types is not None and not callable(types):
        return np.asarray(types) == "slide"
    return np.asarray(vehicle.chain(vehicle.q_nominal).joint_is_slide, dtype=bool)


def joint_value_text(value: float, slide: bool, digits: int | None = None) -> str:
    """A joint value with its unit: ``"-0.080 m"`` for a slide, ``"-4.6 deg"`` for a hinge."""
    if slide:
        return f"{value:.{3 if digits is None else digits}f} m"
    return f"{math.degrees(value):.{1 if digits is None else digits}f} deg"


def _margin_value(label: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not (
        isinstance(value, (int, float)) and math.isfinite(value) and value >= 0
    ):
        raise InvalidParameterError(f"joint_margin {label} = {value!r}: need a finite {unit} >= 0")
    return float(value)


@dataclass(frozen=True)
class JointMargin:
    """How far inside its limits a posture joint is kept: ``hinge`` [rad], ``slide`` [m]."""

    hinge: float = 0.0
    slide: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hinge", _margin_value("hinge", self.hinge, "angle [rad]"))
        object.__setattr__(self, "slide", _margin_value("slide", self.slide, "length [m]"))

    @classmethod
    def of(cls, value: object) -> JointMargin:
        """A JointMargin from itself, a number (hinges [rad]; slides 0), a (hinge, slide) pair
        or a mapping {"hinge": rad, "slide": m}; anything else: InvalidParameterError."""
        if isinstance(value, JointMargin):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {"hinge", "slide"}
            if unknown:
                raise InvalidParameterError(
                    f"joint_margin keys {sorted(unknown)} unknown; use 'hinge' [rad], 'slide' [m]"
                )
            return cls(**value)
        if isinstance(value, (tuple, list)):
            if len(value) != 2:
                raise InvalidParameterError(
                    f"joint_margin = {value!r}: need (hinge [rad], slide [m])"
                )
            return cls(value[0], value[1])
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameterError(
                f"joint_margin = {value!r}: need a number (hinges [rad]), (hinge [rad], "
                "slide [m]) or JointMargin(hinge=..., slide=...)"
            )
        return cls(hinge=value)

    def per_joint(self, vehicle: Vehicle) -> np.ndarray:
        """(n_legs, n_joints) the margin of each joint slot in its unit [rad or m]."""
        return np.where(joint_is_slide(vehicle), self.slide, self.hinge)

    def check(self, vehicle: Vehicle) -> None:
        """Each margin must be less than half of the narrowest finite range of its joint type."""
        free = vehicle.role_mask(POSTURE)
        slide = joint_is_slide(vehicle)
        span = vehicle.q_upper - vehicle.q_lower
        for kind, mask, value, show in (
            ("hinge", free & ~slide, self.hinge, _show_angle),
            ("slide", free & slide, self.slide, _show_length),
        ):
            s = span[mask]
            s = s[np.isfinite(s)]
            if s.size and value >= 0.5 * float(s.min()):
                raise InvalidParameterError(
                    f"joint_margin {kind} = {show(value)} leaves no workspace for "
                    f"{vehicle.name!r}: need less than half the narrowest {kind} posture-joint "
                    f"range ({show(0.5 * float(s.min()))})"
                )


def _show_angle(v: float) -> str:
    return f"{v:.4g} rad ({math.degrees(v):.1f} deg)"


def _show_length(v: float) -> str:
    return f"{v:.4g} m"
