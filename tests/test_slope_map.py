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
