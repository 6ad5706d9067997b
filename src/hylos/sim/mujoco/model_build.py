"""Building the simulation model: the vehicle's MJCF on the terrain with actuators, wheel
collision geoms, contact and log sensors, tyres and faults compiled into one ``MjModel``, and
where each vehicle joint, wheel and sensor lives in it (:class:`ModelMap`)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hylos.errors import InvalidParameterError, SimulationError
from hylos.model.vehicle import INERT, POSTURE, STEERING, WHEEL, Vehicle
from hylos.sim.mujoco.actuators import (
    ActuatorChoice,
    add_wheel_motors,
    choose_actuators,
    is_builtin_model,
)
from hylos.sim.mujoco.config import FaultConfig
from hylos.sim.mujoco.scenery import add_scenery, set_clip_planes
from hylos.sim.mujoco.settings import (
    ActuatorSettings,
    ContactSettings,
    TyreSettings,
    apply_actuator_settings,
    apply_contact_settings,
)
from hylos.sim.mujoco.terrain import add_terrain
from hylos.terrain.base import Terrain

#: the roles of the joints the engine drives (every other non-inert joint is passive: free)
DRIVEN = (POSTURE, STEERING, WHEEL)
#: the platform body of vehicles that do not name one (the MJCF of hylos.model.mjcf_hylos)
DEFAULT_PLATFORM_BODY = "platform"


def platform_body_name(vehicle: Vehicle) -> str:
    """The MJCF body whose frame is the vehicle's platform frame: the one the loader found
    (``MujocoVehicle.spec.platform``, e.g. a URDF's ``base_link``, REP-105), else
    :data:`DEFAULT_PLATFORM_BODY` (the body of :func:`hylos.model.mjcf_hylos.hylos_mjcf`)."""
    for attr in ("platform_body_name", "platform_name"):
        name = getattr(vehicle, attr, None)
        if isinstance(name, str) and name:
            return name
    name = getattr(getattr(vehicle, "spec", None), "platform", None)
    return name if isinstance(name, str) and name else DEFAULT_PLATFORM_BODY


def friction_statement(vehicle: Vehicle) -> tuple[float, str]:
    """(friction coefficient, where it comes from) of the wheels on the ground, as the engines
    use it (``vehicle.friction``); the source from the vehicle's ``friction_source`` when it
    says, else from how it was built."""
    mu = float(vehicle.friction)
    said = getattr(vehicle, "friction_source", None)
    if isinstance(said, str) and said:
        return mu, said
    spec = getattr(vehicle, "spec", None)
    if spec is None:
        return mu, "vehicle parameters"
    if getattr(spec, "friction", None) is not None:
        return mu, "sidecar"
    return mu, "the model file's wheel geoms (MuJoCo's default 1 where the file gives none)"


@dataclass(frozen=True)
class ModelMap:
    """Where the vehicle lives in the compiled model (ids and addresses; -1 for inert slots)."""

    platform_body: int
    root_body: int
    free_qpos: int
    free_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuator: np.ndarray
    wheel_bodies: np.ndarray
    wheel_geoms: np.ndarray
    force_sensor_adr: np.ndarray
    terrain_geom: int
    #: sensordata addresses of the log's kinematics (``LOG_SENSORS``): per wheel body its
    #: origin (3) and frame axes (9, x then y then z axis = the columns of ``xmat``); the
    #: platform's frame axes (9); the whole vehicle's centre of mass (3), all in world
    wheel_pos_adr: np.ndarray
    wheel_axes_adr: np.ndarray
    platform_axes_adr: int
    com_adr: int
    #: sensordata address of the platform body's origin (world) [m]
    platform_pos_adr: int = -1
    #: name of the platform body (:func:`platform_body_name`)
    platform_name: str = DEFAULT_PLATFORM_BODY
    #: which actuator drives each joint (:mod:`hylos.sim.mujoco.actuators`)
    actuators: ActuatorChoice | None = None
    #: sensordata address, per wheel body, of its origin's linear velocity (3) followed by its
    #: angular velocity (3), world [m/s, rad/s] (the wheel slip of the log)
    wheel_vel_adr: np.ndarray | None = None
    #: the model file's own colliding world geoms (its floor) that the terrain replaced
    replaced_world_geoms: tuple[str, ...] = ()


_AXIS_SENSORS = (
    ("xaxis", mujoco.mjtSensor.mjSENS_FRAMEXAXIS),
    ("yaxis", mujoco.mjtSensor.mjSENS_FRAMEYAXIS),
    ("zaxis", mujoco.mjtSensor.mjSENS_FRAMEZAXIS),
)


def _add_frame_sensors(spec: mujoco.MjSpec, prefix: str, body: str, *, position: bool) -> None:
    """Sensors copying a body frame's origin (``xpos``, if ``position``) and axes (the columns
    of ``xmat``) into sensordata, in world: MuJoCo computes them in the same forward pass as
    the contact-force sensors, so a logged sensordata row carries the kinematics of its own
    instant (the run loop logs whole rows, see :meth:`MujocoSimulation.run`)."""
    xbody = mujoco.mjtObj.mjOBJ_XBODY  # the body frame (mjOBJ_BODY would be the inertial frame)
    if position:
        spec.add_sensor(
            name=f"{prefix}_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=xbody, objname=body
        )
    for suffix, kind in _AXIS_SENSORS:
        spec.add_sensor(name=f"{prefix}_{suffix}", type=kind, objtype=xbody, objname=body)


def _add_log_sensors(spec: mujoco.MjSpec, vehicle: Vehicle, wheel_bodies: list[str]) -> None:
    xbody = mujoco.mjtObj.mjOBJ_XBODY
    for leg, body in zip(vehicle.leg_names, wheel_bodies, strict=True):
        _add_frame_sensors(spec, f"{leg}_wheel_log", body, position=True)
        for suffix, kind in (
            ("linvel", mujoco.mjtSensor.mjSENS_FRAMELINVEL),
            ("angvel", mujoco.mjtSensor.mjSENS_FRAMEANGVEL),
        ):
            spec.add_sensor(
                name=f"{leg}_wheel_log_{suffix}", type=kind, objtype=xbody, objname=body
            )


def _root_body_name(spec: mujoco.MjSpec, body: str) -> str:
    """The name of the top body (child of the world) above ``body``."""
    b = spec.body(body)
    while b.parent is not None and b.parent.name != "world":
        b = b.parent
    if not b.name:
        b.name = "vehicle_root"
    return b.name


def _ground_only_collisions(spec: mujoco.MjSpec, root: str) -> None:
    """The vehicle's colliding geoms touch the ground but not each other (``contype = 1,
    conaffinity = 0``; the terrain has both 1), as in the kinetostatic model: a URDF's geoms
    all collide with each other in MuJoCo, and a wheel then pushes on its own leg."""
    for g in spec.geoms:
        if not (g.contype or g.conaffinity):
            continue
        b = g.parent
        while b is not None and b.name != root and b.name != "world":
            b = b.parent
        if b is not None and b.name == root:
            g.contype, g.conaffinity = 1, 0


def _remove_world_geoms(spec: mujoco.MjSpec) -> tuple[str, ...]:
    """Delete the colliding geoms fixed to the world body (a file's own floor, e.g. a MuJoCo
    Menagerie ``floor`` plane; the generated Hylos MJCF's ``ground``): the scenario's terrain
    is the only ground. Returns their names (``<type>`` for an unnamed geom). Geoms of static
    child bodies (obstacles) are kept."""
    removed = []
    for g in list(spec.worldbody.geoms):
        if g.contype or g.conaffinity:
            removed.append(g.name or f"<{mujoco.mjtGeom(g.type).name.removeprefix('mjGEOM_')}>")
            spec.delete(g)
    return tuple(removed)


def _collision_wheel_geoms(spec: mujoco.MjSpec, body_name: str) -> list:
    body = spec.body(body_name)
    return [g for g in body.geoms if g.contype or g.conaffinity]


def build_simulation_model(
    vehicle: Vehicle,
    xml: str,
    terrain: Terrain,
    *,
    platform_body: str | None = None,
    contact: ContactSettings | None = None,
    actuators: ActuatorSettings | None = None,
    wheel_collision: str = "sphere",
    faults: FaultConfig | None = None,
    tyre: TyreSettings | None = None,
    actuator_source: str = "auto",
    wheel_torque_limit: float | None = None,
) -> tuple[mujoco.MjModel, ModelMap, mujoco.MjSpec]:
    """Compile the vehicle on the terrain with its actuators, sensors and settings.

    ``vehicle`` gives the joint names and roles, wheel radii and speed limits; ``xml`` is its
    MJCF (joint names as in ``vehicle.joint_names``); ``platform_body`` defaults to the
    vehicle's (:func:`platform_body_name`); ``actuator_source`` chooses the model's own
    actuators or the tuned servos (:mod:`hylos.sim.mujoco.actuators`). Returns (model, map,
    spec).
    """
    faults = faults if faults is not None else FaultConfig()
    if platform_body is None:
        platform_body = platform_body_name(vehicle)
    spec = mujoco.MjSpec.from_string(xml)
    if spec.body(platform_body) is None:
        bodies = sorted(b.name for b in spec.bodies if b.name and b.name != "world")
        raise InvalidParameterError(
            f"platform body {platform_body!r} is not in the model of {vehicle.name!r}; its "
            f"bodies are: {', '.join(bodies[:40])}"
        )
    _ground_only_collisions(spec, _root_body_name(spec, platform_body))
    friction = float(vehicle.friction)
    replaced = _remove_world_geoms(spec)
    add_terrain(spec, terrain, friction=friction, replace_ground=None)
    add_scenery(spec)  # sky, checker ground, sun (pictures only, hylos.sim.mujoco.scenery)
    names = vehicle.joint_names
    roles = vehicle.joint_roles
    joints = {j.name for j in spec.joints}
    pairs, limits, passive = [], {}, []
    for i in range(vehicle.n_legs):
        for j in range(vehicle.n_joints):
            if roles[i, j] == INERT:
                continue
            if names[i][j] not in joints:
                raise InvalidParameterError(
                    f"joint {names[i][j]!r} of {vehicle.name!r} is not in the MJCF; its "
                    f"joints are: {', '.join(sorted(joints))}"
                )
            if roles[i, j] in DRIVEN:
                pairs.append((names[i][j], str(roles[i, j])))
                limits[names[i][j]] = float(vehicle.qdot_max[i, j])
            elif names[i][j] not in passive:  # a passive joint may be shared by legs
                passive.append(names[i][j])
    torque = wheel_torque_limit is not None
    choice = choose_actuators(spec, pairs, passive, xml, actuator_source, torque_wheels=torque)
    tuned = set(choice.tuned)
    apply_actuator_settings(spec, [p for p in pairs if p[0] in tuned], limits, actuators)
    if torque:
        add_wheel_motors(spec, [n for n in choice.motors if n in tuned], wheel_torque_limit)
    # wheels: collision geom and contact sensor
    wheel_joint = {i: names[i][int(np.argmax(roles[i] == WHEEL))] for i in range(vehicle.n_legs)}
    body_of = {}
    for b in spec.bodies:
        for jt in b.joints:
            body_of[jt.name] = b.name
    wheel_geom_names = []
    for i in range(vehicle.n_legs):
        bname = body_of[wheel_joint[i]]
        geoms = _collision_wheel_geoms(spec, bname)
        if wheel_collision == "sphere":
            for g in geoms:
                g.contype = 0
                g.conaffinity = 0
            gname = f"{vehicle.leg_names[i]}_wheel_contact"
            spec.body(bname).add_geom(
                name=gname,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[float(vehicle.wheel_radius[i]), 0, 0],
                contype=1,
                conaffinity=0,
                group=3,
                rgba=[0, 0, 0, 0],
                friction=[friction, 0.005, 0.0001],
                mass=0.0,
            )
        else:
            if not geoms:
                raise InvalidParameterError(
                    f"wheel body {bname!r} has no colliding geom; use wheel_collision='sphere'"
                )
            gname = geoms[0].name
            if not gname:
                gname = geoms[0].name = f"{vehicle.leg_names[i]}_wheel_contact"
        wheel_geom_names.append(gname)
        spec.add_sensor(
            name=f"{vehicle.leg_names[i]}_contact_force",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=gname,
            intprm=[3, 3, 1],  # data found|force, reduce netforce, num 1
        )
    _add_log_sensors(spec, vehicle, [body_of[wheel_joint[i]] for i in range(vehicle.n_legs)])
    _add_frame_sensors(spec, "platform_log", platform_body, position=True)
    root_name = _root_body_name(spec, platform_body)
    spec.add_sensor(
        name="vehicle_com_log",
        type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname=root_name,
    )
    if faults.payload_mass > 0:
        # the inertial frame is given explicitly at the body origin: MjSpec's ipos defaults to
        # "undefined" (NaN), which the compiler replaces by the body's pos, i.e. the mass would
        # sit at twice the offset from the platform origin
        spec.body(platform_body).add_body(
            name="payload",
            pos=list(faults.payload_offset),
            ipos=[0.0, 0.0, 0.0],
            iquat=[1.0, 0.0, 0.0, 0.0],
            mass=float(faults.payload_mass),
            inertia=[1e-5, 1e-5, 1e-5],
            explicitinertial=True,
        )
    apply_contact_settings(spec, contact)
    if tyre is not None:
        # explicit wheel-terrain pairs carry the tyre (TyreSettings); the wheel geoms leave
        # the dynamic collisions so that each wheel has exactly one contact model
        cs = contact if contact is not None else ContactSettings()
        wheel_set = set(wheel_geom_names)
        for g in spec.geoms:
            if g.name in wheel_set:
                g.contype = 0
                g.conaffinity = 0
        for gname in wheel_geom_names:
            spec.add_pair(
                name=f"{gname}_tyre",
                geomname1=gname,
                geomname2="terrain",
                condim=cs.condim,
                friction=[friction, friction, 0.005, 0.0001, 0.0001],
                solref=[-1.0, -1.0],  # set from the compiled inverse weights below
                solimp=list(tyre.solimp()),
                solreffriction=list(cs.solref),
            )
    try:
        model = spec.compile()
    except ValueError as exc:
        raise SimulationError(f"MuJoCo could not compile the simulation model: {exc}") from None
    set_clip_planes(model)  # near / far clip in metres, not in units of the terrain's extent

    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    pb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, platform_body)  # checked above
    root = int(model.body_rootid[pb])
    free = [j for j in range(model.njnt) if model.jnt_bodyid[j] == root]
    if not free or model.jnt_type[free[0]] != mujoco.mjtJoint.mjJNT_FREE:
        raise InvalidParameterError(
            f"the root body of {platform_body!r} has no free joint; the dynamic engine needs a "
            "floating base"
        )
    shape = roles.shape
    qadr = np.full(shape, -1)
    dadr = np.full(shape, -1)
    act = np.full(shape, -1)
    act_of_joint = {
        int(model.actuator_trnid[a, 0]): a
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
    }
    for i in range(shape[0]):
        for j in range(shape[1]):
            if roles[i, j] != INERT:  # driven and passive joints (these have no actuator)
                k = jid(names[i][j])
                qadr[i, j] = model.jnt_qposadr[k]
                dadr[i, j] = model.jnt_dofadr[k]
                act[i, j] = act_of_joint.get(k, -1) if roles[i, j] in DRIVEN else -1
    wb = np.array([model.jnt_bodyid[jid(wheel_joint[i])] for i in range(vehicle.n_legs)], dtype=int)
    wg = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in wheel_geom_names])
    sadr = np.array(
        [
            model.sensor_adr[
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{leg}_contact_force")
            ]
            for leg in vehicle.leg_names
        ]
    )
    tg = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")

    def sadr_of(name: str) -> int:
        return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

    wheel_pos_adr = np.array([sadr_of(f"{leg}_wheel_log_pos") for leg in vehicle.leg_names])
    wheel_axes_adr = np.array([sadr_of(f"{leg}_wheel_log_xaxis") for leg in vehicle.leg_names])
    platform_axes_adr = sadr_of("platform_log_xaxis")
    wheel_vel_adr = np.array([sadr_of(f"{leg}_wheel_log_linvel") for leg in vehicle.leg_names])
    for leg, a in zip(vehicle.leg_names, wheel_vel_adr, strict=True):
        assert sadr_of(f"{leg}_wheel_log_angvel") == a + 3
    for leg in list(vehicle.leg_names) + [None]:
        base = "platform_log" if leg is None else f"{leg}_wheel_log"
        a = sadr_of(f"{base}_xaxis")
        assert sadr_of(f"{base}_yaxis") == a + 3 and sadr_of(f"{base}_zaxis") == a + 6
    if tyre is not None:
        quarter = float(np.sum(model.body_mass)) / vehicle.n_legs
        tyre.check_honoured(quarter, float(np.min(vehicle.wheel_radius)), model.opt.timestep)
        for i, gname in enumerate(wheel_geom_names):
            pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, f"{gname}_tyre")
            model.pair_solref[pid] = tyre.solref(float(model.body_invweight0[wb[i], 0]), quarter)
    mapping = ModelMap(
        platform_body=pb,
        root_body=root,
        free_qpos=int(model.jnt_qposadr[free[0]]),
        free_dof=int(model.jnt_dofadr[free[0]]),
        joint_qpos=qadr,
        joint_dof=dadr,
        actuator=act,
        wheel_bodies=wb,
        wheel_geoms=wg,
        force_sensor_adr=sadr,
        terrain_geom=tg,
        wheel_pos_adr=wheel_pos_adr,
        wheel_axes_adr=wheel_axes_adr,
        platform_axes_adr=platform_axes_adr,
        com_adr=sadr_of("vehicle_com_log"),
        platform_pos_adr=sadr_of("platform_log_pos"),
        platform_name=platform_body,
        actuators=choice,
        wheel_vel_adr=wheel_vel_adr,
        replaced_world_geoms=() if is_builtin_model(xml) else replaced,
    )
    return model, mapping, spec
