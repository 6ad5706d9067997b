"""The compiled SQP (hylos.posture.sqp): its QP against the KKT conditions, and the whole
optimal posture against the reference path (scipy's SLSQP) on a grid of cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture import local_solvers
from hylos.posture.optimal import OptimizationStatus, optimal_posture
from hylos.posture.seeds import nominal_posture_vector
from hylos.posture.sqp import compiled_qp, sqp_ready

V = HylosClosedForm()


def test_the_qp_meets_the_kkt_conditions_or_says_incompatible():
    from scipy.optimize import linprog

    qp = compiled_qp()
    rng = np.random.default_rng(3)
    solved = refused = 0
    for _ in range(120):
        n, m = 7, int(rng.integers(1, 43))
        M = rng.normal(size=(n, n))
        H = M @ M.T + 0.1 * np.eye(n)
        c, A, b = rng.normal(size=n), rng.normal(size=(m, n)), rng.normal(size=m) + 0.3
        x, lam = np.empty(n), np.empty(m)
        ok = qp(H.copy(), c, A, b, x, lam)
        # feasibility of A x + b >= 0 decided independently (a linear programme)
        feasible = linprog(np.zeros(n), A_ub=-A, b_ub=b, bounds=[(None, None)] * n).status == 0
        assert ok == feasible
        if not ok:
            refused += 1
            continue
        solved += 1
        slack = A @ x + b
        assert slack.min() >= -1e-9  # primal feasible
        assert lam.min() >= -1e-12  # dual feasible
        np.testing.assert_allclose(H @ x + c, A.T @ lam, atol=1e-8)  # stationary
        assert np.max(np.abs(lam * slack)) <= 1e-8  # complementary
    assert solved > 30 and refused > 5  # both cases met (49 and 71 with this seed)


needs_compiled = pytest.mark.skipif(not sqp_ready(), reason="the compiled SQP is not built")


def _both(monkeypatch, *args, **kwargs):
    """optimal_posture with the compiled SQP and with the reference SLSQP path."""
    out = []
    for compiled in (True, False):
        monkeypatch.setattr(local_solvers, "COMPILED_SQP", compiled)
        out.append(optimal_posture(V, *args, **kwargs))
    return out


@needs_compiled
@pytest.mark.parametrize("slope_deg", [5, 20, 35])
@pytest.mark.parametrize("heading_deg", [0, 45, 90])
def test_compiled_and_reference_paths_agree(monkeypatch, slope_deg, heading_deg):
    terrain, yaw = slope_terrain(math.radians(slope_deg)), math.radians(heading_deg)
    fast, ref = _both(monkeypatch, terrain, yaw)
    assert fast.status is ref.status is OptimizationStatus.CONVERGED
    assert fast.phi == pytest.approx(ref.phi, rel=1e-6)
    assert fast.active == ref.active
    # one tick later (the on-line case): warm, the same family
    moved = slope_terrain(math.radians(slope_deg + 0.3))
    fast_w, ref_w = _both(monkeypatch, moved, yaw + 0.01, x0=ref.p, multistart=False)
    assert fast_w.converged and ref_w.converged
    assert fast_w.phi == pytest.approx(ref_w.phi, rel=1e-6)
    assert fast_w.active == ref_w.active
    assert fast_w.kkt_residual < 1e-3


@needs_compiled
def test_the_compiled_path_keeps_the_time_budget_semantics(monkeypatch):
    monkeypatch.setattr(local_solvers, "COMPILED_SQP", True)
    terrain, yaw = slope_terrain(math.radians(25)), math.radians(90)
    start = optimal_posture(V, terrain, yaw, x0=nominal_posture_vector(V), max_iterations=1,
                            multistart=False)  # fmt: skip
    short = optimal_posture(V, terrain, yaw, x0=start.p, multistart=False, time_budget=1e-6)
    assert short.status is OptimizationStatus.TIME_BUDGET and short.admissible
    assert short.phi <= start.phi * (1 + 1e-9)
    records = []
    res = optimal_posture(V, terrain, yaw, x0=start.p, multistart=False, callback=records.append)
    assert res.converged and len(records) == res.iterations >= 1
    assert records[-1].phi == pytest.approx(res.phi, rel=1e-9)


@needs_compiled
def test_a_singular_quasi_newton_matrix_is_reset_not_handed_to_slsqp(monkeypatch):
    # 27.4 deg / heading 234.2 deg: after 43 iterations of one continued start the BFGS matrix
    # had lost its positive definiteness to rounding (smallest eigenvalue 3e-18), the QP failed
    # and SciPy's SLSQP redid the run from its start (25-48 ms for the cold solve, 11 ms now)
    import hylos.posture.optimal as opt

    calls = []
    real = opt._slsqp
    monkeypatch.setattr(opt, "_slsqp", lambda *a: calls.append(1) or real(*a))
    terrain, yaw = slope_terrain(math.radians(27.42167937922779)), math.radians(234.16533945641388)
    monkeypatch.setattr(local_solvers, "COMPILED_SQP", True)
    fast = optimal_posture(V, terrain, yaw)
    assert fast.converged and calls == []  # no run handed to SLSQP
    monkeypatch.setattr(local_solvers, "COMPILED_SQP", False)
    ref = optimal_posture(V, terrain, yaw)
    assert ref.converged and calls  # the stand-in does call the reference solver
    assert fast.phi == pytest.approx(ref.phi, rel=1e-6)
