"""Load balancing on the twist mode: an extension of ours beyond the paper (Section 4.3).

Why. The posture vector p = (roll, pitch, z_g, x_1..n) of Eq. (15) moves the contact heights
only through the three rigid modes of a plane (z_g, roll, pitch). With four or more wheels the
leg-height space has further modes that no platform motion produces; for four legs one, the
*twist* (for Hylos about ``(+1, -1, -1, +1)`` in FL, FR, RL, RR order). The paper's
average-plane normal estimator averages the twist away, so on twisted ground a stiff
four-legged robot rests on a diagonal with one wheel lifted, and Eq. (24) never sees it.

What. With sensed normal wheel loads f (``SensorReading.wheel_forces``, e.g. contact sensors),
the load imbalance is the part of f in the support's null space,
``f_N = P f``, ``P = I - A (A^t A)^-1 A^t``, ``A = [1, x_i, y_i]`` (n x 3, the contacts in the
platform frame): the loads a rigid plane motion cannot change. Each wheel is then asked to
move along its contact normal, relative to the ground, at::

    s_i = k_w n (P f)_i / sum_j f_j        [m/s]   (s_i < 0: push into the ground = extend)

For four wheels P = w w^t / |w|^2 with w the twist mode, so with w scaled to |w|^2 = 4 this is
``s = k_w delta w``, ``delta = (w . f) / sum f`` the diagonal load difference over the total
(+1: all the load on the FL-RR diagonal). The legs of the overloaded diagonal retract and
those of the unloaded one extend until the diagonal loads are equal; the twist mode does not
move the platform (sum_i s_i = 0 and it carries no roll or pitch), so it does not disturb
Eq. (24). With three wheels (or fewer) the null space is empty and s = 0; without force
readings (sum f ~ 0, or none) s = 0.

Loop gain. With a contact stiffness k_c per wheel [N/m], a twist displacement e per wheel
changes delta by about ``4 k_c e / sum f``: the loop rate is ``k_w 4 k_c / sum f`` [1/s] and
with a control period T it is stable for ``k_w 4 k_c T / sum f < 2`` (deadbeat at 1).

Two regimes (``law="two-regime"``, optional). While a wheel is off the ground (its load below
``lift_fraction`` times the mean load) the loop has no stiffness at all: the gain can be large
without any stability concern, and a gain chosen by the rule above (small with stiff contacts)
closes the gap slowly. That regime asks each leg for a fixed normal rate ``k_lift`` along the
null-space direction, ``s = k_lift sqrt(n) P f / |P f|`` (four wheels: ``k_lift sign(delta) w``,
every leg at k_lift), with ``k_lift = max(lifted_gain, k_w)``; with every wheel loaded the
proportional law above applies with k_w (choose it by the stability rule). Optionally
(``integral_time`` T_i > 0, both laws) an integral term ``k_w / T_i int(n P f / sum f) dt``: the
terrain's twist changing at a steady rate (a ramp) needs a steady leg rate that a proportional
law gives only with a steady imbalance (none at all beyond k_w); the integral supplies it
(anti-windup: the term is clamped to ``integral_limit`` per leg).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

#: default twist gain k_w [m/s]: the per-leg normal rate at a fully unbalanced diagonal.
DEFAULT_TWIST_GAIN = 0.01
#: load-balancing laws: the proportional law above, or two regimes (lifted / in contact).
TWIST_LAWS = ("proportional", "two-regime")
#: default law (the proportional one).
DEFAULT_TWIST_LAW = "proportional"
#: default per-leg normal rate [m/s] of the lifted regime of the two-regime law.
DEFAULT_LIFTED_GAIN = 0.03
#: a wheel whose load is below this fraction of the mean load counts as lifted.
DEFAULT_LIFT_FRACTION = 0.05
#: default largest per-leg rate [m/s] of the optional integral term (anti-windup clamp).
DEFAULT_INTEGRAL_LIMIT = 0.02
#: total sensed load [N] below which the loads carry no information (airborne): s = 0.
MIN_TOTAL_LOAD = 1e-6


def support_null_projector(r: npt.ArrayLike) -> np.ndarray:
    """P = I - A (A^t A)^-1 A^t, A = [1, x_i, y_i]: (..., n, n) projector on the leg-height
    combinations no rigid plane motion (z, roll, pitch) produces (the twist for n = 4).

    Parameters
    ----------
    r : (..., n, 3) or (..., n, 2) contact points in the platform frame [m] (x, y used).
    """
    r = np.asarray(r, dtype=float)
    n = r.shape[-2]
    A = np.concatenate([np.ones(r.shape[:-1] + (1,)), r[..., :2]], axis=-1)
    if n <= 3:
        return np.zeros(r.shape[:-2] + (n, n))
    At = np.swapaxes(A, -1, -2)
    return np.eye(n) - A @ np.linalg.solve(At @ A, At)


def twist_mode(r: npt.ArrayLike) -> np.ndarray:
    """The four-wheel twist mode w (..., 4) with |w|^2 = 4 and w_0 > 0 (Hylos: ~(1, -1, -1, 1)).

    The null vector of A^t (A = [1, x_i, y_i]): w_i = (-1)^i det(A without row i).
    """
    r = np.asarray(r, dtype=float)
    A = np.concatenate([np.ones(r.shape[:-1] + (1,)), r[..., :2]], axis=-1)
    minors = np.stack([np.delete(A, i, axis=-2) for i in range(4)], axis=-3)
    w = np.linalg.det(minors) * np.array([1.0, -1.0, 1.0, -1.0])
    w = w * np.where(w[..., :1] < 0, -1.0, 1.0)
    return 2.0 * w / np.linalg.norm(w, axis=-1, keepdims=True)


def twist_rates(
    r: npt.ArrayLike, wheel_forces: npt.ArrayLike, gain: float
) -> tuple[np.ndarray, np.ndarray]:
    """Normal rates s (..., n) [m/s] and the load imbalance (...) of the module docstring.

    Parameters
    ----------
    r : (..., n, 3) contact points, platform frame [m].
    wheel_forces : (..., n) sensed normal loads [N] (negative values are read as 0).
    gain : k_w [m/s].

    Returns
    -------
    s : (..., n) ``k_w n (P f)_i / sum f`` (0 where sum f is ~0 or n <= 3).
    imbalance : (...) ``sqrt(n) |P f| / sum f`` signed by the first wheel's component; for four
        wheels the diagonal load difference ``delta = (w . f) / sum f`` in [-1, 1].
    """
    f = np.maximum(np.asarray(wheel_forces, dtype=float), 0.0)
    n = f.shape[-1]
    r = np.asarray(r, dtype=float)
    if f.shape == (4,) and r.shape[0] == 4 and r.ndim == 2:
        single = _twist_rates_single(r[:, :2].tolist(), f.tolist(), gain)
        if single is not None:
            return single
    P = support_null_projector(r)
    fN = np.einsum("...ij,...j->...i", P, f)
    total = f.sum(axis=-1)
    ok = total > MIN_TOTAL_LOAD
    inv_total = np.where(ok, 1.0 / np.where(ok, total, 1.0), 0.0)
    s = gain * n * fN * inv_total[..., None]
    sign = np.where(fN[..., 0] < 0, -1.0, 1.0)
    imbalance = sign * np.sqrt(n) * np.linalg.norm(fN, axis=-1) * inv_total
    return s, imbalance


def _twist_rates_single(xy: list, f: list, gain: float) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`twist_rates` for one four-wheel support in plain floats: for n = 4 the projector
    is ``P = w w^t / |w|^2`` with w the twist mode (:func:`twist_mode`, unnormalised:
    w_i = (-1)^i det(A without row i)); None if the contacts are (nearly) collinear."""
    w = []
    for i in range(4):
        (x0, y0), (x1, y1), (x2, y2) = (xy[j] for j in range(4) if j != i)
        det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)  # det [1 x y] of three rows
        w.append(det if i % 2 == 0 else -det)
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]
    scale = sum(abs(x) + abs(y) for x, y in xy)
    if not ww > 1e-18 * scale**4:
        return None
    k = (w[0] * f[0] + w[1] * f[1] + w[2] * f[2] + w[3] * f[3]) / ww
    fN = [k * wi for wi in w]
    total = f[0] + f[1] + f[2] + f[3]
    inv_total = 1.0 / total if total > MIN_TOTAL_LOAD else 0.0
    s = np.array([gain * 4 * x * inv_total for x in fN])
    norm = math.sqrt(fN[0] * fN[0] + fN[1] * fN[1] + fN[2] * fN[2] + fN[3] * fN[3])
    imbalance = (-2.0 if fN[0] < 0 else 2.0) * norm * inv_total
    return s, np.array(imbalance)


