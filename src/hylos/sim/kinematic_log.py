"""What the kinematic engine logs: recorded samples, their quasi-static criteria, the SimLogs.

:class:`KinematicLog` records each logged sample of
:class:`hylos.sim.kinematic.KinematicSimulator` and turns the records into one
:class:`~hylos.sim.log.SimLog` per run, with the contact forces and criteria of every logged
sample computed in one batched pass (:func:`quasi_static_criteria`).
"""

from __future__ import annotations

import time as _time

import numpy as np

from hylos.analysis import axis_names
from hylos.criteria.margins import classical_margins
from hylos.criteria.objective import objective
from hylos.criteria.stability import ANGLE_METHODS, stability_margin, tipover_angles
from hylos.criteria.traction import traction_ratios
from hylos.geometry.plane_fit import plane_normal
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.statics import GRAVITY, applied_wrench
from hylos.kinetostatics.velocity import locomotion_matrices
from hylos.model.vehicle import Vehicle
from hylos.posture.placement import attitude_on_normal
from hylos.posture.vector import posture_from_contacts, posture_names
from hylos.sim.log import SimLog, standard_labels
from hylos.sim.normal_error import BatchNormalErrors
from hylos.sim.passive_settle import supported_forces, supported_margin
from hylos.sim.rest_check import run_checks
from hylos.terrain.base import Terrain
from hylos.terrain.jit import raise_if_off


class _Radii:
    """Stand-in for ContactGeometry in :func:`posture_from_contacts` (only ``r`` is used)."""

    def __init__(self, r: np.ndarray) -> None:
        self.r = r


def _plane_normal(points: np.ndarray) -> np.ndarray:
    """Upward unit normal of the least-squares plane of (..., n, 3) points."""
    return plane_normal(points)  # closed form of the SVD's last right singular vector


