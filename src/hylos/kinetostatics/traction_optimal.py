"""Traction-optimal contact forces: the distribution of ``L^t f = w_t`` that minimises max rho_i.

Eq. (13)'s minimum-norm forces are one solution of a statically indeterminate problem (3n
unknowns, 6 equations). When the wheel torques are the controlled inputs the distribution is a
choice; the best one for traction (Iagnemma & Dubowsky, rough-terrain control) solves::

    min_f  max_i rho_i = |(f_t,i, f_l,i)| / f_n,i       (Eq. 11)
    s.t.   L^t f = w_t                                   (Eq. 8)
           f_n,i >= 0

The constraint ``|(f_t,i, f_l,i)| <= t f_n,i`` is a second-order cone for each fixed t, so the
problem is quasi-convex in t. It is solved with Clarabel (an interior-point conic solver) by a
Dinkelbach iteration for min-max ratios (Crouzeix, Ferland & Schaible 1985): from a feasible
f_k with t_k = max_i rho_i(f_k), solve the cone program

    min s   s.t.  L^t f = w_t,  |(f_t,i, f_l,i)| <= t_k f_n,i + s f_n,i(k),  f_n >= 0,  s >= -t_k

and take t_k+1 = max_i rho_i of its solution; each step lowers t strictly, and s = 0 (no
improvement) certifies the optimum. A last cone program returns the minimum-norm forces among
those with max rho_i <= t* (1 + 1e-7) (internal "squeezing" forces grow without bound on
non-planar ground otherwise; on a plane they cannot). On a planar slope of angle eta the
optimum is exactly tan(eta) for any posture: every f_n,i is along the same normal, so
``sum |f_tl,i| >= |sum f_tl,i| = tan(eta) sum f_n,i``.

A vehicle with passive joints adds their zero-torque rows ``P f = rhs`` (Eq. 9 with tau = 0,
:func:`~hylos.kinetostatics.statics.passive_constraints`) to the equalities.

Batches are solved one element after the other (a Python loop calling Clarabel; a few ms each).
On a plane the optimum tan(eta) is a lower bound known in advance (:func:`parallel_normals_bound`):
where the last program reaches it, it is the only one solved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields
from hylos.errors import HylosError, InvalidParameterError

#: the contact-force distributions hylos computes: Eq. (13) and this module's
FORCE_METHODS = ("min-norm", "traction-optimal")
#: relative slack of the last (minimum-norm) solve above the optimal max rho
POLISH_SLACK = 1e-7
#: Dinkelbach steps that improve t by less than this (relative) end the iteration
STEP_TOLERANCE = 1e-10
MAX_STEPS = 50
#: traction ratio allowed while looking for a first distribution with every wheel loaded
START_RATIO = 1e3


class TractionSolverError(HylosError):
    """The conic solver failed on a traction-optimal problem (numerical trouble)."""


@dataclass(frozen=True)
class TractionOptimalSolution:
    """Traction-optimal contact forces.

    Attributes
    ----------
    forces : (..., n, 3) f_i = (f_t, f_l, f_n) in each contact frame [N]; where ``feasible``
        is False, the minimum-norm forces of Eq. (13) (the caller marks the posture).
    rho_max : (...) the optimal max_i rho_i; +inf where no distribution has every f_n,i >= 0.
    feasible : (...) bool, a distribution with f_n >= 0 balancing w_t exists.
    residual : (...) |L^t f - w_t| (and the passive rows P f - rhs) [N and N m mixed, 2-norm].
    steps : (...) Dinkelbach steps taken (each one Clarabel solve).
    """

    forces: np.ndarray
    rho_max: np.ndarray
    feasible: np.ndarray
    residual: np.ndarray
    steps: np.ndarray

    def __post_init__(self) -> None:
        freeze_array_fields(self)


def _clarabel():
    try:
        import clarabel
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise InvalidParameterError(
            "forces='traction-optimal' needs the Clarabel solver: pip install clarabel"
        ) from exc
    return clarabel


def _rho_max(f: np.ndarray) -> float:
    fn = f[:, 2]
    tl = np.hypot(f[:, 0], f[:, 1])
    if np.any(fn <= 0):
        return np.inf
    return float(np.max(tl / fn))


class _Problem:
    """The cone programs of one balance A f = b (A = L^t and any passive-joint rows; n contacts;
    variables f (3n) and one extra)."""

    def __init__(self, Lt: np.ndarray, w: np.ndarray) -> None:
        self.clarabel = _clarabel()
        self.Lt, self.w = Lt, w
        self.m = Lt.shape[0]
        self.n = Lt.shape[1] // 3
        self.nv = 3 * self.n + 1
        settings = self.clarabel.DefaultSettings()
        settings.verbose = False
        self.settings = settings

    def _solve(self, P, q, blocks, cones):
        import scipy.sparse as sp

        A = sp.csc_matrix(np.vstack([blk[0] for blk in blocks]))
        b = np.concatenate([blk[1] for blk in blocks])
        solver = self.clarabel.DefaultSolver(sp.csc_matrix(P), q, A, b, cones, self.settings)
        sol = solver.solve()
        status = str(sol.status)
        ok = status.endswith("Solved") and not status.endswith("AlmostSolved")
        almost = status.endswith("AlmostSolved")
        x = np.asarray(sol.x, dtype=float)
        if not (ok or almost) or not np.all(np.isfinite(x)):
            return None, status
        return x, status

    def _balance(self):
        A = np.zeros((self.m, self.nv))
        A[:, : 3 * self.n] = self.Lt
        return A, self.w

    def _cones(self, t: float, extra: np.ndarray):
        """|(f_t, f_l)| <= t f_n + extra_i x_last for each contact (SOC rows)."""
        rows = np.zeros((3 * self.n, self.nv))
        for i in range(self.n):
            rows[3 * i, 3 * i + 2] = -t
            rows[3 * i, -1] = -extra[i]
            rows[3 * i + 1, 3 * i] = -1.0
            rows[3 * i + 2, 3 * i + 1] = -1.0
        return rows, np.zeros(3 * self.n)

    def _normals_nonneg(self, shift: float = 0.0):
        rows = np.zeros((self.n, self.nv))
        for i in range(self.n):
            rows[i, 3 * i + 2] = -1.0
            rows[i, -1] = shift
        return rows, np.zeros(self.n)

    def _cone_list(self, n_nonneg: int):
        c = self.clarabel
        return [c.ZeroConeT(self.m), c.NonnegativeConeT(n_nonneg)] + [
            c.SecondOrderConeT(3) for _ in range(self.n)
        ]

    def loaded_start(self) -> np.ndarray | None:
        """A balance with every f_n,i > 0 and rho_i <= START_RATIO (max of min_i f_n,i)."""
        cap = np.linalg.norm(self.w[:3]) / self.n + 1.0  # w[:3]: the applied force
        nonneg = self._normals_nonneg(shift=1.0)  # f_n,i - m >= 0
        upper = (np.eye(1, self.nv, self.nv - 1), np.array([cap]))  # m <= cap
        q = np.zeros(self.nv)
        q[-1] = -1.0
        x, _ = self._solve(
            np.zeros((self.nv, self.nv)),
            q,
            [self._balance(), nonneg, upper, self._cones(START_RATIO, np.zeros(self.n))],
            self._cone_list(self.n + 1),
        )
        if x is None or x[-1] <= 1e-9 * max(cap, 1.0):
            return None
        return x[:-1].reshape(self.n, 3)

    def dinkelbach_step(self, t: float, f: np.ndarray) -> tuple[float, np.ndarray | None]:
        """min s (see the module docstring) from the feasible f with max rho = t."""
        lower = (-np.eye(1, self.nv, self.nv - 1), np.array([t]))  # s + t >= 0
        q = np.zeros(self.nv)
        q[-1] = 1.0
        x, _ = self._solve(
            np.zeros((self.nv, self.nv)),
            q,
            [self._balance(), self._normals_nonneg(), lower, self._cones(t, f[:, 2])],
            self._cone_list(self.n + 1),
        )
        if x is None:
            return 0.0, None
        return float(x[-1]), x[:-1].reshape(self.n, 3)

    def min_norm_within(self, t: float) -> np.ndarray | None:
        """Minimum |f|^2 with L^t f = w and rho_i <= t for every contact."""
        P = np.eye(self.nv)
        P[-1, -1] = 0.0
        fix = (np.eye(1, self.nv, self.nv - 1), np.zeros(1))  # last variable = 0 (unused)
        c = self.clarabel
        cones = [c.ZeroConeT(self.m + 1)] + [c.SecondOrderConeT(3) for _ in range(self.n)]
        A_bal, b_bal = self._balance()
        blocks = [(np.vstack([A_bal, fix[0]]), np.concatenate([b_bal, fix[1]]))]
        blocks.append(self._cones(t, np.zeros(self.n)))
        x, _ = self._solve(P, np.zeros(self.nv), blocks, cones)
        return None if x is None else x[:-1].reshape(self.n, 3)


def parallel_normals_bound(Lt: np.ndarray, w: np.ndarray) -> float | None:
    """The lower bound |F_tl| / F_n of max rho_i when every contact normal is the same unit
    vector n (a plane): F = w[:3] is the total contact force, F_n = F . n > 0 and F_tl its part
    across n; since sum |f_tl,i| >= |sum f_tl,i|, no distribution does better (module
    docstring). None when the normals differ (> 1e-12) or F_n <= 0."""
    normals = Lt[:3, 2::3].T  # the force rows of L^t: column 3i+2 is contact i's normal
    n = normals[0]
    if not np.all(np.abs(normals - n) <= 1e-12):
        return None
    F = w[:3]
    fn = float(F @ n)
    if not fn > 0:
        return None
    return float(np.linalg.norm(F - fn * n)) / fn


def _polished(prob: _Problem, Lt: np.ndarray, w: np.ndarray, t: float) -> tuple | None:
    """The minimum-norm forces with max rho <= t (1 + POLISH_SLACK), or None when that cone
    program fails or does not reach t or balance w."""
    f = prob.min_norm_within(t * (1.0 + POLISH_SLACK) + POLISH_SLACK * 1e-3)
    if f is None:
        return None
    t_pol = _rho_max(f)
    res = np.linalg.norm(Lt @ f.ravel() - w)
    if t_pol <= t * (1.0 + 2 * POLISH_SLACK) + 1e-9 and res <= 1e-6 * (np.linalg.norm(w) + 1.0):
        return f, t_pol
    return None


def _solve_one(Lt: np.ndarray, w: np.ndarray, f_start: np.ndarray) -> tuple:
    """(forces, rho_max, feasible, steps) of one balance; f_start: the minimum-norm forces.

    On a plane (every normal the same) the optimum is known when it is reachable: the bound of
    :func:`parallel_normals_bound`; one cone program (the last, minimum-norm one) at that bound
    then gives the answer (0 Dinkelbach steps), else the iteration runs as elsewhere."""
    prob = _Problem(Lt, w)
    bound = parallel_normals_bound(Lt, w)
    if bound is not None:
        direct = _polished(prob, Lt, w, bound)
        if direct is not None:
            return direct[0], direct[1], True, 0
    f = f_start
    t = _rho_max(f)
    if not np.isfinite(t):
        f = prob.loaded_start()
        if f is None:
            return f_start, np.inf, False, 0
        t = _rho_max(f)
    steps = 0
    for steps in range(1, MAX_STEPS + 1):  # noqa: B007 - steps is reported
        s, f_new = prob.dinkelbach_step(t, f)
        if f_new is None or s >= -STEP_TOLERANCE:
            break
        t_new = _rho_max(f_new)
        if not t_new < t:
            break
        improved = t - t_new
        f, t = f_new, t_new
        if improved <= STEP_TOLERANCE * max(1.0, t):
            break
    polished = _polished(prob, Lt, w, t)
    if polished is not None:
        f, t = polished
    return f, t, True, steps


def traction_optimal_forces(
    L: npt.ArrayLike,
    w_t: npt.ArrayLike,
    min_norm_forces: npt.ArrayLike,
    P: npt.ArrayLike | None = None,
    rhs: npt.ArrayLike | None = None,
) -> TractionOptimalSolution:
    """Contact forces minimising max_i rho_i subject to L^t f = w_t, f_n >= 0 (Eq. 8, 11).

    Parameters
    ----------
    L : (..., 3n, 6) stacked locomotion matrix (platform coordinates).
    w_t : (..., 6) applied wrench (force, moment about G) [N, N m].
    min_norm_forces : (..., n, 3) the minimum-norm solution of Eq. (13), the starting point
        (and the fallback where no distribution with f_n >= 0 exists).
    P, rhs : (..., n_p, 3n), (..., n_p) extra equality rows ``P f = rhs`` (zero torque at
        passive joints, :func:`~hylos.kinetostatics.statics.passive_constraints`), or None.

    Raises :class:`TractionSolverError` when the solver's answer does not balance w_t.
    """
    L = np.asarray(L, dtype=float)
    w = np.asarray(w_t, dtype=float)
    f0 = np.asarray(min_norm_forces, dtype=float)
    batch = w.shape[:-1]
    n = L.shape[-2] // 3
    Lf = L.reshape((-1,) + L.shape[-2:])
    wf = w.reshape(-1, 6)
    A = np.swapaxes(Lf, -1, -2)
    b = wf
    if P is not None:
        Pf = np.broadcast_to(np.asarray(P, dtype=float), batch + np.shape(P)[-2:])
        rf = np.broadcast_to(np.asarray(rhs, dtype=float), batch + np.shape(P)[-2:-1])
        A = np.concatenate([A, Pf.reshape((-1,) + Pf.shape[-2:])], axis=-2)
        b = np.concatenate([wf, rf.reshape(-1, rf.shape[-1])], axis=-1)
    ff = f0.reshape(-1, n, 3)
    forces = np.empty_like(ff)
    rho = np.empty(wf.shape[0])
    feasible = np.empty(wf.shape[0], dtype=bool)
    steps = np.empty(wf.shape[0], dtype=int)
    for k in range(wf.shape[0]):
        forces[k], rho[k], feasible[k], steps[k] = _solve_one(A[k], b[k], ff[k])
    residual = np.linalg.norm(np.einsum("bij,bj->bi", A, forces.reshape(-1, 3 * n)) - b, axis=-1)
    scale = np.linalg.norm(b, axis=-1) + 1.0
    bad = feasible & ~(residual <= 1e-6 * scale)
    if np.any(bad):
        raise TractionSolverError(
            f"the traction-optimal forces of batch element {int(np.argmax(bad))} do not balance "
            f"the applied wrench (residual {float(residual[bad][0]):.3g}): solver trouble"
        )
    return TractionOptimalSolution(
        forces=forces.reshape(batch + (n, 3)),
        rho_max=rho.reshape(batch),
        feasible=feasible.reshape(batch),
        residual=residual.reshape(batch),
        steps=steps.reshape(batch),
    )
