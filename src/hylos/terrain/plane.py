"""A planar terrain with slope angle eta_s (Fig. 7)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.terrain.base import MAX_AZIMUTH, MAX_COORDINATE, Terrain


class PlaneTerrain(Terrain):
    """The plane through (0, 0, z0) descending at ``slope`` [rad] towards ``downhill_azimuth``.

    ``downhill_azimuth`` [rad] is the world-frame direction (from +x, counter-clockwise) of the
    line of maximum slope, pointing downhill. A vehicle whose yaw equals
    ``downhill_azimuth + theta_s`` has heading theta_s in the sense of Fig. 7 / Eq. (29):
    theta_s = 0 faces straight downhill (positive, nose-down pitch in REP-103), theta_s = pi/2
    has the vehicle's left side uphill (positive roll).
    """

    planar = True

    def __init__(self, slope: float = 0.0, downhill_azimuth: float = 0.0, z0: float = 0.0) -> None:
        for label, value in (("slope", slope), ("downhill_azimuth", downhill_azimuth), ("z0", z0)):
            if not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
                raise InvalidParameterError(f"plane {label} = {value!r}: need a finite number")
        if abs(z0) > MAX_COORDINATE or abs(downhill_azimuth) > MAX_AZIMUTH:
            raise InvalidParameterError(
                f"plane z0 = {z0!r} m, downhill_azimuth = {downhill_azimuth!r} rad: need |z0| <= "
                f"{MAX_COORDINATE:g} m and |azimuth| <= 20 pi (ten turns)"
            )
        if not 0.0 <= slope < math.pi / 2:
            raise InvalidParameterError(
                f"slope = {math.degrees(slope):.3g} deg: a terrain slope must be in [0, 90) deg"
            )
        self.slope = float(slope)
        self.downhill_azimuth = float(downhill_azimuth)
        self.z0 = float(z0)
        self.name = f"plane {math.degrees(slope):.1f} deg"
        d = np.array([math.cos(downhill_azimuth), math.sin(downhill_azimuth)])
        self._gradient = -math.tan(slope) * d  # dh/dxy
        self._normal = np.array([math.sin(slope) * d[0], math.sin(slope) * d[1], math.cos(slope)])

    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        p = self._xy(xy)
        return self.z0 + p @ self._gradient

    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        p = self._xy(xy)
        out = np.empty(p.shape[:-1] + (3,))  # the normal at every point (a copy)
        out[...] = self._normal
        return out

    def describe(self) -> dict:
        return {
            "type": "plane",
            "slope_deg": math.degrees(self.slope),
            "downhill_azimuth_deg": math.degrees(self.downhill_azimuth),
            "z0": self.z0,
        }
