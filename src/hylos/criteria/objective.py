"""The posture objective, Eq. (12): Phi = sum_i (K_s / theta_i^2 + K_rho rho_i^2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def objective(
    theta: npt.ArrayLike, rho: npt.ArrayLike, k_s: float = 1.0, k_rho: float = 1.0
) -> np.ndarray:
    """Phi of Eq. (12), shape (...).

    The sums run over the tip-over axes (theta) and the contacts (rho) separately, which is
    Eq. (12) when both number n. A posture with some theta_i <= 0 (tipping) or some f_n <= 0
    (rho = inf) is not admissible: Phi is +inf there (DESIGN.md slip 6), never NaN or a large
    finite number.
    """
    th = np.asarray(theta, dtype=float)
    r = np.asarray(rho, dtype=float)
    admissible = np.all(th > 0, axis=-1) & np.all(np.isfinite(r), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = k_s * np.sum(1.0 / th**2, axis=-1) + k_rho * np.sum(r**2, axis=-1)
    return np.where(admissible, phi, np.inf)
