"""Fuzz: the public Python API with generated shapes and values (issue 12, item 8).

Oracle: a finite result (where the docstring says finite; Phi may be +inf, never NaN) or a
:class:`hylos.errors.HylosError` subclass; never a bare NumPy/SciPy/KeyError/TypeError.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import hylos
from fuzz_helpers import (
    any_floats,
    assert_finite,
    examples,
    extreme_floats,
    numbers,
    outcome,
)
from hylos.analysis import evaluate, nominal_on_slope
from hylos.geometry import platform_to_world
from hylos.model.registry import get_vehicle
from hylos.posture import (
    configuration_to_posture,
    optimal_posture,
    place_on_terrain,
    posture_to_configuration,
    suboptimal_posture,
)
from hylos.terrain import HeightfieldTerrain, PlaneTerrain, ProfileTerrain

VEHICLES = {"hylos": get_vehicle("hylos"), "quadruped": get_vehicle("quadruped")}
vehicles = st.sampled_from(sorted(VEHICLES)).map(VEHICLES.__getitem__)

#: floats that are mostly ordinary, sometimes extreme or non-finite
mixed = st.one_of(st.floats(-3, 3), st.floats(-3, 3), extreme_floats)


def small_array(shape_strategy, elements=mixed):
    return hnp.arrays(np.float64, shape_strategy, elements=elements)


@st.composite
def joint_arrays(draw, vehicle):
    """q near the nominal posture (usable), or of a wrong shape, or with NaN/inf/huge."""
    kind = draw(st.sampled_from(["near", "near", "shape", "values"]))
    base = vehicle.q_nominal
    if kind == "near":
        noise = draw(small_array(base.shape, st.floats(-0.2, 0.2)))
        return base + noise
    if kind == "shape":
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, max_side=5))
        return draw(small_array(shape))
    q = base.copy()
    flat = q.reshape(-1)
    flat[draw(st.integers(0, flat.size - 1))] = draw(extreme_floats)
    return q


@st.composite
def rotations(draw):
    """Rotation matrices, sometimes not orthonormal, of a wrong shape or non-finite."""
    kind = draw(st.sampled_from(["rot", "rot", "rot", "junk"]))
    if kind == "rot":
        yaw, pitch, roll = (draw(st.floats(-math.pi, math.pi)) for _ in range(3))
        return platform_to_world(yaw, 0.5 * pitch, 0.5 * roll)
    shape = draw(st.sampled_from([(3, 3), (3,), (2, 3, 3), (4, 4), ()]))
    return draw(small_array(shape))


terrains = st.one_of(
    st.builds(PlaneTerrain, st.floats(0, 1.2), st.floats(-4, 4)),
    st.just(PlaneTerrain()),
)


@settings(max_examples=examples(40))
@given(
    st.data(),
    vehicles,
    st.floats(0, 0.6),
    st.sampled_from(["exact", "paper", "other"]),
    st.sampled_from(["force-angle", "axis-centre", "other"]),
    st.one_of(st.just(1.0), numbers),
    st.one_of(
        st.just(None),
        small_array(st.just((3,)), st.floats(-100, 100)),
        small_array(st.sampled_from([(3,), (2,), (1, 3)])),
    ),
    st.booleans(),
)
def test_evaluate(data, vehicle, slope, contact, stability, k_s, force, allow_off_ground):
    q0, pose, terrain = nominal_on_slope(vehicle, slope, 0.3)
    q = data.draw(st.one_of(st.just(q0), joint_arrays(vehicle)))
    R = data.draw(st.one_of(st.just(pose.rotation), rotations()))
    pos = data.draw(st.one_of(st.just(pose.position), small_array(st.just((3,)))))
    ev = outcome(
        evaluate,
        vehicle,
        q,
        pos,
        R,
        terrain,
        contact_model=contact,
        stability_method=stability,
        k_s=k_s,
        external_force=force,
        allow_off_ground=allow_off_ground,
        allow_outside_limits=allow_off_ground,
    )
    if ev is None:
        return
    assert_finite("evaluate", ev.forces, ev.theta, ev.margin, ev.com_world, ev.residual, ev.torques)
    assert not np.any(np.isnan(ev.phi)), f"Phi is NaN (k_s={k_s!r})"
    assert not np.any(np.isnan(ev.rho)), "rho is NaN"


@settings(max_examples=examples(30))
@given(
    vehicles,
    st.one_of(st.floats(0, 1.5), any_floats),
    st.one_of(st.floats(-10, 10), any_floats),
    st.sampled_from(["exact", "paper", "bad"]),
    st.one_of(st.none(), st.floats(0, 2), any_floats),
)
@example(VEHICLES["hylos"], 0.3, 1e300, "exact", None)
def test_nominal_on_slope_and_analyze(vehicle, slope, heading, contact, friction):
    placed = outcome(nominal_on_slope, vehicle, slope, heading, contact)
    if placed is None:
        return
    q, pose, terrain = placed
    assert_finite("pose", pose.position, pose.yaw, pose.pitch, pose.roll)
    res = outcome(hylos.analyze, vehicle, q, pose, terrain, friction=friction)
    if res is None:
        return
    data = res.to_dict()
    assert_finite("analysis", res.evaluation.forces, res.evaluation.margin)
    assert abs(data["statics_residual"]) < 1e-6, data["statics_residual"]


@settings(max_examples=examples(30))
@given(
    st.data(),
    vehicles,
    terrains,
    st.one_of(st.just((0.0, 0.0)), small_array(st.sampled_from([(2,), (3,), (1, 2)]))),
    st.one_of(st.floats(-4, 4), extreme_floats),
)
def test_place_on_terrain(data, vehicle, terrain, xy, yaw):
    q = data.draw(joint_arrays(vehicle))
    pose = outcome(place_on_terrain, vehicle, q, terrain, xy, yaw)
    if pose is None:
        return
    assert_finite("pose", pose.position, pose.yaw, pose.pitch, pose.roll)


@settings(max_examples=examples(30))
@given(
    st.one_of(
        small_array(st.just((4,)), st.floats(-1, 1)),
        small_array(hnp.array_shapes(min_dims=0, max_dims=2, max_side=5)),
    ),
    st.one_of(st.floats(-1, -0.01), any_floats),
    st.one_of(st.floats(-1.5, 1.5), any_floats),
)
def test_suboptimal_posture(x_nominal, z_g, pitch):
    p = outcome(suboptimal_posture, x_nominal, z_g, pitch)
    if p is not None:
        assert_finite("suboptimal posture", p)


@st.composite
def posture_vectors(draw, vehicle):
    """p near the nominal posture vector, or broken."""
    from hylos.posture import nominal_posture_vector

    base = nominal_posture_vector(vehicle)
    kind = draw(st.sampled_from(["near", "near", "shape", "values"]))
    if kind == "near":
        return base + draw(small_array(base.shape, st.floats(-0.05, 0.05)))
    if kind == "shape":
        return draw(small_array(hnp.array_shapes(min_dims=0, max_dims=2, max_side=8)))
    p = base.copy()
    p[draw(st.integers(0, p.size - 1))] = draw(extreme_floats)
    return p


@settings(max_examples=examples(30))
@given(st.data(), vehicles, terrains, st.one_of(st.floats(-4, 4), extreme_floats))
def test_posture_round_trip(data, vehicle, terrain, yaw):
    p = data.draw(posture_vectors(vehicle))
    sol = outcome(posture_to_configuration, vehicle, p, terrain, yaw=yaw)
    if sol is None:
        return
    assert_finite("configuration", sol.q, sol.pose.position, sol.pose.pitch, sol.pose.roll)
    back = outcome(configuration_to_posture, vehicle, sol.q, sol.pose, terrain)
    if back is not None:
        p_back = getattr(back, "p", back)
        assert_finite("posture", p_back)


@settings(max_examples=examples(6))
@given(
    vehicles,
    st.floats(0, 0.8),
    st.one_of(st.floats(-4, 4), extreme_floats),
    st.one_of(st.none(), st.floats(0, 2), any_floats),
    st.one_of(st.just(1.0), numbers),
)
def test_optimal_posture(vehicle, slope, yaw, friction, k_s):
    res = outcome(
        optimal_posture, vehicle, PlaneTerrain(slope), yaw, friction=friction, k_s=k_s,
        max_iterations=10,
    )  # fmt: skip
    if res is None:
        return
    assert_finite("optimal posture", res.p, res.q)
    assert not math.isnan(res.phi), "Phi is NaN"


# --- terrains ---------------------------------------------------------------------------------
xy_queries = st.one_of(
    small_array(st.sampled_from([(2,), (5, 2), (2, 3, 2)]), st.floats(-3, 3)),
    small_array(st.sampled_from([(2,), (3,), (4, 2), (0, 2), ()])),
)


def _query(terrain, xy) -> None:
    """Finite heights and normals at finite points (a NaN point may give NaN: documented)."""
    finite_points = np.all(np.isfinite(xy))
    for fn in (terrain.height, terrain.normal):
        value = outcome(fn, xy)
        if value is not None and finite_points:
            assert_finite(f"{type(terrain).__name__}.{fn.__name__}", value)


@settings(max_examples=examples(30))
@given(numbers, numbers, numbers, xy_queries)
def test_plane_terrain(slope, azimuth, z0, xy):
    terrain = outcome(PlaneTerrain, slope, azimuth, z0)
    if terrain is not None:
        _query(terrain, xy)


@settings(max_examples=examples(30))
@given(
    small_array(hnp.array_shapes(min_dims=1, max_dims=2, max_side=4), st.floats(-5, 5)),
    small_array(hnp.array_shapes(min_dims=1, max_dims=2, max_side=5), st.floats(-2, 2)),
    st.one_of(st.floats(0, 0.5), numbers),
    st.one_of(st.floats(-4, 4), numbers),
    xy_queries,
)
def test_profile_terrain(breakpoints, slopes, blend, azimuth, xy):
    terrain = outcome(ProfileTerrain, np.sort(breakpoints), slopes, blend, azimuth)
    if terrain is not None:
        _query(terrain, xy)


@settings(max_examples=examples(30))
@given(
    small_array(hnp.array_shapes(min_dims=0, max_dims=3, max_side=6), st.floats(-1, 1)),
    st.one_of(st.floats(0.01, 1), numbers, st.tuples(numbers, numbers)),
    st.one_of(st.just((0.0, 0.0)), st.tuples(numbers, numbers)),
    st.sampled_from(["raise", "clamp", "wrap"]),
    st.sampled_from(["bilinear", "triangles", "cubic"]),
    xy_queries,
)
def test_heightfield_terrain(heights, cell, origin, outside, interpolation, xy):
    terrain = outcome(
        HeightfieldTerrain, heights, cell, origin, outside=outside, interpolation=interpolation
    )
    if terrain is not None:
        _query(terrain, xy)
