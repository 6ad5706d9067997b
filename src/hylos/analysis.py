"""One full kinetostatic analysis of a posture: contacts, L and J, statics, criteria.

:func:`evaluate` is the batch-first core (leading batch axes on q and the pose);
:func:`analyze` wraps it for one posture and returns a :class:`PostureAnalysis` record that the
CLI prints or writes as JSON. :func:`nominal_on_slope` places the rigid nominal posture
(alpha = 0, beta = -pi/2, Section 5) on a planar slope (Fig. 7, Eq. 29).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields
from hylos.criteria.margins import axis_margins
from hylos.criteria.objective import objective
from hylos.criteria.passive_stability import (
    EffectiveMargin,
    effective_tipover_angles,
    ray_matrix,
    without_neutral_rows,
)
from hylos.criteria.stability import (
    ANGLE_METHODS,
    margin_unit,
    stability_margin,
    tipover_angles,
)
from hylos.criteria.traction import traction_ratios
from hylos.errors import InvalidParameterError, WheelsOffGroundError
from hylos.geometry.rotations import check_rotation, cross
from hylos.kinetostatics.contact import ContactGeometry, contact_geometry
from hylos.kinetostatics.statics import (
    GRAVITY,
    applied_wrench,
    generalized_gravity,
    joint_torques,
    passive_constraints,
    solve_contact_forces,
    solve_contact_forces_passive,
)
from hylos.kinetostatics.traction_optimal import FORCE_METHODS, traction_optimal_forces
from hylos.kinetostatics.velocity import leg_jacobians, locomotion_matrices, stack_locomotion
from hylos.model.vehicle import Vehicle
from hylos.posture.placement import Pose, place_on_terrain
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

#: [m] default largest |gap| between a wheel and the terrain that :func:`evaluate` accepts as
#: touching (the kinematic engine's default ``contact_tolerance``, a tyre's compliance)
CONTACT_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Evaluation:
    """Batched analysis results (leading batch axes ``...``); see :func:`evaluate`.

    forces (..., n, 3) [N] in contact frames; rho (..., n); theta (..., n_axes) [rad];
    margin (...) [rad]; phi (...); com_world (..., 3) [m]; residual (...) |L^t f - w_t|;
    torques (..., n, k) [N m]; L (..., n, 3, 6); J (..., n, 3, k).
    theta, margin and phi are always the angles of Eq. (10) (the force-angle ones when
    ``stability_method`` is not an angle); axis_margin (..., n_axes) and method_margin (...) are
    the chosen method's values in ``margin_unit`` ("rad", "m" or "J"). theta and axis_margin are
    those of the axes between contacts; for a vehicle with passive joints margin, method_margin
    and phi are those of its effective support polygon (``effective``) instead, and
    contact_margin keeps the contacts' m_s. forces_method says which
    distribution the forces are ("min-norm", Eq. 13, or "traction-optimal"); rho_min_norm
    (..., n) are the minimum-norm rho_i beside them.
    """

    contact: ContactGeometry
    L: np.ndarray
    J: np.ndarray
    forces: np.ndarray
    rho: np.ndarray
    theta: np.ndarray
    margin: np.ndarray
    phi: np.ndarray
    com_world: np.ndarray
    mass: float
    residual: np.ndarray
    torques: np.ndarray
    stability_method: str = "force-angle"
    axis_margin: np.ndarray | None = None
    method_margin: np.ndarray | None = None
    margin_unit: str = "rad"
    forces_method: str = "min-norm"
    rho_min_norm: np.ndarray | None = None
    #: m_s over the polygon of all contacts (Eq. 10 as the paper writes it), (...) [rad]
    contact_margin: np.ndarray | None = None
    #: a vehicle with passive joints: Eq. (10) on its effective support polygon
    #: (:mod:`hylos.criteria.passive_stability`), which gives margin, method_margin and phi
    effective: EffectiveMargin | None = None

    def __post_init__(self) -> None:
        freeze_array_fields(self)


def evaluate(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    position: npt.ArrayLike,
    R_world_platform: npt.ArrayLike,
    terrain: Terrain,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    lump_mass: bool = False,
    external_force: npt.ArrayLike | None = None,
    external_moment: npt.ArrayLike | None = None,
    k_s: float = 1.0,
    k_rho: float = 1.0,
    gravity: float = GRAVITY,
    contact_tolerance: float = CONTACT_TOLERANCE,
    allow_off_ground: bool = False,
    allow_outside_limits: bool = False,
    forces: str = "min-norm",
) -> Evaluation:
    """Contacts, L and J (Eq. 4-7), statics (Eq. 8, 9, 13) and criteria (Eq. 10-12).

    The statics assume every wheel on the ground: a configuration with a wheel farther than
    ``contact_tolerance`` [m] from the terrain (either way) raises
    :class:`~hylos.errors.WheelsOffGroundError`, and one with a joint outside the vehicle's
    limits :class:`~hylos.errors.UnreachablePostureError`, unless the caller asks for it
    (``allow_off_ground``, ``allow_outside_limits``: e.g. the paper's model beyond the leg
    workspace in a slope map).

    Parameters
    ----------
    q : (..., n_legs, n_joints)
    position : (..., 3) platform origin G in world [m].
    R_world_platform : (..., 3, 3)
    lump_mass : put all the mass at G, as the paper does, instead of the true COM.
    external_force, external_moment : (..., 3) extra applied wrench, platform coordinates,
        about G [N, N m].
    stability_method : one of :data:`~hylos.criteria.stability.STABILITY_METHODS`; the static
        and energy margins (:mod:`hylos.criteria.margins`) are defined for gravity alone and
        refuse an external wrench.
    forces : "min-norm" (Eq. 13, default) or "traction-optimal"
        (:mod:`hylos.kinetostatics.traction_optimal`: min max_i rho_i, one Clarabel solve
        sequence per batch element; where no distribution with f_n >= 0 exists the forces are
        the minimum-norm ones and every rho_i is +inf).
    """
    unit = margin_unit(stability_method)  # refuses an unknown method
    if forces not in FORCE_METHODS:
        raise InvalidParameterError(
            f"forces {forces!r} unknown; choose one of {', '.join(FORCE_METHODS)}"
        )
    angle_method = stability_method if stability_method in ANGLE_METHODS else "force-angle"
    if angle_method != stability_method and (
        external_force is not None or external_moment is not None
    ):
        raise InvalidParameterError(
            f"the {stability_method} margin is defined for gravity alone; with an external "
            "wrench use stability_method='force-angle' (Papadopoulos & Rey)"
        )
    q = vehicle.check_q(q)
    if not allow_outside_limits:
        vehicle.check_limits(q)
    R = _finite_array("R_world_platform", R_world_platform, q.shape[:-2] + (3, 3))
    check_rotation(R)
    p = _finite_array("position", position, q.shape[:-2] + (3,))
    for label, value in (("k_s", k_s), ("k_rho", k_rho), ("gravity", gravity)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameterError(f"{label} = {value!r}: need a finite number >= 0")
        if not (math.isfinite(value) and value >= 0):
            raise InvalidParameterError(f"{label} = {value!r}: need a finite number >= 0")
    if not (isinstance(contact_tolerance, (int, float)) and contact_tolerance > 0):
        raise InvalidParameterError(
            f"contact_tolerance = {contact_tolerance!r} m: need a number > 0 (default 1e-3)"
        )
    for label, value in (("external_force", external_force), ("external_moment", external_moment)):
        if value is not None:
            _check_batch(label, _finite_array(label, value, None, last=3), q.shape[:-2])
    chain = vehicle.chain(q)
    contact = contact_geometry(p, R, chain, vehicle.wheel_radius, terrain, contact_model)
    if not allow_off_ground:
        _check_on_ground(vehicle, contact.gap, contact_tolerance)
    L_legs = locomotion_matrices(contact)
    J_legs = leg_jacobians(contact, chain)
    com_p = np.zeros_like(chain.com) if lump_mass else chain.com
    w = applied_wrench(R, com_p, chain.mass, external_force, external_moment, gravity)
    q_g = generalized_gravity(chain, R, gravity)
    L_stacked = stack_locomotion(L_legs)
    P = rhs = None
    if vehicle.passive_groups:  # tau = 0 at passive joints too (statics module docstring)
        P, rhs = passive_constraints(
            J_legs,
            0.0 * q_g if lump_mass else q_g,
            vehicle.passive_groups,
            vehicle.passive_basis[0],
        )
        statics = solve_contact_forces_passive(L_stacked, w, P, rhs)
    else:
        statics = solve_contact_forces(L_stacked, w)
    if not np.all(np.isfinite(statics.forces)):
        raise InvalidParameterError(
            "the contact forces overflow: the applied wrench (gravity, external_force, "
            "external_moment) is too large to balance in floating point"
        )
    rho_min_norm = traction_ratios(statics.forces)
    f, rho, residual = statics.forces, rho_min_norm, statics.residual
    if forces == "traction-optimal":
        opt = traction_optimal_forces(L_stacked, w, statics.forces, P, rhs)
        f, residual = opt.forces, opt.residual
        rho = np.where(opt.feasible[..., None], traction_ratios(f), np.inf)
    torques = joint_torques(J_legs, f, q_g, vehicle.shared_slots)
    com_w = p + np.einsum("...ij,...j->...i", R, com_p)
    # net applied force and moment about the COM, world frame
    f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
    m_about_g = np.einsum("...ij,...j->...i", R, w[..., 3:])
    m_w = m_about_g - cross(com_w - p, f_w)
    has_moment = external_moment is not None or external_force is not None
    theta = tipover_angles(
        contact.point_world,
        com_w,
        f_w,
        vehicle.support_cycle,
        m_w if has_moment else None,
        angle_method,
    )
    per_axis = theta
    if angle_method != stability_method:
        per_axis = axis_margins(
            stability_method, contact.point_world, com_w, f_w, vehicle.support_cycle
        )
    margin, method_margin, eff_theta, effective = stability_margin(theta), None, theta, None
    if P is not None:  # the effective support polygon of the passive joints (Eq. 9 and 10)
        effective = effective_tipover_angles(
            contact.point_world,
            ray_matrix(contact.frame_world, *without_neutral_rows(P, rhs, L_stacked, w), f_w),
            com_w, f_w,
            m_w if has_moment else None, angle_method,
            None if angle_method == stability_method else stability_method,
        )  # fmt: skip
        eff_theta, margin = effective.theta, effective.margin
        method_margin = np.min(effective.theta if effective.extra is None else effective.extra, -1)
    return Evaluation(
        contact=contact,
        L=L_legs,
        J=J_legs,
        forces=f,
        rho=rho,
        theta=theta,
        margin=margin,
        phi=objective(eff_theta, rho, k_s, k_rho),
        com_world=com_w,
        mass=chain.mass,
        residual=residual,
        torques=torques,
        stability_method=stability_method,
        axis_margin=per_axis,
        method_margin=np.min(per_axis, axis=-1) if method_margin is None else method_margin,
        margin_unit=unit,
        forces_method=forces,
        rho_min_norm=rho_min_norm,
        contact_margin=stability_margin(theta),
        effective=effective,
    )


def _finite_array(
    label: str, value: npt.ArrayLike, shape: tuple | None, last: int | None = None
) -> np.ndarray:
    """``value`` as a float array of ``shape`` (or any shape ending in ``last``), all finite."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{label}: need an array of numbers, got {value!r}") from None
    if shape is not None and a.shape != shape:
        raise InvalidParameterError(
            f"{label} has shape {a.shape}; expected {shape} (the batch shape of q, then the "
            "vector's own)"
        )
    if last is not None and (a.ndim == 0 or a.shape[-1] != last):
        raise InvalidParameterError(f"{label} has shape {a.shape}; expected (..., {last})")
    if not np.all(np.isfinite(a)):
        raise InvalidParameterError(f"{label} contains NaN or inf")
    return a


