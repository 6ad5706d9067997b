"""Slope maps of Fig. 8: shape of the limits, writers, figure, bad input."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from hylos.errors import InvalidParameterError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams
from hylos.posture.slope_map import CRITERIA, first_crossing, slope_map

V = HylosClosedForm()
RES = math.radians(1.0)


@pytest.fixture(scope="module")
def fast_map():
    return slope_map(V, postures=("nominal", "suboptimal"))


@pytest.fixture(scope="module")
def optimal_map():
    return slope_map(
        V,
        postures=("nominal", "optimal"),
        resolution=math.radians(4.0),
        heading_resolution=math.radians(45.0),
        max_slope=math.radians(40.0),
    )


def test_first_crossing_interpolates_linearly():
    slopes = np.radians(np.arange(0, 11.0))
    # a margin 0.3 - eta crosses zero at eta = 0.3 rad = 17.19 deg; on this grid it never fails
    lim, bnd = first_crossing(slopes, 0.3 - slopes)
    assert not bnd and lim == slopes[-1]
    lim, bnd = first_crossing(slopes, np.radians(6.5) - slopes)
    assert bnd and np.isclose(lim, np.radians(6.5))
    lim, bnd = first_crossing(slopes, np.where(slopes < np.radians(4.5), 1.0, -np.inf))
    assert bnd and np.isclose(lim, np.radians(4.0))  # no slope information: the last good slope
    lim, bnd = first_crossing(slopes, -np.ones(11))
    assert bnd and lim == 0.0


def test_nominal_limits_are_smallest_across_the_slope(fast_map):
    k = fast_map.postures.index("nominal")
    th = np.degrees(fast_map.headings)
    stab = fast_map.limits["stability"][k]
    ctrl = fast_map.limits["controllability"][k]
    i0, i90 = 0, int(np.argmin(np.abs(th - 90)))
    # the gauge (0.30 m) is smaller than the wheelbase (0.60 m): tipping sideways comes first
    assert round(th[np.argmin(stab)]) % 180 == 90
    assert stab[i90] < stab[i0] - math.radians(10)
    # controllability is worst away from the fall line too (within 45 deg of pi/2)
    assert 45 <= th[np.argmin(ctrl)] % 180 <= 135
    assert ctrl[i90] < ctrl[i0]


def test_suboptimal_controllability_is_isotropic_at_atan_fs():
    for mu in (0.8, 0.5):
        m = slope_map(V, friction=mu, postures=("suboptimal",))
        lim = m.limits["controllability"][0]
        assert np.all(m.bounded["controllability"][0])
        assert np.max(np.abs(lim - math.atan(mu))) <= RES
        # where the legs really reach (leg masses included) it holds as well
        reach = ~m.beyond_reach[0]
        j = np.nonzero(reach[:, np.searchsorted(m.slopes, lim.max())])[0]
        assert j.size > 0
        assert np.max(np.abs(lim[j] - math.atan(mu))) <= RES


def test_suboptimal_domain_contains_the_nominal_one(fast_map):
    kn, ks = fast_map.postures.index("nominal"), fast_map.postures.index("suboptimal")
    for crit in ("stability", "controllability"):
        assert np.all(fast_map.limits[crit][ks] >= fast_map.limits[crit][kn] - 1e-12), crit
    # and in practice it is bounded by the leg workspace, as the paper says
    assert np.all(fast_map.bounded["workspace"][ks])
    assert not np.any(fast_map.bounded["workspace"][kn])


def test_workspace_limit_matches_the_inverse_model(fast_map):
    from hylos.errors import UnreachablePostureError
    from hylos.posture.slope_map import suboptimal_on_slope

    ks = fast_map.postures.index("suboptimal")
    for j in (0, 6, 18):
        th = float(fast_map.headings[j])
        lim = fast_map.limits["workspace"][ks, j]
        suboptimal_on_slope(V, lim - 0.01, th)  # inside: fine
        with pytest.raises(UnreachablePostureError):
            suboptimal_on_slope(V, lim + 0.01, th)


def test_mirror_symmetry_is_what_a_full_computation_gives():
    kw = dict(
        postures=("nominal", "suboptimal"),
        resolution=math.radians(3),
        heading_resolution=math.radians(30),
    )
    a = slope_map(V, mirror=True, **kw)
    b = slope_map(V, mirror=False, **kw)
    for crit in CRITERIA:
        assert np.allclose(a.limits[crit], b.limits[crit], atol=1e-9)


def test_optimal_map(optimal_map):
    kn, ko = optimal_map.postures.index("nominal"), optimal_map.postures.index("optimal")
    # the optimum is always inside the workspace
    assert not np.any(optimal_map.bounded["workspace"][ko])
    for crit in ("stability", "controllability"):
        assert np.all(optimal_map.limits[crit][ko] >= optimal_map.limits[crit][kn]), crit


def test_writers_round_trip(fast_map, tmp_path):
    lim_path, grid_path = fast_map.write_csv(tmp_path)
    rows = list(csv.DictReader(lim_path.open()))
    assert len(rows) == len(fast_map.postures) * fast_map.headings.size
    k = fast_map.postures.index("suboptimal")
    for row in rows:
        if row["posture"] != "suboptimal":
            continue
        j = int(round(float(row["heading_deg"]) / 5.0))
        assert float(row["controllability_limit_deg"]) == pytest.approx(
            math.degrees(fast_map.limits["controllability"][k, j]), rel=1e-5
        )
    grid = list(csv.DictReader(grid_path.open()))
    assert len(grid) == len(fast_map.postures) * fast_map.headings.size * fast_map.slopes.size
    data = json.loads(fast_map.write_json(tmp_path / "m.json").read_text())
    assert data["limits_deg"]["nominal"]["stability"]["limit"] == pytest.approx(
        np.degrees(fast_map.limits["stability"][0]).tolist()
    )


def test_result_is_read_only(fast_map):
    with pytest.raises(ValueError):
        fast_map.limits["stability"][0, 0] = 1.0
    with pytest.raises(ValueError):
        fast_map.margin[0, 0, 0] = 1.0


def test_figure(fast_map, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    from hylos.report.slope_map_figure import slope_map_figure

    path = tmp_path / "fig8.png"
    fig = slope_map_figure(fast_map, path)
    assert path.stat().st_size > 10_000
    axes = fig.axes
    assert len(axes) == len(fast_map.postures)
    ks = fast_map.postures.index("suboptimal")
    ctrl = [ln for ln in axes[ks].lines if "controllability" in ln.get_label()][0]
    r = ctrl.get_ydata()
    assert np.allclose(r[:-1], np.degrees(fast_map.limits["controllability"][ks]))
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"resolution": 0.0}, "resolution"),
        ({"heading_resolution": math.radians(7)}, "divide 360"),
        ({"max_slope": math.radians(89.5)}, "max slope"),
        ({"postures": ("nominal", "rigid")}, "postures"),
        ({"postures": ()}, "postures"),
        ({"friction": -1.0}, "friction"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        slope_map(V, **kwargs)


def test_wider_platform_moves_the_nominal_limit():
    # a second, independent check of the sideways limit: doubling the gauge raises it
    wide = HylosClosedForm(HylosParams(l_y=0.30))
    kw = dict(postures=("nominal",), heading_resolution=math.radians(90))
    a = slope_map(V, **kw).limits["stability"][0, 1]
    b = slope_map(wide, **kw).limits["stability"][0, 1]
    assert b > a + math.radians(5)


# --- mirror symmetry of any vehicle, early stop, partial maps (issue 11 item 5) ---------------
def _zoo(name):
    from pathlib import Path

    from hylos.model.registry import get_vehicle

    path = Path(__file__).resolve().parents[1] / "examples" / "vehicles" / name
    return get_vehicle(path if path.suffix else name)


@pytest.mark.parametrize(
    "name",
    [
        "quadruped",
        "rover6.urdf",
    ],
)
def test_mirror_found_for_symmetric_vehicles_and_gives_the_full_map(name):
    from hylos.model.symmetry import mirror_pairs

    v = _zoo(name)
    sigma = mirror_pairs(v)
    assert sigma is not None and all(sigma[sigma[i]] == i != sigma[i] for i in range(v.n_legs))
    kw = dict(postures=("nominal", "suboptimal"), resolution=math.radians(3.0),
              heading_resolution=math.radians(30.0), max_slope=math.radians(45.0))  # fmt: skip
    folded = slope_map(v, **kw)  # default: mirror found
    full = slope_map(v, mirror=False, **kw)
    for crit in CRITERIA:
        assert np.allclose(folded.limits[crit], full.limits[crit], atol=1e-9), crit
        assert np.array_equal(folded.bounded[crit], full.bounded[crit]), crit


def test_mirror_refused_for_a_lopsided_vehicle():
    import dataclasses

    from hylos.model.symmetry import is_mirror_symmetric, mirror_pairs

    class Lopsided(HylosClosedForm):  # a payload 2 cm to the left
        def chain(self, q):
            ch = super().chain(q)
            return dataclasses.replace(ch, com=np.asarray(ch.com) + [0.0, 0.02, 0.0])

    assert mirror_pairs(V) == (1, 0, 3, 2)
    assert not is_mirror_symmetric(Lopsided())
    assert not is_mirror_symmetric(_zoo("rocker6.xml"))  # shared passive joints: not followed


def test_interrupted_cli_run_keeps_the_finished_postures(tmp_path, monkeypatch, capsys):
    import hylos.posture.optimal_map as om
    from hylos.cli.main import main

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(om, "optimal_posture", interrupted)
    out = tmp_path / "map"
    argv = ["slope-map", "--resolution", "5", "--heading-resolution", "45", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 130
    data = json.loads((out / "slope_map.json").read_text())
    assert list(data["limits_deg"]) == ["nominal", "suboptimal"]
    assert data["postures_pending"] == ["optimal"]
    assert (out / "slope_limits.csv").is_file() and (out / "slope_map.png").is_file()
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["status"] == "interrupted" and "slope_map.json" in manifest["outputs"]
    assert (out / "INCOMPLETE").is_file()


def test_finished_postures_are_on_disk_before_the_optimal_map_starts(tmp_path, monkeypatch):
    """Each finished posture's map is written as soon as it is done: when the first optimal
    solve starts, slope_map.json already holds the nominal and sub-optimal limits."""
    import hylos.posture.optimal_map as om
    from hylos.cli.main import main

    out = tmp_path / "map"
    seen = []

    def first_solve(*args, **kwargs):
        data = json.loads((out / "slope_map.json").read_text())
        seen.append((list(data["limits_deg"]), data["postures_pending"]))
        raise KeyboardInterrupt

    monkeypatch.setattr(om, "optimal_posture", first_solve)
    argv = ["slope-map", "--resolution", "5", "--heading-resolution", "45", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 130
    assert seen == [(["nominal", "suboptimal"], ["optimal"])]


def test_optimal_chain_stops_once_every_limit_is_known():
    from hylos.posture.optimal_map import all_crossed

    assert not all_crossed(np.array([1.0, 0.5]), np.array([1.0, -0.1]), np.array([1.0, 1.0]))
    assert all_crossed(np.array([1.0, -0.5]), np.array([1.0, -0.1]), np.array([1.0, np.nan]))
    m = slope_map(
        V, postures=("optimal",), friction=0.3, resolution=math.radians(4.0),
        heading_resolution=math.radians(90.0), max_slope=math.radians(60.0),
    )  # fmt: skip
    # the optimal posture stays stable beyond 60 deg on Hylos: every slope is computed
    assert m.computed.all() and not np.isnan(m.margin).any()


def test_optimal_chain_left_out_slopes_do_not_change_the_limits(monkeypatch):
    """A stand-in optimiser whose margin 0.6 - eta fails at 0.6 rad (36 deg on a 4-deg grid)
    and whose rho_max = k tan(eta) fails at atan(0.8 / k): the chain of each heading stops at
    36 deg, and the limits are those of the whole grid solved in full."""
    from types import SimpleNamespace

    import hylos.analysis
    import hylos.posture.optimal_map as om

    calls = []
    k_rho = [1.2]

    def fake(vehicle, eta, heading, **kwargs):
        calls.append((eta, kwargs))
        m_s = 0.6 - eta
        return SimpleNamespace(
            p=np.zeros(7), margin=m_s, rho_max=k_rho[0] * math.tan(eta), q=V.q_nominal,
            phi=1.0, max_violation=0.0 if m_s > 0 else 1.0,
        )  # fmt: skip

    monkeypatch.setattr(hylos.analysis, "slope_terrain", lambda eta: eta)
    monkeypatch.setattr(om, "optimal_posture", fake)
    kw = dict(
        postures=("optimal",), resolution=math.radians(4.0),
        heading_resolution=math.radians(90.0), max_slope=math.radians(60.0),
        workers=1,  # the stand-in optimiser counts its calls in this process
    )  # fmt: skip
    for k_rho[0] in (1.2, 2.0):  # controllability fails at 36 / 24 deg
        calls.clear()
        m = slope_map(V, **kw)
        n_calls = len(calls)
        full = slope_map(V, stop_early=False, **kw)
        slopes = m.slopes
        stop = int(np.argmax(0.6 - slopes <= 0))
        assert slopes[stop] == pytest.approx(math.radians(36.0))
        # 3 headings computed (mirror), slope 0 solved once; per heading slope 1 warm from
        # slope 0, each later one from the extrapolated start, every MAP_SCOUT_EVERY-th with
        # its check from the previous optimum (MAP_SCOUT_ITERATIONS; the stand-in's Phi is
        # constant, no check gains), the failing slope extrapolated, previous and cold
        checks = len(range(2, stop, om.MAP_SCOUT_EVERY))
        assert n_calls == 3 * (1 + (stop - 2) + checks + 3) + 1
        # past the controllability limit (om.past_limit) the warm solves are short; the
        # checks keep their budget, the cold solve from every seed its own
        crossed = int(np.argmax(0.8 - k_rho[0] * np.tan(slopes) <= 0))  # 36 / 24 deg
        for eta, kwargs in calls[:n_calls]:
            cap = kwargs.get("max_iterations")
            if cap != om.MAP_SCOUT_ITERATIONS:
                past = slopes[crossed] < eta - 1e-12 and "x0" in kwargs
                assert (cap == om.MAP_PAST_ITERATIONS) == past
        assert len(calls) > n_calls + 3 * (len(slopes) - stop - 1)  # the full grid solved all
        assert m.computed[0, :, : stop + 1].all() and full.computed.all()
        assert not m.computed[0, :, stop + 1 :].any()
        assert np.isnan(m.margin[0, :, stop + 1 :]).all()
        for crit in CRITERIA:
            assert np.array_equal(m.limits[crit], full.limits[crit]), crit
            assert np.array_equal(m.bounded[crit], full.bounded[crit]), crit
        not_computed = m.to_dict()["grid_points_not_computed"]["optimal"]
        assert not_computed == 4 * (len(slopes) - stop - 1)
