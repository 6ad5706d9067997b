"""Analytic profile terrains: a height profile h(s) along one horizontal direction.

A :class:`ProfileTerrain` is the ruled surface ``z = h(s)``, ``s = (x, y) . d`` with ``d`` the
unit horizontal *profile direction* (azimuth from world +x, counter-clockwise); the height does
not vary across ``d``. The profile is piecewise linear in ``s`` (breakpoints ``s_k``, slopes
``m_k = dh/ds``) with every corner replaced by a parabolic blend of half-width ``b_k``: over
``[s_k - b_k, s_k + b_k]`` the slope ``h'`` changes linearly from ``m_{k-1}`` to ``m_k``. So h is
C1 and the normal is continuous (the blend is the second-order approximation of a circular
fillet of radius ``2 b_k / |m_k - m_{k-1}|``)::

    h(s)  = h_0 + m_0 s + sum_k (m_k - m_{k-1}) R_k(s)
    R_k   = 0 (s < s_k - b_k),  (s - s_k + b_k)^2 / (4 b_k) (in the blend),  s - s_k (after)
    h'(s) = m_0 + sum_k (m_k - m_{k-1}) clip((s - s_k + b_k) / (2 b_k), 0, 1)
    n     = (-h' d_x, -h' d_y, 1) / sqrt(1 + h'^2)

:func:`two_slopes` builds the terrain of the paper's first experiment (Figs. 13-14).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.terrain.base import MAX_AZIMUTH, MAX_COORDINATE, Terrain

#: The fixed geometry of :func:`two_slopes` (keep these fixed so results stay comparable).
TWO_SLOPES_DEFAULTS = {
    "first_deg": 18.0,
    "second_deg": 34.0,
    "run_up": 0.6,
    "length_1": 1.5,
    "length_2": 1.5,
    "blend": 0.15,
}


class ProfileTerrain(Terrain):
    """Piecewise-linear height profile with parabolic blends, along a horizontal direction.

    Parameters
    ----------
    breakpoints : (K,) increasing profile coordinates s_k [m] of the corners.
    slopes : (K + 1,) slopes dh/ds of the K + 1 linear pieces (before s_1, ..., after s_K)
        [m/m, i.e. tan of the signed inclination; negative descends along +s].
    blend : half-width b_k of the blend at every corner [m], one number or (K,); blends must
        not overlap (``s_k + b_k <= s_{k+1} - b_{k+1}``). 0 gives sharp corners.
    azimuth : direction d of the profile axis, from world +x counter-clockwise [rad].
    h0 : height at s = 0 [m].
    name : label for logs.
    """

    def __init__(
        self,
        breakpoints: Sequence[float],
        slopes: Sequence[float],
        blend: float | Sequence[float] = 0.0,
        azimuth: float = 0.0,
        h0: float = 0.0,
        name: str = "profile",
    ) -> None:
        try:
            s = np.atleast_1d(np.asarray(breakpoints, dtype=float))
            m = np.atleast_1d(np.asarray(slopes, dtype=float))
            b = np.asarray(blend, dtype=float)
            azimuth, h0 = float(azimuth), float(h0)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"profile terrain: breakpoints {breakpoints!r}, slopes {slopes!r}, blend "
                f"{blend!r}, azimuth {azimuth!r}, h0 {h0!r}: need numbers (lists of numbers "
                "for breakpoints and slopes)"
            ) from None
        if s.ndim != 1 or m.ndim != 1 or m.size != s.size + 1:
            raise InvalidParameterError(
                f"profile terrain: {s.size} breakpoints need {s.size + 1} slopes, got {m.size}"
            )
        if b.ndim > 1 or b.size not in (1, s.size):
            raise InvalidParameterError(
                f"profile terrain: blend needs one number or one per breakpoint ({s.size})"
            )
        b = np.broadcast_to(b, s.shape).copy()
        for label, arr in (("breakpoints", s), ("slopes", m), ("blend", b)):
            if not np.all(np.isfinite(arr)):
                raise InvalidParameterError(f"profile terrain {label} must be finite numbers")
        for label, arr in (("breakpoints", s), ("blend", b), ("h0", h0)):
            if np.any(np.abs(arr) > MAX_COORDINATE):
                raise InvalidParameterError(
                    f"profile terrain {label} must be within +-{MAX_COORDINATE:g} m"
                )
        if not (math.isfinite(azimuth) and abs(azimuth) <= MAX_AZIMUTH):
            raise InvalidParameterError(
                f"profile terrain azimuth = {azimuth!r} rad: need a finite angle within +-20 pi"
            )
        if not math.isfinite(h0):
            raise InvalidParameterError(f"profile terrain h0 = {h0!r} is not finite")
        if np.any(np.diff(s) <= 0):
            raise InvalidParameterError("profile terrain breakpoints must be strictly increasing")
        if np.any(b < 0):
            raise InvalidParameterError("profile terrain blend half-widths must be >= 0 m")
        if np.any(s[:-1] + b[:-1] > s[1:] - b[1:] + 1e-12):
            raise InvalidParameterError(
                "profile terrain blends overlap: need s_k + b_k <= s_(k+1) - b_(k+1); use smaller "
                "blends or longer pieces"
            )
        if np.any(np.abs(np.arctan(m)) >= math.radians(89.0)):
            raise InvalidParameterError("profile terrain slopes must be below 89 deg")
        self.breakpoints = s
        self.slopes = m
        self.blend = b
        self.azimuth = float(azimuth)
        self.h0 = float(h0)
        self.name = name
        self._d = np.array([math.cos(azimuth), math.sin(azimuth)])
        self._dm = np.diff(m)
        # constants of profile_height / profile_slope (computed once: a query is many small
        # array operations, an interpreted run makes ~18,000 of them)
        self._blended = b > 0
        self._quad = 4 * np.where(self._blended, b, 1.0)  # 4 b (1 where b = 0)
        self._width = np.where(self._blended, 2 * b, 1.0)  # 2 b (1 where b = 0)
        self._end = s + b
        for arr in (self.breakpoints, self.slopes, self.blend, self._d, self._dm):
            arr.setflags(write=False)

    # --- the profile ------------------------------------------------------------------------
    def profile_coordinate(self, xy: npt.ArrayLike) -> np.ndarray:
        """s = (x, y) . d [m], shape (...)."""
        return self._xy(xy) @ self._d

    def profile_height(self, s: npt.ArrayLike) -> np.ndarray:
        """h(s) [m]."""
        s = np.asarray(s, dtype=float)[..., None]
        k, b = self.breakpoints, self.blend
        u = s - k + b
        inside = np.where(self._blended, u * u / self._quad, 0.0)
        ramp = np.where(u <= 0, 0.0, np.where(s >= self._end, s - k, inside))
        return self.h0 + self.slopes[0] * s[..., 0] + ramp @ self._dm

    def profile_slope(self, s: npt.ArrayLike) -> np.ndarray:
        """h'(s) = dh/ds, shape (...)."""
        s = np.asarray(s, dtype=float)[..., None]
        k, b = self.breakpoints, self.blend
        ramp = ((s - k + b) / self._width).clip(0.0, 1.0)
        frac = np.where(self._blended, ramp, (s >= k).astype(float))
        return self.slopes[0] + frac @ self._dm

    # --- the Terrain interface --------------------------------------------------------------
    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        return self.profile_height(self.profile_coordinate(xy))

    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        g = self.profile_slope(self.profile_coordinate(xy))
        inv = 1.0 / np.sqrt(1.0 + g * g)
        out = np.empty(g.shape + (3,))
        out[..., 0] = -g * self._d[0] * inv
        out[..., 1] = -g * self._d[1] * inv
        out[..., 2] = inv
        return out

    def inclination(self, xy: npt.ArrayLike) -> np.ndarray:
        """Local slope angle eta_s = atan|h'| [rad] at (x, y)."""
        return np.arctan(np.abs(self.profile_slope(self.profile_coordinate(xy))))

    def describe(self) -> dict:
        return {
            "type": "profile",
            "name": self.name,
            "breakpoints_m": self.breakpoints.tolist(),
            "slopes_deg": np.degrees(np.arctan(self.slopes)).tolist(),
            "blend_m": self.blend.tolist(),
            "azimuth_deg": math.degrees(self.azimuth),
            "h0_m": self.h0,
        }


