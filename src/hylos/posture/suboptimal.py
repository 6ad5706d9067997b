"""The sub-optimal posture on slopes, Section 4.4, Eq. (28).

Balance of the vertical loads is reached when the horizontal projection of the centre of mass
falls on the centroid of the contacts. With a constant gauge this asks for zero roll, and in
the sagittal plane for contacts at horizontal distance x_n (algebraic: + front, - rear) from G.
A contact at (x_i, z_i) in a platform pitched by psi (REP-103: positive is nose-down) lies at
horizontal distance ``x_i cos(psi) + z_i sin(psi)``, hence Eq. (28)::

    x_i = x_n / cos(psi) - z_g tan(psi)

with z_i approximated by z_g (the printed form); ``exact_heights`` uses each contact's own z_i.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G


def suboptimal_wheelbases(
    x_nominal: npt.ArrayLike, z_g: npt.ArrayLike, pitch: npt.ArrayLike
) -> np.ndarray:
    """x_i of Eq. (28): ``x_n / cos(psi) - z_g tan(psi)``; x_nominal (..., n) algebraic [m]."""
    xn = np.asarray(x_nominal, dtype=float)
    psi = np.asarray(pitch, dtype=float)[..., None]
    zg = np.asarray(z_g, dtype=float)[..., None]
    return xn / np.cos(psi) - zg * np.tan(psi)


def suboptimal_posture(x_nominal: npt.ArrayLike, z_g: float, pitch: float = 0.0) -> np.ndarray:
    """The sub-optimal posture vector p (Eq. 15) with roll 0 and wheelbases from Eq. (28).

    Parameters
    ----------
    x_nominal : (n,) algebraic nominal wheelbase of each leg [m] (+x_n front, -x_n rear).
    z_g : ground clearance, mean contact height in the platform frame [m] (negative).
    pitch : platform pitch psi [rad], |psi| < 90 deg.
    """
    for label, value in (("z_g", z_g), ("pitch", pitch)):
        try:
            finite = math.isfinite(float(value))
        except (TypeError, ValueError):
            finite = False
        if not finite:
            raise InvalidParameterError(
                f"sub-optimal posture: {label} = {value!r}: need a finite number"
            )
    if abs(pitch) >= math.pi / 2:
        raise InvalidParameterError(f"pitch = {math.degrees(pitch):.3g} deg: must be within +-90")
    try:
        xn = np.asarray(x_nominal, dtype=float)
    except (TypeError, ValueError):
        xn = np.full(0, np.nan)
    if xn.ndim != 1 or xn.size == 0 or not np.all(np.isfinite(xn)):
        raise InvalidParameterError(
            f"sub-optimal posture: x_nominal = {x_nominal!r}: need a 1-D array of finite "
            "wheelbases [m], one per leg (e.g. [0.3, 0.3, -0.3, -0.3])"
        )
    p = np.zeros(X_FIRST + xn.shape[-1])
    p[ROLL] = 0.0
    p[PITCH] = pitch
    p[Z_G] = z_g
    p[X_FIRST:] = suboptimal_wheelbases(xn, z_g, pitch)
    return p