class KinematicLog:
    """Recording and log building of :class:`~hylos.sim.kinematic.KinematicSimulator` (a
    mixin: it reads the simulator's vehicle, terrain, config and controller)."""

    def _record(self, rec, t, s, contact, in_contact, pred, qdot, cmd) -> None:
        B = s.q.shape[0]
        rec["time"].append(np.full(B, t))
        rec["position"].append(s.pos.copy())
        rec["yaw"].append(s.yaw.copy())
        rec["pitch"].append(s.pitch.copy())
        rec["roll"].append(s.roll.copy())
        rec["q"].append(s.q.copy())
        rec["qdot"].append(qdot.copy())
        rec["in_contact"].append(in_contact.copy())
        rec["gap"].append(np.where(in_contact, contact.gap, np.maximum(contact.gap, pred)))
        # p and the ground attitude are computed for all samples at once in _finish
        rec["_r"].append(contact.r)
        rec["_point"].append(contact.point_world)
        rec["steering_cmd"].append(cmd.steering.copy())
        rec["p_target"].append(cmd.p_target.copy())
        rec["speed_scale"].append(np.asarray(cmd.scale, dtype=float).copy())
        rec["speed_saturated"].append(np.asarray(cmd.speed_saturated).copy())
        rec["joint_limited"].append(cmd.joint_limited.copy())
        rec["steering_limited"].append(cmd.steering_limited.copy())
        B_ = s.q.shape[0]
        tw = cmd.twist_rate if cmd.twist_rate is not None else np.zeros((B_, s.q.shape[1]))
        li = cmd.load_imbalance if cmd.load_imbalance is not None else np.zeros(B_)
        rec["twist_rate"].append(np.broadcast_to(tw, (B_, s.q.shape[1])).copy())
        rec["load_imbalance"].append(np.broadcast_to(li, (B_,)).copy())

    def _finish(self, rec, B: int, meta: dict, wall0: float) -> list[SimLog]:
        v = self.vehicle
        data = {  # (B, T, ...); a compiled run hands over (T, B, ...) arrays
            k: np.swapaxes(x, 0, 1) if isinstance(x, np.ndarray) else np.stack(x, axis=1)
            for k, x in rec.items()
            if len(x)
        }
        T = data["time"].shape[1]
        # posture vector (Eq. 15) and the attitude on the contacts' least-squares plane
        r, point = data.pop("_r"), data.pop("_point")
        data["contact_point"] = point  # (B, T, n, 3) world [m], as MuJoCo's log has it
        errors = self._normal_error_results(data, point, B)
        n_g, R, derived = self._log_geometry(point.reshape((B * T,) + point.shape[2:]), r, data)
        if derived is None:
            data["p"] = posture_from_contacts(data["roll"], data["pitch"], _Radii(r))
            derived = attitude_on_normal(n_g.reshape(B, T, 3), data["yaw"])
        else:
            data["p"] = derived.pop()
        data["ground_pitch"], data["ground_roll"] = derived
        data = {k: data[k] for k in _RECORDED if k in data} | {
            k: a for k, a in data.items() if k not in _RECORDED
        }
        if R is None:
            R = platform_to_world(data["yaw"], data["pitch"], data["roll"])
        args = (
            data["q"].reshape((B * T,) + data["q"].shape[2:]),
            data["position"].reshape(B * T, 3),
            R.reshape(B * T, 3, 3),
            data["in_contact"].reshape(B * T, -1),
        )
        crit = self._compiled_criteria(*args)
        if crit is None:
            crit = quasi_static_criteria(
                v,
                args[0],
                args[1],
                args[2],
                self.terrain,
                args[3],
                contact_model=self.config.contact_model,
                stability_method=self.config.stability_method,
            )
        for key, arr in crit.items():
            data[key] = arr.reshape((B, T) + arr.shape[1:])
        # samples with m_s < 0 of a four-wheeler: re-rested on the tripods (hylos.sim.rest_check)
        rest = run_checks(
            v,
            self.terrain,
            data,
            contact_model=self.config.contact_model,
            stability_method=self.config.stability_method,
        )
        wall = _time.perf_counter() - wall0
        legs, joints, labels = self._log_names()
        base_meta = {
            "engine": self.engine,
            "vehicle": v.name,
            "backend": v.backend,
            "terrain": self.terrain.describe(),
            "dt": self.config.dt,
            "control_rate_hz": self.controller.rate_hz,
            "controller_mode": self.controller.mode,
            "target": getattr(self.controller.target, "name", type(self.controller.target)),
            "guarded_ticks": getattr(self.controller.target, "guarded_ticks", None),
            "target_ticks": getattr(self.controller.target, "ticks", None),
            "escape_ticks": getattr(self.controller, "escape_ticks", None),
            "range_ticks": getattr(self.controller, "range_ticks", None),
            "margin_ticks": getattr(self.controller, "margin_ticks", None),
            "guard_reason": getattr(self.controller.target, "last_reason", None) or None,
            "gains": self.controller.K.tolist(),
            "normals": self.controller.normals,
            "twist_gain": float(getattr(self.controller, "twist_gain", 0.0)),
            "load_sensing": self._senses_loads(),
            "leg_names": list(legs),
            "joint_names": list(joints),
            "axis_names": list(axis_names(v)),
            "posture_names": list(posture_names(legs)),
            "stability_method": self.config.stability_method,
            "contact_model": self.config.contact_model,
            "batch_size": B,
            "wall_time_s": wall,
            "wall_time_per_run_s": wall / B,
        }
        base_meta.update(meta)
        return [
            SimLog(
                channels={k: a[b] for k, a in data.items()},
                labels=labels,
                meta=dict(base_meta, run_index=b, **errors[b])
                | ({} if rest is None else {"rest_check": rest[b]}),
            )
            for b in range(B)
        ]

    def _log_names(self) -> tuple:
        """(leg names, joint names, channel labels) of the logs: the vehicle's, built once per
        vehicle object (each SimLog gets its own copy of the labels)."""
        v = self.vehicle
        cached = getattr(self, "_log_names_for", None)
        if cached is None or cached[0] is not v:
            legs = tuple(v.leg_names)
            joints = tuple(name for leg in v.joint_names for name in leg)
            labels = {
                **standard_labels(v),
                "twist_rate": (legs,),
                "contact_point": (legs, ("x", "y", "z")),
            }
            cached = self._log_names_for = (v, legs, joints, labels)
        return cached[1], cached[2], cached[3]

    def _log_geometry(self, points: np.ndarray, r: np.ndarray, data: dict) -> tuple:
        """(n_g (S, 3), R (S, 3, 3) or None, derived or None) of the S = B T logged samples:
        the upward normal of each sample's contact-point plane and its R_world_platform, by one
        compiled pass (``kinematic_jit_batch.log_geometry``) when the run went compiled (the
        samples where its closed form does not apply by ``plane_normal``), and then by a second
        (``log_posture``) ``derived`` = [ground pitch, ground roll, p] (B, T, ...): the
        attitude on n_g (``attitude_on_normal``) and the posture of Eq. (15)
        (``posture_from_contacts``, r (B, T, n, 3)); else NumPy's n_g (R, derived None: the
        caller's)."""
        compiled = getattr(self, "_compiled", None)
        if compiled is None or "log_geometry" not in compiled[2]:
            return _plane_normal(points), None, None
        S = points.shape[0]
        n_g, R, ok = np.empty((S, 3)), np.empty((S, 3, 3)), np.empty(S, dtype=np.bool_)
        yaw, pitch, roll = (
            np.ascontiguousarray(data[key], dtype=float).reshape(S)
            for key in ("yaw", "pitch", "roll")
        )
        pts = np.ascontiguousarray(points, dtype=float)
        compiled[2]["log_geometry"](pts, yaw, pitch, roll, n_g, ok, R)
        if not np.all(ok):
            n_g[~ok] = _plane_normal(pts[~ok])
        shape = data["yaw"].shape
        n = r.shape[-2]
        p, gp, gr = np.empty((S, 3 + n)), np.empty(S), np.empty(S)
        rr = np.ascontiguousarray(r, dtype=float).reshape(S, n, 3)
        compiled[2]["log_posture"](rr, yaw, pitch, roll, n_g, p, gp, gr)
        derived = [gp.reshape(shape), gr.reshape(shape), p.reshape(shape + (3 + n,))]
        return n_g, R.reshape(shape + (3, 3)), derived

    def _compiled_criteria(self, q, position, R, in_contact) -> dict | None:
        """:func:`quasi_static_criteria` by the compiled pass
        (:mod:`hylos.sim.kinematic_jit_criteria`, the same operations) when the run went
        compiled, the margin is an angle and the vehicle has no passive joint; None otherwise,
        or when a sample is singular (the NumPy pass then raises the error naming it)."""
        compiled = getattr(self, "_compiled", None)
        v, cfg = self.vehicle, self.config
        if (
            compiled is None
            or "criteria_batch" not in compiled[2]
            or cfg.stability_method not in ANGLE_METHODS
            or getattr(self, "_passive", None) is not None  # (PassiveJoints.of: passive groups)
        ):
            return None
        consts, spec, kernels = compiled
        on = np.ascontiguousarray(in_contact, dtype=np.bool_)
        full = on.all(axis=-1)
        if np.any(full):
            v.check_q(q[full])  # as evaluate() does
        S, n = on.shape
        cycle = np.asarray(v.support_cycle, dtype=np.int64)
        out = {
            "force": np.zeros((S, n, 3)),
            "rho": np.full((S, n), np.inf),
            "theta": np.full((S, len(cycle)), np.nan),
            "margin": np.zeros(S),
            "phi": np.full(S, np.inf),
            "axis_static_margin": np.full((S, len(cycle)), np.nan),
            "axis_energy_margin": np.full((S, len(cycle)), np.nan),
            "static_margin": np.zeros(S),
            "energy_margin": np.zeros(S),
        }
        status = np.zeros(S, dtype=np.int64)
        bad = kernels["criteria_batch"](
            np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(position, dtype=float),
            np.ascontiguousarray(R, dtype=float), on, consts["chain"], consts["rw"], *spec,
            bool(consts["paper"]), 1 if self.terrain.planar else 3,
            ANGLE_METHODS.index(cfg.stability_method), cycle, float(consts["total"]), GRAVITY,
            *out.values(), status,
        )  # fmt: skip
        raise_if_off(self.terrain, spec)
        return None if bad else out

    def _normal_error_results(self, data: dict, point: np.ndarray, B: int) -> list[dict]:
        """Per run, the controller's normals against the terrain's (hylos.sim.normal_error),
        metered at every control tick (the compiled ticks' normals are handed over by the
        compiled loop)."""
        meters = getattr(self, "_normal_errors", None) or BatchNormalErrors(B)
        return [m.result() for m in meters.meters]


