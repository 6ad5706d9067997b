"""The result records of :func:`hylos.posture.optimal.optimal_posture`: status, iterations,
the optimum with its criteria and its JSON form (SI units; joints with their units)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from hylos.model.vehicle import INERT
from hylos.posture.placement import Pose
from hylos.posture.units import joint_is_slide
from hylos.posture.vector import PITCH, ROLL


class OptimizationStatus(enum.Enum):
    """Why the optimiser stopped."""

    CONVERGED = "converged"  #: the solver's stopping test was met at an admissible posture
    MAX_ITERATIONS = "max_iterations"  #: iteration budget spent; best admissible posture returned
    STALLED = "stalled"  #: line search / precision loss before the test was met
    INFEASIBLE = "infeasible"  #: no admissible posture within the workspace was found
    #: the time budget was spent; the best admissible posture evaluated is returned
    TIME_BUDGET = "time_budget"


@dataclass(frozen=True)
class IterationRecord:
    """One optimiser iteration: its index, Phi [-], p, largest constraint violation, time [s]."""

    iteration: int
    phi: float
    p: np.ndarray
    max_violation: float
    elapsed: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", np.array(self.p, dtype=float))
        self.p.setflags(write=False)


#: the ``gradient`` of a result whose gradients came from :mod:`hylos.posture.phi_kernel`
EXACT_GRADIENT = "exact (complex step)"
#: the ``gradient`` of a result whose gradients are central finite differences
FD_GRADIENT = "central finite differences"
#: ... forward finite differences (optimal_posture's ``forward_differences``)
FD_FORWARD_GRADIENT = "forward finite differences"


@dataclass(frozen=True)
class OptimalPosture:
    """Result of :func:`optimal_posture`.

    Attributes
    ----------
    status, message : why it stopped (``message`` says it in words).
    method : "slsqp" or "cg".
    gradient : how the solver's gradients were computed: :data:`EXACT_GRADIENT` (Hylos' closed
        form on a plane, :mod:`hylos.posture.phi_kernel`), :data:`FD_GRADIENT` or
        :data:`FD_FORWARD_GRADIENT`.
    iterations : solver iterations; evaluations: batched ``evaluate`` calls.
    phi : Phi(p*) of Eq. (12) (+inf only when status is INFEASIBLE and nothing admissible).
    p : (3 + n,) p* = (roll [rad], pitch [rad], z_g [m], x_i [m]); always finite.
    q : (n, k) joints [rad]; pose : platform pose (world).
    theta : (n_axes,) tip-over angles [rad]; margin: m_s = min theta (Eq. 10).
    rho : (n,) traction ratios (Eq. 11); rho_max = max rho.
    normal_forces : (n,) f_n [N].
    friction : f_s used for ``controllable``.
    active : names of the workspace bounds active at p* (within 1e-6 rad).
    max_violation : largest violation of a constraint at p* [rad or N].
    solve_time : wall-clock time of the solve [s].
    history : per-iteration records (empty unless requested).
    kkt_residual : relative first-order optimality residual at p* (0 at a KKT point; see
        :mod:`hylos.posture.stationarity`); CONVERGED requires it below
        :data:`~hylos.posture.stationarity.STATIONARITY_TOLERANCE`.
    failed_constraint : "" when p* is admissible, else the most violated constraint's name.
    starts : the starting postures the solver ran from (seed names, "x0", restarts).
    leg_names, joint_names, joint_is_slide : the vehicle's, for the units of ``q``.
    admissible : property, Phi finite and no constraint failed.
    """

    status: OptimizationStatus
    message: str
    method: str
    iterations: int
    evaluations: int
    phi: float
    p: np.ndarray
    q: np.ndarray
    pose: Pose
    theta: np.ndarray
    margin: float
    rho: np.ndarray
    rho_max: float
    normal_forces: np.ndarray
    friction: float
    active: tuple[str, ...]
    max_violation: float
    solve_time: float
    posture_names: tuple[str, ...]
    history: tuple[IterationRecord, ...] = field(default=())
    kkt_residual: float = float("nan")
    failed_constraint: str = ""
    starts: tuple[str, ...] = field(default=())
    leg_names: tuple[str, ...] = field(default=())
    joint_names: tuple[tuple[str, ...], ...] = field(default=())
    joint_is_slide: tuple[tuple[bool, ...], ...] = field(default=())
    gradient: str = "central finite differences"

    def __post_init__(self) -> None:
        for name in ("p", "q", "theta", "rho", "normal_forces"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def converged(self) -> bool:
        return self.status is OptimizationStatus.CONVERGED

    @property
    def admissible(self) -> bool:
        """Phi finite and every constraint met (see ``failed_constraint`` when not)."""
        return bool(math.isfinite(self.phi) and not self.failed_constraint)

    @property
    def stable(self) -> bool:
        return bool(self.margin > 0)

    @property
    def controllable(self) -> bool:
        return bool(self.rho_max < self.friction)

    def joints_with_units(self) -> dict:
        """{leg: {"<joint>_rad" or "<joint>_m": value}} (slides in m, hinges in rad; padding
        slots left out)."""
        return {
            leg: {
                f"{name}_{'m' if slide else 'rad'}": float(v)
                for name, slide, v in zip(names, slides, q_leg, strict=True)
                if name
            }
            for leg, names, slides, q_leg in zip(
                self.leg_names, self.joint_names, self.joint_is_slide, self.q, strict=True
            )
        }

    def to_dict(self) -> dict:
        """JSON-friendly content (angles also in degrees)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(float(x)) else None

        return {
            "status": self.status.value,
            "message": self.message,
            "method": self.method,
            "gradient": self.gradient,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "solve_time_s": self.solve_time,
            "phi": num(self.phi),
            "posture": {
                f"{name}_{'rad' if k in (ROLL, PITCH) else 'm'}": float(v)
                for k, (name, v) in enumerate(zip(self.posture_names, self.p, strict=True))
            },
            "roll_deg": math.degrees(self.p[ROLL]),
            "pitch_deg": math.degrees(self.p[PITCH]),
            "joints": self.joints_with_units(),
            "position_m": self.pose.position.tolist(),
            "yaw_rad": float(self.pose.yaw),
            "theta_rad": self.theta.tolist(),
            "stability_margin_rad": float(self.margin),
            "stability_margin_deg": math.degrees(float(self.margin)),
            "rho": [num(r) for r in self.rho],
            "rho_max": num(self.rho_max),
            "normal_forces_N": self.normal_forces.tolist(),
            "friction": self.friction,
            "stable": self.stable,
            "controllable": self.controllable,
            "active_bounds": list(self.active),
            "max_violation": self.max_violation,
            "admissible": self.admissible,
            "failed_constraint": self.failed_constraint or None,
            "kkt_residual": num(self.kkt_residual),
            "starts": list(self.starts),
        }


