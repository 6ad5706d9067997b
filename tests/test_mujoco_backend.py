"""The generic MuJoCo backend against the closed-form Hylos and against MuJoCo's own Jacobians."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hylos.errors import InvalidParameterError, ModelFileError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf, hylos_mujoco_vehicle
from hylos.model.mujoco_vehicle import MujocoVehicle, support_cycle_from_points
from hylos.model.params import HylosParams

TOL = 1e-9
FIELDS = (
    "wheel_center",
    "wheel_axis",
    "wheel_rotation",
    "joint_axis",
    "joint_anchor",
    "joint_is_slide",
    "subtree_com",
    "subtree_mass",
    "com",
)


def random_q(vehicle, rng: np.random.Generator, n: int) -> np.ndarray:
    """n configurations uniform within the joint limits (wheel spin in [-10, 10] rad)."""
    lo = np.where(np.isfinite(vehicle.q_lower), vehicle.q_lower, -10.0)
    hi = np.where(np.isfinite(vehicle.q_upper), vehicle.q_upper, 10.0)
    return rng.uniform(lo, hi, size=(n,) + vehicle.q_nominal.shape)


def assert_same_geometry(a, b, tol: float = TOL) -> None:
    for field in FIELDS:
        x = np.asarray(getattr(a, field), dtype=float)
        y = np.asarray(getattr(b, field), dtype=float)
        assert x.shape == y.shape, field
        err = np.max(np.abs(x - y))
        assert err <= tol, f"{field}: max |mujoco - closed form| = {err:.3g}"
    assert a.mass == pytest.approx(b.mass, abs=tol)


@pytest.fixture(scope="module")
def closed() -> HylosClosedForm:
    return HylosClosedForm()


@pytest.fixture(scope="module")
def mj() -> MujocoVehicle:
    return hylos_mujoco_vehicle()


def test_hylos_mjcf_compiles_with_named_parts() -> None:
    model = mujoco.MjModel.from_xml_string(hylos_mjcf())
    assert model.nq == 7 + 16 and model.nu == 16
    for leg in ("FL", "FR", "RL", "RR"):
        for body in ("link1", "link2", "steer", "wheel"):
            assert model.body(f"{leg}_{body}").id > 0
        for slot in ("hip", "knee", "steer", "wheel"):
            assert model.actuator(f"{leg}_{slot}_act").id >= 0
    assert model.jnt_type[model.joint("root").id] == mujoco.mjtJoint.mjJNT_FREE
    assert model.body_subtreemass[model.body("platform").id] == pytest.approx(12.0)
    assert not model.jnt_limited[model.joint("FL_wheel").id]
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_nominal_keyframe_puts_wheels_on_the_ground() -> None:
    model = mujoco.MjModel.from_xml_string(hylos_mjcf())
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("nominal").id)
    mujoco.mj_kinematics(model, data)
    for leg in ("FL", "FR", "RL", "RR"):
        centre = data.xpos[model.body(f"{leg}_wheel").id]
        assert centre[2] == pytest.approx(0.05, abs=1e-12)  # r_w above the ground
        assert abs(centre[0]) == pytest.approx(0.30, abs=1e-12)  # l_x + l_1


def test_same_vehicle_attributes(closed: HylosClosedForm, mj: MujocoVehicle) -> None:
    assert mj.leg_names == closed.leg_names
    assert mj.joint_names == closed.joint_names
    assert np.array_equal(mj.joint_roles, closed.joint_roles)
    for attr in ("wheel_radius", "q_nominal", "q_lower", "q_upper", "qdot_max"):
        assert np.allclose(getattr(mj, attr), getattr(closed, attr), atol=1e-12), attr
    assert mj.support_cycle == closed.support_cycle
    assert mj.friction == closed.friction
    assert mj.total_mass == pytest.approx(closed.total_mass)


def test_agree_at_nominal(closed: HylosClosedForm, mj: MujocoVehicle) -> None:
    assert_same_geometry(mj.chain(closed.q_nominal), closed.chain(closed.q_nominal))


def test_agree_at_500_random_configurations(closed: HylosClosedForm, mj: MujocoVehicle) -> None:
    q = random_q(closed, np.random.default_rng(20240611), 500)
    assert_same_geometry(mj.chain(q), closed.chain(q))


def test_agree_with_other_parameters() -> None:
    params = HylosParams(
        l_x=0.13, l_y=0.11, l_1=0.23, l_2=0.17, r_w=0.07, m_platform=5.5, m_link_1=0.45,
        m_link_2=0.2, m_wheel=0.6, beta_min=math.radians(-160), beta_max=math.radians(-20),
    )  # fmt: skip
    closed = HylosClosedForm(params)
    mj = hylos_mujoco_vehicle(params)
    q = random_q(closed, np.random.default_rng(7), 100)
    assert_same_geometry(mj.chain(q), closed.chain(q))


def test_batch_axes_are_kept(closed: HylosClosedForm, mj: MujocoVehicle) -> None:
    q = random_q(closed, np.random.default_rng(3), 6).reshape(2, 3, 4, 4)
    geo = mj.chain(q)
    assert geo.wheel_center.shape == (2, 3, 4, 3)
    assert geo.wheel_rotation.shape == (2, 3, 4, 3, 3)
    assert geo.joint_anchor.shape == (2, 3, 4, 4, 3)
    assert geo.com.shape == (2, 3, 3)
    assert_same_geometry(geo, closed.chain(q))


def test_joint_screws_match_mj_jac(closed: HylosClosedForm, mj: MujocoVehicle) -> None:
    """Linear Jacobian of a wheel-body point = sum over the leg's joints of axis x (p - anchor)."""
    rng = np.random.default_rng(11)
    model, data = mj.model, mj.data
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    for q in random_q(closed, rng, 20):
        geo = mj.chain(q)
        mj.forward(q)  # platform at the world origin: world frame == platform frame
        for leg in range(mj.n_legs):
            body = int(mj.wheel_bodies[leg])
            offset = rng.uniform(-0.05, 0.05, size=3)  # a material point of the wheel body
            point = geo.wheel_center[leg] + geo.wheel_rotation[leg] @ offset
            mujoco.mj_jac(model, data, jacp, jacr, point, body)
            for k in range(mj.n_joints):
                dof = int(mj.dof_adr[leg, k])
                axis, anchor = geo.joint_axis[leg, k], geo.joint_anchor[leg, k]
                screw = np.cross(axis, point - anchor)
                assert np.allclose(jacp[:, dof], screw, atol=1e-12)
                assert np.allclose(jacr[:, dof], axis, atol=1e-12)
            other = [int(d) for i in range(mj.n_legs) if i != leg for d in mj.dof_adr[i]]
            assert np.all(jacp[:, other] == 0.0)


