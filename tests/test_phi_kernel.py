"""The compiled Phi kernel (posture/phi_kernel.py): equal to the NumPy reference, exact Jacobians,
deterministic optimiser answers for any BLAS thread count."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from hylos.analysis import evaluate, slope_terrain
from hylos.errors import UnreachablePostureError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture import phi_kernel as pk
from hylos.posture.inverse import posture_to_configuration
from hylos.posture.optimal import optimal_posture
from hylos.posture.optimal_problem import PostureProblem, default_clearance
from hylos.posture.seeds import nominal_posture_vector
from hylos.posture.units import JointMargin
from hylos.terrain.plane import PlaneTerrain

V = HylosClosedForm()
pk.compiled_jacobian()  # compiled (or loaded) now: the tests below need the kernel ready


def problems():
    """(label, exact problem, finite-difference problem) over flags, slopes and placements."""
    rng = np.random.default_rng(5)
    out = []
    flags = [
        ("exact", "force-angle", False, 0.0),
        ("paper", "force-angle", False, 0.0),
        ("exact", "axis-centre", False, 0.0),
        ("exact", "force-angle", True, 0.0),
        ("paper", "axis-centre", True, 0.1),
    ]
    for contact, stability, lump, margin in flags:
        slope, azimuth = rng.uniform(0, math.radians(40)), rng.uniform(-3, 3)
        terrain = PlaneTerrain(slope, azimuth, z0=rng.uniform(-1, 1))
        xy, yaw = rng.uniform(-2, 2, 2), rng.uniform(-4, 4)
        args = (
            V, terrain, xy, yaw, 1.0, 0.7, contact, stability, lump, default_clearance(V),
            JointMargin(margin, 0.0),
        )  # fmt: skip
        exact = PostureProblem(*args)
        fd = PostureProblem(*args, exact_gradients=False)
        assert exact.exact_gradients and not fd.exact_gradients
        out.append((f"{contact}/{stability}/lump={lump}/margin={margin}", exact, fd))
    return out


def near_postures(n, seed):
    rng = np.random.default_rng(seed)
    p0 = nominal_posture_vector(V)
    P = p0 + rng.normal(0.0, [0.2, 0.2, 0.05, 0.08, 0.08, 0.08, 0.08], (n, 7))
    P[: n // 2, 2] *= 0.4  # crouched bodies too, hips near the clearance
    return P


def test_values_equal_the_numpy_reference():
    P = near_postures(40, 1)
    for label, exact, fd in problems():
        ref = fd.terms(P)
        phi, g = exact.values(P)
        finite = np.isfinite(ref["phi"])
        assert np.array_equal(finite, np.isfinite(phi)), label
        assert finite.sum() > 5, label  # admissible postures were compared
        assert np.allclose(phi[finite], ref["phi"][finite], rtol=1e-9, atol=0), label
        assert np.allclose(g, ref["g"], rtol=0, atol=1e-9), label
        for k in np.nonzero(finite)[0][:5]:
            one = exact.posture_terms(P[k])
            ev = ref["ev"]
            assert np.allclose(one["theta"], ev.theta[k], atol=1e-9), label
            assert np.allclose(one["rho"], ev.rho[k], atol=1e-9), label
            assert np.allclose(one["forces"], ev.forces[k], atol=1e-7), label
            assert np.allclose(one["q"], ref["q"][k], atol=1e-9), label
            assert np.allclose(one["pos"], ref["pos"][k], atol=1e-9), label


def test_values_equal_analysis_evaluate():
    # the kernel's real part against the project's full evaluation of the same configuration
    P = near_postures(30, 3)
    terrain, yaw = PlaneTerrain(math.radians(25), 0.4, z0=0.3), 1.1
    exact = PostureProblem(V, terrain, np.zeros(2), yaw, 1.0, 1.0, "exact", "force-angle", False,
                           default_clearance(V))  # fmt: skip
    compared = 0
    for p in P:
        one = exact.posture_terms(p)
        if not np.all(np.isfinite(one["theta"])) or np.any(one["forces"][:, 2] <= 0):
            continue
        try:
            sol = posture_to_configuration(V, p, terrain, (0, 0), yaw, check_limits=False)
        except UnreachablePostureError:  # beyond the two-link reach: no configuration
            continue
        ev = evaluate(V, sol.q, sol.pose.position, sol.pose.rotation, terrain,
                      allow_outside_limits=True)  # fmt: skip
        assert np.allclose(one["q"], sol.q, rtol=0, atol=1e-12)
        assert np.allclose(one["theta"], ev.theta, rtol=1e-12, atol=1e-14)
        assert np.allclose(one["forces"], ev.forces, rtol=1e-12, atol=1e-11)
        assert np.allclose(one["rho"], ev.rho, rtol=1e-12, atol=1e-14)
        phi, _ = exact.values(p[None])
        if np.isfinite(ev.phi):
            assert phi[0] == pytest.approx(float(ev.phi), rel=1e-12)
        compared += 1
    assert compared >= 10


def test_until_the_kernel_is_compiled_the_solver_uses_finite_differences(monkeypatch, tmp_path):
    started = []
    monkeypatch.setattr(pk, "kernel_ready", lambda: False)
    monkeypatch.setattr(pk, "compile_in_background", lambda: started.append(True))
    args = (np.zeros(2), 0.0, 1.0, 1.0, "exact", "force-angle", False, default_clearance(V))
    prob = PostureProblem(V, slope_terrain(0.3), *args)
    assert not prob.exact_gradients and started  # no wait: FD now, the compiler started
    res = optimal_posture(V, slope_terrain(0.3), 0.5)
    assert res.gradient == "central finite differences" and res.converged
    # an empty cache folder holds no compiled kernel for this source
    import hylos._compile_cache as cc

    monkeypatch.setattr(cc, "cache_folder_of", lambda source: tmp_path)
    assert not pk._cached_for_current_source()


def test_kernel_ready_asks_the_cache_while_a_background_compile_runs(monkeypatch):
    # the background warm-up is kept as its pid (hylos.warmup.compile_in_background returns
    # an int or None): kernel_ready called .poll() on it, an AttributeError on the second
    # optimal_posture of a process that started without a cached kernel
    from hylos.control.jit import numba_or_none

    monkeypatch.setattr(pk, "_COMPILED", {})
    for pid in (4242, None):
        monkeypatch.setattr(pk, "_BACKGROUND", [pid])
        monkeypatch.setattr(pk, "_cached_for_current_source", lambda: False)
        assert pk.kernel_ready() is (numba_or_none() is None)
        monkeypatch.setattr(pk, "_cached_for_current_source", lambda: True)
        assert pk.kernel_ready() is True


def test_jacobians_equal_central_differences():
    P = near_postures(6, 2)
    for label, exact, fd in problems():
        for p in P:
            a, b = exact.with_gradient(p), fd.with_gradient(p)
            if not (np.isfinite(a["phi"]) and a["phi_ext"] < 1e6):
                continue
            scale = max(1.0, float(np.max(np.abs(b["grad"]))))
            assert np.allclose(a["grad"], b["grad"], rtol=1e-5, atol=1e-5 * scale), label
            assert np.allclose(a["gjac"], b["gjac"], rtol=1e-5, atol=1e-6), label
            assert a["phi_ext"] == pytest.approx(b["phi_ext"], rel=1e-9), label


def test_the_kernel_is_used_only_where_it_applies():
    from hylos.terrain.heightfield import HeightfieldTerrain

    hf = HeightfieldTerrain(np.zeros((4, 4)), 1.0)
    args = (np.zeros(2), 0.0, 1.0, 1.0, "exact", "force-angle", False, default_clearance(V))
    assert not PostureProblem(V, hf, *args).exact_gradients
    assert PostureProblem(V, slope_terrain(0.2), *args).exact_gradients
    res = optimal_posture(V, slope_terrain(0.2), 0.4)
    assert res.gradient == "exact (complex step)"


def _optimize_in_subprocess(threads: str, slope: int, heading: int) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
    cmd = [sys.executable, "-m", "hylos.cli.main", "optimize", "--slope", str(slope)]
    cmd += ["--heading", str(heading), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    data.pop("solve_time_s")
    return data


def _same_answer(one: dict, two: dict) -> None:
    assert one["status"] == two["status"] == "converged"
    assert one["phi"] == pytest.approx(two["phi"], rel=1e-9)
    assert np.allclose(list(one["posture"].values()), list(two["posture"].values()), atol=1e-9)
    assert one["active_bounds"] == two["active_bounds"]


@pytest.mark.slow
@pytest.mark.parametrize("slope, heading", [(25, 90), (30, 60), (40, 30)])
def test_the_other_issue_cases_give_the_same_answer_for_any_thread_count(slope, heading):
    _same_answer(_optimize_in_subprocess("1", slope, heading),
                 _optimize_in_subprocess("2", slope, heading))  # fmt: skip


def test_optimize_gives_the_same_answer_for_any_blas_thread_count():
    # 35/45: the finite-difference solver stalled at Phi 14.87 with the default thread count and
    # converged to 6.57 with one thread
    # converged to 6.57 with one thread. SciPy's SLSQP itself calls BLAS, so the last digits
    # (1e-14 here) may still differ between thread counts; the answer is the same
    _same_answer(_optimize_in_subprocess("1", 35, 45), _optimize_in_subprocess("2", 35, 45))


def test_scouting_with_exact_gradients_is_not_worse_than_running_every_start(monkeypatch):
    # 35/90: with one scout continued, the nominal start ended non-stationary at Phi 8.48 while
    # every start run to convergence (the finite-difference path) reaches 8.197
    import hylos.posture.optimal_problem as problem

    terrain, yaw = slope_terrain(math.radians(35)), math.radians(90)
    exact = optimal_posture(V, terrain, yaw)
    assert exact.gradient == "exact (complex step)"
    monkeypatch.setattr(problem, "EXACT_GRADIENTS", False)
    every = optimal_posture(V, terrain, yaw)
    assert every.gradient == "central finite differences"
    assert exact.converged and exact.admissible
    assert exact.phi <= every.phi * (1 + 1e-6)
