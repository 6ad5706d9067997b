"""The terrain interface: height and normal queries, batch-first, world frame (z up)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError

#: [m] largest |coordinate| of a terrain's placement (heights, origins, breakpoints), as
#: hylos.limits.MAX_COORDINATE: beyond it a value is a mistake, not a place.
MAX_COORDINATE = 1.0e5
#: [rad] largest |azimuth| accepted (ten turns, as the analysis headings).
MAX_AZIMUTH = 20 * math.pi


class Terrain(ABC):
    """A terrain surface z = h(x, y) in the world frame.

    Subclasses implement :meth:`height` and :meth:`normal`; both take points of shape (..., 2)
    or (..., 3) (only x and y are used) and return (...,) heights [m] and (..., 3) unit normals.
    """

    name: str = "terrain"
    #: True when the surface is a plane (one contact iteration is then exact).
    planar: bool = False

    @abstractmethod
    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        """Terrain height h(x, y) [m]."""

    @abstractmethod
    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        """Unit upward surface normal at (x, y)."""

    def describe(self) -> dict:
        """JSON-friendly description."""
        return {"type": type(self).__name__, "name": self.name}

    @staticmethod
    def _xy(xy: npt.ArrayLike) -> np.ndarray:
        """The (..., 2) x, y of query points (..., 2|3) [m]; a NaN point gives a NaN result
        (batches may carry masked entries), a wrong shape or type raises
        :class:`~hylos.errors.InvalidParameterError` (a ValueError)."""
        try:
            a = np.asarray(xy, dtype=float)
        except (TypeError, ValueError):
            a = np.empty(0)
        if a.ndim == 0 or a.shape[-1] not in (2, 3):
            raise InvalidParameterError(
                f"terrain query points have shape {a.shape}; expected (..., 2) or (..., 3) "
                "numbers [m]"
            )
        return a[..., :2]


def normal_from_gradient(dh_dx: npt.ArrayLike, dh_dy: npt.ArrayLike) -> np.ndarray:
    """Unit normal (-h_x, -h_y, 1)/norm of a surface z = h(x, y)."""
    gx, gy = np.broadcast_arrays(np.asarray(dh_dx, float), np.asarray(dh_dy, float))
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)
