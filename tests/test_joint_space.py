"""Optimal and sub-optimal postures of vehicles whose posture map has rank < dim p
(hylos.posture.joint_space): legs of one pitch hip each, wheels fixed to the body."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.model.registry import get_vehicle
from hylos.posture import joint_space as js
from hylos.posture.optimal import optimal_posture
from hylos.posture.optimal_problem import default_clearance
from hylos.posture.placement import place_on_terrain
from hylos.posture.suboptimal_reach import reachable_posture
from hylos.posture.units import JointMargin


def _inertial(m: float, i: float = 0.002) -> str:
    return (
        f'<inertial><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" '
        'iyz="0"/></inertial>'
    )


_WHEEL = '<collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="{r}" length="0.06"/></geometry></collision>'  # noqa: E501


def _urdf(name: str, legs, body_mass: float, radius: float, limit: float) -> str:
    """legs: (prefix, x, y, leg) with leg +1 / -1 (a pitch hip, the wheel ahead / behind it)
    or 0 (the wheel fixed to the body)."""
    out = [
        '<?xml version="1.0"?>', f'<robot name="{name}">', '<link name="base_footprint"/>',
        f'<link name="base_link">{_inertial(body_mass, 0.3)}<collision><geometry><box size="0.6 0.4 0.1"/></geometry></collision></link>',  # noqa: E501
        '<joint name="base_joint" type="fixed"><parent link="base_footprint"/><child link="base_link"/><origin xyz="0 0 0.3"/></joint>',  # noqa: E501
    ]  # fmt: skip
    wheel = _WHEEL.format(r=radius)
    for n, x, y, leg in legs:
        s = 1 if y > 0 else -1
        if leg:
            out += [
                f'<link name="{n}_leg">{_inertial(0.9)}</link>',
                f'<joint name="{n}_hip_joint" type="revolute"><parent link="base_link"/><child link="{n}_leg"/><origin xyz="{x} {y} -0.03"/><axis xyz="0 1 0"/><limit lower="-{limit}" upper="{limit}" effort="150" velocity="1"/></joint>',  # noqa: E501
                f'<link name="{n}_wheel">{_inertial(0.7)}{wheel}</link>',
                f'<joint name="{n}_wheel_joint" type="continuous"><parent link="{n}_leg"/><child link="{n}_wheel"/><origin xyz="{0.1 * leg} {s * 0.02} -0.19"/><axis xyz="0 1 0"/></joint>',  # noqa: E501
            ]  # fmt: skip
        else:
            out += [
                f'<link name="{n}_wheel">{_inertial(0.7)}{wheel}</link>',
                f'<joint name="{n}_wheel_joint" type="continuous"><parent link="base_link"/><child link="{n}_wheel"/><origin xyz="{x} {y + s * 0.02} -0.22"/><axis xyz="0 1 0"/></joint>',  # noqa: E501
            ]  # fmt: skip
    return "\n".join(out + ["</robot>"]) + "\n"


@pytest.fixture(scope="module")
def hips4(tmp_path_factory):
    """Four legs of one pitch hip each (4 joints + z, roll, pitch - 4 contacts = 3 free)."""
    legs = [
        ("front_left", 0.25, 0.24, 1), ("front_right", 0.25, -0.24, 1),
        ("rear_left", -0.25, 0.24, -1), ("rear_right", -0.25, -0.24, -1),
    ]  # fmt: skip
    path = tmp_path_factory.mktemp("hips4") / "hips4.urdf"
    path.write_text(_urdf("hips4", legs, 12.0, 0.08, 0.8))
    return get_vehicle(path)


@pytest.fixture(scope="module")
def mixed6(tmp_path_factory):
    """Six wheels: front and rear legs of one pitch hip, the middle wheels on the body (1 free)."""
    legs = [
        ("fl", 0.35, 0.27, 1), ("fr", 0.35, -0.27, 1), ("ml", 0.0, 0.27, 0),
        ("mr", 0.0, -0.27, 0), ("rl", -0.35, 0.27, -1), ("rr", -0.35, -0.27, -1),
    ]  # fmt: skip
    path = tmp_path_factory.mktemp("mixed6") / "mixed6.urdf"
    path.write_text(_urdf("mixed6", legs, 16.0, 0.1, 0.6))
    return get_vehicle(path)


def _problem(vehicle, slope_deg: float, heading_deg: float) -> js.JointSpaceProblem:
    return js.JointSpaceProblem(
        vehicle, slope_terrain(math.radians(slope_deg)), np.zeros(2), math.radians(heading_deg),
        1.0, 1.0, "exact", "force-angle", False, default_clearance(vehicle), JointMargin(),
    )  # fmt: skip


def _nominal_phi(vehicle, slope_deg: float, heading_deg: float) -> float:
    prob = _problem(vehicle, slope_deg, heading_deg)
    pose = place_on_terrain(vehicle, prob._q_base, prob.terrain, (0.0, 0.0), prob.yaw)
    return float(prob.terms(prob.variables(prob._q_base, pose)[None])["phi"][0])


def brute_force(prob, fixed, grids) -> tuple[float, np.ndarray]:
    """The lowest Phi over admissible configurations on a grid of the variables ``fixed``
    (indices into v), the others solved from the contacts (batched Newton, square)."""
    pose = place_on_terrain(prob.vehicle, prob._q_base, prob.terrain, prob.xy, prob.yaw)
    v0 = prob.variables(prob._q_base, pose)
    values = np.stack(np.meshgrid(*grids, indexing="ij"), -1).reshape(-1, len(fixed))
    V = np.tile(v0, (values.shape[0], 1))
    V[:, fixed] = values
    rest = [i for i in range(v0.size) if i not in fixed]
    for _ in range(40):
        h = prob.contact_terms(V)["h"]
        J = np.empty(h.shape + (len(rest),))
        for c, i in enumerate(rest):
            W = V.copy()
            W[:, i] += 1e-7
            J[..., c] = (prob.contact_terms(W)["h"] - h) / 1e-7
        V[:, rest] -= np.clip((np.linalg.pinv(J) @ h[..., None])[..., 0], -0.2, 0.2)
    t = prob.terms(V)
    on = np.max(np.abs(prob.contact_terms(V)["h"]), axis=-1) < 1e-9
    ok = on & np.all(t["g"] >= 0, axis=-1) & np.isfinite(t["phi"])
    assert ok.sum() > 10  # the grid reaches the admissible region
    k = int(np.argmin(np.where(ok, t["phi"], np.inf)))
    return float(t["phi"][k]), V[k]


ZOO = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "vehicles"


def test_rank_detection(hips4, mixed6):
    """The realisable directions of p at the nominal: 3 of 7 for four one-hip legs, 1 of 7 with
    the middle wheels on the body; Hylos, the quadruped and rover6 keep the p-space solver."""
    assert js.posture_rank(hips4) == (3, 7) and js.joint_space_needed(hips4)
    assert js.posture_rank(mixed6) == (1, 7) and js.joint_space_needed(mixed6)
    for name in ("hylos", "quadruped", str(ZOO / "rover6.urdf")):
        rank, chosen = js.posture_rank(get_vehicle(name))
        assert rank == chosen and not js.joint_space_needed(get_vehicle(name)), name


def _check_answer(vehicle, res, slope_deg: float, heading_deg: float) -> None:
    """An admissible configuration with every wheel on the slope, joints within limits, p
    (Eq. 15) from its contacts."""
    prob = _problem(vehicle, slope_deg, heading_deg)
    v = prob.variables(res.q, res.pose)
    c = prob.contact_terms(v[None])
    assert np.max(np.abs(c["h"])) < 1e-9
    np.testing.assert_allclose(c["p"][0], res.p, atol=1e-12)
    t = prob.terms(v[None])
    assert np.min(t["g"]) > -1e-6
    assert res.admissible and res.margin > 0
    free = vehicle.role_mask("posture")
    q = np.asarray(res.q)[free]
    assert np.all(q >= vehicle.q_lower[free] - 1e-9) and np.all(q <= vehicle.q_upper[free] + 1e-9)


HIPS4_GRID = [np.linspace(-0.2, 0.2, 13), np.linspace(-0.5, 0.5, 13), np.linspace(-0.6, 0.6, 13)]


@pytest.mark.parametrize("slope, heading", [(20, 0), (25, 45)])
def test_hips4_optimum_beats_nominal_and_grid(hips4, slope, heading):
    """optimize moves off the nominal (main returned it 'converged' in 1 iteration) to a
    converged admissible optimum no worse than a brute-force grid of the 3 free DOF
    (z, roll, pitch; each hip solved from its contact)."""
    res = optimal_posture(hips4, slope_terrain(math.radians(slope)), math.radians(heading))
    nominal = _nominal_phi(hips4, slope, heading)
    prob = _problem(hips4, slope, heading)
    pose = place_on_terrain(hips4, prob._q_base, prob.terrain, prob.xy, prob.yaw)
    z0 = prob.variables(prob._q_base, pose)[4]
    grid = [z0 + HIPS4_GRID[0], HIPS4_GRID[1], HIPS4_GRID[2]]
    best, _ = brute_force(prob, [4, 5, 6], grid)
    assert res.converged and res.iterations > 1
    assert best < 0.9 * nominal  # a better admissible posture exists
    assert res.phi <= best * (1 + 1e-9)
    assert res.kkt_residual < 1e-3
    _check_answer(hips4, res, slope, heading)


@pytest.mark.parametrize("slope, heading", [(25, 0), (20, 45), (25, 90)])
def test_mixed6_optimum_beats_nominal_and_grid(mixed6, slope, heading):
    """Middle wheels on the body: one free DOF (the pitch about the middle axle); the optimum
    is no worse than a fine 1-D grid of it, and below the nominal except where the nominal
    is (to the grid's resolution) optimal: at 25/90 it is a symmetric stationary point, which
    the starts beside it leave."""
    res = optimal_posture(mixed6, slope_terrain(math.radians(slope)), math.radians(heading))
    nominal = _nominal_phi(mixed6, slope, heading)
    prob = _problem(mixed6, slope, heading)
    pose = place_on_terrain(mixed6, prob._q_base, prob.terrain, prob.xy, prob.yaw)
    pitch0 = prob.variables(prob._q_base, pose)[6]
    best, _ = brute_force(prob, [6], [pitch0 + np.linspace(-0.15, 0.15, 121)])
    assert res.converged
    assert res.phi <= best * (1 + 1e-9)
    assert res.phi < nominal
    if heading != 90:
        assert res.phi < 0.99 * nominal
    _check_answer(mixed6, res, slope, heading)


def test_not_admissible_is_said(hips4):
    """No admissible posture (a 60 deg side slope): the answer says which constraint fails."""
    res = optimal_posture(hips4, slope_terrain(math.radians(60)), math.radians(90))
    assert not res.admissible and res.failed_constraint
    assert res.status.value != "converged"


@pytest.mark.parametrize("heading", [0, 90])
def test_suboptimal_more_level_than_rigid(hips4, heading):
    """The sub-optimal posture (level body, Eq. 28) is unreachable for one-hip legs on a 20 deg
    slope (main: 'no configuration realises this posture'); the nearest reachable one is
    more level than the rigid posture, every wheel on the ground, joints within limits."""
    from hylos.posture.slope_map import suboptimal_vector

    slope = math.radians(20)
    terrain = slope_terrain(slope)
    sol = reachable_posture(
        hips4, suboptimal_vector(hips4), terrain, (0.0, 0.0), math.radians(heading)
    )
    tilt = math.acos(float(sol.pose.rotation[2, 2]))
    assert sol.method == "joint-space"
    assert tilt < slope - math.radians(3)
    prob = _problem(hips4, 20, heading)
    v = prob.variables(sol.q, sol.pose)
    assert np.max(np.abs(prob.contact_terms(v[None])["h"])) < 1e-9
    free = hips4.role_mask("posture")
    q = np.asarray(sol.q)[free]
    assert np.all(q >= hips4.q_lower[free] - 1e-9) and np.all(q <= hips4.q_upper[free] + 1e-9)


def test_cli_analyze_suboptimal(hips4, tmp_path, capsys):
    """``hylos analyze --posture suboptimal`` answers (main exited 3) and says what it did."""
    from hylos.cli.main import main

    path = tmp_path / "hips4.urdf"
    path.write_text(
        _urdf("hips4", [("front_left", 0.25, 0.24, 1), ("front_right", 0.25, -0.24, 1),
                        ("rear_left", -0.25, 0.24, -1), ("rear_right", -0.25, -0.24, -1)],
              12.0, 0.08, 0.8)
    )  # fmt: skip
    code = main(["analyze", "--robot", str(path), "--slope", "20", "--heading", "0",
                 "--posture", "suboptimal"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0
    assert "cannot level the body" in err
    # optimize: exit 0 with an admissible optimum, 3 where there is none (60 deg side slope)
    assert main(["optimize", "--robot", str(path), "--slope", "20", "--heading", "0"]) == 0
    assert main(["optimize", "--robot", str(path), "--slope", "60", "--heading", "90"]) == 3


def test_slope_map_never_below_nominal(hips4):
    """The slope map of one-hip legs: the optimal posture's stability and controllability
    limits are at least the nominal's at every heading (main: the optimal map, stuck at the
    nominal until it became unrealisable, fell below it: 39 against 56.8 deg at 45 deg), and
    the sub-optimal posture exists on every slope (main: its limits were 0 everywhere)."""
    from hylos.posture.slope_map import slope_map

    smap = slope_map(
        hips4, resolution=math.radians(5), heading_resolution=math.radians(45),
        max_slope=math.radians(40), workers=1,
    )  # fmt: skip
    for heading in smap.headings:
        for crit in ("stability", "controllability"):
            nominal = smap.limit("nominal", crit, heading)
            assert smap.limit("optimal", crit, heading) >= nominal - 1e-12, (crit, heading)
        assert smap.limit("suboptimal", "workspace", heading) >= math.radians(40) - 1e-12
    k = smap.postures.index("suboptimal")
    assert np.all(np.isfinite(smap.margin[k]))


def test_cg_says_slsqp_ran(hips4):
    """The paper's CG has no form with the contact equalities: SLSQP runs, and says so."""
    res = optimal_posture(hips4, slope_terrain(math.radians(20)), 0.0, method="cg")
    assert res.method == "slsqp" and "SLSQP was used" in res.message and res.converged


