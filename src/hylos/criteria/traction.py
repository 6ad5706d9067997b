"""Traction criterion, Eq. (11): rho_i = sqrt(f_t^2 + f_l^2) / f_n."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def traction_ratios(forces: npt.ArrayLike) -> np.ndarray:
    """rho_i of each contact, shape (..., n). A wheel with f_n <= 0 gets +inf (no grip at all).

    Parameters
    ----------
    forces : (..., n, 3) contact forces (f_t, f_l, f_n) in the contact frames [N].
    """
    f = np.asarray(forces, dtype=float)
    tangential = np.hypot(f[..., 0], f[..., 1])
    fn = f[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = tangential / fn
    return np.where(fn > 0, rho, np.inf)


def slipping(rho: npt.ArrayLike, friction: float) -> np.ndarray:
    """True where the controllability limit rho_i >= f_s is reached (Section 3.1)."""
    return np.asarray(rho) >= friction
