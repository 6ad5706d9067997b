"""First-order optimality (KKT) test of a constrained minimum, for :mod:`hylos.posture.optimal`.

At a local minimum of f(p) subject to g_j(p) >= 0 and lo <= p <= hi, the gradient of f is a
non-negative combination of the gradients of the active constraints (Karush-Kuhn-Tucker)::

    grad f = sum_j lambda_j grad g_j + sum_{p_k = lo_k} mu_k e_k - sum_{p_k = hi_k} nu_k e_k,
    lambda, mu, nu >= 0.

The residual of the best such combination (non-negative least squares) is zero at a KKT point;
a solver that stops with a large residual has stopped at a point that is not stationary (the
SLSQP of recent SciPy releases can report success there). Units: those of grad f.
"""

from __future__ import annotations

import numpy as np

#: a constraint counts as active below this value [rad, m or share of the weight]
ACTIVE_TOLERANCE = 1e-5
#: a box bound counts as active within this distance [rad, m]
BOX_TOLERANCE = 1e-7
#: largest KKT residual, relative to max(1, |grad f|), accepted as stationary
STATIONARITY_TOLERANCE = 1e-3


def kkt_residual(
    grad: np.ndarray,
    g: np.ndarray,
    gjac: np.ndarray,
    p: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> float:
    """Relative KKT residual at p: min over lambda >= 0 of |grad f - A^T lambda| / max(1, |grad f|).

    grad : (m,) gradient of the objective; g : (n_g,) constraints (>= 0 admissible);
    gjac : (n_g, m) their Jacobian; lo, hi : (m,) the box. Non-finite input gives +inf.
    """
    grad = np.asarray(grad, dtype=float)
    if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(gjac)) and np.all(np.isfinite(g))):
        return float("inf")
    m = grad.shape[0]
    eye = np.eye(m)
    rows = [
        np.asarray(gjac, dtype=float)[np.asarray(g) < ACTIVE_TOLERANCE],
        eye[p <= lo + BOX_TOLERANCE],
        -eye[p >= hi - BOX_TOLERANCE],
    ]
    A = np.concatenate(rows, axis=0)
    scale = max(1.0, float(np.linalg.norm(grad)))
    if A.shape[0] == 0:
        return float(np.linalg.norm(grad)) / scale
    from scipy.optimize import nnls  # here: importing this module loads no SciPy

    _, resid = nnls(A.T, grad)
    return float(resid) / scale


def is_stationary(residual: float) -> bool:
    """True when a :func:`kkt_residual` is within :data:`STATIONARITY_TOLERANCE`."""
    return bool(residual <= STATIONARITY_TOLERANCE)
