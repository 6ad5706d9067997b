"""Eq. (10) on the effective support polygon of a vehicle with passive joints.

hylos.criteria.passive_stability: the contact forces, parallel to the net applied force, must
hold every passive joint at zero torque (Eq. 9 with tau_passive = 0); the extreme rays of that
cone carry their loads at "effective contacts", whose hull is the support polygon m_s is taken
over. A rigid vehicle keeps the paper's m_s; an oscillating axle's front pair acts as one point
below its pivot (tests/data/oscillating_axle4.xml, MuJoCo: held at 37 deg, tipped at 40 deg).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from hylos.analysis import evaluate, nominal_on_slope
from hylos.criteria.passive_stability import (
    effective_contacts,
    effective_tipover_angles,
    ray_matrix,
    without_neutral_rows,
)
from hylos.criteria.stability import tipover_angles
from hylos.kinetostatics.statics import applied_wrench, generalized_gravity, passive_constraints
from hylos.kinetostatics.velocity import stack_locomotion
from hylos.model.registry import get_vehicle

DATA = Path(__file__).parent / "data"
ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
AXLE = DATA / "oscillating_axle4.xml"
RIGID = ["hylos", "quadruped", "quad_steer.xml", "rover6.urdf", "skid4.urdf", "slider4.xml"]


def _vehicle(name: str):
    return get_vehicle(ZOO / name if "." in name else name)


def _on_slope(v, slope_deg: float, heading_deg: float, **kw):
    q, pose, terrain = nominal_on_slope(v, math.radians(slope_deg), math.radians(heading_deg))
    return q, pose, evaluate(v, q, pose.position, pose.rotation, terrain, **kw)


def _passive_rows(v, q, pose, ev):
    """(P, rhs, f_r world, w) of a placed posture, as evaluate() builds them."""
    chain = v.chain(q)
    R = pose.rotation
    P, rhs = passive_constraints(
        ev.J, generalized_gravity(chain, R), v.passive_groups, v.passive_basis[0]
    )
    w = applied_wrench(R, chain.com, chain.mass)
    return P, rhs, R @ w[:3], w


@pytest.fixture(scope="module")
def axle():
    return get_vehicle(AXLE)


@pytest.mark.parametrize("name", RIGID)
def test_rigid_vehicles_keep_the_papers_margin(name) -> None:
    """No passive joint: evaluate() is unchanged, and the effective polygon of an empty
    constraint set (every contact a ray, ordered by their hull) gives the same m_s."""
    v = _vehicle(name)
    assert not v.passive_groups
    for slope in (0.0, 12.0, 25.0):
        for heading in range(0, 360, 60):
            for method in ("force-angle", "axis-centre", "static"):
                _, _, ev = _on_slope(v, slope, heading, stability_method=method)
                assert ev.effective is None and float(ev.margin) == float(ev.contact_margin)
                f_r = np.array([0.0, 0.0, -ev.mass * 9.81])
                em = effective_tipover_angles(
                    ev.contact.point_world, np.zeros((0, v.n_legs)), ev.com_world, f_r,
                    method=method,
                )  # fmt: skip
                expected = ev.method_margin if method == "static" else ev.margin
                assert abs(float(em.margin) - float(expected)) <= 1e-12
                assert sorted(em.cycles[0]) == sorted(v.support_cycle)  # the contacts' hull


def test_oscillating_axle_margin_crosses_zero_between_held_and_tipped(axle) -> None:
    """MuJoCo (rigid, heading 90, friction 1.5): held at 37 deg, tipped at 40 deg, where the
    contacts' m_s is still +2.6 deg. The effective margin is > 0 at 37 and < 0 at 40."""
    _, _, held = _on_slope(axle, 37.0, 90.0)
    _, _, tipped = _on_slope(axle, 40.0, 90.0)
    assert held.contact_margin > 0 and tipped.contact_margin > 0  # m_s alone says it stands
    assert held.margin > 0 > tipped.margin
    assert held.margin < held.contact_margin
    assert np.isfinite(held.phi) and np.isinf(tipped.phi)  # Eq. (12) on the same polygon
    for heading in (45.0, 270.0):  # either side, and with a pitch component
        _, _, ev = _on_slope(axle, 40.0, heading)
        assert ev.contact_margin > 0 > ev.margin