def test_chain_rejects_wrong_shape(mj: MujocoVehicle) -> None:
    with pytest.raises(InvalidParameterError, match="expected"):
        mj.chain(np.zeros((4, 3)))


def test_results_are_in_the_platform_frame_whatever_the_base_pose() -> None:
    """A platform nested under a posed top-level body: outputs are still platform coordinates."""
    xml = hylos_mjcf().replace(
        '<body name="platform">\n      <freejoint name="root"/>',
        '<body name="base" pos="1 2 3" euler="0.3 -0.2 0.5">\n      <freejoint name="root"/>\n'
        '      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>\n'
        '      <body name="platform" pos="0.2 -0.1 0.4" euler="0.1 0.7 -0.4">',
    )
    xml = xml.replace("    </body>\n  </worldbody>", "    </body>\n    </body>\n  </worldbody>")
    from hylos.model.mjcf_hylos import hylos_vehicle_spec

    nested = MujocoVehicle(mujoco.MjModel.from_xml_string(xml), hylos_vehicle_spec())
    closed = HylosClosedForm()
    q = random_q(closed, np.random.default_rng(5), 20)
    assert_same_geometry(nested.chain(q), closed.chain(q), tol=1e-9)


def test_unknown_names_list_what_exists() -> None:
    from dataclasses import replace

    from hylos.model.mjcf_hylos import hylos_vehicle_spec

    model = mujoco.MjModel.from_xml_string(hylos_mjcf())
    spec = hylos_vehicle_spec()
    with pytest.raises(ModelFileError, match="platform body 'chassis' not found; bodies are: .*"):
        MujocoVehicle(model, replace(spec, platform="chassis"))
    bad_leg = replace(spec.legs[0], joints=("FL_hip", "FL_elbow", "FL_steer", "FL_wheel"))
    with pytest.raises(ModelFileError, match="joint 'FL_elbow' .*not found; joints are: root"):
        MujocoVehicle(model, replace(spec, legs=(bad_leg,) + spec.legs[1:]))
    swapped = replace(spec.legs[0], joints=("FL_knee", "FL_hip", "FL_steer", "FL_wheel"))
    with pytest.raises(ModelFileError, match="root to tip"):
        MujocoVehicle(model, replace(spec, legs=(swapped,) + spec.legs[1:]))


def test_support_cycle_from_points() -> None:
    # six-wheel rover: middle wheels on the hull edges are kept, in order
    xy = [(0.3, 0.2), (0.3, -0.2), (0.0, 0.2), (0.0, -0.2), (-0.3, 0.2), (-0.3, -0.2)]
    assert support_cycle_from_points(xy) == (0, 2, 4, 5, 3, 1)
    # an interior point is left out
    assert support_cycle_from_points([(1, 1), (-1, 1), (-1, -1), (1, -1), (0, 0)]) == (0, 1, 2, 3)
    with pytest.raises(ModelFileError, match="collinear"):
        support_cycle_from_points([(0, 0), (1, 0), (2, 0)])