def two_slopes(
    first_deg: float = TWO_SLOPES_DEFAULTS["first_deg"],
    second_deg: float = TWO_SLOPES_DEFAULTS["second_deg"],
    *,
    run_up: float = TWO_SLOPES_DEFAULTS["run_up"],
    length_1: float = TWO_SLOPES_DEFAULTS["length_1"],
    length_2: float = TWO_SLOPES_DEFAULTS["length_2"],
    blend: float = TWO_SLOPES_DEFAULTS["blend"],
) -> ProfileTerrain:
    """The two successive slopes of the paper's first experiment (Fig. 13), our fixed geometry.

    The profile axis is world +x and the ground *descends* along it (as
    :func:`hylos.analysis.slope_terrain`), so a vehicle with yaw theta_s has heading theta_s in
    the sense of Fig. 7 / Eq. (29) on each slope (theta_s = 0 faces downhill; positive pitch is
    nose-down, positive roll left side up). From s = 0 [m] along +x:

    - flat run-up from -inf to ``run_up`` (0.6 m);
    - slope 1 of ``first_deg`` (18 deg) over ``length_1`` (1.5 m, horizontal);
    - slope 2 of ``second_deg`` (34 deg) over ``length_2`` (1.5 m, horizontal);
    - flat run-out to +inf;

    every corner blended over +-``blend`` (0.15 m). Heights: 0 on the run-up, about -0.49 m at
    the end of slope 1 and -1.50 m on the run-out. The pieces are long enough (1.5 m) for the
    0.6 m x 0.3 m Hylos at heading 38 deg (0.66 m along s) to stand fully on each slope.
    """
    for label, value in (("first_deg", first_deg), ("second_deg", second_deg)):
        if not (math.isfinite(value) and 0.0 <= value < 80.0):
            raise InvalidParameterError(f"two_slopes {label} = {value!r}: need [0, 80) deg")
    for label, value in (("length_1", length_1), ("length_2", length_2), ("run_up", run_up)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"two_slopes {label} = {value!r} m: must be > 0")
    m1, m2 = -math.tan(math.radians(first_deg)), -math.tan(math.radians(second_deg))
    k = [run_up, run_up + length_1, run_up + length_1 + length_2]
    return ProfileTerrain(
        breakpoints=k,
        slopes=[0.0, m1, m2, 0.0],
        blend=blend,
        azimuth=0.0,
        name=f"two slopes {first_deg:g} then {second_deg:g} deg",
    )
