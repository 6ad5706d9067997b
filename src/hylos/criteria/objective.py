"""The posture objective, Eq. (12): Phi = sum_i (K_s / theta_i^2 + K_rho rho_i^2)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError


def check_weights(k_s: float, k_rho: float) -> None:
    """Raise :class:`~hylos.errors.InvalidParameterError` unless the Eq. (12) weights K_s and
    K_rho are finite numbers >= 0 (a NaN weight would make Phi NaN)."""
    for label, value in (("k_s", k_s), ("k_rho", k_rho)):
        ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(
            value, bool
        )
        if not (ok and math.isfinite(value) and value >= 0):
            raise InvalidParameterError(
                f"objective weight {label} = {value!r}: need a finite number >= 0 (default 1.0)"
            )


def objective(
    theta: npt.ArrayLike, rho: npt.ArrayLike, k_s: float = 1.0, k_rho: float = 1.0
) -> np.ndarray:
    """Phi of Eq. (12), shape (...).

    The sums run over the tip-over axes (theta) and the contacts (rho) separately, which is
    Eq. (12) when both number n. A posture with some theta_i <= 0 (tipping) or some f_n <= 0
    (rho = inf) is not admissible: Phi is +inf there (paper slip 6), never NaN or a large
    finite number. ``k_s`` and ``k_rho`` must be finite and >= 0
    (:class:`~hylos.errors.InvalidParameterError` otherwise).
    """
    check_weights(k_s, k_rho)
    th = np.asarray(theta, dtype=float)
    r = np.asarray(rho, dtype=float)
    admissible = np.all(th > 0, axis=-1) & np.all(np.isfinite(r), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = k_s * np.sum(1.0 / th**2, axis=-1) + k_rho * np.sum(r**2, axis=-1)
    return np.where(admissible, phi, np.inf)