def test_oscillating_axle_on_level_ground_is_its_stability_triangle(axle) -> None:
    """Level ground: the rear wheels and the front pair's single point below the pivot (the
    midpoint of the front contacts, loads 1/2 each): the triangle's Eq. (10), built apart."""
    _, _, ev = _on_slope(axle, 0.0, 0.0)
    legs = axle.leg_names
    eff = ev.effective.contacts
    vertices = {
        "+".join(legs[i] for i in eff.supports[k]): eff.points[k] for k in ev.effective.cycles[0]
    }
    assert sorted(vertices) == ["FL+FR", "RL", "RR"]
    p = ev.contact.point_world
    front = 0.5 * (p[legs.index("FL")] + p[legs.index("FR")])
    np.testing.assert_allclose(vertices["FL+FR"], front, atol=1e-12)
    triangle = np.stack([p[legs.index("RL")], p[legs.index("RR")], front])
    d = triangle - triangle[0]
    ccw = (0, 1, 2) if np.cross(d[1], d[2])[2] > 0 else (0, 2, 1)
    theta = tipover_angles(triangle, ev.com_world, np.array([0, 0, -1.0]), ccw)
    assert abs(float(ev.margin) - float(np.min(theta))) <= 1e-12
    assert ev.margin < ev.contact_margin - math.radians(10)  # much narrower than the rectangle


def _equilibrium_exists(points, A, com, u) -> bool:
    """An LP, apart from the ray enumeration: lambda >= 0 with A lambda = 0, sum 1, and the
    parallel forces lambda_i u at the contacts balancing the weight about ``com``."""
    n = points.shape[0]
    moment = np.cross(points - com, u).T  # (3, n): sum lambda_i (p_i - c) x u = 0
    A_eq = np.vstack([A, np.ones((1, n)), moment])
    b_eq = np.concatenate([np.zeros(A.shape[0]), [1.0], np.zeros(3)])
    res = linprog(np.zeros(n), A_eq=A_eq, b_eq=b_eq, bounds=[(0, None)] * n, method="highs")
    return res.status == 0