def _check_batch(label: str, a: np.ndarray, batch: tuple[int, ...]) -> None:
    """A (..., 3) vector argument's batch axes must broadcast to q's batch ``batch``."""
    try:
        ok = np.broadcast_shapes(a.shape[:-1], batch) == batch
    except ValueError:
        ok = False
    if not ok:
        raise InvalidParameterError(
            f"{label} has shape {a.shape}; expected (3,) or q's batch shape {batch} + (3,)"
        )


def _check_on_ground(vehicle: Vehicle, gap: np.ndarray, tolerance: float) -> None:
    """Raise :class:`WheelsOffGroundError` if a wheel is off (or into) the terrain."""
    worst = np.abs(gap)
    if not np.all(np.isfinite(worst)):
        raise WheelsOffGroundError(
            "the wheel-terrain distance is not finite (is the platform far outside the terrain?)"
        )
    if np.any(worst > tolerance):
        flat = gap.reshape(-1, vehicle.n_legs)
        row = int(np.argmax(np.max(np.abs(flat), axis=-1)))
        leg = int(np.argmax(np.abs(flat[row])))
        where = f" (batch element {row})" if gap.ndim > 1 else ""
        side = "above" if flat[row, leg] > 0 else "into"
        raise WheelsOffGroundError(
            f"wheel {vehicle.leg_names[leg]} is {1000 * abs(flat[row, leg]):.3g} mm {side} the "
            f"terrain{where}, beyond the contact tolerance {1000 * tolerance:.3g} mm: the statics "
            "(Eq. 13) hold for wheels on the ground. Place the vehicle with place_on_terrain "
            "(or nominal_on_slope), or pass allow_off_ground=True to evaluate it anyway"
        )


