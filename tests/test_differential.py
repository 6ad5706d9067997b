"""Differentials: two passive rockers coupled through the body (theta_R = -theta_L).

The vehicle is a four-wheeler whose wheels hang in pairs on two side rockers (passive hinges
about y), its body's centre of mass 5 cm above the rocker axle. Without a differential the body
would swing about the axle on any slope with a pitch component (no static forces hold both
rockers at zero torque: refused); with one (an MJCF joint equality, or a URDF mimic joint) the
statics hold zero *generalised* torque along the coupled motion, tau_L = tau_R, and both
engines let the rockers settle with the coupling kept.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope
from hylos.errors import ModelFileError, SingularConfigurationError
from hylos.kinetostatics.statics import GRAVITY
from hylos.model.registry import get_vehicle
from hylos.posture.placement import settle_on_terrain

COUPLING = '<equality><joint joint1="right_rocker" joint2="left_rocker" polycoef="{c}"/></equality>'


def _mjcf(coupling: str | None = "0 -1 0 0 0", com_z: float = 0.05) -> str:
    legs = ""
    for side, y in (("left", 0.28), ("right", -0.28)):
        wheels = "".join(
            f'<body name="{fb}_{side}_wheel" pos="{x} 0 -0.15">'
            f'<joint name="{fb}_{side}_wheel_joint" axis="0 1 0"/>'
            '<geom type="cylinder" size="0.1 0.03" zaxis="0 1 0" mass="1.0"/></body>'
            for fb, x in (("front", 0.3), ("rear", -0.3))
        )
        legs += (
            f'<body name="{side}_rocker" pos="0 {y} -0.05">'
            f'<joint name="{side}_rocker" axis="0 1 0" range="-0.4 0.4"/>'
            '<geom type="capsule" fromto="0.3 0 -0.15 -0.3 0 -0.15" size="0.02" mass="1.0" '
            f'contype="0" conaffinity="0"/>{wheels}</body>'
        )
    equality = "" if coupling is None else COUPLING.format(c=coupling)
    return (
        '<mujoco model="diffbar4"><compiler angle="radian"/><worldbody>'
        '<body name="base_link" pos="0 0 0.35"><freejoint name="root"/>'
        f'<inertial pos="0 0 {com_z}" mass="20" diaginertia="0.3 0.8 1.0"/>'
        f'<geom type="box" size="0.35 0.2 0.06" mass="0" contype="0" conaffinity="0"/>{legs}'
        f"</body></worldbody>{equality}</mujoco>"
    )


def _sidecar() -> str:
    return "".join(
        f'[[legs]]\nname = "{fb[0].upper()}{side[0].upper()}"\n'
        f'joints = ["{side}_rocker", "{fb}_{side}_wheel_joint"]\nroles = ["passive", "wheel"]\n'
        for fb in ("front", "rear")
        for side in ("left", "right")
    )


def _vehicle(tmp_path: Path, **kw):
    (tmp_path / "diffbar4.xml").write_text(_mjcf(**kw))
    (tmp_path / "diffbar4.hylos.toml").write_text(_sidecar())
    return get_vehicle(tmp_path / "diffbar4.xml")


def test_without_differential_the_body_would_swing(tmp_path):
    v = _vehicle(tmp_path, coupling=None)
    assert v.passive_couplings == ()
    q, pose, terrain = nominal_on_slope(v, math.radians(12), math.radians(45))
    with pytest.raises(SingularConfigurationError, match="not in static equilibrium"):
        evaluate(v, q, pose.position, pose.rotation, terrain)


@pytest.mark.parametrize("heading_deg", [0.0, 45.0, 120.0])
def test_differential_statics_by_virtual_work(tmp_path, heading_deg):
    """Weight balanced; the work of the contact forces and gravity over the coupled motion
    (left rocker +1, right -1; finite differences of the chain) is zero; the rockers carry
    equal torques (the bar takes the body's moment about the axle)."""
    v = _vehicle(tmp_path)
    assert len(v.passive_couplings) == 1 and v.passive_couplings[0][2] == -1.0
    q, pose, terrain = nominal_on_slope(v, math.radians(12), math.radians(heading_deg))
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    weight = ev.mass * GRAVITY
    total = np.einsum("nij,ni->j", ev.contact.frame_world, ev.forces)
    np.testing.assert_allclose(total, [0.0, 0.0, weight], atol=1e-6 * weight)
    groups = v.passive_groups
    eps = 1e-6

    def moved(sign: float) -> np.ndarray:
        qq = q.copy()
        for group, rate in zip(groups, (1.0, -1.0), strict=True):  # left, then right rocker
            for leg, slot in group:
                qq[leg, slot] += sign * rate * eps
        return qq

    chains = [v.chain(moved(s)) for s in (1.0, -1.0)]
    R = pose.rotation
    dp = (chains[0].wheel_center - chains[1].wheel_center) / (2 * eps)  # contacts move with centres
    work_contact = sum(
        float(ev.contact.frame_world[i].T @ ev.forces[i] @ (R @ dp[i])) for i in range(v.n_legs)
    )
    dcom = (chains[0].com - chains[1].com) / (2 * eps)
    work_gravity = float(ev.mass * np.array([0.0, 0.0, -GRAVITY]) @ (R @ dcom))
    assert abs(work_contact + work_gravity) < 1e-6 * weight
    left = sum(ev.torques[leg, slot] for leg, slot in groups[0])
    right = sum(ev.torques[leg, slot] for leg, slot in groups[1])
    assert abs(left - right) < 1e-8 * weight
    if heading_deg != 0.0:
        assert abs(left) > 0.1  # [N m] the bar carries a moment: not the trivial zero


def _urdf() -> str:
    """The same vehicle as a URDF, the right rocker a <mimic> of the left one."""

    def inertial(m: float, z: float = 0.0) -> str:
        return (
            f'<inertial><origin xyz="0 0 {z}"/><mass value="{m}"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
        )

    out = ['<robot name="diffbar4u"><link name="base_link">' + inertial(20.0, 0.05) + "</link>"]
    for side, y in (("left", 0.28), ("right", -0.28)):
        mimic = '<mimic joint="left_rocker" multiplier="-1" offset="0"/>' if side == "right" else ""
        out.append(f'<link name="{side}_rocker_link">{inertial(1.0, -0.15)}</link>')
        out.append(
            f'<joint name="{side}_rocker" type="revolute"><parent link="base_link"/>'
            f'<child link="{side}_rocker_link"/><origin xyz="0 {y} -0.05"/><axis xyz="0 1 0"/>'
            f'<limit lower="-0.4" upper="0.4" effort="0" velocity="0"/>{mimic}</joint>'
        )
        for fb, x in (("front", 0.3), ("rear", -0.3)):
            out.append(
                f'<link name="{fb}_{side}_wheel">{inertial(1.0)}<collision>'
                '<origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" '
                'length="0.06"/></geometry></collision></link>'
            )
            out.append(
                f'<joint name="{fb}_{side}_wheel_joint" type="continuous">'
                f'<parent link="{side}_rocker_link"/><child link="{fb}_{side}_wheel"/>'
                f'<origin xyz="{x} 0 -0.15"/><axis xyz="0 1 0"/></joint>'
            )
    return "".join(out) + "</robot>"


def test_a_urdf_mimic_joint_is_the_same_differential(tmp_path):
    """MuJoCo compiles a URDF <mimic multiplier offset> into the same joint equality: the
    same coupling, and the same loads as the MJCF on a slope."""
    (tmp_path / "diffbar4u.urdf").write_text(_urdf())
    (tmp_path / "diffbar4u.hylos.toml").write_text(_sidecar())
    u = get_vehicle(tmp_path / "diffbar4u.urdf")
    dep, ind, ratio, offset = u.passive_couplings[0]
    assert (ratio, offset) == (-1.0, 0.0)
    names = [u.joint_names[g[0][0]][g[0][1]] for g in u.passive_groups]
    assert (names[dep], names[ind]) == ("right_rocker", "left_rocker")
    m = _vehicle(tmp_path)
    loads = []
    for v in (u, m):
        q, pose, terrain = nominal_on_slope(v, math.radians(12), math.radians(45))
        loads.append(evaluate(v, q, pose.position, pose.rotation, terrain).forces[:, 2])
    assert np.ptp(loads[0]) > 5.0  # [N] unequal loads: a real test of the same statics
    np.testing.assert_allclose(loads[0], loads[1], rtol=2e-2)


@pytest.mark.parametrize(
    "coupling, match",
    [
        ("0 -1 0.5 0 0", "only a linear coupling"),
        ("0.1 -1 0 0 0", "nominal posture breaks the coupling right_rocker = -1 left_rocker"),
    ],
)
def test_couplings_that_cannot_be_modelled_are_refused(tmp_path, coupling, match):
    with pytest.raises(ModelFileError, match=match):
        _vehicle(tmp_path, coupling=coupling)


def test_other_equalities_are_still_refused(tmp_path):
    text = _mjcf().replace(
        "</equality>",
        '<connect body1="left_rocker" body2="right_rocker" anchor="0 0 0"/></equality>',
    )
    (tmp_path / "loop.xml").write_text(text)
    (tmp_path / "loop.hylos.toml").write_text(_sidecar())
    with pytest.raises(ModelFileError, match="connect.*closed kinematic loop"):
        get_vehicle(tmp_path / "loop.xml")


def test_settling_on_a_step_keeps_the_coupling(tmp_path):
    """On a ramp under the left wheels only the rockers turn: every wheel touches, right =
    -left exactly, and the body is at the mean (the left front wheel 5 cm up)."""
    from hylos.terrain.base import Terrain

    class LeftRamp(Terrain):  # the left front wheel's ground 5 cm higher
        name = "left ramp"

        def height(self, xy):
            xy = np.asarray(xy, dtype=float)
            x, y = xy[..., 0], xy[..., 1]
            return np.where((y > 0) & (x > 0), 0.05, 0.0) + 0.0 * x

        def normal(self, xy):
            xy = np.asarray(xy, dtype=float)
            return np.broadcast_to([0.0, 0.0, 1.0], xy.shape[:-1] + (3,)).copy()

    v = _vehicle(tmp_path)
    q, pose = settle_on_terrain(v, v.q_nominal, LeftRamp())
    (gl, _), (gr, _) = (g[0] for g in v.passive_groups)
    left, right = q[gl, 0], q[gr, 0]
    assert abs(left) > 0.03  # [rad] the rockers turned (about atan(0.05 / 0.6) / 2)
    assert abs(right + left) < 1e-12


def _left_step():
    """A 4 cm ramp up (over 0.1 m from x = 0.5 m) under the left wheels' track only."""
    from hylos.terrain.base import Terrain

    class LeftStep(Terrain):
        name = "left step"

        def height(self, xy):
            xy = np.asarray(xy, dtype=float)
            x, y = xy[..., 0], xy[..., 1]
            return 0.04 * np.clip((x - 0.5) / 0.1, 0.0, 1.0) * (y > 0)

        def normal(self, xy):
            xy = np.asarray(xy, dtype=float)
            x, y = xy[..., 0], xy[..., 1]
            ramp = ((x > 0.5) & (x < 0.6) & (y > 0)).astype(float)
            n = np.stack([-0.4 * ramp, 0.0 * x, 1.0 + 0.0 * x], axis=-1)
            return n / np.linalg.norm(n, axis=-1, keepdims=True)

    return LeftStep()


def test_kinematic_engine_settles_the_rockers_with_the_coupling(tmp_path):
    """Driving the left front wheel onto a step: the rockers turn, right = -left at every
    logged sample, every wheel stays on the ground, the loads balance the weight."""
    from hylos.control import PostureController, SuboptimalTarget
    from hylos.sim.kinematic import KinematicConfig, KinematicSimulator

    v = _vehicle(tmp_path)
    target = SuboptimalTarget.for_vehicle(v)
    ctrl = PostureController(v, target=target, mode="none")
    sim = KinematicSimulator(v, _left_step(), ctrl, KinematicConfig(log_hz=20))
    log = sim.run(5.0, (0.2, 0.0, 0.0))
    names = [v.joint_names[g[0][0]][g[0][1]] for g in v.passive_groups]
    q = np.asarray(log["q"])  # (T, n, k)
    (gl, _), (gr, _) = (g[0] for g in v.passive_groups)
    left, right = q[:, gl, 0], q[:, gr, 0]
    assert names == ["left_rocker", "right_rocker"]
    assert np.max(np.abs(left)) > 0.02  # [rad] the step turned the rockers
    np.testing.assert_allclose(right, -left, atol=1e-12)
    assert np.all(np.asarray(log["in_contact"]))
    fn = np.asarray(log["force"])[..., 2].sum(axis=-1)
    assert np.all(fn > 0.5 * float(np.sum(v.chain(v.q_nominal).mass)) * GRAVITY)


def test_mujoco_keeps_the_differential_and_agrees_on_the_loads(tmp_path):
    """The file's joint equality is MuJoCo's too: its settled normal loads on a 12 deg slope
    (heading 45 deg: unequal loads) agree with the statics within 2 % of the weight."""
    import csv
    import json

    from hylos.cli.main import main

    v = _vehicle(tmp_path)
    q, pose, terrain = nominal_on_slope(v, math.radians(12), math.radians(45))
    expected = evaluate(v, q, pose.position, pose.rotation, terrain).forces[:, 2]
    scenario = tmp_path / "bar.toml"
    scenario.write_text(
        'name = "bar"\nduration = 2.0\n[vehicle]\nname = "diffbar4.xml"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 12.0\n'
        "[motion]\nspeed = 0.0\nheading_deg = 45.0\n"
        '[controller]\ntype = "none"\n[sim]\nengine = "mujoco"\n'
        '[outputs]\nformats = ["csv"]\nfigure = false\n'
    )
    out = tmp_path / "out"
    assert main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"]) == 0
    rows = list(csv.DictReader((out / "log.csv").open()))[-10:]
    legs = v.leg_names
    measured = np.array([np.mean([float(r[f"force_{leg}_n"]) for r in rows]) for leg in legs])
    weight = float(np.sum(v.chain(v.q_nominal).mass)) * GRAVITY
    assert np.ptp(expected) > 10.0  # [N]
    np.testing.assert_allclose(measured, expected, atol=0.02 * weight)
    names = [v.joint_names[g[0][0]][g[0][1]] for g in v.passive_groups]
    last = rows[-1]
    left, right = (float(last[f"q_{name}"]) for name in names)
    assert abs(left + right) < 1e-3  # [rad] MuJoCo's soft equality
    assert json.loads((out / "summary.json").read_text())["tipped_over"] is False
