"""Differentials: linear couplings between passive joints.

A rocker-bogie rover's two rockers are tied through the body by a differential (a bar or
gears): the body stays at the mean of the two rocker angles, so the rockers turn by opposite
amounts, ``theta_R = -theta_L``. Without it the body could swing freely about the rocker axle
and would only rest where its centre of mass is on the axle. A model file says so with an
equality constraint between the two joints, which MuJoCo reads as

    q_1 - q_1,ref = c_0 + c_1 (q_2 - q_2,ref)     (<equality><joint joint1 joint2 polycoef>)

with ``q_ref`` the joints' reference values (``qpos0``); a URDF ``<mimic joint=... multiplier
offset>`` is compiled by MuJoCo to the same constraint. Such a coupling is accepted between two
passive joints when it is linear (``c_2 = c_3 = c_4 = 0``); every other equality constraint (a
closed loop) is refused (:func:`hylos.model.file_checks.check_no_closed_loops`).

The m passive joint values are then ``theta = T phi + t0`` over r = m - (number of couplings)
independent values phi (:func:`passive_basis`): T is the identity on the independent joints, and
row ``dep`` of a coupling holds ``c_1`` in the column of its independent joint. Zero torque at
the passive joints (Eq. 9 with tau_passive = 0) becomes zero *generalised* torque along each
free motion ``delta theta = T delta phi``: ``T^t tau_passive = 0``, the virtual work of the
contact forces and gravity over every motion the mechanism allows
(:func:`hylos.kinetostatics.statics.passive_constraints`). For the differential this is
``tau_L = tau_R``: the bar carries the body's moment about the axle.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hylos.errors import ModelFileError

#: largest |polycoef[2:]| read as a linear coupling
LINEAR_TOLERANCE = 1e-12
#: [rad or m] largest violation of a coupling by the nominal posture
NOMINAL_TOLERANCE = 1e-6


def joint_equalities(model: mujoco.MjModel) -> list[int]:
    """Ids of the model's active joint-equality constraints (the candidate couplings)."""
    return [
        e
        for e in range(model.neq)
        if int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and bool(model.eq_active0[e])
    ]


def couplings_from_model(
    model: mujoco.MjModel,
    joint_ids: np.ndarray,
    groups: tuple[tuple[tuple[int, int], ...], ...],
    q_nominal: np.ndarray,
) -> tuple[tuple[int, int, float, float], ...]:
    """The couplings (dependent group, independent group, ratio, offset) of a vehicle:
    ``theta_dep = ratio * theta_ind + offset`` [rad or m], from the model's joint equalities.

    ``joint_ids`` (n_legs, n_joints) are the legs' MuJoCo joint ids, ``groups`` the passive
    groups (``Vehicle.passive_groups``), ``q_nominal`` the nominal posture (it must satisfy
    every coupling). Raises :class:`ModelFileError` for a coupling that is not linear, that
    involves a joint that is not passive, or that chains (a dependent joint used again).
    """
    group_of = {int(joint_ids[g[0]]): k for k, g in enumerate(groups)}
    out: list[tuple[int, int, float, float]] = []
    dependent: set[int] = set()
    for e in joint_equalities(model):
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in (j1, j2)]
        label = " and ".join(repr(n) for n in names if n)
        coef = np.asarray(model.eq_data[e, :5], dtype=float)
        if j2 < 0 or np.any(np.abs(coef[2:]) > LINEAR_TOLERANCE):
            raise ModelFileError(
                f"equality constraint between {label}: only a linear coupling of two joints "
                "(polycoef 'c0 c1 0 0 0', a differential) is supported"
            )
        if j1 not in group_of or j2 not in group_of:
            raise ModelFileError(
                f"equality constraint between {label}: a coupling is supported between two "
                "passive joints of the legs (role 'passive', a differential); the kinetostatics "
                "treat the other joints as independent, so the file is refused"
            )
        dep, ind = group_of[j1], group_of[j2]
        if dep in dependent or ind in dependent or dep == ind:
            raise ModelFileError(
                f"equality constraint between {label}: each passive joint may follow at most "
                "one other, independent one (no chains of couplings)"
            )
        dependent.add(dep)
        ref1 = float(model.qpos0[model.jnt_qposadr[j1]])
        ref2 = float(model.qpos0[model.jnt_qposadr[j2]])
        ratio = float(coef[1])
        offset = ref1 + float(coef[0]) - ratio * ref2
        out.append((dep, ind, ratio, offset))
    if any(ind in dependent for _, ind, _, _ in out):
        raise ModelFileError(
            "equality constraints: each passive joint may follow at most one other, independent "
            "one (no chains of couplings)"
        )
    for dep, ind, ratio, offset in out:
        theta = [float(q_nominal[groups[k][0]]) for k in (dep, ind)]
        if abs(theta[0] - (ratio * theta[1] + offset)) > NOMINAL_TOLERANCE:
            names = [
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(joint_ids[groups[k][0]]))
                for k in (dep, ind)
            ]
            raise ModelFileError(
                f"the nominal posture breaks the coupling {names[0]} = {ratio:g} {names[1]} + "
                f"{offset:g} ({theta[0]:.6g} against {ratio * theta[1] + offset:.6g}); give a "
                "nominal posture that satisfies it"
            )
    return tuple(out)


def passive_basis(
    n_groups: int, couplings: tuple[tuple[int, int, float, float], ...]
) -> tuple[np.ndarray, np.ndarray]:
    """(T (m, r), t0 (m,)): passive values ``theta = T phi + t0`` over the independent ones
    (module docstring); T = I and t0 = 0 without couplings."""
    dependent = {dep for dep, _, _, _ in couplings}
    free = [g for g in range(n_groups) if g not in dependent]
    col = {g: c for c, g in enumerate(free)}
    T = np.zeros((n_groups, len(free)))
    t0 = np.zeros(n_groups)
    for g in free:
        T[g, col[g]] = 1.0
    for dep, ind, ratio, offset in couplings:
        T[dep, col[ind]] = ratio
        t0[dep] = offset
    return T, t0
