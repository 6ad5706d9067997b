"""The classical tip-over margins beside the force-angle one: static and energy stability margins.

Both use the same tip-over axes as Eq. (10): axis i joins consecutive contacts
P_i -> P_i+1 of the vehicle's support cycle (counter-clockwise seen from above). Both are
defined for gravity alone: ``up = -f_r / |f_r|`` is the upward vertical and ``|f_r| = m g``
the weight (f_r the net applied force, no contact forces). Any frame works (world usually).

Static stability margin (McGhee & Frank 1968; on slopes, the projection along gravity of
Messuri & Klein 1985): project the COM c and the contacts along gravity onto a horizontal plane;
``d_i`` is the signed distance from the projected COM to the projected axis line, > 0 when the
COM lies on the support polygon's side, so ``S = min_i d_i`` [m]. Equivalently d_i is the
signed distance of c from the vertical plane that contains axis i.

Energy stability margin (Messuri & Klein 1985): the work needed to rotate the vehicle about axis
i until the COM lies in the vertical plane through the axis (the top of the circle the COM
describes about the axis). With ``r_i`` the perpendicular from the axis to c and ``psi_i`` the
axis' inclination from the horizontal::

    h_i = |r_i| cos(psi_i) - r_i . up          height the COM must rise [m]
    E_i = m g h_i                                [J]

``E = min_i E_i``; the normalised energy margin ``h = E / (m g) = min_i h_i`` [m] is Hirose's
NESM. Sign convention (ours, as m_s < 0 in Eq. 10): h_i and E_i take the sign of d_i, so a
negative value means the COM is already beyond that axis (it tips) and its magnitude is the
rise back to the tipping point. All three are 0 exactly where the force-angle theta_i is 0.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.geometry.rotations import cross

#: margins other than the force-angle family, with the unit of their values
MARGIN_UNITS = {"static": "m", "energy": "J", "energy-normalised": "m"}


def _axes(contact_points: npt.ArrayLike, support_cycle: tuple[int, ...]):
    P = np.asarray(contact_points, dtype=float)
    idx = np.asarray(support_cycle)
    p0 = P[..., idx, :]
    p1 = P[..., np.roll(idx, -1), :]
    length = np.linalg.norm(p1 - p0, axis=-1, keepdims=True)
    if np.any(length <= 0):
        raise InvalidParameterError(
            "two consecutive contacts of the support cycle coincide: a tip-over axis has no "
            "direction"
        )
    return p0, (p1 - p0) / length


def _up(net_force: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(net_force, dtype=float)
    weight = np.linalg.norm(f, axis=-1)
    if np.any(~np.isfinite(weight) | (weight <= 0)):
        raise InvalidParameterError(
            "the net applied force is zero or not finite: the static and energy margins need "
            "gravity (weight m g > 0) to define the vertical"
        )
    return -f / weight[..., None], weight


def static_margins(
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
) -> np.ndarray:
    """Signed distance d_i [m] of the COM's projection along gravity to each tip-over axis,
    shape (..., n_axes); > 0 on the support side (see the module docstring).

    Parameters
    ----------
    contact_points : (..., n, 3) [m]; com : (..., 3) [m]; net_force : (..., 3) [N], the weight
        (its direction is the vertical); all in one frame. support_cycle : leg indices,
        counter-clockwise seen from above.
    """
    p0, a = _axes(contact_points, support_cycle)
    up, _ = _up(net_force)
    up = up[..., None, :]
    # horizontal unit vector perpendicular to the axis, pointing into the support polygon
    # (a counter-clockwise cycle has its interior on the left: up x a)
    inward = cross(up, a)
    inward = inward / np.linalg.norm(inward, axis=-1, keepdims=True)
    rel = np.asarray(com, dtype=float)[..., None, :] - p0
    return np.sum(rel * inward, axis=-1)


def energy_heights(
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
) -> np.ndarray:
    """Signed rise h_i [m] of the COM to tip over each axis (Messuri & Klein), (..., n_axes):
    ``h_i = |r_i| cos(psi_i) - r_i . up`` with the sign of the static distance d_i."""
    p0, a = _axes(contact_points, support_cycle)
    up, _ = _up(net_force)
    up = up[..., None, :]
    rel = np.asarray(com, dtype=float)[..., None, :] - p0
    r = rel - np.sum(rel * a, axis=-1, keepdims=True) * a  # axis -> COM, perpendicular
    up_along = np.sum(up * a, axis=-1)
    cos_psi = np.sqrt(np.clip(1.0 - up_along**2, 0.0, 1.0))  # inclination psi of the axis
    rise = np.linalg.norm(r, axis=-1) * cos_psi - np.sum(r * up, axis=-1)
    rise = np.maximum(rise, 0.0)  # >= 0 up to rounding: the top of the circle is its maximum
    d = static_margins(contact_points, com, net_force, support_cycle)
    return np.where(d >= 0, rise, -rise)


def energy_margins(
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
) -> np.ndarray:
    """Energy E_i = m g h_i [J] to tip over each axis (Messuri & Klein), (..., n_axes); m g is
    ``|net_force|``."""
    _, weight = _up(net_force)
    return weight[..., None] * energy_heights(contact_points, com, net_force, support_cycle)


def axis_margins(
    method: str,
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
) -> np.ndarray:
    """Per-axis margins of ``method`` ("static" [m], "energy" [J], "energy-normalised" [m])."""
    if method == "static":
        return static_margins(contact_points, com, net_force, support_cycle)
    if method == "energy":
        return energy_margins(contact_points, com, net_force, support_cycle)
    if method == "energy-normalised":
        return energy_heights(contact_points, com, net_force, support_cycle)
    raise InvalidParameterError(
        f"margin {method!r} unknown here; choose one of {', '.join(MARGIN_UNITS)}"
    )


def classical_margins(
    contact_points: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    support_cycle: tuple[int, ...],
) -> dict[str, np.ndarray]:
    """The static and energy margins of every axis and their minima, for a log.

    Returns ``axis_static_margin`` (..., n_axes) [m] (the d_i of :func:`static_margins`),
    ``axis_energy_margin`` (..., n_axes) [J] (the E_i of :func:`energy_margins`),
    ``static_margin`` (...) [m] = min_i d_i and ``energy_margin`` (...) [J] = min_i E_i.
    """
    d = static_margins(contact_points, com, net_force, support_cycle)
    e = energy_margins(contact_points, com, net_force, support_cycle)
    return {
        "axis_static_margin": d,
        "axis_energy_margin": e,
        "static_margin": np.min(d, axis=-1),
        "energy_margin": np.min(e, axis=-1),
    }
