"""How far the controller's contact normals are from the truth, for every normals mode.

The controller acts on the normals it estimates (the paper's average plane, the rolling
estimator, or the terrain's own with ``normals = "known"``). The engines know the truth: the
terrain normal below each wheel (the kinematic engine's contacts, the MuJoCo engine's terrain
under the wheel centres). :class:`NormalErrorMeter` accumulates the angle between the two at
every control tick, for the wheels on the ground; ``summary.json`` reports
``normal_error_mean_deg`` and ``normal_error_max_deg``.
"""

from __future__ import annotations

import math

import numpy as np


def normal_angles_deg(used: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Angles [deg] between unit-normalised rows of ``used`` and ``truth`` (..., 3)."""
    u = np.asarray(used, dtype=float)
    t = np.asarray(truth, dtype=float)
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-300)
    t = t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-300)
    return np.degrees(np.arccos(np.clip(np.sum(u * t, axis=-1), -1.0, 1.0)))


class NormalErrorMeter:
    """Mean and max angle between used and true normals over the ticks it is given."""

    def __init__(self) -> None:
        self.total = 0.0
        self.count = 0
        self.largest = 0.0

    def add(self, used, truth, on_ground=None) -> None:
        """One tick: ``used`` and ``truth`` (..., n, 3) in one frame; ``on_ground`` (..., n)
        bool selects the wheels that count (all when None). Non-finite rows are skipped."""
        angles = normal_angles_deg(used, truth)
        keep = np.isfinite(angles)
        if on_ground is not None:
            keep &= np.broadcast_to(np.asarray(on_ground, dtype=bool), angles.shape)
        if not keep.any():
            return
        a = angles[keep]
        self.total += float(a.sum())
        self.count += int(a.size)
        self.largest = max(self.largest, float(a.max()))

    def result(self) -> dict[str, float | int | None]:
        """``normal_error_mean_deg``, ``normal_error_max_deg`` (None without a sample) and the
        number of wheel-ticks ``normal_error_samples``."""
        if self.count == 0:
            return {
                "normal_error_mean_deg": None,
                "normal_error_max_deg": None,
                "normal_error_samples": 0,
            }
        mean = self.total / self.count
        return {
            "normal_error_mean_deg": mean if math.isfinite(mean) else None,
            "normal_error_max_deg": self.largest,
            "normal_error_samples": self.count,
        }


class BatchNormalErrors:
    """One :class:`NormalErrorMeter` per run of a batch (runs in lockstep)."""

    def __init__(self, runs: int) -> None:
        self.meters = [NormalErrorMeter() for _ in range(runs)]

    def add(self, used, truth, on_ground=None) -> None:
        """``used``, ``truth`` (B, n, 3) (or (n, 3) for one run); ``on_ground`` (B, n)."""
        used = np.asarray(used, dtype=float)
        truth = np.asarray(truth, dtype=float)
        B = len(self.meters)
        used = np.broadcast_to(used, (B,) + used.shape[-2:])
        truth = np.broadcast_to(truth, (B,) + truth.shape[-2:])
        mask = None if on_ground is None else np.broadcast_to(on_ground, (B, used.shape[1]))
        for b, meter in enumerate(self.meters):
            meter.add(used[b], truth[b], None if mask is None else mask[b])

    @property
    def empty(self) -> bool:
        return all(m.count == 0 for m in self.meters)