#: JSON key of each non-angle margin (with its unit); per axis ``margin_<unit>``
MARGIN_KEYS = {
    "static": "stability_margin_m",
    "energy": "stability_margin_J",
    "energy-normalised": "stability_margin_normalised_m",
}


@dataclass(frozen=True)
class PostureAnalysis:
    """The analysis of one posture, as printed by ``hylos analyze``.

    Forces are those of the ground on each wheel, in its contact frame (t, l, n) [N]; angles in
    rad; positions in world [m]. ``stable`` is m_s > 0; ``controllable`` is max rho_i < f_s.
    """

    vehicle: str
    leg_names: tuple[str, ...]
    axis_names: tuple[str, ...]
    q: np.ndarray
    pose: Pose
    evaluation: Evaluation
    friction: float
    stability_method: str
    contact_model: str
    friction_source: str = "--friction"
    #: per leg, per slot: the joint names and the unit of their values ("rad", "m", "-")
    joint_names: tuple[tuple[str, ...], ...] = ()
    joint_units: tuple[tuple[str, ...], ...] = ()
    #: the vehicle has passive joints (rocker, bogie, oscillating axle)
    passive_joints: bool = False

    def __post_init__(self) -> None:
        freeze_array_fields(self)

    @property
    def lifting_wheels(self) -> tuple[str, ...]:
        """The wheels whose min-norm normal force (Eq. 13, with the passive joints' zero torque
        where there are any) is not positive: they would pull on the ground. A rigid vehicle's
        load then shifts to the other wheels (m_s > 0 still holds it); a passive joint limits
        that shift, which the effective support polygon of such a vehicle's m_s accounts for
        (:mod:`hylos.criteria.passive_stability`)."""
        e = self.evaluation
        rho = e.rho if e.rho_min_norm is None else e.rho_min_norm
        return tuple(n for n, r in zip(self.leg_names, rho, strict=True) if not np.isfinite(r))

    def joints_by_unit(self) -> dict[str, dict[str, float]]:
        """Per leg, ``{<joint>_<unit>: value}`` in the joint's SI unit (``FL_hip_rad``,
        ``FL_lift_m``); padding slots left out. Empty when the names are not known."""
        out: dict[str, dict[str, float]] = {}
        for i, leg in enumerate(self.leg_names[: len(self.joint_names)]):
            out[leg] = {
                f"{name}_{unit}": float(self.q[i, j])
                for j, (name, unit) in enumerate(
                    zip(self.joint_names[i], self.joint_units[i], strict=True)
                )
                if unit != "-"
            }
        return out

    @property
    def stable(self) -> bool:
        return bool(self.evaluation.margin > 0)

    @property
    def controllable(self) -> bool:
        return bool(np.max(self.evaluation.rho) < self.friction)

    def to_dict(self) -> dict:
        """JSON-friendly content (keys documented in the README)."""
        e = self.evaluation
        c = e.contact

        def num(x: float) -> float | None:
            x = float(x)
            return x if math.isfinite(x) else None

        wheels = []
        for i, name in enumerate(self.leg_names):
            f = e.forces[i]
            wheels.append(
                {
                    "leg": name,
                    "traction_N": float(f[0]),
                    "lateral_N": float(f[1]),
                    "normal_N": float(f[2]),
                    "tangential_N": float(np.hypot(f[0], f[1])),
                    "rho": num(e.rho[i]),
                    "rho_min_norm": num(e.rho_min_norm[i]),
                    "slipping": bool(e.rho[i] >= self.friction),
                    "contact_point_world_m": c.point_world[i].tolist(),
                    "contact_frame_world": {
                        "t": c.frame_world[i, 0].tolist(),
                        "l": c.frame_world[i, 1].tolist(),
                        "n": c.frame_world[i, 2].tolist(),
                    },
                    "joint_torques_Nm": e.torques[i].tolist(),
                }
            )
        axes = [
            {"axis": name, "theta_rad": float(t), "theta_deg": math.degrees(float(t))}
            for name, t in zip(self.axis_names, e.theta, strict=True)
        ]
        margin_key = MARGIN_KEYS.get(e.stability_method)
        if margin_key is not None:  # the static / energy margins, beside the angles
            for axis, value in zip(axes, e.axis_margin, strict=True):
                axis[margin_key.replace("stability_margin", "margin")] = float(value)
        return {
            "vehicle": self.vehicle,
            "stability_method": self.stability_method,
            "contact_model": self.contact_model,
            "friction": self.friction,
            "friction_source": self.friction_source,
            "pose": {
                "position_m": self.pose.position.tolist(),
                "yaw_rad": float(self.pose.yaw),
                "pitch_rad": float(self.pose.pitch),
                "roll_rad": float(self.pose.roll),
                "pitch_deg": math.degrees(float(self.pose.pitch)),
                "roll_deg": math.degrees(float(self.pose.roll)),
            },
            "joints": self.joints_by_unit(),
            # kept for compatibility: each joint's SI value, so metres for slides (use "joints")
            "joints_rad": {leg: self.q[i].tolist() for i, leg in enumerate(self.leg_names)},
            "wheels": wheels,
            "tipover_axes": axes,
            "stability_margin_rad": float(e.margin),
            "stability_margin_deg": math.degrees(float(e.margin)),
            **({margin_key: float(e.method_margin)} if margin_key else {}),
            "forces_method": e.forces_method,
            "rho_max": num(np.max(e.rho)),
            "rho_max_min_norm": num(np.max(e.rho_min_norm)),
            "phi": num(e.phi),
            "com_world_m": e.com_world.tolist(),
            "total_mass_kg": float(e.mass),
            "statics_residual": float(e.residual),
            "stable": self.stable,
            "controllable": self.controllable,
            "lifting_wheels": list(self.lifting_wheels),
            "passive_joints": self.passive_joints,
            **self._effective_dict(),
        }

    def _effective_dict(self) -> dict:
        """A vehicle with passive joints: the contacts' m_s and the effective support polygon
        (its vertices in order, each a set of wheels with their load shares, and its axes)."""
        e = self.evaluation
        if e.effective is None:
            return {}
        eff = e.effective.contacts
        cycle = e.effective.cycles[0]
        names = ["+".join(self.leg_names[i] for i in eff.supports[k]) for k in cycle]
        support = [
            {
                "wheels": [self.leg_names[i] for i in eff.supports[k]],
                "load_shares": [float(eff.loads[k, i]) for i in eff.supports[k]],
                "point_world_m": eff.points[k].tolist(),
            }
            for k in cycle
        ]
        theta = e.effective.theta
        axes = [
            {"axis": f"{a} / {b}", "theta_rad": float(t), "theta_deg": math.degrees(float(t))}
            for a, b, t in zip(names, names[1:] + names[:1], theta[list(cycle)], strict=True)
        ]
        return {
            "contact_margin_rad": float(e.contact_margin),
            "contact_margin_deg": math.degrees(float(e.contact_margin)),
            "effective_support": support,
            "effective_tipover_axes": axes,
        }


