"""The :class:`~hylos.posture.optimal_result.OptimalPosture` of a joint-space solve
(:mod:`hylos.posture.joint_space`): the best admissible of its runs, its status honest."""

from __future__ import annotations

import math
import time

import numpy as np

from hylos.posture.optimal_result import (
    FD_GRADIENT,
    OptimalPosture,
    OptimizationStatus,
    _joint_names,
    _limit_names,
    _slide_table,
)
from hylos.posture.placement import Pose
from hylos.posture.stationarity import STATIONARITY_TOLERANCE, is_stationary
from hylos.posture.vector import posture_names


def _violation(r: dict) -> float:
    """Largest violation of g >= 0 and of the contacts h = 0 [rad, m, share of the weight]."""
    return max(float(np.max(-r["g"], initial=0.0)), float(np.max(np.abs(r["h"]))))


def joint_space_result(prob, runs: list, friction: float, t0: float) -> OptimalPosture:
    """The result of ``runs`` [(label, v, record, scipy status or None for a start, message,
    iterations, KKT residual)]: the admissible one of lowest Phi (else the least violated),
    CONVERGED only where SLSQP stopped on its test at an admissible, stationary point."""
    from hylos.posture.joint_space import FEASIBILITY, posture_rank

    vehicle = prob.vehicle
    rank, chosen = posture_rank(vehicle, prob.contact_model)
    where = f"joint space (posture map of rank {rank} < {chosen} at the nominal)"
    if not runs:
        raise_no_start(vehicle)
    ok = [run for run in runs if math.isfinite(run[2]["phi"]) and _violation(run[2]) <= FEASIBILITY]
    if ok:
        label, v, r, raw, message, _, residual = min(
            ok, key=lambda run: (run[2]["phi"], run[3] is None)
        )
    else:
        label, v, r, raw, message, _, residual = min(runs, key=lambda run: _violation(run[2]))
    iterations = sum(run[5] for run in runs)
    viol = _violation(r)
    started = [run[0] for run in runs if run[3] is None]
    tried = (
        f"{len(started)} starts: {', '.join(started)}"
        if len(started) < 4
        else (f"{len(started)} starts: {started[0]}, {len(started) - 2} beside it, {started[-1]}")
    )
    if not ok:
        status = OptimizationStatus.INFEASIBLE
        message = f"{where}: no admissible configuration found (of {tried}; least violated {label})"
    elif raw is None:
        status = OptimizationStatus.STALLED
        message = f"{where}: no solver run ended below its start; kept {label} (of {tried})"
    elif raw == 9:
        status = OptimizationStatus.MAX_ITERATIONS
        message = f"{where}: {message} (kept {label}; {tried})"
    elif raw != 0 or not is_stationary(residual):
        status = OptimizationStatus.STALLED
        why = message if raw != 0 else f"KKT residual {residual:.2g} > {STATIONARITY_TOLERANCE:g}"
        message = f"{where}: not a stationary point ({why}; kept {label}; {tried})"
    else:
        status = OptimizationStatus.CONVERGED
        message = f"{where}: {message} (kept {label}; {tried})"
    ev = r["ev"]
    theta, rho, forces = ev.theta[0], ev.rho[0], ev.forces[0]
    g = r["g"]
    limit_names = _limit_names(prob)
    n_limits = len(limit_names)
    active = tuple(limit_names[k] for k in np.flatnonzero(g[:n_limits] < 1e-6).tolist())
    core = len(g) - prob.n_pbound  # the box rows on p come last
    if prob.joint_names:
        tail = g[core - len(prob.joint_names) : core]
        clear = prob.joint_clearance_names()
        active += tuple(clear[k] for k in np.flatnonzero(tail < 1e-6).tolist())
    if prob.n_pbound:
        box = prob.constraint_names()[core:]
        active += tuple(box[k] for k in np.flatnonzero(g[core:] < 1e-6).tolist())
    failed = ""
    if viol > FEASIBILITY:
        names = prob.constraint_names()
        worst_g = float(np.max(-g, initial=0.0))
        if worst_g >= float(np.max(np.abs(r["h"]))):
            failed = names[int(np.argmin(g))]
        else:
            failed = f"{vehicle.leg_names[int(np.argmax(np.abs(r['h'])))]} wheel on the ground"
    if not math.isfinite(r["phi"]) and not failed:
        failed = "Phi finite (a wheel unloaded or a tip-over angle <= 0)"
    nj = prob.n_joints
    pose = Pose(position=r["pos"], yaw=prob.yaw, pitch=float(v[nj + 2]), roll=float(v[nj + 1]))
    return OptimalPosture(
        status=status, message=message, method="slsqp", iterations=int(iterations),
        evaluations=prob.evaluations, phi=float(r["phi"]), p=r["p"], q=r["q"], pose=pose,
        theta=theta, margin=float(np.min(theta)), rho=rho, rho_max=float(np.max(rho)),
        normal_forces=forces[:, 2], friction=float(friction), active=active,
        max_violation=viol, solve_time=time.perf_counter() - t0,
        posture_names=posture_names(tuple(vehicle.leg_names)), kkt_residual=float(residual),
        failed_constraint=failed, starts=tuple(run[0] for run in runs),
        leg_names=tuple(vehicle.leg_names), joint_names=_joint_names(vehicle),
        joint_is_slide=_slide_table(vehicle), gradient=FD_GRADIENT,
    )  # fmt: skip


def raise_no_start(vehicle) -> None:
    """No start stands on the terrain: the rigid nominal does not touch it with every wheel."""
    from hylos.errors import NoAdmissiblePostureError

    raise NoAdmissiblePostureError(
        f"{vehicle.name}: neither the nominal nor a level configuration keeps every wheel on "
        "this terrain (joint-space optimisation has no start)"
    )
