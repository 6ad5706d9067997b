"""A slope map's warm solves start from the optimum extrapolated along the slopes
(optimal_map.MAP_WARM_EXTRAPOLATE), checked by a short run from the previous optimum: the
optimum's Phi per cell against the earlier path (the previous optimum alone) on a coarse grid
of the default 1-deg step, where a speed-up must not change it by more than stated."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from hylos.model.registry import get_vehicle
from hylos.posture import optimal_map
from hylos.posture.optimal import default_clearance, default_posture_bounds
from hylos.posture.optimal_map import _extrapolated, heading_chains
from hylos.posture.slope_map import MAP_TOLERANCE

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
#: (vehicle, headings [deg]): the quadruped's rear headings are its hardest chains
CASES = [
    ("quadruped", (100.0, 150.0)),
    (str(ZOO / "rover6.urdf"), (60.0, 120.0)),
    (str(ZOO / "slider4.xml"), (60.0, 120.0)),
]


def _chains(vehicle, headings, extrapolate, monkeypatch):
    monkeypatch.setattr(optimal_map, "MAP_WARM_EXTRAPOLATE", extrapolate)
    opts = dict(
        bounds=default_posture_bounds(vehicle), clearance=default_clearance(vehicle),
        tolerance=MAP_TOLERANCE,
    )  # fmt: skip
    slopes = np.radians(np.arange(0.0, 41.0, 1.0))[::2]  # 2-deg steps to 40 deg
    chains = heading_chains(
        vehicle, slopes, np.radians(headings), vehicle.friction, opts, workers=1,
        stop_early=False,
    )  # fmt: skip
    return np.array([c.phi for c in chains])


@pytest.mark.skipif(os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="slow uncompiled")
@pytest.mark.parametrize("name,headings", CASES)
def test_extrapolated_warm_starts_keep_the_optimum(name, headings, monkeypatch):
    """Every cell admissible where the earlier path found an admissible optimum; rover6 and
    slider4 no worse than 1e-6 in any cell; the quadruped (many local minima: a chain whose
    path changes lands in other ones, either way) per cell at most 1.25 x and on average
    (mean log ratio) at most 0.02 above, as forward differences were held to (measured here:
    0.77-1.19 x, mean log +0.0005 on 60/100/120/150 deg)."""
    v = get_vehicle(name)
    earlier = _chains(v, headings, False, monkeypatch)
    new = _chains(v, headings, True, monkeypatch)
    ok = np.isfinite(earlier)
    assert ok.sum() >= 30
    assert np.all(np.isfinite(new[ok]))
    ratio = new[ok] / earlier[ok]
    if name == "quadruped":
        assert np.max(ratio) <= 1.25
        assert np.mean(np.log(ratio)) <= 0.02
    else:
        assert np.max(ratio) <= 1 + 1e-6


def test_the_extrapolated_start_is_linear_and_stays_in_the_box():
    class Res:
        def __init__(self, p):
            self.p = np.asarray(p, dtype=float)

    slopes = np.radians([0.0, 1.0, 2.0, 4.0])
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 0.5])
    guess = _extrapolated(Res([0.2, 0.1]), Res([0.1, 0.0]), slopes, 3, (lo, hi))
    np.testing.assert_allclose(guess, [0.4, 0.3])  # twice the last step: 2 deg after 1 deg
    guess = _extrapolated(Res([0.2, 0.4]), Res([0.1, 0.0]), slopes, 2, (lo, hi))
    np.testing.assert_allclose(guess, [0.3, 0.5])  # 0.8 clipped to the box
    assert _extrapolated(Res([0.2, 0.4]), None, slopes, 2, (lo, hi)) is None
    assert math.isfinite(float(np.sum(_extrapolated(Res([0, 0]), Res([0, 0]), slopes, 2, None))))


@pytest.mark.skipif(os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="slow uncompiled")
@pytest.mark.parametrize("name", ["quadruped", str(ZOO / "rover6.urdf")])
def test_short_solves_past_the_controllability_limit_keep_the_limits(name, monkeypatch):
    """Past a heading's controllability limit the warm solves run at most
    MAP_PAST_ITERATIONS iterations (optimal_map.MAP_PAST_CONTROLLABILITY): the same
    stability, controllability and workspace limits, the same admissible cells, and the
    cells before the limit the same optimum, as every slope solved alike (2-deg grid to 60 deg;
    rover6's stability limit at 45 deg is 41 deg on the 1-deg grid, well inside it)."""
    from hylos.posture.slope_grid import first_crossing

    v = get_vehicle(name)
    opts = dict(
        bounds=default_posture_bounds(v), clearance=default_clearance(v), tolerance=MAP_TOLERANCE
    )
    slopes = np.radians(np.arange(0.0, 61.0, 2.0))
    runs = []
    for past in (False, True):
        monkeypatch.setattr(optimal_map, "MAP_PAST_CONTROLLABILITY", past)
        runs.append(
            heading_chains(v, slopes, np.radians([45.0, 135.0]), v.friction, opts, workers=1)
        )
    for before, after in zip(*runs, strict=True):
        for a, b in (
            (before.margin, after.margin),
            (v.friction - before.rho_max, v.friction - after.rho_max),
            (before.workspace, after.workspace),
        ):
            assert np.array_equal(first_crossing(slopes, a)[0], first_crossing(slopes, b)[0])
        assert np.array_equal(np.isfinite(before.phi), np.isfinite(after.phi))
        crossed = int(np.argmax(~(v.friction - before.rho_max > 0)))
        assert crossed > 0
        assert np.array_equal(before.phi[: crossed + 1], after.phi[: crossed + 1])


@pytest.mark.parametrize("switch", [5, 6])
def test_a_check_left_out_is_run_once_the_next_one_finds_a_lower_branch(switch, monkeypatch):
    """A stand-in optimiser with two branches: the upper one (Phi 10 + eta) wherever a run
    starts on it, the lower one (Phi 5 + eta) from slope ``switch`` on, found there by the
    check from the previous optimum (a run of MAP_SCOUT_ITERATIONS) or from a start on it.
    Checking every other slope (MAP_SCOUT_EVERY = 2: at slopes 2, 4, 6, ...), the chain
    records the lower branch from ``switch`` on, as checking every slope does: a switch at
    the unchecked slope 5 is found by the check at 6, which runs the one left out at 5."""
    from types import SimpleNamespace

    import hylos.analysis
    from hylos.model.hylos_closed_form import HylosClosedForm
    from hylos.posture.optimal_result import OptimizationStatus

    vehicle = HylosClosedForm()
    slopes = np.arange(12) * 0.05
    calls = []

    def fake(vehicle_, eta, heading, x0=None, **kwargs):
        check = kwargs.get("max_iterations") == optimal_map.MAP_SCOUT_ITERATIONS
        calls.append(check)
        step = int(round(eta / 0.05))
        lower = step >= switch and (check or (x0 is not None and x0[0] > 0.5))
        return SimpleNamespace(
            p=np.full(7, 1.0 if lower else 0.0), margin=0.5, rho_max=0.1,
            q=vehicle.q_nominal, phi=(5.0 if lower else 10.0) + eta, max_violation=0.0,
            status=OptimizationStatus.CONVERGED,
        )  # fmt: skip

    monkeypatch.setattr(hylos.analysis, "slope_terrain", lambda eta: eta)
    monkeypatch.setattr(optimal_map, "optimal_posture", fake)
    phis, checks = [], []
    for every in (1, 2):
        monkeypatch.setattr(optimal_map, "MAP_SCOUT_EVERY", every)
        calls.clear()
        chain = optimal_map.heading_chain(vehicle, slopes, 0.0, 0.8, {}, stop_early=False)
        phis.append(chain.phi)
        checks.append(sum(calls))
    expected = np.where(np.arange(12) >= switch, 5.0, 10.0) + slopes
    np.testing.assert_array_equal(phis[0], expected)
    np.testing.assert_array_equal(phis[1], expected)
    assert checks[1] < checks[0]