@pytest.mark.parametrize(("slope", "heading"), [(0.0, 0.0), (20.0, 90.0), (35.0, 45.0)])
def test_effective_polygon_is_where_the_mechanism_can_stand(axle, slope, heading) -> None:
    """Shifting the centre of mass over a grid: the effective polygon's static margin is > 0
    exactly where an LP finds parallel forces with the passive joint at zero torque."""
    q, pose, ev = _on_slope(axle, slope, heading)
    P, rhs, f_r, _ = _passive_rows(axle, q, pose, ev)
    A = ray_matrix(ev.contact.frame_world, P, rhs, f_r)
    u = -f_r / np.linalg.norm(f_r)
    e1 = np.cross(u, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    checked = {True: 0, False: 0}
    for a in np.linspace(-0.5, 0.5, 11):
        for b in np.linspace(-0.4, 0.4, 9):
            com = ev.com_world + a * e1 + b * e2
            m = float(
                effective_tipover_angles(ev.contact.point_world, A, com, f_r, None, "static").margin
            )
            if abs(m) < 1e-4:  # [m] on an edge: either answer
                continue
            inside = _equilibrium_exists(ev.contact.point_world, A, com, u)
            assert inside == (m > 0), (a, b, m)
            checked[inside] += 1
    assert checked[True] > 5 and checked[False] > 5


def test_rays_hold_the_passive_joints_at_zero_torque(axle) -> None:
    """Every effective contact's loads satisfy A lambda = 0 with lambda >= 0, on the minimal
    support (no wheel of a ray can be dropped)."""
    q, pose, ev = _on_slope(axle, 30.0, 60.0)
    P, rhs, f_r, _ = _passive_rows(axle, q, pose, ev)
    A = ray_matrix(ev.contact.frame_world, P, rhs, f_r)
    eff = effective_contacts(ev.contact.point_world, A)
    assert np.sum(eff.valid) >= 3
    for k in np.flatnonzero(eff.valid):
        lam = eff.loads[k]
        np.testing.assert_allclose(A @ lam, 0.0, atol=1e-12)
        support = np.flatnonzero(lam > 0)
        assert tuple(support) == eff.supports[k] and np.isclose(np.sum(lam), 1.0)
        for drop in support:  # minimal: without any one wheel no positive solution
            rest = [i for i in support if i != drop]
            assert len(rest) == 0 or np.linalg.matrix_rank(A[:, rest], tol=1e-9) == len(rest)


def test_rocker_body_swing_is_held_like_a_differential() -> None:
    """rocker6 (no differential, its body's centre of mass on the rocker axle): the body's
    turn about the axle is a neutral free motion. Read as a constraint it would leave a support
    line (m_s = 0 everywhere); taken as held (the kinematic engine's choice) the margin is the
    six wheels' effective polygon, inside the contacts' one."""
    v = get_vehicle(ZOO / "rocker6.xml")
    for slope, heading in ((0.0, 0.0), (20.0, 90.0), (30.0, 180.0)):
        q, pose, ev = _on_slope(v, slope, heading)
        P, rhs, f_r, w = _passive_rows(v, q, pose, ev)
        line = effective_tipover_angles(
            ev.contact.point_world, ray_matrix(ev.contact.frame_world, P, rhs, f_r),
            ev.com_world, f_r,
        )  # fmt: skip
        assert abs(float(line.margin)) < 1e-9  # the axle line, the COM on it
        assert len(line.cycles[0]) == 2
        assert math.radians(5) < ev.margin <= ev.contact_margin + 1e-12
        held = without_neutral_rows(P, rhs, stack_locomotion(ev.L), w)
        np.testing.assert_allclose(held[0] @ ev.forces.reshape(-1), held[1], atol=1e-9)


def test_rocker6_and_differential_limits_are_sensible(tmp_path) -> None:
    """The slope at which the margin reaches 0 (side slope): rocker6 47.75 deg, between MuJoCo's
    held 47.5 (and 48) and tipped 48.5 deg (friction 2, 6 s), below its contacts' 49.2 deg;
    the differential four-wheeler of tests/test_differential.py: the effective margin is lower
    than the contacts' one where the rockers' pitch matters (heading 45 deg)."""
    from test_differential import _vehicle as differential

    rocker = get_vehicle(ZOO / "rocker6.xml")

    def limit(v, heading, key):
        lo, hi = 20.0, 70.0
        for _ in range(25):
            mid = 0.5 * (lo + hi)
            _, _, ev = _on_slope(v, mid, heading)
            lo, hi = (mid, hi) if float(getattr(ev, key)) > 0 else (lo, mid)
        return lo

    eff, contacts = limit(rocker, 90.0, "margin"), limit(rocker, 90.0, "contact_margin")
    assert 47.0 < eff < 48.5 and eff < contacts
    bar = differential(tmp_path)
    assert limit(bar, 45.0, "margin") < limit(bar, 45.0, "contact_margin") - 2.0
    for heading in (0.0, 90.0):
        _, _, ev = _on_slope(bar, 20.0, heading)
        assert 0 < ev.margin <= ev.contact_margin + 1e-12


def _mujoco_tips(tmp_path: Path, vehicle_file: Path, slope: float, heading: float) -> bool:
    """A rigid MuJoCo run (no controller, wheels held) of 4 s: did the vehicle tip over?"""
    import json
    import shutil

    from hylos.cli.main import main

    for suffix in (".xml", ".hylos.toml"):
        source = vehicle_file.with_suffix("").with_suffix(suffix)
        if source.parent != tmp_path:
            shutil.copy(source, tmp_path)
    tag = f"s{slope:g}h{heading:g}".replace(".", "_")
    scenario = tmp_path / f"{tag}.toml"
    scenario.write_text(
        f'name = "{tag}"\nduration = 4.0\n[vehicle]\nname = "{vehicle_file.name}"\n'
        f'[terrain]\ntype = "plane"\nslope_deg = {slope}\n'
        f"[motion]\nspeed = 0.0\nheading_deg = {heading}\n"
        '[controller]\ntype = "none"\n[sim]\nengine = "mujoco"\n'
        '[outputs]\nformats = ["csv"]\nfigure = false\n'
    )
    out = tmp_path / tag
    assert main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"]) == 0
    return bool(json.loads((out / "summary.json").read_text())["tipped_over"])


@pytest.mark.slow
def test_mujoco_agrees_on_which_slopes_tip(tmp_path, axle) -> None:
    """The oscillating axle at heading 90 deg (friction 1.5): MuJoCo holds it at 37 deg and
    it tips over at 40 deg; the effective margin says so, the contacts' m_s says both hold.
    (~10 s; measured beside: MuJoCo also holds it at 38 and 39 deg, the margin being 0 at
    37.7 deg: friction can spread the lateral loads less evenly than the parallel forces do,
    so the margin errs on the safe side.)"""
    for slope, tips in ((37.0, False), (40.0, True)):
        _, _, ev = _on_slope(axle, slope, 90.0)
        assert ev.contact_margin > 0
        assert (ev.margin < 0) == tips
        assert _mujoco_tips(tmp_path, AXLE, slope, 90.0) == tips


def test_optimiser_and_guard_take_the_effective_margin(axle) -> None:
    """criteria_terms (Phi and g of optimize, the guard's comparison) gives evaluate()'s passive
    statics and effective margin, and optimize's answer is judged by it."""
    from hylos.analysis import analyze, slope_terrain
    from hylos.posture.optimal import criteria_terms, optimal_posture

    slope, heading = math.radians(36.0), math.radians(90.0)
    q, pose, ev = _on_slope(axle, 36.0, 90.0)
    terrain = slope_terrain(slope)
    batch = criteria_terms(
        axle, np.stack([q, q]), np.stack([pose.position] * 2), np.stack([pose.rotation] * 2),
        terrain,
    )  # fmt: skip
    assert np.all(batch.margin == float(ev.margin)) and np.all(batch.phi == float(ev.phi))
    np.testing.assert_array_equal(batch.forces[0], ev.forces)
    assert np.min(batch.theta[0]) == float(ev.margin) and np.all(np.isfinite(batch.theta))
    res = optimal_posture(axle, terrain, heading)
    again = analyze(axle, res.q, res.pose, terrain)
    assert abs(res.margin - float(again.evaluation.margin)) < 1e-9
    assert res.margin < float(again.evaluation.contact_margin)  # not the contacts' m_s
    np.testing.assert_allclose(res.normal_forces, again.evaluation.forces[:, 2], atol=1e-6)


def test_no_equilibrium_in_a_batch_is_not_admissible(tmp_path) -> None:
    """A body hung off its rocker axle with no differential: balanced on level ground, not on
    a pitched slope; criteria_terms marks that element (NaN forces, -pi, Phi inf) and keeps the
    other's values."""
    from hylos.posture.optimal import criteria_terms
    from test_differential import _vehicle as differential

    v = differential(tmp_path, coupling=None)
    items = [nominal_on_slope(v, math.radians(s), math.radians(45.0)) for s in (0.0, 12.0)]
    level = evaluate(v, items[0][0], items[0][1].position, items[0][1].rotation, items[0][2])
    terms = [
        criteria_terms(
            v,
            np.stack([q, q]),
            np.stack([pose.position] * 2),
            np.stack([pose.rotation] * 2),
            terrain,
        )  # fmt: skip
        for q, pose, terrain in items
    ]
    assert np.all(np.isfinite(terms[0].forces)) and terms[0].margin[0] == float(level.margin)
    assert np.all(np.isnan(terms[1].forces)) and np.all(np.isinf(terms[1].phi))
    assert np.all(terms[1].margin == -np.pi)


def test_kinematic_log_takes_the_effective_margin(axle) -> None:
    """The kinematic engine's quasi-static criteria (its log, summary and tip-over verdict):
    every wheel down, evaluate()'s effective margin and Phi; the uphill rear wheel lifted, the
    polygon of the three others' rays, inside the four's."""
    from hylos.sim.kinematic_log import quasi_static_criteria

    q, pose, ev = _on_slope(axle, 36.0, 90.0)
    terrain = nominal_on_slope(axle, math.radians(36.0), math.radians(90.0))[2]
    both = np.array([[True] * 4, [leg != "RL" for leg in axle.leg_names]])
    crit = quasi_static_criteria(
        axle, np.stack([q, q]), np.stack([pose.position] * 2), np.stack([pose.rotation] * 2),
        terrain, both,
    )  # fmt: skip
    assert abs(crit["margin"][0] - float(ev.margin)) <= 1e-12
    assert crit["phi"][0] == pytest.approx(float(ev.phi), rel=1e-12)
    assert crit["margin"][0] < float(ev.contact_margin)  # not the contacts' m_s
    assert crit["margin"][1] < crit["margin"][0]


@pytest.mark.slow
def test_mujoco_agrees_on_the_differential_vehicle(tmp_path) -> None:
    """test_differential's four-wheeler (rockers coupled by a differential), friction 2 so that
    it tips before it slides, heading 45 deg: MuJoCo holds it at 44 deg and it tips over at
    48 deg, where the contacts' m_s is still positive (0 at 50.6 deg) and the effective margin
    is not (0 at 45.6 deg; measured beside: MuJoCo also holds it at 45, 46 and 47 deg, on the
    safe side as for the axle). ~10 s."""
    from test_differential import _mjcf, _sidecar

    grip = '<default><geom friction="2.0 0.005 0.0001"/></default><worldbody>'
    (tmp_path / "diffbar4.xml").write_text(_mjcf().replace("<worldbody>", grip, 1))
    (tmp_path / "diffbar4.hylos.toml").write_text(_sidecar())
    v = get_vehicle(tmp_path / "diffbar4.xml")
    for slope, tips in ((44.0, False), (48.0, True)):
        _, _, ev = _on_slope(v, slope, 45.0)
        assert ev.contact_margin > 0
        assert (ev.margin < 0) == tips
        assert _mujoco_tips(tmp_path, tmp_path / "diffbar4.xml", slope, 45.0) == tips