def axis_names(vehicle: Vehicle) -> tuple[str, ...]:
    """Names of the tip-over axes, e.g. ('FL-RL', 'RL-RR', 'RR-FR', 'FR-FL')."""
    cyc = vehicle.support_cycle
    return tuple(
        f"{vehicle.leg_names[a]}-{vehicle.leg_names[b]}"
        for a, b in zip(cyc, cyc[1:] + cyc[:1], strict=True)
    )


def analyze(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    pose: Pose,
    terrain: Terrain,
    *,
    friction: float | None = None,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    **kwargs,
) -> PostureAnalysis:
    """Analyse one posture (no batch axes). ``friction`` defaults to the vehicle's."""
    mu = vehicle.friction if friction is None else float(friction)
    if not math.isfinite(mu) or mu < 0:
        raise InvalidParameterError(f"friction = {friction!r}: need a finite number >= 0")
    q = vehicle.check_q(q)
    if q.ndim != 2:
        raise InvalidParameterError("analyze() takes one posture; use evaluate() for batches")
    ev = evaluate(
        vehicle,
        q,
        pose.position,
        pose.rotation,
        terrain,
        contact_model=contact_model,
        stability_method=stability_method,
        **kwargs,
    )
    return PostureAnalysis(
        vehicle=vehicle.name,
        leg_names=vehicle.leg_names,
        axis_names=axis_names(vehicle),
        q=q,
        pose=pose,
        evaluation=ev,
        friction=mu,
        stability_method=stability_method,
        contact_model=contact_model,
        friction_source=vehicle.friction_source if friction is None else "--friction",
        joint_names=tuple(tuple(leg) for leg in vehicle.joint_names),
        joint_units=tuple(tuple(str(u) for u in leg) for leg in vehicle.joint_units),
        passive_joints=bool(vehicle.passive_groups),
    )


