"""Any vehicle's legs as a kinematic tree of plain arrays, and its forward kinematics in loops.

:meth:`MujocoVehicle.chain` asks MuJoCo (``mj_kinematics``, ``mj_comPos``) once per
configuration; a compiled loop cannot. :func:`kinematic_tree` copies what that computation
reads from the model into arrays: the bodies of the platform's subtree (parent, position and
orientation in the parent frame, mass, centre of mass), and the hinge and slide joints of the
legs (axis and anchor in their body's frame, reference position ``qpos0``, leg and slot).
:func:`tree_chain_run` then evaluates the chain of one configuration in the platform frame
with MuJoCo's recursion (``x_b = x_p + R_p pos_b``, ``R_b = R_p R_b0``; per joint: slide
``x_b += a (q - q0)``, hinge ``R_b = R_b Rot(a, q - q0)``, ``x_b = anchor - R_b pos_j``;
subtree centres of mass summed leaf to root). It is plain Python, compiled by
:mod:`hylos.sim.kinematic_jit`; equal to MuJoCo's chain to rounding (tested, 1e-12).

Joints of the platform's subtree that are in no leg stay at ``qpos0`` (as in
:meth:`MujocoVehicle.chain`) and are left out; a ball or free joint there, or a leg joint that is
neither hinge nor slide, makes :func:`kinematic_tree` return None (the caller keeps MuJoCo); so
does any vehicle that is not a :class:`~hylos.model.mujoco_vehicle.MujocoVehicle` or overrides
its ``chain``, or shares a joint between legs (a rocker's passive joint).
"""

from __future__ import annotations

import math

import numpy as np

#: joint types of the tree (MuJoCo's mjJNT_SLIDE = 2, mjJNT_HINGE = 3).
HINGE, SLIDE = 0, 1
_MJ_SLIDE, _MJ_HINGE = 2, 3


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(c) for c in q / np.linalg.norm(q))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def kinematic_tree(vehicle) -> tuple | None:
    """(t_i, t_f, j_i, j_f, wheel) of a :class:`~hylos.model.mujoco_vehicle.MujocoVehicle`
    (module docstring), else None.

    t_i (nb, 3) int: parent (tree index, -1 for the platform), first joint, joint count;
    t_f (nb, 17): position (3) and orientation (9, row-major) in the parent frame, mass, centre
    of mass in the body frame (3), subtree mass [kg]; j_i (nj, 3) int: type (HINGE, SLIDE),
    leg, slot; j_f (nj, 7): axis (3), anchor (3) in the body frame, qpos0; wheel (n, 2) int:
    each leg's wheel body (tree index) and wheel joint slot. Body 0 is the platform; parents
    come first.
    """
    import sys

    loaded = sys.modules.get("hylos.model.mujoco_vehicle")  # not loaded: no MujocoVehicle yet
    if loaded is None:  # (importing it would load MuJoCo into a closed-form run)
        return None
    MujocoVehicle = loaded.MujocoVehicle
    if not isinstance(vehicle, MujocoVehicle) or type(vehicle).chain is not MujocoVehicle.chain:
        return None  # another backend, or a chain() of its own: the tree would not be it
    model = vehicle.model
    pb = int(vehicle.platform_body)
    bodies = [pb]
    for b in range(pb + 1, model.nbody):
        if int(model.body_parentid[b]) in bodies:
            bodies.append(b)
    index = {b: k for k, b in enumerate(bodies)}
    slot_of = {}
    for leg in range(vehicle.joint_ids.shape[0]):
        for slot in range(vehicle.joint_ids.shape[1]):
            jid = int(vehicle.joint_ids[leg, slot])
            if jid >= 0:
                if jid in slot_of:
                    return None  # a joint shared by several legs (a rocker): not done here
                slot_of[jid] = (leg, slot)
    t_i = np.zeros((len(bodies), 3), dtype=np.int64)
    t_f = np.zeros((len(bodies), 17))
    j_i, j_f = [], []
    for k, b in enumerate(bodies):
        t_i[k, 0] = -1 if k == 0 else index[int(model.body_parentid[b])]
        t_i[k, 1] = len(j_i)
        if k > 0:
            t_f[k, 0:3] = model.body_pos[b]
            t_f[k, 3:12] = _quat_to_matrix(model.body_quat[b]).reshape(-1)
        else:
            t_f[k, 3:12] = np.eye(3).reshape(-1)
        t_f[k, 12] = model.body_mass[b]
        t_f[k, 13:16] = model.body_ipos[b]
        t_f[k, 16] = model.body_subtreemass[b]
        first, count = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        for j in range(first, first + count):
            jtype = int(model.jnt_type[j])
            if j not in slot_of:
                if jtype in (_MJ_SLIDE, _MJ_HINGE) or k == 0:
                    continue  # held at qpos0 (identity); the platform's own joint: its pose
                return None  # a ball or free joint inside the vehicle: not a tree of axes
            if jtype not in (_MJ_SLIDE, _MJ_HINGE) or k == 0:
                return None  # a leg joint that moves the platform frame itself
            leg, slot = slot_of[j]
            j_i.append((SLIDE if jtype == _MJ_SLIDE else HINGE, leg, slot))
            j_f.append((*model.jnt_axis[j], *model.jnt_pos[j], model.qpos0[model.jnt_qposadr[j]]))
        t_i[k, 2] = len(j_i) - t_i[k, 1]
    if len(j_i) != len(slot_of):
        return None  # a leg joint outside the platform's subtree
    wheel = np.array(
        [
            (index.get(int(b), -1), int(w))
            for b, w in zip(vehicle.wheel_bodies, vehicle._wheel_slots, strict=True)
        ],
        dtype=np.int64,
    ).reshape(-1, 2)
    if np.any(wheel[:, 0] < 0):
        return None
    return (
        t_i,
        t_f,
        np.array(j_i, dtype=np.int64).reshape(-1, 3),
        np.array(j_f, dtype=float).reshape(-1, 7),
        wheel,
    )


