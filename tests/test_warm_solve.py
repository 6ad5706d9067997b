"""The on-line (warm) optimal posture's short path: the compiled KKT test against SciPy's, the
quick answer of a good warm solve against the full checks, the light result records, and the
input checks remembered per vehicle (still refusing bad values)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.errors import InvalidParameterError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture import kkt_jit
from hylos.posture import optimal as opt
from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture
from hylos.posture.optimal_result import OptimalPosture, fresh_record
from hylos.posture.placement import Pose
from hylos.posture.sqp import compiled_solver, sqp_ready
from hylos.posture.stationarity import kkt_residual

V = HylosClosedForm()
needs_compiled = pytest.mark.skipif(not sqp_ready(), reason="the compiled SQP is not built")


def _random_kkt_cases(n_cases: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for trial in range(n_cases):
        m, n_g = 7, 28
        grad = rng.normal(size=m) * 10 ** rng.uniform(-3, 2)
        g = rng.uniform(-1e-4, 1, size=n_g)
        near = rng.random(n_g) < 0.15
        g[near] = rng.uniform(-1e-6, 1e-6, size=int(near.sum()))
        gjac = rng.normal(size=(n_g, m))
        act = np.flatnonzero(g < 1e-5)
        if trial % 3 == 0 and act.size:  # grad inside the cone of the active gradients
            grad = gjac[act].T @ rng.uniform(0, 2, act.size) + rng.normal(size=m) * 1e-9
        if trial % 5 == 0 and act.size > 1:  # two parallel active gradients
            gjac[act[1]] = 2.0 * gjac[act[0]]
        lo, hi = -np.ones(m), np.ones(m)
        p = rng.uniform(-1, 1, m)
        p[rng.random(m) < 0.2] = -1.0
        p[rng.random(m) < 0.2] = 1.0
        yield grad, g, np.ascontiguousarray(gjac), p, lo, hi


@pytest.mark.parametrize("compiled", [False, True])
def test_the_loop_kkt_residual_equals_scipys_nnls(compiled):
    fn = kkt_jit.compile_kkt() if compiled else kkt_jit.kkt_residual_loops
    worst, stationary, not_stationary = 0.0, 0, 0
    for case in _random_kkt_cases(1500):
        ref = kkt_residual(*case)
        got = fn(*case)
        worst = max(worst, abs(got - ref))
        stationary += ref <= 1e-3
        not_stationary += ref > 1e-3
    assert worst <= 1e-12
    assert stationary > 300 and not_stationary > 300  # both verdicts exercised
    bad = list(next(_random_kkt_cases(1)))
    bad[0] = bad[0].copy()
    bad[0][2] = math.nan
    assert fn(*bad) == math.inf == kkt_residual(*bad)


@needs_compiled
def test_the_kkt_residual_at_solver_answers_equals_scipys():
    compiled_solver()
    fn = kkt_jit.compiled_kkt_residual()
    assert fn is not None
    lo, hi = default_posture_bounds(V)
    for slope, heading in ((5, 0), (25, 90), (35, 45), (40, 30)):
        res = optimal_posture(V, slope_terrain(math.radians(slope)), math.radians(heading))
        prob = opt.PostureProblem(
            V, slope_terrain(math.radians(slope)), np.zeros(2), math.radians(heading), 1.0, 1.0,
            "exact", "force-angle", False, default_clearance(V),
        )  # fmt: skip
        r = prob.with_gradient(np.array(res.p))
        p = np.array(res.p)
        args = (r["log_grad"], r["g"], r["gjac"], p, lo, hi)
        assert fn(*args) == pytest.approx(kkt_residual(*args), rel=1e-9, abs=1e-13)
        assert res.kkt_residual == pytest.approx(kkt_residual(*args), rel=1e-9, abs=1e-13)


def _drive(n: int):
    eta, th, out = math.radians(20.0), 0.3, []
    rng = np.random.default_rng(4)
    for _ in range(n):
        eta = min(max(eta + math.radians(rng.uniform(-0.3, 0.3)), math.radians(5)), 0.7)
        th += math.radians(rng.uniform(-1.0, 1.0))
        out.append((eta, th))
    return out


def _fields(res: OptimalPosture) -> dict:
    d = dict(vars(res))
    d.pop("solve_time")
    d["pose"] = {k: np.asarray(v) for k, v in vars(res.pose).items()}
    return d


def _assert_same(a: OptimalPosture, b: OptimalPosture) -> None:
    fa, fb = _fields(a), _fields(b)
    assert fa.keys() == fb.keys()
    for key in fa:
        if key == "pose":
            for k in fa["pose"]:
                np.testing.assert_array_equal(fa["pose"][k], fb["pose"][k])
        elif isinstance(fa[key], np.ndarray):
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
        else:
            assert fa[key] == fb[key], key


@needs_compiled
@pytest.mark.parametrize("options", [{}, {"multistart": False}, {"time_budget": 0.05}])
def test_the_quick_warm_answer_is_the_result_of_the_full_checks(monkeypatch, options):
    bounds, clearance = default_posture_bounds(V), default_clearance(V)
    drive = _drive(12)
    p = optimal_posture(V, slope_terrain(drive[0][0]), drive[0][1]).p
    quick_used = 0
    for eta, th in drive:
        kw = dict(x0=p, bounds=bounds, clearance=clearance, **options)
        monkeypatch.setattr(opt, "QUICK_WARM_ANSWER", True)
        fast = optimal_posture(V, slope_terrain(eta), th, **kw)
        monkeypatch.setattr(opt, "QUICK_WARM_ANSWER", False)
        full = optimal_posture(V, slope_terrain(eta), th, **kw)
        _assert_same(fast, full)
        quick_used += fast.converged and fast.starts == ("x0",)
        p = full.p
    assert quick_used >= 8


def test_a_light_record_equals_the_dataclass_construction():
    res = optimal_posture(V, slope_terrain(0.3), 0.4)
    fields = dict(vars(res))
    again = OptimalPosture(**fields)
    _assert_same(res, again)
    for name in ("p", "q", "theta", "rho", "normal_forces"):
        arr = getattr(res, name)
        assert arr.dtype == np.float64 and not arr.flags.writeable
    for name in ("position", "yaw", "pitch", "roll"):
        assert not getattr(res.pose, name).flags.writeable
    pose = fresh_record(Pose, **vars(res.pose))
    assert set(vars(pose)) == set(vars(Pose(**vars(res.pose))))
    np.testing.assert_array_equal(pose.rotation, res.pose.rotation)
    with pytest.raises(ValueError):
        res.p[0] = 1.0


def test_remembered_bounds_are_still_checked_when_they_change():
    lo, hi = default_posture_bounds(V)
    terrain = slope_terrain(0.2)
    start = optimal_posture(V, terrain, 0.0, bounds=(lo, hi)).p
    optimal_posture(V, terrain, 0.0, x0=start, bounds=(lo, hi))  # accepted, remembered
    lo[3] = hi[3] + 0.1  # the same arrays, now wrong
    with pytest.raises(InvalidParameterError, match="lower < upper"):
        optimal_posture(V, terrain, 0.0, x0=start, bounds=(lo, hi))
    with pytest.raises(InvalidParameterError, match="shape"):
        optimal_posture(V, terrain, 0.0, x0=start, bounds=(lo[:5], hi[:5]))
    lo, hi = default_posture_bounds(V)
    far = np.array(start)
    far[2] = lo[2] - 0.01
    with pytest.raises(InvalidParameterError, match="x0 z_g = .* outside the bounds"):
        optimal_posture(V, terrain, 0.0, x0=far, bounds=(lo, hi))
    far = np.array(start)
    far[0] = math.nan
    with pytest.raises(InvalidParameterError, match="NaN"):
        optimal_posture(V, terrain, 0.0, x0=far, bounds=(lo, hi))
    with pytest.raises(InvalidParameterError, match="shape"):
        optimal_posture(V, terrain, 0.0, x0=start[:4], bounds=(lo, hi))


_DRIVE_SCRIPT = """
import json, math
from hylos.analysis import slope_terrain
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture
v = HylosClosedForm()
b, c = default_posture_bounds(v), default_clearance(v)
p = optimal_posture(v, slope_terrain(0.4), 0.3).p
out = []
for k in range(6):
    r = optimal_posture(v, slope_terrain(0.4 + 0.004 * k), 0.3 + 0.015 * k, x0=p, bounds=b,
                        clearance=c)
    p = r.p
    out.append([r.phi.hex(), r.kkt_residual.hex(), [x.hex() for x in r.p.tolist()], r.status.value])