#: [rad] the largest |heading| accepted (ten turns; beyond, a float heading carries little of
#: its angle and results would depend on rounding)
MAX_HEADING = 20 * math.pi


def check_slope(slope: float, heading: float) -> None:
    """Validate a slope [rad] in [0, pi/2) and a finite heading [rad] within +-MAX_HEADING."""
    if not (isinstance(slope, (int, float)) and math.isfinite(slope)):
        raise InvalidParameterError(
            f"slope = {slope!r}: need a finite number of degrees in [0, 90)"
        )
    if not 0 <= slope < math.pi / 2:
        raise InvalidParameterError(
            f"slope = {math.degrees(slope):.4g} deg: must be in [0, 90) deg"
        )
    if not (isinstance(heading, (int, float)) and math.isfinite(heading)):
        raise InvalidParameterError(f"heading = {heading!r}: need a finite number of degrees")
    if abs(heading) > MAX_HEADING:
        raise InvalidParameterError(
            f"heading = {math.degrees(heading):.4g} deg: must be within +-"
            f"{math.degrees(MAX_HEADING):.0f} deg (an angle that large has lost its precision; "
            "give it modulo 360)"
        )


def slope_terrain(slope: float) -> PlaneTerrain:
    """The planar slope of Fig. 7: eta_s [rad], descending towards world +x."""
    return PlaneTerrain(slope=slope, downhill_azimuth=0.0)


def nominal_on_slope(
    vehicle: Vehicle, slope: float, heading: float, contact_model: str = "exact"
) -> tuple[np.ndarray, Pose, PlaneTerrain]:
    """The rigid nominal posture placed on a slope eta_s [rad] at heading theta_s [rad].

    Returns (q, pose, terrain). The vehicle's yaw is theta_s (terrain descending towards +x).
    """
    check_slope(slope, heading)
    terrain = slope_terrain(slope)
    q = vehicle.q_nominal.copy()
    pose = place_on_terrain(vehicle, q, terrain, (0.0, 0.0), heading, contact_model)
    return q, pose, terrain
