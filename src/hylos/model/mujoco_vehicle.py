"""The generic MuJoCo kinematics backend: any MJCF/URDF vehicle as a :class:`Vehicle`.

A :class:`VehicleSpec` says which body of an :class:`mujoco.MjModel` is the platform and, for
each leg, which joints form its chain (root to wheel) and what each one does (posture, steering
or wheel). :class:`MujocoVehicle` then computes :class:`~hylos.model.vehicle.ChainGeometry` with
``mujoco.mj_kinematics`` and ``mujoco.mj_comPos``, reading ``xanchor``/``xaxis`` of the joints,
``xpos``/``xmat`` of the wheel bodies and ``subtree_com``/``body_subtreemass`` of the joints'
bodies. Results are expressed in the platform frame (origin: the platform body's frame origin,
axes: the platform body's axes), whatever the pose of the floating base in ``qpos``.

Conventions a model must follow (checked, :class:`~hylos.errors.ModelFileError` otherwise):

* every leg joint is a hinge or a slide in the subtree of the platform (not on the platform
  itself), and a leg's joints are listed root to tip along one serial chain;
* each leg has exactly one wheel joint (a hinge, the last joint of the chain) and at least one
  posture joint; the wheel body is the body that the wheel joint moves, and its frame origin lies
  on the wheel axis (it is the wheel centre);
* the wheel radius is given, or read from the largest cylinder or sphere geom of the wheel body
  (a cylinder must have its axis along the wheel joint axis).

Legs with fewer joints than the longest leg are padded with *inert* slots: zero axis, anchor and
subtree COM at the wheel centre, zero subtree mass, value fixed at 0 (limits [0, 0]), no speed
limit (inf).

This backend loops over leading batch axes in Python (some 40 us per configuration): it is the
slow, general one; :class:`~hylos.model.hylos_closed_form.HylosClosedForm` is the fast one. A
:class:`MujocoVehicle` owns one ``MjData`` and is not thread-safe.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError, ModelFileError
from hylos.model.mujoco_tree import (  # noqa: F401  (re-exported: the backend's public helpers)
    body_id,
    check_mass_outside_platform,
    is_ancestor,
    joint_id,
    mesh_wheel_radius,
    root_body,
    support_cycle_from_points,
    wheel_geom,
)
from hylos.model.passive_coupling import couplings_from_model
from hylos.model.vehicle import (
    INERT,
    PASSIVE,
    POSTURE,
    STEERING,
    WHEEL,
    ChainGeometry,
    Vehicle,
)

#: friction used when neither the spec nor a wheel geom gives one.
DEFAULT_FRICTION = 0.8
#: MuJoCo's built-in sliding friction: a wheel geom showing it was given no friction.
MUJOCO_DEFAULT_FRICTION = 1.0
#: how far [m] the wheel body's origin may lie from the wheel joint axis.
AXIS_TOLERANCE = 1e-6
_ROLES = (POSTURE, STEERING, WHEEL, PASSIVE)
_JOINT_TYPE_NAMES = {
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
}
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)


#: keyframe names read as the nominal posture, in order (``home``: MuJoCo Menagerie's convention)
NOMINAL_KEYFRAMES = ("nominal", "home")


def nominal_keyframe(model: mujoco.MjModel) -> tuple[int, str]:
    """(id, name) of the keyframe that holds the nominal posture (the first of
    :data:`NOMINAL_KEYFRAMES` in the model), ``(-1, "")`` if none: then ``qpos0``."""
    for name in NOMINAL_KEYFRAMES:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, name)
        if key >= 0:
            return int(key), name
    return -1, ""


@dataclass(frozen=True)
class LegSpec:
    """One wheel-leg chain of a MuJoCo model.

    Attributes
    ----------
    name : str
        Leg name (e.g. "FL"), used in messages and outputs.
    joints : tuple of str
        Joint names, root (platform side) to tip (wheel). A passive joint may appear in
        several legs (a rocker carrying two wheels); no other joint may.
    roles : tuple of str
        One of "posture", "steering", "wheel", "passive" per joint.
    wheel_body : str, optional
        Body moved by the wheel joint; default: that body (checked if given).
    wheel_radius : float, optional
        [m]; default: from the wheel body's cylinder or sphere geom.
    nominal : tuple of float, optional
        Nominal joint values [rad or m]; default: keyframe "nominal" of the model if any, else
        ``qpos0``.
    qdot_max : tuple of (float or None), optional
        Speed limits [rad/s or m/s]; ``None`` entries (or no tuple) fall back to the
        ``ctrlrange`` of a velocity actuator on the joint, else inf.
    """

    name: str
    joints: tuple[str, ...]
    roles: tuple[str, ...]
    wheel_body: str | None = None
    wheel_radius: float | None = None
    nominal: tuple[float, ...] | None = None
    qdot_max: tuple[float | None, ...] | None = None


@dataclass(frozen=True)
class VehicleSpec:
    """How to read a wheel-legged vehicle out of a MuJoCo model.

    Attributes
    ----------
    platform : str
        Name of the platform body; its frame is the platform frame R.
    legs : tuple of LegSpec
        In the order used everywhere (joint arrays, outputs).
    name : str
        Vehicle name.
    support_cycle : tuple of int, optional
        Leg indices counter-clockwise seen from above; default: the convex hull of the wheel
        centres at the nominal posture (legs on hull edges included).
    friction : float, optional
        Wheel-ground friction coefficient; default: the smallest sliding friction of the wheel
        geoms if the model gives one (a value other than MuJoCo's built-in 1.0, or
        ``geom_friction_explicit``), else :data:`DEFAULT_FRICTION`.
    friction_source : str
        What ``friction`` is called in outputs when given ("sidecar" from the loader).
    geom_friction_explicit : bool
        The model file sets geom friction itself (so a wheel friction of 1.0 is meant).
    """

    platform: str
    legs: tuple[LegSpec, ...]
    name: str = "vehicle"
    support_cycle: tuple[int, ...] | None = None
    friction: float | None = None
    friction_source: str = "spec"
    geom_friction_explicit: bool = False


class MujocoVehicle(Vehicle):
    """A :class:`Vehicle` computed by MuJoCo from any model and a :class:`VehicleSpec`.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled model.
    spec : VehicleSpec
        Platform body, legs, optional nominal posture, support cycle and friction.
    xml : str, optional
        The MJCF text of ``model`` (kept for export, see :func:`hylos.model.registry.vehicle_mjcf`).

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    spec : VehicleSpec
    xml : str or None
    platform_body : int
        Body id of the platform.
    wheel_bodies : (n_legs,) int
        Body ids of the wheels.
    joint_ids : (n_legs, n_joints) int
        MuJoCo joint ids (-1 for inert slots).
    qpos_adr, dof_adr : (n_legs, n_joints) int
        Addresses of each slot in ``qpos`` / ``qvel`` (-1 for inert slots).
    free_qpos_adr : int or None
        ``qpos`` address of the free joint of the platform's root body, if it has one.
    """

    backend = "mujoco"

    def __init__(self, model: mujoco.MjModel, spec: VehicleSpec, xml: str | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.spec = spec
        self.xml = xml
        self.name = spec.name
        if not spec.legs:
            raise ModelFileError(f"vehicle {spec.name!r}: the spec has no legs")
        self.platform_body = body_id(model, spec.platform, "platform body")
        if self.platform_body == 0:
            raise ModelFileError("the platform cannot be the world body; name a moving body")
        self.platform_body_name = spec.platform
        leg_names = [leg.name for leg in spec.legs]
        if len(set(leg_names)) != len(leg_names):
            raise ModelFileError(f"leg names must be unique; got {', '.join(leg_names)}")
        self.leg_names = tuple(leg_names)

        n_legs = len(spec.legs)
        # at least 3 slots: the per-leg velocity model (Eq. 21) is a 3-row solve per leg
        n_joints = max(3, max(len(leg.joints) for leg in spec.legs))
        self.joint_ids = np.full((n_legs, n_joints), -1, dtype=int)
        roles = np.full((n_legs, n_joints), INERT, dtype=object)
        names: list[tuple[str, ...]] = []
        seen: dict[int, tuple[str, str]] = {}
        slots_of: dict[int, list[tuple[int, int]]] = {}
        wheel_bodies: list[int] = []
        wheel_slots: list[int] = []
        for i, leg in enumerate(spec.legs):
            ids = self._check_leg(leg, seen)
            for k, jid in enumerate(ids):
                slots_of.setdefault(jid, []).append((i, k))
            self.joint_ids[i, : len(ids)] = ids
            roles[i, : len(ids)] = leg.roles
            pad = [f"{leg.name}_inert{k}" for k in range(n_joints - len(ids))]
            names.append(tuple(leg.joints) + tuple(pad))
            w = leg.roles.index(WHEEL)
            wheel_slots.append(w)
            wheel_bodies.append(int(model.jnt_bodyid[ids[w]]))
        self.joint_names = tuple(names)
        self.joint_roles = roles.astype(str)
        self.shared_slots = tuple(tuple(g) for g in slots_of.values() if len(g) > 1)
        self.wheel_bodies = np.array(wheel_bodies, dtype=int)
        self._wheel_slots = np.array(wheel_slots, dtype=int)
        self._valid = self.joint_ids >= 0
        safe = np.where(self._valid, self.joint_ids, 0)
        self._safe_ids = safe
        self.qpos_adr = np.where(self._valid, model.jnt_qposadr[safe], -1)
        self.dof_adr = np.where(self._valid, model.jnt_dofadr[safe], -1)
        self._joint_bodies = model.jnt_bodyid[safe]
        self._is_slide = self._valid & (model.jnt_type[safe] == _SLIDE)

        root = root_body(model, self.platform_body)
        self.free_qpos_adr: int | None = None
        for j in range(model.njnt):
            if int(model.jnt_bodyid[j]) == root and int(model.jnt_type[j]) == _FREE:
                self.free_qpos_adr = int(model.jnt_qposadr[j])

        self._set_limits()
        self.wheel_radius = np.array(
            [self._wheel_radius(i, leg) for i, leg in enumerate(spec.legs)], dtype=float
        )
        self.q_nominal = self._nominal()
        self._check_nominal()
        self.passive_couplings = couplings_from_model(
            model, self.joint_ids, self.passive_groups, self.q_nominal
        )
        self.friction, self.friction_source = self._friction()
        self.support_cycle = self._support_cycle()
        self.actuated_joints = frozenset(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0]))
            or ""
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        )
        self.has_actuators = model.nu > 0

    # --- construction helpers --------------------------------------------------------------
    def _check_leg(self, leg: LegSpec, seen: dict[int, str]) -> list[int]:
        model = self.model
        where = f"leg {leg.name}"
        if not leg.joints:
            raise ModelFileError(f"{where}: no joints given")
        if len(leg.roles) != len(leg.joints):
            raise ModelFileError(
                f"{where}: {len(leg.joints)} joints but {len(leg.roles)} roles; give one role "
                f"({', '.join(_ROLES)}) per joint"
            )
        for name, role in zip(leg.joints, leg.roles, strict=True):
            if role not in _ROLES:
                raise ModelFileError(
                    f"{where}: joint {name!r} has role {role!r}; roles are {', '.join(_ROLES)}"
                )
        if leg.roles.count(WHEEL) != 1:
            raise ModelFileError(
                f"{where}: needs exactly one wheel joint, found {leg.roles.count(WHEEL)} "
                f"(joints: {', '.join(leg.joints)})"
            )
        if leg.roles[-1] != WHEEL:
            raise ModelFileError(
                f"{where}: the wheel joint must be the last joint of the chain; got roles "
                f"{', '.join(leg.roles)}"
            )
        ids = [joint_id(model, name, leg.name) for name in leg.joints]
        previous = self.platform_body
        for name, role, jid in zip(leg.joints, leg.roles, ids, strict=True):
            if jid in seen:
                other, other_role = seen[jid]
                if other == leg.name:
                    raise ModelFileError(f"{where}: joint {name!r} is listed twice")
                if role != PASSIVE or other_role != PASSIVE:
                    raise ModelFileError(
                        f"{where}: joint {name!r} already belongs to leg {other}; only passive "
                        "joints (role 'passive', e.g. a rocker) may be shared by several legs"
                    )
            seen[jid] = (leg.name, role)
            jtype = int(model.jnt_type[jid])
            if jtype not in (_HINGE, _SLIDE):
                raise ModelFileError(
                    f"{where}: joint {name!r} is a {_JOINT_TYPE_NAMES.get(jtype, jtype)} joint; "
                    "leg joints must be hinges or slides"
                )
            body = int(model.jnt_bodyid[jid])
            if body == self.platform_body or not is_ancestor(model, self.platform_body, body):
                raise ModelFileError(
                    f"{where}: joint {name!r} does not move a body below the platform "
                    f"{self.spec.platform!r}"
                )
            if not is_ancestor(model, previous, body):
                raise ModelFileError(
                    f"{where}: joints must be listed root to tip along one chain, but joint "
                    f"{name!r} is not below the previous joint's body"
                )
            previous = body
        w = ids[-1]
        if int(model.jnt_type[w]) != _HINGE:
            raise ModelFileError(f"{where}: wheel joint {leg.joints[-1]!r} must be a hinge")
        wbody = int(model.jnt_bodyid[w])
        if leg.wheel_body is not None:
            given = body_id(model, leg.wheel_body, f"{where}: wheel body")
            if given != wbody:
                actual = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, wbody)
                raise ModelFileError(
                    f"{where}: wheel joint {leg.joints[-1]!r} moves body {actual!r}, but the "
                    f"wheel body is given as {leg.wheel_body!r}; the wheel body must be the body "
                    "of the wheel joint"
                )
        # the wheel body origin must lie on the wheel axis (joint pos/axis in the body frame)
        pos, axis = model.jnt_pos[w], model.jnt_axis[w]
        off = pos - np.dot(pos, axis) * axis
        if float(np.linalg.norm(off)) > AXIS_TOLERANCE:
            raise ModelFileError(
                f"{where}: the wheel body's origin is {float(np.linalg.norm(off)):.3g} m away "
                f"from the wheel joint axis {leg.joints[-1]!r}; put the wheel body frame at the "
                "wheel centre (joint pos on the axis through the body origin)"
            )
        for key, values in (("nominal", leg.nominal), ("qdot_max", leg.qdot_max)):
            if values is not None and len(values) != len(leg.joints):
                raise ModelFileError(
                    f"{where}: {key} has {len(values)} values for {len(leg.joints)} joints"
                )
        return ids

    def _set_limits(self) -> None:
        model = self.model
        lo = np.where(self._valid, -np.inf, 0.0)
        hi = np.where(self._valid, np.inf, 0.0)
        limited = self._valid & model.jnt_limited[self._safe_ids].astype(bool)
        rng = model.jnt_range[self._safe_ids]
        lo = np.where(limited, rng[..., 0], lo)
        hi = np.where(limited, rng[..., 1], hi)
        self.q_lower, self.q_upper = lo, hi

        speed = np.full(self._valid.shape, np.inf)
        from_actuator = self._actuator_speed_limits()
        for i, leg in enumerate(self.spec.legs):
            for k, jid in enumerate(self.joint_ids[i]):
                if jid < 0:
                    continue
                override = leg.qdot_max[k] if leg.qdot_max is not None else None
                if override is not None:
                    if not override > 0:
                        raise ModelFileError(
                            f"leg {leg.name}: speed limit of {leg.joints[k]!r} is {override}; "
                            "must be > 0 (or omitted)"
                        )
                    speed[i, k] = float(override)
                elif int(jid) in from_actuator:
                    speed[i, k] = from_actuator[int(jid)]
        self.qdot_max = speed

    def _actuator_speed_limits(self) -> dict[int, float]:
        """Joint id -> speed limit from velocity (or intvelocity) actuators' ctrlrange."""
        model = self.model
        out: dict[int, float] = {}
        affine = int(mujoco.mjtBias.mjBIAS_AFFINE)
        fixed = int(mujoco.mjtGain.mjGAIN_FIXED)
        for a in range(model.nu):
            if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
                continue
            if not model.actuator_ctrllimited[a]:
                continue
            gain, bias = model.actuator_gainprm[a], model.actuator_biasprm[a]
            dyn = int(model.actuator_dyntype[a])
            ok_types = (
                int(model.actuator_gaintype[a]) == fixed
                and int(model.actuator_biastype[a]) == affine
            )
            velocity = (
                ok_types
                and dyn == int(mujoco.mjtDyn.mjDYN_NONE)
                and bias[1] == 0.0
                and bias[2] != 0.0
                and np.isclose(gain[0], -bias[2])
            )
            intvelocity = (
                ok_types
                and dyn == int(mujoco.mjtDyn.mjDYN_INTEGRATOR)
                and bias[1] != 0.0
                and np.isclose(gain[0], -bias[1])
            )
            if not (velocity or intvelocity):
                continue
            gear = abs(float(model.actuator_gear[a, 0])) or 1.0
            limit = float(np.max(np.abs(model.actuator_ctrlrange[a]))) / gear
            jid = int(model.actuator_trnid[a, 0])
            if limit > 0:
                out[jid] = min(limit, out.get(jid, np.inf))
        return out

    def _wheel_radius(self, i: int, leg: LegSpec) -> float:
        if leg.wheel_radius is not None:
            r = float(leg.wheel_radius)
            if not (np.isfinite(r) and r > 0):
                raise ModelFileError(f"leg {leg.name}: wheel_radius = {r}; must be > 0 [m]")
            return r
        body = int(self.wheel_bodies[i])
        jid = int(self.joint_ids[i, self._wheel_slots[i]])
        g = wheel_geom(self.model, body, self.model.jnt_axis[jid])
        bname = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        from_mesh = None if g is not None else mesh_wheel_radius(self.model, body, jid)
        if g is None and from_mesh is None:
            raise ModelFileError(
                f"leg {leg.name}: wheel body {bname!r} has no cylinder, sphere or mesh geom to "
                "read the wheel radius from; add one or give wheel_radius in a sidecar"
            )
        r = float(self.model.geom_size[g, 0]) if from_mesh is None else from_mesh[0]
        if not r > 0:
            raise ModelFileError(f"leg {leg.name}: wheel radius of body {bname!r} is {r}; need > 0")
        return r

    def _nominal(self) -> np.ndarray:
        model = self.model
        key, key_name = nominal_keyframe(model)
        qpos = model.key_qpos[key] if key >= 0 else model.qpos0
        q = np.zeros(self._valid.shape)
        for i, leg in enumerate(self.spec.legs):
            n = len(leg.joints)
            if leg.nominal is not None:
                q[i, :n] = np.asarray(leg.nominal, dtype=float)
            else:
                q[i, :n] = qpos[self.qpos_adr[i, :n]]
        if not np.all(np.isfinite(q)):
            raise ModelFileError(f"vehicle {self.name!r}: nominal posture is not finite")
        self._nominal_source = (
            f"keyframe {key_name!r}" if key >= 0 else "the file's zero pose (qpos0)"
        )
        return q

    @property
    def nominal_source(self) -> str:
        """Where :attr:`q_nominal` comes from: ``"sidecar"``, ``"keyframe 'nominal'"``,
        ``"keyframe 'home'"`` or ``"qpos0"`` (``"sidecar and ..."`` when it gives some legs)."""
        given = [leg.nominal is not None for leg in self.spec.legs]
        if all(given):
            return "sidecar"
        return f"sidecar and {self._nominal_source}" if any(given) else self._nominal_source

    def _check_nominal(self) -> None:
        """Raise :class:`ModelFileError` if the nominal posture is outside the joint limits."""
        bad = (self.q_nominal < self.q_lower - 1e-9) | (self.q_nominal > self.q_upper + 1e-9)
        if np.any(bad):
            i, k = (int(v) for v in np.argwhere(bad)[0])
            leg = self.spec.legs[i]
            source = "the spec" if leg.nominal is not None else self._nominal_source
            unit = "m" if self._is_slide[i, k] else "rad"
            raise ModelFileError(
                f"leg {leg.name}: nominal value {self.q_nominal[i, k]:.6g} {unit} of joint "
                f"{self.joint_names[i][k]!r} (from {source}) is outside its range "
                f"[{self.q_lower[i, k]:.6g}, {self.q_upper[i, k]:.6g}] {unit}; give a nominal "
                "posture (sidecar 'nominal' or a keyframe named 'nominal' or 'home') inside the "
                "limits"
            )

    def _friction(self) -> tuple[float, str]:
        """(f_s, source): the spec's, else the wheel geoms' if the model sets one, else 0.8."""
        if self.spec.friction is not None:
            f = float(self.spec.friction)
            if not (np.isfinite(f) and f >= 0):
                raise ModelFileError(f"friction = {f}; must be a finite number >= 0")
            return f, self.spec.friction_source
        values = []
        for i, body in enumerate(self.wheel_bodies):
            g = wheel_geom(self.model, int(body))
            if g is None:
                jid = int(self.joint_ids[i, self._wheel_slots[i]])
                g = (mesh_wheel_radius(self.model, int(body), jid) or (0.0, None))[1]
            if g is not None:
                values.append(float(self.model.geom_friction[g, 0]))
        if values and (self.spec.geom_friction_explicit or min(values) != MUJOCO_DEFAULT_FRICTION):
            if not (np.isfinite(min(values)) and min(values) >= 0):
                raise ModelFileError(f"wheel geom friction {min(values)}; must be finite >= 0")
            return min(values), "model file"
        return DEFAULT_FRICTION, "default"

    def _support_cycle(self) -> tuple[int, ...]:
        n = self.n_legs
        if self.spec.support_cycle is not None:
            cycle = tuple(int(i) for i in self.spec.support_cycle)
            if (
                len(cycle) < 3
                or len(set(cycle)) != len(cycle)
                or not all(0 <= i < n for i in cycle)
            ):
                raise ModelFileError(
                    f"support_cycle {cycle}: need at least 3 distinct leg indices in [0, {n})"
                )
            return cycle
        centres = self.chain(self.q_nominal).wheel_center
        return support_cycle_from_points(centres[:, :2])

    # --- kinematics ------------------------------------------------------------------------
    def qpos(self, q: npt.ArrayLike) -> np.ndarray:
        """Full MuJoCo ``qpos`` (nq,) for one configuration q (n_legs, n_joints).

        Joints not in any leg keep ``qpos0``; the platform's free joint (if any) is put at the
        identity pose at the world origin, so world coordinates are platform coordinates.
        """
        q = self.check_q(q)
        if q.ndim != 2:
            raise InvalidParameterError(
                f"qpos() takes one configuration of shape {self._valid.shape}; got {q.shape}"
            )
        return self._qpos(q)

    def _qpos(self, q: np.ndarray) -> np.ndarray:
        qpos = self.model.qpos0.copy()
        if self.free_qpos_adr is not None:
            a = self.free_qpos_adr
            qpos[a : a + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        qpos[self.qpos_adr[self._valid]] = q[self._valid]
        return qpos

    def forward(self, q: npt.ArrayLike) -> mujoco.MjData:
        """Set ``self.data`` to configuration q (one config) and run kinematics + COM."""
        self.data.qpos[:] = self.qpos(q)
        return self._forward()

    def _forward(self) -> mujoco.MjData:
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        return self.data

    def _chain_constants(self):
        """What :meth:`chain` needs of the model at every call, computed once: the qpos of
        :meth:`_qpos` before the legs' joints are set, the legs' qpos addresses, the wheel
        joints' ids and the joints' subtree masses (an interpreted run calls :meth:`chain`
        ~10,000 times, one configuration each)."""
        consts = self.__dict__.get("_chain_consts")
        if consts is None:
            qpos0 = self.model.qpos0.copy()
            if self.free_qpos_adr is not None:
                a = self.free_qpos_adr
                qpos0[a : a + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
            n_legs = self._valid.shape[0]
            consts = self._chain_consts = (
                qpos0,
                self.qpos_adr[self._valid],
                self.joint_ids[np.arange(n_legs), self._wheel_slots],
                np.where(self._valid, self.model.body_subtreemass[self._joint_bodies], 0.0),
            )
        return consts

    def chain(self, q: npt.ArrayLike) -> ChainGeometry:
        """Forward kinematics by MuJoCo, in platform coordinates (loops over batch axes)."""
        q = self.check_q(q)
        batch = q.shape[:-2]
        n_legs, n_joints = self._valid.shape
        flat = q.reshape((-1, n_legs, n_joints))
        count = flat.shape[0]
        center = np.empty((count, n_legs, 3))
        sigma = np.empty((count, n_legs, 3))
        rot = np.empty((count, n_legs, 3, 3))
        axis = np.empty((count, n_legs, n_joints, 3))
        anchor = np.empty((count, n_legs, n_joints, 3))
        sub_com = np.empty((count, n_legs, n_joints, 3))
        com = np.empty((count, 3))
        d = self.data
        pb = self.platform_body
        qpos0, adr, wheel_jids, sub_mass = self._chain_constants()
        valid = self._valid[..., None]
        for n in range(count):
            qpos = qpos0.copy()  # self._qpos(flat[n]) with its constants kept
            qpos[adr] = flat[n][self._valid]
            d.qpos[:] = qpos
            self._forward()
            r_p = d.xmat[pb].reshape(3, 3)
            x_p = d.xpos[pb]
            c = (d.xpos[self.wheel_bodies] - x_p) @ r_p
            center[n] = c
            sigma[n] = d.xaxis[wheel_jids] @ r_p
            rot[n] = r_p.T @ d.xmat[self.wheel_bodies].reshape(n_legs, 3, 3)
            axis[n] = np.where(valid, d.xaxis[self._safe_ids] @ r_p, 0.0)
            anchor[n] = np.where(valid, (d.xanchor[self._safe_ids] - x_p) @ r_p, c[:, None, :])
            sub_com[n] = np.where(
                valid, (d.subtree_com[self._joint_bodies] - x_p) @ r_p, c[:, None, :]
            )
            com[n] = (d.subtree_com[pb] - x_p) @ r_p
        return ChainGeometry(
            wheel_center=center.reshape(batch + (n_legs, 3)),
            wheel_axis=sigma.reshape(batch + (n_legs, 3)),
            wheel_rotation=rot.reshape(batch + (n_legs, 3, 3)),
            joint_axis=axis.reshape(batch + (n_legs, n_joints, 3)),
            joint_anchor=anchor.reshape(batch + (n_legs, n_joints, 3)),
            joint_is_slide=self._is_slide.copy(),
            subtree_com=sub_com.reshape(batch + (n_legs, n_joints, 3)),
            subtree_mass=sub_mass.copy(),
            com=com.reshape(batch + (3,)),
            mass=float(self.model.body_subtreemass[pb]),
        )
