"""The vehicle interface every kinematics backend implements.

A *vehicle* is a platform (the body whose frame R = (G, x, y, z) is the reference) carrying
``n_legs`` serial wheel-leg chains. Each leg has the same number ``n_joints`` of joint slots
(a leg with fewer joints is padded with inert slots whose axis is zero). Joint values are an
array ``q`` of shape (..., n_legs, n_joints) [rad or m]; leading axes are a batch.

A backend turns ``q`` into :class:`ChainGeometry`: everything the core math needs, in the
platform frame, so that the core (contacts, kinetostatics, criteria) never sees MuJoCo or files.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields, readonly
from hylos.errors import InvalidParameterError, NoPostureJointsError, UnreachablePostureError

#: Joint roles, one per joint slot of a leg. A *passive* joint has no actuator (rocker, bogie,
#: differential, oscillating axle): the statics hold it at zero torque; it may be shared by
#: several legs (the same joint in one slot of each leg it carries).
POSTURE, STEERING, WHEEL, INERT = "posture", "steering", "wheel", "inert"
PASSIVE = "passive"
#: Joint types of the slots (:attr:`Vehicle.joint_types`) and the unit of their values.
HINGE, SLIDE = "hinge", "slide"
JOINT_UNITS = {HINGE: "rad", SLIDE: "m", INERT: "-"}


@dataclass(frozen=True)
class ChainGeometry:
    """Geometry of all wheel-leg chains at one (or a batch of) configuration(s).

    All vectors are in platform coordinates, positions relative to the platform origin G [m].

    Attributes
    ----------
    wheel_center : (..., n_legs, 3)
    wheel_axis : (..., n_legs, 3) unit wheel spin axis sigma_i.
    wheel_rotation : (..., n_legs, 3, 3) orientation of each wheel body (spin included),
        ``R_platform_wheel``; used to follow material points of the wheel.
    joint_axis : (..., n_legs, n_joints, 3) unit joint axes (zero for inert slots).
    joint_anchor : (..., n_legs, n_joints, 3) a point on each joint axis.
    joint_is_slide : (n_legs, n_joints) bool, prismatic joints (column = axis).
    subtree_com : (..., n_legs, n_joints, 3) centre of mass of everything the joint moves.
    subtree_mass : (n_legs, n_joints) mass of everything the joint moves [kg].
    com : (..., 3) centre of mass of the whole vehicle.
    mass : float, total mass [kg].
    """

    wheel_center: np.ndarray
    wheel_axis: np.ndarray
    wheel_rotation: np.ndarray
    joint_axis: np.ndarray
    joint_anchor: np.ndarray
    joint_is_slide: np.ndarray
    subtree_com: np.ndarray
    subtree_mass: np.ndarray
    com: np.ndarray
    mass: float

    def __post_init__(self) -> None:
        freeze_array_fields(self)


#: Vehicle attributes stored as read-only arrays (so no caller can change a joint limit).
_READONLY_ATTRIBUTES = frozenset(
    {"joint_roles", "wheel_radius", "q_nominal", "q_lower", "q_upper", "qdot_max"}
)


class Vehicle(ABC):
    """A wheel-legged vehicle: names, limits, masses and a forward-kinematics backend.

    Subclasses set the attributes in ``__init__`` and implement :meth:`chain`.

    Attributes
    ----------
    name : str
    leg_names : tuple of str, fixed order used everywhere (Hylos: FL, FR, RL, RR).
    joint_names : tuple (per leg) of tuples (per slot) of str.
    joint_roles : (n_legs, n_joints) array of role strings (posture/steering/wheel/inert).
    wheel_radius : (n_legs,) [m]
    q_nominal : (n_legs, n_joints) the nominal configuration.
    q_lower, q_upper : (n_legs, n_joints) joint limits (+-inf where unlimited).
    qdot_max : (n_legs, n_joints) joint speed limits [rad/s or m/s] (inf where none).
    support_cycle : tuple of leg indices, counter-clockwise seen from above; consecutive pairs
        (cyclically) are the tip-over axes.
    friction : float, wheel-ground friction coefficient f_s used by default.
    friction_source : str, where ``friction`` comes from ("sidecar", "model file", "default"
        (0.8, nothing given), "parameters" (Hylos TOML)); printed as "friction 0.8 (default)".
    platform_body_name : str or None, the model body that is the platform (file vehicles).
    has_actuators : bool, the model file defines actuators of its own.
    actuated_joints : frozenset of joint names driven by the file's actuators.
    shared_slots : tuple of groups, one per joint that several legs share (passive joints only):
        each group the (leg, slot) pairs where that joint appears, first one first.
    """

    name: str
    leg_names: tuple[str, ...]
    joint_names: tuple[tuple[str, ...], ...]
    joint_roles: np.ndarray
    wheel_radius: np.ndarray
    q_nominal: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    qdot_max: np.ndarray
    support_cycle: tuple[int, ...]
    friction: float
    friction_source: str = "parameters"
    platform_body_name: str | None = None
    has_actuators: bool = False
    actuated_joints: frozenset[str] = frozenset()
    shared_slots: tuple[tuple[tuple[int, int], ...], ...] = ()
    #: differentials: (dependent group, independent group, ratio, offset) over passive_groups,
    #: theta_dep = ratio theta_ind + offset (:mod:`hylos.model.passive_coupling`)
    passive_couplings: tuple[tuple[int, int, float, float], ...] = ()
    backend: str = "abstract"

    def __setattr__(self, name: str, value: object) -> None:
        if name in _READONLY_ATTRIBUTES and isinstance(value, np.ndarray):
            value = readonly(np.array(value))
        super().__setattr__(name, value)

    @property
    def n_legs(self) -> int:
        return len(self.leg_names)

    @property
    def n_joints(self) -> int:
        return int(self.q_nominal.shape[1])

    @property
    def total_mass(self) -> float:
        return float(self.chain(self.q_nominal).mass)

    def role_mask(self, role: str) -> np.ndarray:
        """(n_legs, n_joints) bool mask of the joint slots with the given role."""
        return self.joint_roles == role

    @property
    def has_posture_joints(self) -> bool:
        """True if some joint shapes the posture (role "posture")."""
        return bool(np.any(self.joint_roles == POSTURE))

    def require_posture_joints(self, task: str, hint: str = "") -> None:
        """Raise :class:`NoPostureJointsError` (naming ``task``) if there is no posture joint."""
        if not self.has_posture_joints:
            roles = ", ".join(sorted(set(self.joint_roles.ravel().tolist()) - {INERT}))
            raise NoPostureJointsError(
                f"{self.name!r} has no posture joints (roles: {roles}), so {task} is "
                "meaningless (its posture is fixed); "
                + (hint or "analyze its stability and traction in the nominal posture instead")
            )

    @property
    def joint_types(self) -> np.ndarray:
        """(n_legs, n_joints) "hinge", "slide" or "inert" (padding) per joint slot."""
        cached = self.__dict__.get("_joint_types")
        if cached is None:
            slide = np.asarray(self.chain(self.q_nominal).joint_is_slide, dtype=bool)
            types = np.where(slide, SLIDE, HINGE).astype(object)
            types[self.joint_roles == INERT] = INERT
            cached = readonly(types.astype(str))
            self.__dict__["_joint_types"] = cached
        return cached

    @property
    def joint_units(self) -> np.ndarray:
        """(n_legs, n_joints) unit of each slot's value: "rad" (hinge), "m" (slide), "-"."""
        return np.vectorize(JOINT_UNITS.get, otypes=[str])(self.joint_types)

    def format_joint_value(self, leg: int, slot: int, value: float) -> str:
        """A joint value with its unit: "0.080 m" for a slide, "-4.58 deg" for a hinge."""
        if self.joint_types[leg, slot] == SLIDE:
            return f"{value:.3f} m"
        return f"{np.degrees(value):.2f} deg"

    @property
    def passive_groups(self) -> tuple[tuple[tuple[int, int], ...], ...]:
        """One group of (leg, slot) pairs per physical passive joint (shared ones once)."""
        shared = {pair for group in self.shared_slots for pair in group}
        groups = [g for g in self.shared_slots if self.joint_roles[g[0]] == PASSIVE]
        for leg, slot in zip(*np.nonzero(self.joint_roles == PASSIVE), strict=True):
            if (int(leg), int(slot)) not in shared:
                groups.append(((int(leg), int(slot)),))
        return tuple(groups)

    @property
    def passive_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """(T (m, r), t0 (m,)): the passive joint values ``theta = T phi + t0`` over the
        independent ones (:func:`hylos.model.passive_coupling.passive_basis`; T = I without
        couplings), m = ``len(passive_groups)``."""
        from hylos.model.passive_coupling import passive_basis

        return passive_basis(len(self.passive_groups), self.passive_couplings)

    @abstractmethod
    def chain(self, q: npt.ArrayLike) -> ChainGeometry:
        """Forward kinematics of every leg at ``q`` (..., n_legs, n_joints)."""

    # --- validation helpers shared by all backends -----------------------------------------
    def check_q(self, q: npt.ArrayLike) -> np.ndarray:
        """Return ``q`` as a float array of shape (..., n_legs, n_joints) or raise."""
        q = np.asarray(q, dtype=float)
        if q.shape[-2:] != (self.n_legs, self.n_joints):
            raise InvalidParameterError(
                f"joint array for {self.name!r} has shape {q.shape}; expected (..., "
                f"{self.n_legs}, {self.n_joints}) (legs {', '.join(self.leg_names)})"
            )
        if not np.isfinite(q).all():
            raise InvalidParameterError(f"joint array for {self.name!r} contains NaN or inf")
        for group in self.shared_slots:
            first = q[(..., *group[0])]
            for leg, slot in group[1:]:
                if np.any(np.abs(q[..., leg, slot] - first) > 1e-12):
                    raise InvalidParameterError(
                        f"joint {self.joint_names[leg][slot]!r} is shared by legs "
                        f"{', '.join(self.leg_names[g[0]] for g in group)}: its value must be "
                        "the same in each of their slots"
                    )
        return q

    def check_limits(self, q: npt.ArrayLike, tol: float = 1e-9) -> None:
        """Raise :class:`UnreachablePostureError` naming the first leg/joint out of its limits."""
        q = self.check_q(q)
        low = q < self.q_lower - tol
        high = q > self.q_upper + tol
        bad = low | high
        if np.any(bad):
            idx = np.argwhere(bad)[0]
            leg, j = int(idx[-2]), int(idx[-1])
            value = float(q[tuple(idx)])
            if self.joint_types[leg, j] == SLIDE:
                where = f"{value:.4f} m is outside its workspace [{self.q_lower[leg, j]:.4f}, "
                where += f"{self.q_upper[leg, j]:.4f}] m"
            else:
                where = f"{np.degrees(value):.2f} deg is outside its workspace "
                where += f"[{np.degrees(self.q_lower[leg, j]):.1f}, "
                where += f"{np.degrees(self.q_upper[leg, j]):.1f}] deg"
            raise UnreachablePostureError(
                f"leg {self.leg_names[leg]}: joint {self.joint_names[leg][j]!r} = {where}"
            )

    def __repr__(self) -> str:
        """One line: name, class, legs, joints by role, mass and friction (no arrays)."""
        roles = self.joint_roles
        try:
            mass = f", {self.total_mass:.2f} kg"
        except Exception:  # a repr never raises, even on a half-built vehicle
            mass = ""
        counts = [
            f"{int(np.sum(roles == role))} {role}"
            for role in (POSTURE, STEERING, WHEEL, PASSIVE)
            if np.any(roles == role)
        ]
        return (
            f"<{type(self).__name__} {self.name!r}: {self.n_legs} legs "
            f"({' '.join(self.leg_names)}), joints: {', '.join(counts)}{mass}, friction "
            f"{self.friction:g} ({self.friction_source})>"
        )

    def describe(self) -> dict:
        """A JSON-friendly summary (names, joint counts)."""
        roles = self.joint_roles
        return {
            "name": self.name,
            "backend": self.backend,
            "legs": list(self.leg_names),
            "mass_kg": self.total_mass,
            "joints_total": int(np.sum(roles != INERT)),
            "posture_joints": int(np.sum(roles == POSTURE)),
            "steering_joints": int(np.sum(roles == STEERING)),
            "wheel_joints": int(np.sum(roles == WHEEL)),
            "passive_joints": len(self.passive_groups),
            "slide_joints": int(np.sum(self.joint_types == SLIDE)),
            "friction": float(self.friction),
            "friction_source": self.friction_source,
        }