print(json.dumps(out))
"""


@needs_compiled
def test_a_warm_drive_is_the_same_to_the_bit_for_any_blas_thread_count():
    import json
    import os
    import subprocess
    import sys

    runs = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        r = subprocess.run([sys.executable, "-c", _DRIVE_SCRIPT], capture_output=True, text=True,
                           env=env, timeout=300)  # fmt: skip
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert runs[0] == runs[1]
    assert all(tick[3] == "converged" for tick in runs[0])


@needs_compiled
def test_a_loose_tolerance_still_ends_stationary_from_its_warm_start():
    # bench_posture's warm solves at tol 1e-6: two of twenty stopped short of a KKT point
    # (residual 0.0017, 0.0028 > 1e-3), ran every other start and its restarts with the same
    # tolerance and returned STALLED after ~6 ms; continued at the default tolerance from the
    # x0 run's answer they converge near the answer of tol 1e-10
    bounds, clearance = default_posture_bounds(V), default_clearance(V)
    rng = np.random.default_rng(0)
    for _ in range(14):
        eta, th = rng.uniform(0, math.radians(40)), rng.uniform(0, 2 * math.pi)
        cold = optimal_posture(V, slope_terrain(eta), th, bounds=bounds, clearance=clearance)
        eta2 = min(max(eta + rng.uniform(-1, 1) * math.radians(1), 0.0), math.radians(41))
        th2 = th + rng.uniform(-1, 1) * math.radians(1)
        kw = dict(x0=cold.p, bounds=bounds, clearance=clearance)
        loose = optimal_posture(V, slope_terrain(eta2), th2, tolerance=1e-6, **kw)
        tight = optimal_posture(V, slope_terrain(eta2), th2, **kw)
        assert loose.converged and loose.kkt_residual <= 1e-3
        assert loose.starts == ("x0",)
        assert loose.phi == pytest.approx(tight.phi, rel=1e-4)  # (a looser stop)
