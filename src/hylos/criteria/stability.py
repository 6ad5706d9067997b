"""Tip-over stability: the force-angle measure, Eq. (10).

Default (``method="force-angle"``): Papadopoulos & Rey [19]. For each tip-over axis a_i joining
consecutive contacts P_i -> P_i+1 (counter-clockwise seen from above), with c the centre of mass,
f_r the net applied force and n_r the net applied moment about c::

    l_i  = (I - a a^t)(P_i+1 - c)                   perpendicular from c to the axis
    f_i* = (I - a a^t) f_r + (l_i/|l_i| x a a^t n_r)/|l_i|
    theta_i = s_i * angle(f_i*, l_i),  s_i = +1 if (l_i x f_i*).a_i > 0 (restoring) else -1

``method="axis-centre"`` follows the paper's wording (Section 3.1): h_i joins c to the *centre*
of each axis and theta_i is the angle between h_i and f_r, signed the same way (paper
slip 5). The margin is m_s = min_i theta_i (Eq. 10); m_s < 0 means tip-over.

:data:`STABILITY_METHODS` is the registry of every margin hylos computes: the two angles above
(:data:`ANGLE_METHODS`, the ones Phi of Eq. 12 can use) and the static and energy margins of
:mod:`hylos.criteria.margins` (metres, joules); :func:`margin_unit` names each one's unit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.criteria.margins import MARGIN_UNITS
from hylos.errors import InvalidParameterError
from hylos.geometry.rotations import cross

#: the angle margins (theta_i [rad]); Phi (Eq. 12) takes one of these
ANGLE_METHODS = ("force-angle", "axis-centre")
#: every stability margin: the angles, then the static [m], energy [J] and normalised energy [m]
STABILITY_METHODS = ANGLE_METHODS + tuple(MARGIN_UNITS)


def margin_unit(method: str) -> str:
    """Unit of the margin ``method`` reports: "rad", "m" or "J"."""
    if method in ANGLE_METHODS:
        return "rad"
    if method in MARGIN_UNITS:
        return MARGIN_UNITS[method]
    raise InvalidParameterError(
        f"stability method {method!r} unknown; choose one of {', '.join(STABILITY_METHODS)}"
    )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between vectors, robust near 0 and pi."""
    sine = np.linalg.norm(cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(sine, dot)


def tipover_angles(
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
    net_moment: npt.ArrayLike | None = None,
    method: str = "force-angle",
) -> np.ndarray:
    """Stability angle theta_i of each tip-over axis [rad], shape (..., n_axes).

    Parameters
    ----------
    contact_points : (..., n, 3) in any frame (world usually).
    com : (..., 3) centre of mass, same frame.
    net_force : (..., 3) applied force (gravity + external, no contact forces), same frame.
    support_cycle : leg indices counter-clockwise seen from above (the frame's +z); axis i
        joins support_cycle[i] -> support_cycle[i+1].
    net_moment : (..., 3) applied moment about the COM, or None.
    method : "force-angle" (Papadopoulos & Rey, default) or "axis-centre" (paper's wording).
    """
    if method not in ANGLE_METHODS:
        hint = (
            " (the static and energy margins are not angles: hylos.criteria.margins)"
            if method in MARGIN_UNITS
            else ""
        )
        raise InvalidParameterError(
            f"stability method {method!r} is not a tip-over angle; choose one of "
            f"{', '.join(ANGLE_METHODS)}{hint}"
        )
    P = np.asarray(contact_points, dtype=float)
    c = np.asarray(com, dtype=float)[..., None, :]
    f = np.asarray(net_force, dtype=float)[..., None, :]
    idx = np.asarray(support_cycle)
    p0 = P[..., idx, :]
    p1 = P[..., np.roll(idx, -1), :]
    a = _unit(p1 - p0)
    if method == "axis-centre":
        h = 0.5 * (p0 + p1) - c
        theta = _angle(h, np.broadcast_to(f, h.shape))
        sign = np.where(np.sum(cross(h, f) * a, axis=-1) > 0, 1.0, -1.0)
        return sign * theta
    rel = p1 - c
    lvec = rel - np.sum(rel * a, axis=-1, keepdims=True) * a
    f_perp = f - np.sum(f * a, axis=-1, keepdims=True) * a
    if net_moment is not None:
        nm = np.asarray(net_moment, dtype=float)[..., None, :]
        n_axis = np.sum(nm * a, axis=-1, keepdims=True) * a
        lnorm = np.linalg.norm(lvec, axis=-1, keepdims=True)
        f_perp = f_perp + cross(lvec / lnorm, n_axis) / lnorm
    theta = _angle(f_perp, lvec)
    sign = np.where(np.sum(cross(lvec, f_perp) * a, axis=-1) > 0, 1.0, -1.0)
    return sign * theta


def stability_margin(theta: npt.ArrayLike) -> np.ndarray:
    """m_s = min_i theta_i, Eq. (10) [rad]."""
    return np.min(np.asarray(theta, dtype=float), axis=-1)
