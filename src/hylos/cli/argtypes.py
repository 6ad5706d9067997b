"""argparse types that reject bad values with a message naming the valid range."""

from __future__ import annotations

import argparse
import math


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{what} must be a finite number, got {text!r}")
    return value


def slope_degrees(text: str) -> float:
    """A slope angle in degrees, in [0, 90)."""
    value = _float(text, "slope")
    if not 0.0 <= value < 90.0:
        raise argparse.ArgumentTypeError(f"slope must be in [0, 90) degrees, got {text}")
    return value


def angle_degrees(text: str) -> float:
    """Any finite angle in degrees."""
    return _float(text, "angle")


def nonnegative_float(text: str) -> float:
    value = _float(text, "value")
    if value < 0:
        raise argparse.ArgumentTypeError(f"value must be >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    value = _float(text, "value")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"value must be > 0, got {text}")
    return value


def friction_coefficient(text: str) -> float:
    """A friction coefficient f_s >= 0."""
    value = _float(text, "friction")
    if value < 0:
        raise argparse.ArgumentTypeError(f"friction must be >= 0, got {text}")
    return value


def output_folder(text: str) -> str:
    """An output folder name: not empty (an empty name would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "output folder is empty: give a folder name, e.g. --out out/run1"
        )
    return text
