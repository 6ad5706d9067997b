"""The most level configuration of a vehicle whose posture map has rank < dim p (Section 4.4).

The sub-optimal posture of Eq. (28) levels the body (roll 0, pitch 0) at the nominal clearance
and wheelbases. A vehicle of :func:`hylos.posture.joint_space.joint_space_needed` cannot
realise it exactly on a slope (its realisable postures are a lower-dimensional manifold of p):
:func:`level_configuration` returns the nearest configuration it can take, as level as its
legs allow, by least squares over v = (posture joints, z, roll, pitch)::

    min  roll^2 + pitch^2 + W_SHAPE (|z_g - z_g*|^2 + sum_i |x_i - x_i*|^2)
    s.t. every wheel on the terrain (exact disk contact), posture joints within their limits

(p* = the Eq. 28 target, x_i over the legs that choose their wheelbase; W_SHAPE small: the
attitude first, the clearance and wheelbases only where the attitude leaves freedom), solved
by SLSQP from the rigid nominal placed on the terrain. :func:`level_solution` wraps it as a
:class:`~hylos.posture.inverse.PostureSolution` for
:func:`hylos.posture.suboptimal_reach.reachable_posture`.
"""

from __future__ import annotations

import numpy as np

from hylos.errors import HylosError, UnreachablePostureError
from hylos.posture.vector import PITCH, ROLL, Z_G

#: [rad^2 / m^2] weight of the clearance and wheelbase errors against the attitude's
W_SHAPE = 1e-3
#: iteration budget of the least squares
LEVEL_ITERATIONS = 200
#: SLSQP's tolerance on it [rad^2] (hip4-like legs, 3 headings x 61 slopes: the same tilt to
#: 1e-3 deg as 1e-14, 3x less CPU; 1e-8 moves it by 0.02 deg)
LEVEL_FTOL = 1e-10


def level_configuration(
    prob, target: np.ndarray | None = None, start: np.ndarray | None = None
) -> np.ndarray | None:
    """v of the most level configuration on ``prob``'s terrain (module docstring) for a
    :class:`~hylos.posture.joint_space.JointSpaceProblem`; ``target``: the p of Eq. 28 whose
    attitude, clearance and wheelbases are approached (default: level at the nominal
    clearance and wheelbases). None where no start stands on the terrain or the least
    squares does not end on the contacts within the joint limits. ``start``: a v to start
    from instead (moved onto the contacts first; e.g. the previous slope's answer)."""
    from scipy.optimize import minimize

    from hylos.posture.placement import place_on_terrain
    from hylos.posture.seeds import nominal_posture_vector

    vehicle = prob.vehicle
    if target is None:
        target = nominal_posture_vector(vehicle, prob.contact_model)
    target = np.asarray(target, dtype=float)
    v0 = None if start is None else prob.on_contacts(start)
    if v0 is None:
        try:
            pose = place_on_terrain(
                vehicle, prob._q_base, prob.terrain, prob.xy, prob.yaw, prob.contact_model
            )
        except HylosError:
            return None
        v0 = prob.variables(prob._q_base, pose)
    from hylos.posture.newton import fore_aft_freedom

    shape = np.concatenate([[False, False, True], fore_aft_freedom(vehicle)])
    nj = prob.n_joints
    weights = np.zeros(target.shape[0])
    weights[shape] = W_SHAPE
    cache: dict = {}

    def at(v: np.ndarray) -> dict:
        key = v.tobytes()
        if key not in cache:
            if len(cache) > 32:
                cache.clear()
            V = prob.difference_postures(v)
            c = prob.contact_terms(V)
            q = prob.configurations(V)[0]
            e = c["p"] - target
            e[:, ROLL], e[:, PITCH] = V[:, nj + 1] - target[ROLL], V[:, nj + 2] - target[PITCH]
            f = np.sum(e**2 * np.where(np.arange(e.shape[1]) < Z_G, 1.0, weights), axis=-1)
            lim = prob.limit_margins(q, None)
            grad, hjac = prob.differences(f, c["h"])
            _, ljac = prob.differences(f, lim)
            cache[key] = (f[0], grad, c["h"][0], hjac, lim[0], ljac)
        return cache[key]

    res = minimize(
        lambda v: at(v)[0],
        v0,
        jac=lambda v: at(v)[1],
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda v: at(v)[2], "jac": lambda v: at(v)[3]},
            {"type": "ineq", "fun": lambda v: at(v)[4], "jac": lambda v: at(v)[5]},
        ],
        options={"maxiter": LEVEL_ITERATIONS, "ftol": LEVEL_FTOL},
    )
    v = np.asarray(res.x, dtype=float)
    if not np.all(np.isfinite(v)):
        return None
    v = prob.on_contacts(v)
    if v is None:
        return None
    q = prob.configurations(v[None])[0]
    if np.any(prob.limit_margins(q, None)[0] < -1e-9):
        return None
    return v


