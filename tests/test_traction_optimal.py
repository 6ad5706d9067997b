"""Traction-optimal contact forces (min max rho_i, hylos.kinetostatics.traction_optimal)."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from hylos.analysis import evaluate, nominal_on_slope, slope_terrain
from hylos.errors import InvalidParameterError, UnreachablePostureError
from hylos.kinetostatics.statics import applied_wrench
from hylos.kinetostatics.traction_optimal import traction_optimal_forces
from hylos.kinetostatics.velocity import stack_locomotion
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.posture.inverse import posture_to_configuration
from hylos.posture.placement import place_on_terrain
from hylos.posture.seeds import nominal_posture_vector
from hylos.terrain.profile import two_slopes


@pytest.fixture(scope="module")
def vehicles():
    return {"hylos": HylosClosedForm(), "quadruped": get_vehicle("quadruped")}


def _posture_vectors(vehicle, rng, n):
    """The nominal posture vector p (Eq. 15) and n random ones around it: roll and pitch within
    +-0.15 rad, z_g within +-2 cm, each wheelbase x_i within +-3 cm."""
    p0 = nominal_posture_vector(vehicle)
    out = [p0]
    for _ in range(n):
        dp = np.concatenate(
            [rng.uniform(-0.15, 0.15, 2), rng.uniform(-0.02, 0.02, 1),
             rng.uniform(-0.03, 0.03, vehicle.n_legs)]
        )  # fmt: skip
        out.append(p0 + dp)
    return out


@pytest.mark.parametrize("name", ["hylos", "quadruped"])
def test_planar_slope_optimum_is_tan_slope_for_any_posture(vehicles, name):
    """On a plane every normal is the same vector n, so for any balance
    sum_i |f_tl,i| >= |sum_i f_tl,i| = tan(eta) sum_i f_n,i, and max_i rho_i >= tan(eta);
    the distribution f_tl,i = tan(eta) f_n,i (along the downhill line) reaches it."""
    vehicle = vehicles[name]
    rng = np.random.default_rng(11)
    checked = 0
    for slope_deg in (5.0, 17.0, 30.0):
        eta = math.radians(slope_deg)
        terrain = slope_terrain(eta)
        for p in _posture_vectors(vehicle, rng, 2):
            for heading_deg in (0.0, 50.0, 90.0, 200.0):
                try:
                    sol = posture_to_configuration(
                        vehicle, p, terrain, (0.0, 0.0), math.radians(heading_deg),
                        check_limits=False,
                    )  # fmt: skip
                except UnreachablePostureError:
                    continue
                ev = evaluate(
                    vehicle, sol.q, sol.pose.position, sol.pose.rotation, terrain,
                    forces="traction-optimal", allow_outside_limits=True,
                )  # fmt: skip
                if not np.all(np.isfinite(ev.rho_min_norm)):
                    continue  # a posture that tips over: not this property's concern
                assert np.max(ev.rho) == pytest.approx(math.tan(eta), abs=1e-4)
                assert np.max(ev.rho_min_norm) >= np.max(ev.rho) - 1e-6  # POLISH_SLACK
                assert np.all(ev.forces[..., 2] >= -1e-9)
                assert ev.residual < 1e-6
                checked += 1
    assert checked >= 20


def test_batched_call_equals_one_by_one(vehicles):
    vehicle = vehicles["hylos"]
    eta = math.radians(25.0)
    terrain = slope_terrain(eta)
    headings = np.radians([0.0, 30.0, 90.0])
    q = np.broadcast_to(vehicle.q_nominal, (3,) + vehicle.q_nominal.shape)
    pose = place_on_terrain(vehicle, q, terrain, np.zeros((3, 2)), headings)
    ev = evaluate(vehicle, q, pose.position, pose.rotation, terrain, forces="traction-optimal")
    assert ev.forces.shape == (3, 4, 3) and ev.rho_min_norm.shape == (3, 4)
    np.testing.assert_allclose(np.max(ev.rho, axis=-1), math.tan(eta), atol=1e-4)
    for k in range(3):
        one = evaluate(
            vehicle, q[k], pose.position[k], pose.rotation[k], terrain, forces="traction-optimal"
        )
        np.testing.assert_allclose(one.forces, ev.forces[k], atol=1e-9)


def test_min_norm_default_is_unchanged(vehicles):
    vehicle = vehicles["hylos"]
    q, pose, terrain = nominal_on_slope(vehicle, math.radians(30), math.radians(90))
    mn = evaluate(vehicle, q, pose.position, pose.rotation, terrain)
    assert mn.forces_method == "min-norm"
    np.testing.assert_array_equal(mn.rho, mn.rho_min_norm)
    # the example: the uphill wheels of the rigid posture on a 30 deg side slope
    assert np.max(mn.rho) == pytest.approx(3.23, abs=0.01)
    to = evaluate(vehicle, q, pose.position, pose.rotation, terrain, forces="traction-optimal")
    np.testing.assert_allclose(to.rho_min_norm, mn.rho)
    assert np.max(to.rho) == pytest.approx(math.tan(math.radians(30)), abs=1e-4)
    # another solution of the same statics: the applied wrench is balanced either way
    assert to.residual < 1e-6 and not np.allclose(to.forces, mn.forces)


def _polygon_bound(Lt, w, n, t_hi, inscribed, sides=64):
    """Smallest t (bisection) for which a linear program (HiGHS) finds a balance L^t f = w with
    every (f_t, f_l) in a regular polygon of ``sides`` around the disc of radius t f_n: the
    polygon inscribed in the disc gives an upper bound of the optimum, the circumscribed one a
    lower bound; they differ by the factor cos(pi / sides)."""
    ang = 2 * np.pi * np.arange(sides) / sides
    reach = 1.0 if not inscribed else math.cos(math.pi / sides)
    rows = []
    for i in range(n):
        for a in ang:
            row = np.zeros(3 * n)
            row[3 * i], row[3 * i + 1] = math.cos(a), math.sin(a)
            rows.append((row, i))

    def feasible(t):
        A = np.array([r for r, _ in rows])
        for k, (_, i) in enumerate(rows):
            A[k, 3 * i + 2] = -t * reach
        bounds = [(None, None), (None, None), (0, None)] * n
        res = linprog(np.zeros(3 * n), A_ub=A, b_ub=np.zeros(len(rows)), A_eq=Lt, b_eq=w,
                      bounds=bounds, method="highs")  # fmt: skip
        return res.status == 0

    lo, hi = 0.0, t_hi
    assert feasible(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def test_non_planar_optimum_lies_between_independent_polygon_bounds(vehicles):
    """Hylos at the foot of the first experiment's first slope (front wheels on the 18 deg
    slope, the rear on the flat run-up; normals 0 / 18 / 12.6 deg apart). Independent bounds
    from linear programs (the friction disc replaced by inscribed / circumscribed 64-gons)
    bracket the conic optimum."""
    vehicle = vehicles["hylos"]
    terrain = two_slopes()
    sol = posture_to_configuration(
        vehicle, nominal_posture_vector(vehicle), terrain, (0.7, 0.0), 0.6, check_limits=False
    )
    q, pose = sol.q, sol.pose
    ev = evaluate(vehicle, q, pose.position, pose.rotation, terrain, forces="traction-optimal")
    normals = ev.contact.frame_world[:, 2]
    assert np.max(np.degrees(np.arccos(np.clip(normals @ normals[0], -1, 1)))) > 5.0
    L = stack_locomotion(ev.L)
    chain = vehicle.chain(q)
    w = applied_wrench(pose.rotation, chain.com, chain.mass)
    t_mn = float(np.max(ev.rho_min_norm))
    upper = _polygon_bound(L.T, w, 4, t_mn / math.cos(math.pi / 64), inscribed=True)
    lower = _polygon_bound(L.T, w, 4, t_mn, inscribed=False)
    rho = float(np.max(ev.rho))
    assert lower - 1e-7 <= rho <= upper + 1e-7
    assert rho < 0.6 * t_mn  # Eq. (13) asks about twice as much of the worst wheel here


def test_infeasible_balance_is_marked_not_invented():
    """Three contacts in the plane z = 0 (contact frames = world axes) at (1, 0), (-1, 1),
    (-1, -1) and a 10 N load whose line passes through x = 2, outside the triangle. Only the
    normals carry F_z and the moments about x and y: f_1 + f_2 + f_3 = 10,
    f_1 - f_2 - f_3 = 20, so f_2 + f_3 = -5: no balance has every f_n >= 0. The result says
    so (rho = inf, not feasible) and hands back the minimum-norm forces."""
    pts = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]])
    L = np.zeros((9, 6))
    for i, r in enumerate(pts):
        for k in range(3):
            e = np.eye(3)[k]
            L[3 * i + k, :3] = e
            L[3 * i + k, 3:] = np.cross(r, e)
    w = np.concatenate([[0.0, 0.0, 10.0], np.cross([2.0, 0.0, 0.0], [0.0, 0.0, 10.0])])
    f0 = np.linalg.lstsq(L.T, w, rcond=None)[0].reshape(3, 3)
    assert f0[0, 2] == pytest.approx(15.0) and f0[1, 2] + f0[2, 2] == pytest.approx(-5.0)
    sol = traction_optimal_forces(L, w, f0)
    assert not sol.feasible and sol.rho_max == np.inf
    np.testing.assert_array_equal(sol.forces, f0)


def test_unknown_force_method_is_refused(vehicles):
    vehicle = vehicles["hylos"]
    q, pose, terrain = nominal_on_slope(vehicle, 0.1, 0.0)
    with pytest.raises(InvalidParameterError, match="traction-optimal"):
        evaluate(vehicle, q, pose.position, pose.rotation, terrain, forces="max-grip")


def _cli(capsys, *argv):
    from hylos.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_analyze_forces_flag(capsys):
    code, out, err = _cli(
        capsys, "analyze", "--slope", "30", "--heading", "90", "--forces", "traction-optimal",
        "--json",
    )  # fmt: skip
    assert code == 0 and err == ""
    d = json.loads(out)
    assert d["forces_method"] == "traction-optimal"
    assert d["rho_max"] == pytest.approx(math.tan(math.radians(30)), abs=1e-4)
    assert d["rho_max_min_norm"] == pytest.approx(3.23, abs=0.01)
    assert all(w["rho"] <= w["rho_min_norm"] + 1e-6 or w["rho_min_norm"] < d["rho_max"]
               for w in d["wheels"])  # fmt: skip
    assert d["controllable"]
    code, out, _ = _cli(capsys, "analyze", "--slope", "30", "--heading", "90")
    assert "NOT controllable" in out and "min-norm (Eq. 13) would ask" not in out
    code, out, _ = _cli(
        capsys, "analyze", "--slope", "30", "--heading", "90", "--forces", "traction-optimal"
    )
    assert "verdict: stable, controllable" in out and "min-norm (Eq. 13) would ask 3.2" in out
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal
        _cli(capsys, "analyze", "--forces", "best")
    assert exc.value.code == 2 and "traction-optimal" in capsys.readouterr().err


def test_passive_joints_keep_zero_torque_with_traction_optimal_forces():
    """The six-wheeled rocker-bogie of examples/vehicles: its passive joints add the rows
    P f = rhs (zero torque, Eq. 9) to the balance; the traction-optimal forces keep them
    (to 1e-9) and still reach tan(slope) on a plane (sum |f_tl| >= tan(eta) sum f_n)."""
    from pathlib import Path

    from hylos.kinetostatics.statics import generalized_gravity, passive_constraints

    path = Path(__file__).resolve().parents[1] / "examples" / "vehicles" / "rocker6.xml"
    vehicle = get_vehicle(str(path))
    assert vehicle.passive_groups
    for slope_deg, heading_deg in ((10.0, 0.0), (20.0, 90.0), (15.0, 45.0)):
        q, pose, terrain = nominal_on_slope(
            vehicle, math.radians(slope_deg), math.radians(heading_deg)
        )
        ev = evaluate(vehicle, q, pose.position, pose.rotation, terrain, forces="traction-optimal")
        P, rhs = passive_constraints(
            ev.J, generalized_gravity(vehicle.chain(q), pose.rotation), vehicle.passive_groups
        )
        assert np.max(np.abs(P @ ev.forces.ravel() - rhs)) < 1e-9
        assert np.max(ev.rho) == pytest.approx(math.tan(math.radians(slope_deg)), abs=1e-4)
        assert np.max(ev.rho) < np.max(ev.rho_min_norm)


def test_slope_map_traction_optimal_controllability_limit(vehicles):
    """With traction-optimal forces the controllability limit on a plane is the friction
    limit atan(f_s) wherever every wheel stays loaded (the grid interpolates f_s - tan(eta)
    linearly: within 0.1 deg on a 2 deg grid); never below the minimum-norm one."""
    from hylos.posture.slope_map import TRACTION_OPTIMAL, slope_map

    vehicle = vehicles["hylos"]
    m = slope_map(
        vehicle, postures=("nominal", "suboptimal"), resolution=math.radians(2.0),
        heading_resolution=math.radians(45.0), forces="traction-optimal",
    )  # fmt: skip
    assert m.criteria[-1] == TRACTION_OPTIMAL
    lim = np.degrees(m.limits[TRACTION_OPTIMAL])
    friction_limit = math.degrees(math.atan(vehicle.friction))
    np.testing.assert_allclose(lim[1], friction_limit, atol=0.1)  # sub-optimal: level body
    assert abs(lim[0, 0] - friction_limit) < 0.1  # nominal, facing downhill
    assert np.all(lim >= np.degrees(m.limits["controllability"]) - 1e-4)  # POLISH_SLACK
    # where the nominal posture tips before friction saturates, the limit stops there
    assert np.all(lim[0] <= np.degrees(m.limits["stability"][0]) + 1e-9)
    d = m.to_dict()
    assert d["forces"] == "traction-optimal" and TRACTION_OPTIMAL in d["limits_deg"]["nominal"]
    plain = slope_map(vehicle, postures=("nominal",), heading_resolution=math.radians(90.0))
    assert plain.criteria == ("stability", "controllability", "workspace")
    assert plain.rho_max_traction_optimal is None
    with pytest.raises(InvalidParameterError, match="forces"):
        slope_map(vehicle, postures=("nominal",), forces="best")


def test_cli_optimize_and_slope_map_forces_flag(capsys, tmp_path):
    code, out, _ = _cli(
        capsys, "optimize", "--slope", "30", "--heading", "90", "--forces", "traction-optimal",
        "--json",
    )  # fmt: skip
    assert code == 0
    d = json.loads(out)
    assert d["forces_method"] == "traction-optimal"
    assert d["rho_max_traction_optimal"] == pytest.approx(math.tan(math.radians(30)), abs=1e-4)
    assert d["rho_max_min_norm"] == pytest.approx(d["rho_max"], rel=1e-6)
    code, out, _ = _cli(
        capsys, "slope-map", "--postures", "nominal", "--resolution", "5",
        "--heading-resolution", "90", "--forces", "traction-optimal", "--no-progress",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert code == 0 and "traction-optimal controllability" in out
    header = (tmp_path / "slope_grid.csv").read_text().splitlines()[0]
    assert header.endswith("rho_max_traction_optimal")


def test_optimal_slope_map_reports_the_asked_margin_and_traction_optimal_rho(vehicles):
    """The optimal posture's map with another margin and traction-optimal forces: Phi keeps the
    force-angle theta_i (same optima), the grid margin is the static one [m] at each optimum
    and the traction-optimal rho_max is tan(slope) wherever the optimum was solved."""
    from hylos.posture.slope_map import TRACTION_OPTIMAL, slope_map

    vehicle = vehicles["hylos"]
    kw = dict(postures=("optimal",), resolution=math.radians(10.0),
              heading_resolution=math.radians(90.0), max_slope=math.radians(40.0))  # fmt: skip
    plain = slope_map(vehicle, **kw)
    m = slope_map(vehicle, stability_method="static", forces="traction-optimal", **kw)
    assert m.criteria[-1] == TRACTION_OPTIMAL and m.to_dict()["margin_unit"] == "m"
    np.testing.assert_array_equal(m.rho_max, plain.rho_max)  # the same optima
    solved = m.computed & np.isfinite(m.rho_max)
    tan = np.broadcast_to(np.tan(m.slopes), m.rho_max.shape)
    assert np.all(np.abs(m.rho_max_traction_optimal[solved] - tan[solved]) < 1e-4)
    assert np.all((m.margin[solved] > 0) == (plain.margin[solved] > 0))
    assert np.all(m.margin[solved] < 1.0)  # metres, not radians of the force-angle margin


def test_plane_shortcut_equals_the_iteration(vehicles, monkeypatch):
    """On a plane the known optimum (parallel normals: tan(eta)) is solved by one cone program
    (0 Dinkelbach steps); the forces equal those of the full iteration."""
    import hylos.kinetostatics.traction_optimal as module

    vehicle = vehicles["quadruped"]
    terrain = slope_terrain(math.radians(25.0))
    n = 6
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    pose = place_on_terrain(vehicle, q, terrain, np.zeros((n, 2)), np.linspace(0.0, 6.0, n))
    args = (vehicle, q, pose.position, pose.rotation, terrain)
    fast = evaluate(*args, forces="traction-optimal")
    monkeypatch.setattr(module, "parallel_normals_bound", lambda Lt, w: None)
    slow = evaluate(*args, forces="traction-optimal")
    np.testing.assert_allclose(np.max(fast.rho, -1), math.tan(math.radians(25.0)), atol=1e-6)
    np.testing.assert_allclose(np.max(fast.rho, -1), np.max(slow.rho, -1), atol=1e-6)
    np.testing.assert_allclose(fast.forces, slow.forces, atol=1e-3 * vehicle.total_mass)


def test_plane_bound_only_for_parallel_normals():
    from hylos.kinetostatics.traction_optimal import parallel_normals_bound

    n = np.array([math.sin(0.3), 0.0, math.cos(0.3)])
    Lt = np.zeros((6, 12))
    for i in range(4):
        Lt[:3, 3 * i + 2] = n
    w = np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0])  # the weight's reaction, world up
    assert parallel_normals_bound(Lt, w) == pytest.approx(math.tan(0.3), rel=1e-12)
    Lt[:3, 5] = [0.0, 0.0, 1.0]  # one contact on another plane
    assert parallel_normals_bound(Lt, w) is None
