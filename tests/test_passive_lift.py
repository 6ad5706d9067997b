"""A passive joint limits how the load can shift: analyze warns when a wheel would pull.

tests/data/oscillating_axle4.xml: a four-wheeler whose front axle swings on a passive roll
hinge. On a side slope its uphill rear wheel unloads first; with the axle free in roll, the
chassis then rests on the pivot and the downhill rear wheel, and it tips over before the
force-angle margin of the four contacts reaches 0 (MuJoCo, rigid, heading 90 deg: held at 37 deg
with that wheel lifting 9 % of the time, tipped at 40 deg, where m_s is still +2.6 deg). The
margin is therefore taken over the effective support polygon (hylos.criteria.passive_stability,
tests/test_passive_margin.py), and analyze says which wheels would pull.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hylos.analysis import analyze, nominal_on_slope
from hylos.cli.main import main
from hylos.model.registry import get_vehicle

AXLE = Path(__file__).parent / "data" / "oscillating_axle4.xml"


def _printed(capsys, robot: str, slope_deg: float, heading_deg: float = 90.0) -> str:
    argv = ["analyze", "--robot", robot, "--slope", str(slope_deg), "--heading", str(heading_deg)]
    assert main(argv) == 0
    return capsys.readouterr().out


def _analysis(vehicle, slope_deg: float, heading_deg: float = 90.0):
    q, pose, terrain = nominal_on_slope(vehicle, math.radians(slope_deg), math.radians(heading_deg))
    return analyze(vehicle, q, pose, terrain)


@pytest.fixture(scope="module")
def axle():
    return get_vehicle(AXLE)


def test_uphill_wheel_pulls_before_the_margin_is_spent(axle, capsys) -> None:
    assert axle.passive_groups
    steep = _analysis(axle, 40.0)
    d = steep.to_dict()
    assert 0 < d["contact_margin_deg"] < 5  # m_s over all contacts says it stands
    assert not d["stable"] and d["stability_margin_deg"] < 0  # the effective polygon's does not
    rl = next(w for w in d["wheels"] if w["leg"] == "RL")
    assert rl["normal_N"] < 0  # the min-norm forces (Eq. 13 with tau_passive = 0) pull
    assert steep.lifting_wheels == ("RL",) and d["lifting_wheels"] == ["RL"]
    assert d["passive_joints"] is True
    assert [sorted(v["wheels"]) for v in d["effective_support"]] == [
        ["FL", "RL"], ["FL", "RR"], ["FL", "FR"],
    ]  # fmt: skip
    text = _printed(capsys, str(AXLE), 40.0)
    assert "verdict: TIPS OVER" in text
    assert "warning: the contacts' polygon would hold it" in text
    assert "over all contacts m_s would be 2.56 deg" in text


def test_no_warning_while_every_wheel_presses(axle, capsys) -> None:
    d = _analysis(axle, 30.0).to_dict()
    assert all(w["normal_N"] > 0 for w in d["wheels"])
    assert d["stable"] and 0 < d["stability_margin_deg"] < d["contact_margin_deg"]
    text = _printed(capsys, str(AXLE), 30.0)
    assert d["lifting_wheels"] == [] and "warning:" not in text and "verdict: stable" in text


def test_rigid_vehicle_load_shift_is_not_flagged(capsys) -> None:
    """A vehicle without passive joints: a wheel the min-norm forces pull on is listed, but its
    load can shift to the others (m_s > 0 holds it), so no warning is printed."""
    v = get_vehicle("quadruped")
    assert not v.passive_groups
    flagged = 0
    for slope in (20.0, 30.0, 40.0):
        d = _analysis(v, slope, 90.0).to_dict()
        assert d["passive_joints"] is False and "effective_support" not in d
        flagged += bool(d["lifting_wheels"])
        assert "warning:" not in _printed(capsys, "quadruped", slope)
    assert flagged  # the case arises (a pulling wheel), and is not warned about
