"""The terrain of paper-sim-irregular: hylos.terrain.heightfield.asymmetric_undulations.

Expected values are derived here from the Hylos parameters (leg geometry and limits, side tip
angle from the statics on a plane), independently of the generator's own numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import analyze, nominal_on_slope
from hylos.errors import InvalidParameterError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.sim.scenario import ENGINES, load_scenario
from hylos.sim.summary import summarize
from hylos.terrain.heightfield import (
    UNDULATIONS,
    UNDULATIONS_BUDGET,
    asymmetric_undulations,
    undulation_profiles,
)

SPEED = 0.30  # [m/s] the paper's Section 5.2
HALF_WHEELBASE = 0.30  # [m] l_x + l_1
HALF_GAUGE = 0.15  # [m] l_y


@pytest.fixture(scope="module")
def terrain():
    return asymmetric_undulations()


def _tracks(terrain, x):
    """Heights under the left and right wheel tracks (the grid's interpolant)."""
    x = np.asarray(x, float)
    left = terrain.height(np.stack([x, np.full_like(x, HALF_GAUGE)], -1))
    right = terrain.height(np.stack([x, np.full_like(x, -HALF_GAUGE)], -1))
    return left, right


def _wheel_heights(terrain, xc):
    """(4, k) ground heights under FL, FR, RL, RR with the centre at xc (heading 0)."""
    fl, fr = _tracks(terrain, xc + HALF_WHEELBASE)
    rl, rr = _tracks(terrain, xc - HALF_WHEELBASE)
    return np.stack([fl, fr, rl, rr])


def test_generator_is_deterministic_and_describes_its_table(terrain):
    again = asymmetric_undulations()
    np.testing.assert_array_equal(terrain.heights, again.heights)
    d = terrain.describe()
    assert d["generator"] == "asymmetric_undulations"
    assert d["undulations"]["left"] == [list(b) for b in UNDULATIONS["left"]]


def test_profiles_are_the_table_and_flat_at_the_start(terrain):
    # by hand: on the common top of the left ridge (+0.125) and right hollow (-0.095) the
    # difference is 0.22 m; at x = 0 (vehicle start, wheels at +-0.30 m) everything is flat
    hl, hr = undulation_profiles(np.array([3.5, 0.0, -0.3, 0.3]))
    assert hl[0] == pytest.approx(0.125) and hr[0] == pytest.approx(-0.095)
    np.testing.assert_allclose(hl[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(hr[1:], 0.0, atol=1e-12)
    # the grid at the tracks agrees with the profiles to the blend's interpolation (< 2 %)
    x = np.linspace(0.0, 6.8, 500)
    gl, gr = _tracks(terrain, x)
    pl, pr = undulation_profiles(x)
    assert np.max(np.abs((gl - gr) - (pl - pr))) < 0.02 * 0.22


def test_rigid_tip_threshold_matches_the_budget():
    """The side tip angle of the rigid nominal posture, from the statics on a plane across the
    heading, and the left-right difference it means over the gauge."""
    v = HylosClosedForm()
    margins = {}
    for deg in (34.0, 36.0):
        q, pose, ter = nominal_on_slope(v, math.radians(deg), math.pi / 2)
        margins[deg] = float(analyze(v, q, pose, ter).evaluation.margin)
    assert margins[34.0] > 0 > margins[36.0]
    # linear interpolation of m_s between 34 and 36 deg
    tip = 34.0 + 2.0 * margins[34.0] / (margins[34.0] - margins[36.0])
    diff = 2 * HALF_GAUGE * math.tan(math.radians(tip))
    assert diff == pytest.approx(UNDULATIONS_BUDGET["rigid_tip_difference_m"], abs=0.002)


def test_left_right_difference_exceeds_the_tip_threshold_long_enough(terrain):
    x = np.arange(-0.5, 7.2, 0.005)
    left, right = _tracks(terrain, x)
    d = left - right
    b = UNDULATIONS_BUDGET
    assert d.max() >= b["difference_min_peak_m"]
    above = d >= b["rigid_tip_difference_m"]
    # one contiguous stretch, longer than the wheelbase and the budget's length
    idx = np.flatnonzero(above)
    assert np.all(np.diff(idx) == 1)
    length = (idx[-1] - idx[0]) * 0.005
    assert length >= b["tip_length_min_m"] > 2 * HALF_WHEELBASE
    assert np.max(np.abs(np.gradient(d, x))) <= b["difference_slope_max"]


def _stroke():
    """Lowest and highest wheel-centre heights relative to the nominal (-l_2) that a leg
    reaches at its nominal wheelbase (x = l_1 from the hip), |alpha| <= 50 deg and
    |beta + 90| <= 50 deg, and the vertical speed there (|alpha_dot|, |beta_dot| <= 0.6)."""
    v = HylosClosedForm()
    p = v.params
    out = []
    for a in np.linspace(-math.radians(50), math.radians(50), 401):
        # l_1 cos a + l_2 cos c = l_1 with c = a + b in (-pi, 0)
        cc = (p.l_1 - p.l_1 * math.cos(a)) / p.l_2
        c = -math.acos(cc)
        b = c - a
        if abs(b + math.pi / 2) > math.radians(50) + 1e-12:
            continue
        z = p.l_1 * math.sin(a) + p.l_2 * math.sin(c)
        jac = np.array(
            [
                [-p.l_1 * math.sin(a) - p.l_2 * math.sin(c), -p.l_2 * math.sin(c)],
                [p.l_1 * math.cos(a) + p.l_2 * math.cos(c), p.l_2 * math.cos(c)],
            ]
        )
        qd = np.linalg.solve(jac, [0.0, 1.0])
        out.append((a, b, z + p.l_2, p.leg_speed / np.max(np.abs(qd))))
    # cross-check one point with the model's own kinematics (Eq. B-1)
    a, b, dz, _ = out[0]
    q = np.tile([0.0, -math.pi / 2, 0.0, 0.0], (4, 1))
    q[0, :2] = a, b
    c = v.chain(q).wheel_center[0]
    assert c[0] == pytest.approx(p.l_x + p.l_1) and c[2] == pytest.approx(dz - p.l_2)
    arr = np.array(out)
    return arr[:, 2].min(), arr[:, 2].max(), arr


def test_leg_stroke_and_speed_budget_hold_along_the_path(terrain):
    low, high, table = _stroke()
    assert low == pytest.approx(-0.118, abs=0.001) and high == pytest.approx(0.166, abs=0.001)
    # the hip alone at the nominal posture: l_1 * 0.6 rad/s
    nominal_speed = HylosClosedForm().params.l_1 * HylosClosedForm().params.leg_speed
    assert nominal_speed == pytest.approx(0.12)
    xc = np.arange(-0.3, 6.9, 0.005)
    h = _wheel_heights(terrain, xc)
    e = h - h.mean(axis=0)  # zero pitch and roll, constant z_g
    b = UNDULATIONS_BUDGET
    assert e.min() >= b["leg_extension_min_m"] > low
    assert e.max() <= b["leg_retraction_max_m"] < high
    de = np.abs(np.gradient(e, xc, axis=1))
    assert de.max() <= b["leg_slope_max"]
    assert SPEED * de.max() <= 0.5 * nominal_speed
    # towards the lower stop the knee slows a leg (0.048 m/s at the stop): the local limit
    # (e_i > 0: ground above the mean, the wheel rises with respect to the platform)
    assert np.all(np.diff(table[:, 2]) > 0)
    speed_at = np.interp(e, table[:, 2], table[:, 3])
    assert np.all(SPEED * de <= speed_at)


def test_twist_demand_within_the_load_balancing_rate(terrain):
    xc = np.arange(-0.3, 6.9, 0.005)
    fl, fr, rl, rr = _wheel_heights(terrain, xc)
    tau = fl - fr - rl + rr
    per_leg = np.max(np.abs(np.gradient(tau, xc))) / 4
    assert per_leg <= UNDULATIONS_BUDGET["twist_slope_per_leg_max"]
    # and the terrain does twist (it is not a pure roll ramp)
    assert np.max(np.abs(tau)) > 0.05


def test_irregular_and_different_on_each_side():
    x = np.arange(0.0, 7.0, 0.005)
    hl, hr = undulation_profiles(x)
    assert not np.allclose(hl, -hr) and not np.allclose(hl, hr)
    # several undulations: sign changes of the slope on each track
    for h in (hl, hr):
        s = np.sign(np.round(np.gradient(h, x), 6))
        s = s[s != 0]
        assert np.count_nonzero(np.diff(s)) >= 4
    nz = x[(np.abs(hl) + np.abs(hr)) > 1e-9]
    assert 5.0 <= nz[-1] - nz[0] <= 6.5


def test_bad_parameters_are_named():
    with pytest.raises(InvalidParameterError, match="half_gauge"):
        asymmetric_undulations(half_gauge=0.7)
    with pytest.raises(InvalidParameterError, match="cell"):
        asymmetric_undulations(cell=0.0)


def test_scenario_uses_it_on_the_kinematic_engine():
    sc = load_scenario("paper-sim-irregular")
    ter = sc.build_terrain()
    np.testing.assert_array_equal(ter.heights, asymmetric_undulations().heights)
    assert ter.outside == "clamp"


def test_kinematic_rigid_tips_over_and_controlled_holds():
    """The paper's Section 5.2 claims on our terrain, quasi-static engine: the rigid nominal
    posture tips over (m_s < 0) on the plateau; the sub-optimal controller keeps all four
    wheels loaded (min normal force above half the mean, as in the paper) and m_s > 0.3.
    Roll error bound: the P loop's lag w / K + w T (K = 2 /s, T = 0.1 s) at the largest ground
    roll rate w = v |dd/dx| / gauge <= 0.30 * 0.20 / 0.30 = 0.2 rad/s: 0.12 rad (6.9 deg)."""
    sc = load_scenario("paper-sim-irregular").with_overrides(engine="kinematic")
    rigid = summarize(ENGINES["kinematic"](sc.with_overrides(controller="none", duration=14.0)))
    assert rigid["tipped_over"] and rigid["margin_min_rad"] < 0
    assert rigid["wheel_lift_fraction"] > 0.3
    held = summarize(ENGINES["kinematic"](sc.with_overrides(controller="suboptimal")))
    assert not held["tipped_over"]
    assert held["wheel_lift_fraction"] == 0.0
    assert held["min_normal_over_mean"] > 0.5
    assert held["margin_min_rad"] > 0.3
    assert held["roll_error_max_deg"] < math.degrees(0.2 / 2.0 + 0.2 * 0.1)