def build_result(
    prob, x_final, r, viol, feas_tol, status, message, method, iterations, yaw, mu, names,
    history, residual, runs, t_start,
) -> OptimalPosture:  # fmt: skip
    """The :class:`OptimalPosture` of :func:`hylos.posture.optimal.optimal_posture` at its
    answer x_final (r: the values there, viol: its largest violation; the rest as named).
    Built as :func:`fresh_record` (new read-only arrays, no second copy: on-line solves build
    one every tick)."""
    import time

    import numpy as np

    vehicle = prob.vehicle
    g = r["g"]
    # forces, criteria, q and pose at the answer: the configuration r was evaluated with
    ref = prob.posture_terms(x_final, r.get("values"), r)
    limit_names = _limit_names(prob)
    n_limits = len(limit_names)
    active = tuple(limit_names[k] for k in np.flatnonzero(g[:n_limits] < 1e-6).tolist())
    if prob.joint_names:  # the other joints' clearances (the last rows of g)
        tail = g[len(g) - len(prob.joint_names) :]
        clear_names = prob.joint_clearance_names()
        active += tuple(clear_names[k] for k in np.flatnonzero(tail < 1e-6).tolist())
    failed = prob.constraint_names()[int(np.argmin(g))] if viol > feas_tol else ""
    if not math.isfinite(r["phi"]) and not failed:
        failed = "Phi finite (a wheel unloaded or a tip-over angle <= 0)"
    rho = _frozen(ref["rho"])
    theta = _frozen(ref["theta"])
    p = _frozen(x_final)
    solve_time = time.perf_counter() - t_start
    pose = fresh_record(
        Pose,
        position=_frozen(ref["pos"]),
        yaw=_frozen(yaw),
        pitch=_frozen(p[PITCH]),
        roll=_frozen(p[ROLL]),
    )
    return fresh_record(
        OptimalPosture,
        status=status,
        message=message,
        method=method,
        iterations=int(iterations),
        evaluations=prob.evaluations,
        phi=float(r["phi"]),
        p=p,
        q=_frozen(ref["q"]),
        pose=pose,
        theta=theta,
        margin=float(np.min(theta)),
        rho=rho,
        rho_max=float(np.max(rho)),
        normal_forces=_frozen(ref["forces"][:, 2]),
        friction=float(mu),
        active=active,
        max_violation=viol,
        solve_time=solve_time,
        posture_names=names,
        history=tuple(history),
        kkt_residual=residual,
        failed_constraint=failed,
        starts=tuple(run.seed for run in runs),
        leg_names=tuple(vehicle.leg_names),
        joint_names=_joint_names(vehicle),
        joint_is_slide=_slide_table(vehicle),
        gradient=EXACT_GRADIENT
        if prob.exact_gradients
        else FD_FORWARD_GRADIENT
        if prob.forward_differences
        else FD_GRADIENT,
    )