def tree_chain_run(q, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com):
    """The chain of one configuration q (n, k) in the platform frame (module docstring):
    center, sigma (n, 3), axis, anchor (n, k, 3) (inert slots: axis 0, anchor the wheel
    centre), com (3,); X (nb, 3), Rw (nb, 3, 3), acc (nb, 3) are scratch arrays."""
    nb = t_i.shape[0]
    n, k = q.shape[0], q.shape[1]
    for i in range(n):
        for j in range(k):
            for c in range(3):
                axis[i, j, c] = 0.0
                anchor[i, j, c] = math.nan  # set below: a joint's anchor, else the centre
    for a in range(3):
        X[0, a] = 0.0
        for b_ in range(3):
            Rw[0, a, b_] = 1.0 if a == b_ else 0.0
    for b in range(nb):
        if b > 0:
            p = t_i[b, 0]
            for a in range(3):
                X[b, a] = X[p, a] + (
                    Rw[p, a, 0] * t_f[b, 0] + Rw[p, a, 1] * t_f[b, 1] + Rw[p, a, 2] * t_f[b, 2]
                )
                for c in range(3):
                    Rw[b, a, c] = (
                        Rw[p, a, 0] * t_f[b, 3 + c]
                        + Rw[p, a, 1] * t_f[b, 6 + c]
                        + Rw[p, a, 2] * t_f[b, 9 + c]
                    )
        for jj in range(t_i[b, 1], t_i[b, 1] + t_i[b, 2]):
            leg, slot = j_i[jj, 1], j_i[jj, 2]
            a0, a1, a2 = j_f[jj, 0], j_f[jj, 1], j_f[jj, 2]
            p0, p1, p2 = j_f[jj, 3], j_f[jj, 4], j_f[jj, 5]
            for a in range(3):
                axis[leg, slot, a] = Rw[b, a, 0] * a0 + Rw[b, a, 1] * a1 + Rw[b, a, 2] * a2
                anchor[leg, slot, a] = X[b, a] + (
                    Rw[b, a, 0] * p0 + Rw[b, a, 1] * p1 + Rw[b, a, 2] * p2
                )
            d = q[leg, slot] - j_f[jj, 6]
            if j_i[jj, 0] == SLIDE:
                for a in range(3):
                    X[b, a] += axis[leg, slot, a] * d
            else:  # R_b <- R_b Rot(a, d) (Rodrigues), then the anchor stays where it was
                cd, sd = math.cos(d), math.sin(d)
                vd = 1.0 - cd
                r00, r01, r02 = cd + a0 * a0 * vd, a0 * a1 * vd - a2 * sd, a0 * a2 * vd + a1 * sd
                r10, r11, r12 = a1 * a0 * vd + a2 * sd, cd + a1 * a1 * vd, a1 * a2 * vd - a0 * sd
                r20, r21, r22 = a2 * a0 * vd - a1 * sd, a2 * a1 * vd + a0 * sd, cd + a2 * a2 * vd
                for a in range(3):
                    m0, m1, m2 = Rw[b, a, 0], Rw[b, a, 1], Rw[b, a, 2]
                    Rw[b, a, 0] = m0 * r00 + m1 * r10 + m2 * r20
                    Rw[b, a, 1] = m0 * r01 + m1 * r11 + m2 * r21
                    Rw[b, a, 2] = m0 * r02 + m1 * r12 + m2 * r22
                for a in range(3):
                    X[b, a] = anchor[leg, slot, a] - (
                        Rw[b, a, 0] * p0 + Rw[b, a, 1] * p1 + Rw[b, a, 2] * p2
                    )
        m = t_f[b, 12]
        for a in range(3):
            xi = X[b, a] + (
                Rw[b, a, 0] * t_f[b, 13] + Rw[b, a, 1] * t_f[b, 14] + Rw[b, a, 2] * t_f[b, 15]
            )
            acc[b, a] = m * xi
    for b in range(nb - 1, 0, -1):  # subtree sums, leaves first (parents come first)
        p = t_i[b, 0]
        for a in range(3):
            acc[p, a] += acc[b, a]
    for a in range(3):
        com[a] = acc[0, a] / t_f[0, 16]
    for i in range(n):
        wb = wheel[i, 0]
        for a in range(3):
            center[i, a] = X[wb, a]
        for j in range(k):
            if math.isnan(anchor[i, j, 0]):
                for a in range(3):
                    anchor[i, j, a] = center[i, a]
        for a in range(3):  # sigma: the wheel joint's axis
            sigma[i, a] = axis[i, wheel[i, 1], a]
