"""How far the controller's contact normals are from the truth, for every normals mode.

The controller acts on the normals it estimates (the paper's average plane, the rolling
estimator, or the terrain's own with ``normals = "known"``). The engines know the truth: the
terrain normal at each wheel's contact (the kinematic engine's contacts) and MuJoCo's own
contact normal on each wheel (its collision geom against the ground).
:class:`NormalErrorMeter` accumulates the angle between the two at every control tick, for the
wheels on the ground; ``summary.json`` reports ``normal_error_mean_deg`` and
``normal_error_max_deg``, and, given the wheel axes, the error split into the contact angle in
each wheel's plane and the sideways tilt.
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


def wheel_plane_angles_deg(normals: np.ndarray, wheel_axis: np.ndarray) -> np.ndarray:
    """(..., n, 2) [deg] of each normal against its wheel: the contact angle in the wheel's
    plane (rotation about the wheel axis sigma, what rolling observes) and the sideways tilt
    asin(n . sigma) (rotation out of that plane). ``normals`` and ``wheel_axis`` (..., n, 3) in
    one frame whose z is up (the platform frame)."""
    n = np.asarray(normals, dtype=float)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    s = np.asarray(wheel_axis, dtype=float)
    s = s / np.linalg.norm(s, axis=-1, keepdims=True)
    forward = np.cross(s, [0.0, 0.0, 1.0])  # in the wheel plane, horizontal
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-300)
    up = np.cross(forward, s)  # in the wheel plane, upwards
    in_plane = np.degrees(np.arctan2(np.sum(n * forward, -1), np.sum(n * up, -1)))
    sideways = np.degrees(np.arcsin(np.clip(np.sum(n * s, -1), -1.0, 1.0)))
    return np.stack([in_plane, sideways], axis=-1)


class NormalErrorMeter:
    """Mean and max angle between used and true normals over the ticks it is given; with the
    wheel axes, also the mean error of the contact angle in each wheel's plane and of the
    sideways tilt (:func:`wheel_plane_angles_deg`)."""

    def __init__(self) -> None:
        self.total = 0.0
        self.count = 0
        self.largest = 0.0
        self.split_total = np.zeros(2)  # in-plane, sideways [deg]
        self.split_count = 0

    def add(self, used, truth, on_ground=None, wheel_axis=None) -> None:
        """One tick: ``used`` and ``truth`` (..., n, 3) in one frame; ``on_ground`` (..., n)
        bool selects the wheels that count (all when None); ``wheel_axis`` (..., n, 3) in the
        same frame (z up) splits the error (optional). Non-finite rows are skipped."""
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
        if wheel_axis is not None:
            axis = np.broadcast_to(np.asarray(wheel_axis, dtype=float), np.shape(used))
            diff = np.abs(wheel_plane_angles_deg(used, axis) - wheel_plane_angles_deg(truth, axis))[
                keep
            ]
            ok = np.all(np.isfinite(diff), axis=-1)
            self.split_total += diff[ok].sum(axis=0)
            self.split_count += int(ok.sum())

    def result(self) -> dict[str, float | int | None]:
        """``normal_error_mean_deg``, ``normal_error_max_deg`` (None without a sample) and the
        number of wheel-ticks ``normal_error_samples``."""
        split = self.split_total / self.split_count if self.split_count else (None, None)
        parts = {
            "normal_error_in_plane_mean_deg": None if split[0] is None else float(split[0]),
            "normal_error_sideways_mean_deg": None if split[1] is None else float(split[1]),
        }
        if self.count == 0:
            return {
                "normal_error_mean_deg": None,
                "normal_error_max_deg": None,
                "normal_error_samples": 0,
                **parts,
            }
        mean = self.total / self.count
        return {
            "normal_error_mean_deg": mean if math.isfinite(mean) else None,
            "normal_error_max_deg": self.largest,
            "normal_error_samples": self.count,
            **parts,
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