def _frozen(value) -> np.ndarray:
    """A new read-only float64 array holding ``value``."""
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


def fresh_record(cls, **fields):
    """An instance of the frozen dataclass ``cls`` with ``fields`` (every field, each already
    in its final form: new read-only float arrays where ``cls.__post_init__`` would make them),
    without ``__init__``'s conversions and copies. Equal to ``cls(**fields)`` (tested)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def _limit_names(prob) -> tuple[str, ...]:
    """The names of the joint bounds and hip clearances (the first entries of g), once per
    vehicle, bound names and clearance."""
    vehicle = prob.vehicle
    key = (prob.bound_names, prob.clearance, tuple(vehicle.leg_names))
    hit = vehicle.__dict__.get("_optimal_limit_names")
    if hit is None or hit[0] != key:
        names = prob.bound_names + tuple(
            f"{leg} hip clearance >= {prob.clearance:.3f} m" for leg in vehicle.leg_names
        )
        hit = (key, names)
        vehicle.__dict__["_optimal_limit_names"] = hit
    return hit[1]


def _joint_names(vehicle) -> tuple[tuple[str, ...], ...]:
    """The vehicle's joint names per leg and slot, "" for the inert padding slots (a leg with
    fewer joints than the widest: not joints of the vehicle's file)."""
    hit = vehicle.__dict__.get("_joint_name_table")
    if hit is None or hit[0] is not vehicle.joint_names:
        roles = getattr(vehicle, "joint_roles", None)
        table = tuple(
            tuple(
                "" if roles is not None and roles[i][j] == INERT else name
                for j, name in enumerate(leg)
            )
            for i, leg in enumerate(vehicle.joint_names)
        )
        hit = (vehicle.joint_names, table)
        vehicle.__dict__["_joint_name_table"] = hit
    return hit[1]


def _slide_table(vehicle) -> tuple[tuple[bool, ...], ...]:
    """joint_is_slide(vehicle) as nested tuples (once per vehicle and nominal joints)."""
    hit = vehicle.__dict__.get("_slide_table")
    if hit is None or hit[0] is not vehicle.q_nominal:
        table = tuple(tuple(bool(b) for b in row) for row in joint_is_slide(vehicle))
        hit = (vehicle.q_nominal, table)
        vehicle.__dict__["_slide_table"] = hit
    return hit[1]
