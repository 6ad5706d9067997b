"""The optimiser's compiled pipeline for tree vehicles on planes (hylos.posture.tree_problem)
equals PostureProblem's NumPy front-ends (values, constraints, central differences), and the
optimal slope map is the same with it, serial or on a process pool."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.errors import InvalidParameterError
from hylos.model.registry import get_vehicle
from hylos.posture import tree_problem
from hylos.posture.ground_check import joint_clearances
from hylos.posture.optimal import default_clearance, default_posture_bounds
from hylos.posture.optimal_map import heading_chains
from hylos.posture.optimal_problem import PostureProblem
from hylos.posture.seeds import nominal_posture_vector
from hylos.posture.slope_map import MAP_TOLERANCE, slope_map
from hylos.terrain.profile import ProfileTerrain

pytestmark = pytest.mark.skipif(
    os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="compiled path switched off"
)

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
CASES = ((0.0, 0.0), (20.0, 90.0), (30.0, 35.0), (12.0, 200.0))  # slope, heading [deg]


def _problem(vehicle, slope_deg, heading_deg, compiled, monkeypatch, terrain=None):
    monkeypatch.setattr(tree_problem, "ENABLED", compiled)
    terrain = slope_terrain(math.radians(slope_deg)) if terrain is None else terrain
    return PostureProblem(
        vehicle, terrain, np.zeros(2), math.radians(heading_deg), 1.0, 1.0, "exact",
        "force-angle", False, default_clearance(vehicle),
    )  # fmt: skip


def _postures(vehicle, n, seed):
    rng = np.random.default_rng(seed)
    p0 = nominal_posture_vector(vehicle)
    scale = np.r_[0.03, 0.03, 0.01, np.full(vehicle.n_legs, 0.03)]
    return p0 + rng.normal(0.0, 1.0, (n, p0.size)) * scale


@pytest.mark.parametrize(
    "name",
    ["quadruped", str(ZOO / "rover6.urdf"), str(ZOO / "slider4.xml"), str(ZOO / "quad_steer.xml")],
)
@pytest.mark.parametrize("slope,heading", CASES)
def test_values_and_gradients_equal_the_numpy_path(name, slope, heading, monkeypatch):
    v = get_vehicle(name)
    ref = _problem(v, slope, heading, False, monkeypatch)
    fast = _problem(v, slope, heading, True, monkeypatch)
    assert ref._tree is None and fast._tree is not None
    P = _postures(v, 12, seed=int(slope + heading))
    t = ref.terms(P)
    phi, g = fast.values(P)
    # the other joints' clearance rows (knees, quad_steer's steering, slider4's z slides) are
    # there in both, last, computed in the compiled kernel (rover6's joints on the hip - wheel
    # segment get none)
    n_rows = len(joint_clearances(v)[3])
    assert (n_rows > 0) == (name != str(ZOO / "rover6.urdf"))
    # quad_steer's steering-tilt rows (hylos.posture.steering_tilt) come after them, computed
    # from the kernel's configurations in NumPy
    n_steer = 0 if ref.steer_rows is None else len(ref.steer_rows.names)
    assert (n_steer > 0) == (name == str(ZOO / "quad_steer.xml"))
    assert g.shape[1] == len(ref.constraint_names()) == fast._tree.n_g + n_steer
    names = ref.constraint_names()[: g.shape[1] - n_steer]
    assert names[len(names) - n_rows :] == ref.joint_clearance_names()
    # the same numbers to the last bit (the same operations in the same order), so that the
    # optimiser takes the same path: the same slope map as the NumPy front-ends
    np.testing.assert_array_equal(phi, t["phi"])
    np.testing.assert_array_equal(g, t["g"])
    for p in P[:3]:
        a, b = ref.with_gradient(p), fast.with_gradient(p)
        for key in ("phi", "phi_ext", "log_phi", "grad", "log_grad", "g", "gjac", "q"):
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
    np.testing.assert_array_equal(fast._q_warm, ref._q_warm)  # the same next warm start


def test_applies_only_where_the_compiled_pipeline_holds(monkeypatch):
    quad = get_vehicle("quadruped")
    assert _problem(quad, 10.0, 0.0, True, monkeypatch)._tree is not None
    profile = ProfileTerrain([5.0], [0.0, 0.2])
    assert _problem(quad, 0.0, 0.0, True, monkeypatch, terrain=profile)._tree is None
    assert _problem(get_vehicle("hylos"), 10.0, 0.0, True, monkeypatch)._tree is None
    rocker = get_vehicle(str(ZOO / "rocker6.xml"))  # passive joints: constrained statics
    assert rocker.passive_groups
    assert _problem(rocker, 10.0, 0.0, True, monkeypatch)._tree is None
    assert _problem(quad, 10.0, 0.0, False, monkeypatch)._tree is None


def _chains(vehicle, workers):
    slopes = np.radians(np.arange(0.0, 31.0, 15.0))
    headings = np.radians([0.0, 150.0])
    opts = dict(
        bounds=default_posture_bounds(vehicle), clearance=default_clearance(vehicle),
        tolerance=MAP_TOLERANCE,
    )  # fmt: skip
    return heading_chains(vehicle, slopes, headings, vehicle.friction, opts, workers=workers)


def test_heading_chains_are_the_same_serial_or_on_a_pool():
    v = get_vehicle("quadruped")
    serial, pool = _chains(v, 1), _chains(v, 2)
    assert len(serial) == len(pool) == 2
    for a, b in zip(serial, pool, strict=True):
        for field in ("margin", "rho_max", "workspace", "solved"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_optimal_map_is_the_same_with_the_compiled_pipeline(monkeypatch):
    """Never worse than the NumPy path: the same limits and margins on a coarse grid."""
    v = get_vehicle("quadruped")
    kw = dict(
        postures=("optimal",), resolution=math.radians(10.0),
        heading_resolution=math.radians(90.0), max_slope=math.radians(30.0), workers=1,
    )  # fmt: skip
    monkeypatch.setattr(tree_problem, "ENABLED", False)
    ref = slope_map(v, **kw)
    monkeypatch.setattr(tree_problem, "ENABLED", True)
    fast = slope_map(v, **kw)
    for crit in ref.limits:
        np.testing.assert_array_equal(fast.limits[crit], ref.limits[crit])
    np.testing.assert_array_equal(fast.margin, ref.margin)
    np.testing.assert_array_equal(fast.rho_max, ref.rho_max)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_slope_map_refuses_bad_worker_counts(bad):
    with pytest.raises(InvalidParameterError, match="workers"):
        slope_map(get_vehicle("quadruped"), postures=("nominal",), workers=bad)


def test_straight_legged_vehicle_starts_like_the_numpy_path(tmp_path, monkeypatch):
    """Without a warm start both paths start Newton from newton_start (bent hinges on legs
    that are singular at the nominal posture)."""
    from vehicle_files import straight_leg_urdf

    path = tmp_path / "straight4.urdf"
    path.write_text(straight_leg_urdf())
    v = get_vehicle(str(path))
    ref = _problem(v, 14.0, 90.0, False, monkeypatch)
    fast = _problem(v, 14.0, 90.0, True, monkeypatch)
    assert fast._tree is not None
    P = _postures(v, 6, seed=5)
    t = ref.terms(P)
    phi, g = fast.values(P)
    np.testing.assert_array_equal(phi, t["phi"])
    np.testing.assert_array_equal(g, t["g"])


def test_knee_rows_equal_where_the_knees_are_below_the_ground(monkeypatch):
    """Deep crouches on a side slope: knee rows negative (a knee through the ground), the same
    in both paths, values and central differences."""
    v = get_vehicle("quadruped")
    ref = _problem(v, 15.0, 90.0, False, monkeypatch)
    fast = _problem(v, 15.0, 90.0, True, monkeypatch)
    rng = np.random.default_rng(11)  # rolled 17 deg, crouched, legs spread: knees folded down
    P = np.r_[0.3, -0.07, -0.2, 0.3, 0.5, -0.3, -0.5] + rng.normal(0.0, 0.02, (10, 7))
    t = ref.terms(P)
    phi, g = fast.values(P)
    knees = t["g"][:, -4:]
    assert np.any(knees[~np.all(t["g"] == -1.0, axis=1)] < 0)
    np.testing.assert_array_equal(g, t["g"])
    for p in P[:2]:
        a, b = ref.with_gradient(p), fast.with_gradient(p)
        for key in ("g", "gjac"):
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)


@pytest.mark.parametrize("name", ["quadruped", str(ZOO / "rover6.urdf")])
def test_jacobians_read_late_or_never_keep_the_numpy_path(name, monkeypatch):
    """A line search reads the values of most points only: the Jacobians computed when first
    read (from the start the values used) are those of the batch solved at once, and the warm
    start sequence is the NumPy path's, whatever is read and when."""
    v = get_vehicle(name)
    ref = _problem(v, 20.0, 60.0, False, monkeypatch)
    fast = _problem(v, 20.0, 60.0, True, monkeypatch)
    P = _postures(v, 8, seed=3)
    P[5, 3:] += 0.5  # wheels out of reach: not within the limits, solved at once
    late = []
    for i, p in enumerate(P):
        a, b = ref.with_gradient(p), fast.with_gradient(p)
        for key in ("phi", "phi_ext", "log_phi", "g", "q"):
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
        if i % 3 == 0:
            late.append((a, b))  # read after the next evaluations
        elif i % 3 == 1:
            np.testing.assert_array_equal(b["gjac"], a["gjac"])
        np.testing.assert_array_equal(fast._q_warm, ref._q_warm)
    for a, b in late:
        for key in ("log_grad", "grad", "gjac"):
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
    with pytest.raises(KeyError):
        fast.with_gradient(P[0])["no such key"]


def test_clearance_rows_come_from_the_compiled_kernel(monkeypatch):
    """The other joints' clearance rows are computed in the compiled call (they were a NumPy
    chain and an einsum per evaluation in the front-end: 30 % of an evaluation's time on the
    quadruped): the compiled path never calls PostureProblem.joint_heights, the reference does,
    and both give the same rows."""
    v = get_vehicle("quadruped")
    ref = _problem(v, 15.0, 90.0, False, monkeypatch)
    fast = _problem(v, 15.0, 90.0, True, monkeypatch)
    calls = []
    own = PostureProblem.joint_heights

    def counted(self, *args):
        calls.append(self)
        return own(self, *args)

    monkeypatch.setattr(PostureProblem, "joint_heights", counted)
    P = _postures(v, 5, seed=2)
    phi, g = fast.values(P)
    fast.with_gradient(P[0])["gjac"]
    assert not calls
    t = ref.terms(P)
    assert calls == [ref]
    assert len(ref.joint_names) == 4
    np.testing.assert_array_equal(g[:, -4:], t["g"][:, -4:])