def level_solution(vehicle, p, terrain, xy=(0.0, 0.0), yaw: float = 0.0, contact_model="exact"):
    """The most level configuration (:func:`level_configuration`, towards p's attitude,
    clearance and wheelbases) as a :class:`~hylos.posture.inverse.PostureSolution` whose ``p``
    is the posture reached (Eq. 15, from its contacts). Raises UnreachablePostureError where
    there is none."""
    from hylos.posture.inverse import PostureSolution
    from hylos.posture.joint_space import JointSpaceProblem
    from hylos.posture.newton import fore_aft_freedom
    from hylos.posture.placement import Pose

    prob = JointSpaceProblem.bare(vehicle, terrain, contact_model)
    prob.xy = np.asarray(xy, dtype=float)
    prob.yaw = float(yaw)
    v = level_configuration(prob, np.asarray(p, dtype=float))
    if v is None:
        raise UnreachablePostureError(
            f"{vehicle.name}: no configuration within the joint limits keeps every wheel on "
            "this terrain near the level posture"
        )
    q, pos, _, _ = prob.configurations(v[None])
    c = prob.contact_terms(v[None])
    nj = prob.n_joints
    pose = Pose(position=pos[0], yaw=float(yaw), pitch=float(v[nj + 2]), roll=float(v[nj + 1]))
    return PostureSolution(
        q=q[0], pose=pose, residual=np.max(np.abs(c["h"][0])), method="joint-space",
        iterations=0, p=c["p"][0], fixed_wheelbase=~fore_aft_freedom(vehicle),
    )  # fmt: skip


def level_grid(vehicle, slopes, headings, contact_model: str = "exact"):
    """The most level configurations on the slopes of Fig. 7 (:func:`level_configuration`
    towards the sub-optimal posture of Section 5), one per (slope [rad], heading [rad]) pair
    (B,), each started from the previous one where the heading is the same (a slope map's
    rows). Returns (q (B, n, k), position (B, 3), R (B, 3, 3), exists (B,))."""
    from hylos.analysis import slope_terrain
    from hylos.posture.joint_space import JointSpaceProblem
    from hylos.posture.slope_map import suboptimal_vector

    target = suboptimal_vector(vehicle)
    slopes = np.asarray(slopes, dtype=float).ravel()
    headings = np.broadcast_to(np.asarray(headings, dtype=float), slopes.shape)
    n = slopes.size
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    pos = np.zeros((n, 3))
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    exists = np.zeros(n, dtype=bool)
    last, last_yaw = None, None
    for b in range(n):
        prob = JointSpaceProblem.bare(vehicle, slope_terrain(float(slopes[b])), contact_model)
        prob.yaw = float(headings[b])
        warm = last if last_yaw == prob.yaw else None
        v = level_configuration(prob, target, warm)
        if v is None and warm is not None:
            v = level_configuration(prob, target)
        last, last_yaw = v, prob.yaw
        if v is None:
            continue
        qb, pb, Rb, _ = prob.configurations(v[None])
        q[b], pos[b], R[b], exists[b] = qb[0], pb[0], Rb[0], True
    return q, pos, R, exists


__all__ = ["W_SHAPE", "level_configuration", "level_grid", "level_solution"]
