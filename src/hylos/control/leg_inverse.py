"""The leg inverse of Eq. (22) with the rolling given to the wheel: ``qdot_i = G_i rhs_i``.

Rows of the leg Jacobian ``J*_i`` (Eq. 21): t (rolling, the contact's tangential velocity), n
(the contact's normal velocity), x (the wheel centre's wheelbase rate); columns: the leg's
active joints, its posture joints and its wheel. The wheel joint moves the contact point along
t only (``c_w = -r_w t``, the disk contact), so it appears in the t row alone.

When the posture joints have more freedom than the n and x rows need (three posture joints, or
two in line: a stretched leg), ``J*_i`` has a null space that mixes the wheel with a motion of
the posture joints turning the shank about the wheel centre, which also rolls the contact. The
minimum-norm pseudo-inverse spreads the rolling over both: the legs then wind while the vehicle
drives, and with the posture locked (no posture control) the wheels turn too slowly (a
four-wheeler with abduction + hip + knee legs drove at 83 % of its commanded speed). So the
posture joints take the n and x rows (minimum norm among themselves, damped least squares
where ``J*_i`` is singular), and the wheel takes the t row given them::

    qdot_P = B_P^+ rhs_(n, x),     qdot_w = c_w^T (rhs - J*_P qdot_P) / |c_w|^2

``G_i`` is a generalised inverse (``J*_i G_i = I`` where the posture block has full row rank);
where ``J*_i`` is square and regular (Hylos) it is its inverse, i.e. the paper's Eq. (22).
"""

from __future__ import annotations

import numpy as np


def _pinv_rows(B: np.ndarray, rank: np.ndarray, damped: np.ndarray, lam: np.ndarray):
    """Pseudo-inverse (..., k, m) of B (..., m, k) over its first ``rank`` singular values,
    damped least squares ``s / (s^2 + lam^2)`` where ``damped`` (lam [same unit as s])."""
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    keep = np.arange(s.shape[-1]) < rank[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        plain = np.where(keep & (s > 0), 1.0 / np.where(s > 0, s, 1.0), 0.0)
    denom = s * s + lam[..., None] ** 2  # 0 only where s = 0 and lam = 0: no motion there
    soft = np.where(keep & (denom > 0), s / np.where(denom > 0, denom, 1.0), 0.0)
    inv = np.where(damped[..., None], soft, plain)
    return np.einsum("...ji,...j,...kj->...ik", Vt, inv, U)


def rolling_priority_inverse(
    J_star: np.ndarray,
    posture: np.ndarray,
    wheel: np.ndarray,
    damped: np.ndarray,
    lam: np.ndarray,
) -> np.ndarray:
    """Generalised inverse G (..., n, k, m) of the leg Jacobians J_star (..., n, m, k) whose
    row 0 is the rolling row t (module docstring).

    posture, wheel : (n, k) column masks (the free posture joints; the wheel joint);
    damped : (..., n) legs solved by damped least squares, lam : (..., n) their damping
    (e.g. ``1e-3`` times the largest singular value of J*_i).
    """
    m = J_star.shape[-2]
    JP = np.where(posture[..., None, :], J_star, 0.0)  # (..., n, m, k)
    n_posture = np.broadcast_to(np.sum(posture, axis=-1), J_star.shape[:-2])
    rank = np.minimum(m - 1, n_posture)
    Bp = _pinv_rows(JP[..., 1:, :], rank, np.asarray(damped), np.asarray(lam))  # (..., k, m-1)
    GP = np.concatenate([np.zeros(Bp.shape[:-1] + (1,)), Bp], axis=-1)  # (..., n, k, m)
    c_w = np.sum(np.where(wheel[..., None, :], J_star, 0.0), axis=-1)  # (..., n, m)
    norm2 = np.sum(c_w * c_w, axis=-1)
    safe = np.where(norm2 > 0, norm2, 1.0)
    w_row = np.where((norm2 > 0)[..., None], c_w / safe[..., None], 0.0)  # (..., n, m)
    resid = np.eye(m) - np.einsum("...ik,...kj->...ij", JP, GP)  # (..., n, m, m)
    wheel_part = np.einsum("...i,...ij->...j", w_row, resid)  # (..., n, m)
    return GP + wheel[..., :, None] * wheel_part[..., None, :]