def lifted_wheels(wheel_forces: npt.ArrayLike, lift_fraction: float) -> np.ndarray:
    """(...) True where some wheel's load is below ``lift_fraction`` times the mean load (a
    wheel off the ground: the twist loop has no stiffness), False when the total is ~0."""
    f = np.maximum(np.asarray(wheel_forces, dtype=float), 0.0)
    total = f.sum(axis=-1)
    mean = total / f.shape[-1]
    return (total > MIN_TOTAL_LOAD) & np.any(f < lift_fraction * mean[..., None], axis=-1)


def two_regime_twist_rates(
    r: npt.ArrayLike,
    wheel_forces: npt.ArrayLike,
    gain: float,
    lifted_gain: float = DEFAULT_LIFTED_GAIN,
    lift_fraction: float = DEFAULT_LIFT_FRACTION,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two-regime law of the module docstring: (s (..., n) [m/s], imbalance (...),
    lifted (...)).

    Lifted (:func:`lifted_wheels`): ``s = max(lifted_gain, gain) sqrt(n) P f / |P f|``;
    otherwise the proportional law :func:`twist_rates` with ``gain``.
    """
    s, imbalance = twist_rates(r, wheel_forces, gain)
    lifted = lifted_wheels(wheel_forces, lift_fraction)
    f = np.maximum(np.asarray(wheel_forces, dtype=float), 0.0)
    n = f.shape[-1]
    fN = np.einsum("...ij,...j->...i", support_null_projector(r), f)
    norm = np.linalg.norm(fN, axis=-1)
    has = lifted & (norm > MIN_TOTAL_LOAD)
    unit = fN / np.where(has, norm, 1.0)[..., None]
    s_lift = max(lifted_gain, gain) * np.sqrt(n) * unit
    return np.where(has[..., None], s_lift, s), imbalance, lifted


def n_pf_over_total(r: npt.ArrayLike, wheel_forces: npt.ArrayLike) -> np.ndarray:
    """(..., n) ``n P f / sum f`` (0 where sum f is ~0): the proportional law's s / k_w."""
    s, _ = twist_rates(r, wheel_forces, 1.0)
    return s
