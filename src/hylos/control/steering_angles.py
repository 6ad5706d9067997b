"""The steering angle compatible with a wheel's motion: Eq. (19), (23) and (B-6).

Eq. (19) is the non-holonomic constraint ``sigma_i . v'_i = 0`` (no side slip at the contact);
:func:`hylos_steering_angle` solves it in closed form for Hylos (Eq. 23 with our signs, see
:mod:`hylos.control.inverse_velocity`), :func:`generic_steering_angle` for any steering joint by
rotating the wheel axis sigma about the steering axis mu (Rodrigues). Of the roots, the one
closest to the current angle is taken (continuity through +-90 deg). Platform frame, rad, m/s.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.model.hylos_closed_form import SIGN_X

#: |v'| below which the steering angle is held (no motion defines no direction) [m/s].
STEERING_HOLD_SPEED = 1e-9


def hylos_steering_angle(
    alpha: npt.ArrayLike,
    beta: npt.ArrayLike,
    v_prime: npt.ArrayLike,
    sign_x: npt.ArrayLike = SIGN_X,
    current: npt.ArrayLike = 0.0,
) -> np.ndarray:
    """Eq. (23) with our signs: ``tan g = v'_y / (-v'_x sin(a+b) + s_x v'_z cos(a+b))``.

    Parameters
    ----------
    alpha, beta : (..., n) hip and knee angles [rad].
    v_prime : (..., n, 3) v'_i of Eq. (23) in platform coordinates [m/s].
    sign_x : (n,) +1 front, -1 rear legs.
    current : (..., n) angle returned where |v'| is ~0 (no direction to follow) [rad].
    """
    ab = np.asarray(alpha, float) + np.asarray(beta, float)
    v = np.asarray(v_prime, dtype=float)
    num = v[..., 1]
    den = -v[..., 0] * np.sin(ab) + np.asarray(sign_x) * v[..., 2] * np.cos(ab)
    gamma = np.arctan2(num * np.where(den < 0, -1.0, 1.0), np.abs(den))  # principal value
    cur = np.broadcast_to(np.asarray(current, float), gamma.shape)
    gamma = _closest_branch(gamma, cur)
    still = np.hypot(num, den) < STEERING_HOLD_SPEED
    return np.where(still, cur, gamma)


def _closest_branch(gamma: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Of gamma and gamma +- pi (the same wheel line, rolled the other way), the one closest
    to the current steering angle (continuity through +-90 deg)."""
    cands = gamma + np.pi * np.array([-1.0, 0.0, 1.0]).reshape((3,) + (1,) * gamma.ndim)
    best = np.argmin(np.abs(cands - current), axis=0)
    return np.take_along_axis(cands, best[None], axis=0)[0]


def generic_steering_angle(
    sigma: npt.ArrayLike, mu: npt.ArrayLike, v_prime: npt.ArrayLike, current: npt.ArrayLike
) -> np.ndarray:
    """Steering angle solving Eq. (19) by rotating sigma about the steering axis mu.

    ``sigma(d) = sigma_0 cos d + (mu x sigma_0) sin d + mu (mu.sigma_0)(1 - cos d)`` (Rodrigues);
    ``sigma(d) . v' = 0`` is ``A cos d + B sin d + C = 0``. Where no root exists
    (|C| > hypot(A, B)) the d minimising |sigma . v'| is used; where |v'| ~ 0 the angle is held.
    Of the roots, the one closest to the current angle is returned (continuity).
    """
    s0 = np.asarray(sigma, dtype=float)
    m = np.asarray(mu, dtype=float)
    v = np.asarray(v_prime, dtype=float)
    ms = np.sum(m * s0, axis=-1, keepdims=True)
    A = np.sum((s0 - m * ms) * v, axis=-1)
    B = np.sum(np.cross(m, s0) * v, axis=-1)
    C = ms[..., 0] * np.sum(m * v, axis=-1)
    R = np.hypot(A, B)
    phi = np.arctan2(B, A)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(R > 0, np.clip(-C / np.where(R > 0, R, 1.0), -1.0, 1.0), 0.0)
    spread = np.arccos(ratio)
    cur = np.broadcast_to(np.asarray(current, dtype=float), phi.shape)
    cands = np.stack([phi + spread, phi - spread])
    cands = (cands + np.pi) % (2 * np.pi) - np.pi  # rotations d in [-pi, pi)
    if np.all(np.abs(C) < 1e-15):  # mu orthogonal to sigma: the roots are pi apart
        d = cands[0]
        d = (d + np.pi / 2) % np.pi - np.pi / 2
        gamma = _closest_branch(cur + d, cur)
    else:
        gamma = cur + np.take_along_axis(cands, np.argmin(np.abs(cands), axis=0)[None], 0)[0]
    still = np.linalg.norm(v, axis=-1) < STEERING_HOLD_SPEED
    return np.where(still, cur, gamma)


def reachable_line(
    want: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike, orthogonal: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """The root of Eq. (19) nearest the steering range and how far beyond it it is.

    Where the steering axis is orthogonal to the wheel axis the roots are ``want + k pi`` (the
    same wheel line, rolled either way); elsewhere only ``want``. Returns (that root clipped to
    [lower, upper], its distance to the range [rad], 0 when the wheel can follow its line).
    want, lower, upper, orthogonal : (..., n) [rad].
    """
    w = np.asarray(want, dtype=float)
    k = np.array([0.0, -1.0, 1.0, -2.0, 2.0]).reshape((5,) + (1,) * w.ndim)
    cands = w + np.pi * np.where(np.asarray(orthogonal, bool), k, 0.0)
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    beyond = np.maximum(np.maximum(lo - cands, cands - hi), 0.0)
    best = np.argmin(beyond, axis=0)[None]  # the first, i.e. ``want``, on ties
    return (
        np.clip(np.take_along_axis(cands, best, 0)[0], lo, hi),
        np.take_along_axis(beyond, best, 0)[0],
    )