#: channels recorded during the run (the criteria are added afterwards).
_RECORDED = (
    "time",
    "position",
    "yaw",
    "pitch",
    "roll",
    "ground_pitch",
    "ground_roll",
    "q",
    "qdot",
    "steering_cmd",
    "p",
    "p_target",
    "in_contact",
    "gap",
    "speed_scale",
    "speed_saturated",
    "joint_limited",
    "steering_limited",
    "twist_rate",
    "load_imbalance",
)


def quasi_static_criteria(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R_world_platform: np.ndarray,
    terrain: Terrain,
    in_contact: np.ndarray,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
) -> dict[str, np.ndarray]:
    """Forces (S, n, 3), rho (S, n), theta (S, n_axes), margin (S,), phi (S,) for S samples,
    and the static [m] and energy [J] margins (per axis and their minima, see
    :func:`hylos.criteria.margins.classical_margins`).

    Samples with every wheel on the ground get the quantities of
    :func:`hylos.analysis.evaluate` (contacts, Eq. 4-7; statics, Eq. 8, 13; criteria,
    Eq. 10-12; the same functions, without the joint torques the log does not keep); samples
    resting on a subset use the same equations on the supporting wheels: the lifted wheel
    carries no force (rho = inf, so Phi = inf), the tip-over axes join the supporting wheels in
    the support-cycle order (theta of a missing axis: NaN; the margin is the minimum over the
    support polygon's axes). Fewer than three supporting wheels cannot hold the vehicle: the
    margin is then <= 0 (two wheels: the angle about their line, taken both ways; one or none:
    -pi/2), so such samples count as tipping; their static and energy margins are <= 0 (two
    wheels: the line taken both ways; one or none: 0, no polygon). Samples are processed by
    contact pattern, in chunks of ``_CRITERIA_CHUNK`` (all operations are per sample, so
    chunking changes nothing but the memory traffic).
    """
    S, n = in_contact.shape
    n_axes = len(vehicle.support_cycle)
    out = {
        "force": np.zeros((S, n, 3)),
        "rho": np.full((S, n), np.inf),
        "theta": np.full((S, n_axes), np.nan),
        "margin": np.zeros(S),
        "phi": np.full(S, np.inf),
        "axis_static_margin": np.full((S, n_axes), np.nan),
        "axis_energy_margin": np.full((S, n_axes), np.nan),
        "static_margin": np.zeros(S),
        "energy_margin": np.zeros(S),
    }
    in_contact = np.asarray(in_contact, dtype=bool)
    code = in_contact.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
    full_code = (1 << n) - 1
    if np.any(code == full_code):
        vehicle.check_q(q[code == full_code])  # as evaluate() does
    for c in np.unique(code).tolist():
        idx = np.flatnonzero(code == c)
        legs = np.flatnonzero([(c >> i) & 1 for i in range(n)])
        for lo in range(0, len(idx), _CRITERIA_CHUNK):
            sel = idx[lo : lo + _CRITERIA_CHUNK]
            part = _support_criteria(
                vehicle,
                q[sel],
                position[sel],
                R_world_platform[sel],
                terrain,
                legs,
                contact_model,
                stability_method,
            )
            for key, arr in part.items():
                out[key][sel] = arr
    return out