def test_box_on_p_is_kept(hips4):
    """optimal_posture's box on p (the on-line target's max tilt) holds in joint space too: the
    unbounded optimum at 20/90 rolls the body 20 deg with the slope; capped at 10 deg it
    stays within 10 deg (to the feasibility tolerance), admissible, and a warm start whose
    p is a rounding outside the box is accepted (a joint-space answer's p meets it to 1e-6)."""
    from hylos.posture.optimal import default_posture_bounds

    terrain = slope_terrain(math.radians(20))
    free = optimal_posture(hips4, terrain, math.radians(90))
    lo, hi = default_posture_bounds(hips4)
    lo[:2], hi[:2] = -math.radians(10), math.radians(10)
    capped = optimal_posture(hips4, terrain, math.radians(90), bounds=(lo, hi))
    assert abs(free.p[0]) > math.radians(15)
    assert capped.admissible and abs(capped.p[0]) <= math.radians(10) + 1e-6
    assert capped.phi >= free.phi
    x0 = np.array(capped.p)
    x0[0] = math.copysign(math.radians(10) + 1e-9, x0[0])
    warm = optimal_posture(hips4, terrain, math.radians(90), bounds=(lo, hi), x0=x0)
    assert warm.admissible and abs(warm.p[0]) <= math.radians(10) + 1e-6


def test_time_budget_is_said(mixed6):
    """A budget spent before every start ran: status time_budget (not converged), the answer
    still the best admissible one evaluated (the first start always runs)."""
    res = optimal_posture(mixed6, slope_terrain(math.radians(25)), 0.0, time_budget=1e-9)
    assert res.status.value == "time_budget" and "time budget" in res.message
    assert res.admissible