#: samples per chunk of :func:`quasi_static_criteria` (keeps the work arrays in cache).
_CRITERIA_CHUNK = 4096


def _support_criteria(
    vehicle: Vehicle,
    q: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    terrain: Terrain,
    legs: np.ndarray,
    contact_model: str,
    stability_method: str,
) -> dict[str, np.ndarray]:
    """:func:`quasi_static_criteria` of samples that all rest on the wheels ``legs``."""
    n = vehicle.n_legs
    cyc = vehicle.support_cycle
    n_axes = len(cyc)
    chain = vehicle.chain(q)
    if len(legs) < 3:
        # a line or point support cannot hold the vehicle: it is tipping. Two contacts give
        # one axis, taken both ways: the smaller angle is <= 0 unless the COM is exactly
        # above the line. One contact or none: margin -pi/2 (falling).
        margin = np.full(len(p), -np.pi / 2)
        if len(legs) == 2:
            contact = contact_geometry(p, R, chain, vehicle.wheel_radius, terrain, contact_model)
            w = applied_wrench(R, chain.com, chain.mass)
            com_w = p + np.einsum("...ij,...j->...i", R, chain.com)
            f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
            pair = (int(legs[0]), int(legs[1]))
            th = tipover_angles(contact.point_world, com_w, f_w, pair, None, stability_method)
            margin = np.minimum(np.min(th, axis=-1), 0.0)
            both_ways = classical_margins(contact.point_world, com_w, f_w, pair)
            return {
                "margin": margin,
                "static_margin": np.minimum(both_ways["static_margin"], 0.0),
                "energy_margin": np.minimum(both_ways["energy_margin"], 0.0),
            }
        return {"margin": margin}
    contact = contact_geometry(p, R, chain, vehicle.wheel_radius, terrain, contact_model)
    L = locomotion_matrices(contact)
    if len(legs) < n:
        L = L[:, legs]
    w = applied_wrench(R, chain.com, chain.mass)
    st_forces = supported_forces(vehicle, contact, chain, R, L, w, legs)  # passive: tau = 0
    com_w = p + np.einsum("...ij,...j->...i", R, chain.com)
    f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
    eff = None  # passive joints: m_s (and Phi) on the effective support polygon, as evaluate()
    if vehicle.passive_groups:
        eff = supported_margin(vehicle, contact, chain, p, R, L, w, legs, stability_method).theta
    if len(legs) == n:  # all wheels down: evaluate()'s statics and criteria (Eq. 10-13)
        rho = traction_ratios(st_forces)
        theta = tipover_angles(contact.point_world, com_w, f_w, cyc, None, stability_method)
        return {
            "force": st_forces,
            "rho": rho,
            "theta": theta,
            "margin": stability_margin(theta if eff is None else eff),
            "phi": objective(theta if eff is None else eff, rho),
            **classical_margins(contact.point_world, com_w, f_w, cyc),
        }
    forces = np.zeros((len(p), n, 3))
    forces[:, legs] = st_forces
    rho = np.full((len(p), n), np.inf)
    rho[:, legs] = traction_ratios(st_forces)
    sub = tuple(i for i in cyc if i in set(legs.tolist()))
    th = tipover_angles(contact.point_world, com_w, f_w, sub, None, stability_method)
    classical = classical_margins(contact.point_world, com_w, f_w, sub)
    theta = np.full((len(p), n_axes), np.nan)
    per_axis = {k: np.full((len(p), n_axes), np.nan) for k in _PER_AXIS_MARGINS}
    for j, a in enumerate(sub):
        # column "a-b" of the full cycle holds the support axis a-b only when b, the next wheel
        # of the cycle, also supports; an axis through a lifted wheel is NaN (the axis that
        # bridges it, a to the next supporting wheel, counts in the margin but has no column)
        b = sub[(j + 1) % len(sub)]
        if cyc[(cyc.index(a) + 1) % n_axes] == b:
            theta[:, cyc.index(a)] = th[:, j]
            for k in _PER_AXIS_MARGINS:
                per_axis[k][:, cyc.index(a)] = classical[k][:, j]
    return {
        "force": forces,
        "rho": rho,
        "theta": theta,
        "margin": stability_margin(th if eff is None else eff),
        "phi": objective(th if eff is None else eff, rho),
        "static_margin": classical["static_margin"],
        "energy_margin": classical["energy_margin"],
        **per_axis,
    }


#: per-axis channels of :func:`hylos.criteria.margins.classical_margins`
_PER_AXIS_MARGINS = ("axis_static_margin", "axis_energy_margin")
