"""Load any wheel-legged vehicle from an MJCF (.xml) or URDF (.urdf) file.

The file says the geometry and masses; hylos also needs to know which body is the platform and
which joints form each wheel-leg, with their roles. Two ways (``docs/vehicle-files.md``):

1. **A sidecar TOML** next to the model, ``<stem>.hylos.toml`` (``rover.xml`` ->
   ``rover.hylos.toml``), or passed explicitly::

       name = "rover"                 # optional, default: the model name or the file stem
       platform = "base"              # optional, default: naming rule below
       friction = 0.8                 # optional, default: the wheel geoms' sliding friction
       support_cycle = ["FL", "RL", "RR", "FR"]   # optional, default: convex hull at nominal

       [[legs]]                       # optional, default: naming rules below; in leg order
       name = "FL"
       joints = ["FL_hip", "FL_knee", "FL_wheel"]  # root to wheel
       roles = ["posture", "posture", "wheel"]     # optional: from the joint-name suffixes
       wheel_body = "FL_wheel"        # optional: the wheel joint's body (checked if given)
       wheel_radius = 0.05            # optional [m]: from the wheel body's cylinder/sphere geom
       nominal = [0.0, -1.5708, 0.0]  # optional [rad or m]: keyframe nominal/home, else qpos0
       speed_limits = [0.6, 0.6, 30]  # optional [rad/s or m/s]: URDF, actuators, else inf

2. **Naming rules** when there is no sidecar (or it has no ``[[legs]]``): the platform is the
   body named ``platform``, else ``base_link`` (ROS REP-105: ``base_footprint`` -> ``base_link``),
   else the only top-level body; every hinge or slide below the platform is a leg joint whose
   name gives its leg and role (:mod:`hylos.model.naming`: ``FL_hip``, ``fl_wheel_joint``,
   ``front_left_steer_joint``, ``left_rear_lift_joint`` ...; legs in the order their first
   joint appears in the model; ``*wheel*`` wheel, ``*steer*`` steering, else posture).

If the platform's top-level body has no joint, a free joint named ``root`` is added to it (a
URDF never has one), so the model can also be simulated. URDF files are compiled with
``fusestatic`` off (bodies joined by fixed joints are kept, so their names stay usable) and the
``<limit velocity>`` of URDF joints become speed limits unless the sidecar gives them.

Friction: the sidecar's ``friction``, else the wheel geoms' (MJCF files that set it) or a URDF's
Gazebo ``<mu1>``/``<mu2>`` of its wheel links (MuJoCo reads no friction from URDF), else the
documented default 0.8; the vehicle says which (``friction_source``: "sidecar", "model file",
"model file: <gazebo> mu1/mu2", "default"). Mesh and texture files are made absolute, ROS
``package://`` URIs resolved (:func:`_resolve_files`).

Any problem (missing file, text that is not UTF-8, malformed XML/URDF/TOML, NaN or inf in the
model, equality constraints other than a differential (closed loops), unknown body or joint, a
leg without a wheel joint, a non-positive wheel radius, a nominal posture outside the limits
...) raises
:class:`~hylos.errors.ModelFileError`, one line saying what was wrong and where.
"""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from hylos.errors import ModelFileError
from hylos.model.file_checks import (
    check_finite,
    check_no_closed_loops,
    check_text_numbers,
    read_utf8,
    urdf_gazebo_friction,
    urdf_speed_limits,
)
from hylos.model.mujoco_vehicle import (
    LegSpec,
    MujocoVehicle,
    VehicleSpec,
    check_mass_outside_platform,
    is_ancestor,
)
from hylos.model.naming import leg_and_role, role_from_name, sidecar_example
from hylos.model.sidecar_joints import JOINT_TABLES, apply_joint_tables
from hylos.model.vehicle import PASSIVE, STEERING, WHEEL

MJCF_SUFFIXES = (".xml", ".mjcf")
URDF_SUFFIXES = (".urdf",)
SIDECAR_SUFFIX = ".hylos.toml"
_TOP_KEYS = {"name", "platform", "friction", "support_cycle", "legs", *JOINT_TABLES}
_LEG_KEYS = {"name", "joints", "roles", "wheel_body", "wheel_radius", "nominal", "speed_limits"}
_ROLE_ALIASES = {
    "posture": "posture",
    "steering": STEERING,
    "steer": STEERING,
    "wheel": WHEEL,
    "passive": PASSIVE,
}
#: REP-105: the robot's body frame (``base_footprint`` is its projection on the ground).
REP105_PLATFORM = "base_link"
__all__ = ["load_vehicle_file", "role_from_name", "sidecar_path"]


def sidecar_path(model_path: str | Path) -> Path:
    """The default sidecar of a model file: ``<stem>.hylos.toml`` in the same folder."""
    p = Path(model_path)
    return p.with_name(p.stem + SIDECAR_SUFFIX)


def _read_spec(path: Path) -> tuple[mujoco.MjSpec, str, bool]:
    """Parse the model file into an MjSpec; return it, its kind ("mjcf" or "urdf") and whether
    a file it names (mesh, texture, heightfield) was made absolute (:func:`_resolve_files`)."""
    if not path.is_file():
        raise ModelFileError(
            f"model file {str(path)!r} does not exist (expected an MJCF .xml or URDF .urdf file)"
        )
    suffix = path.suffix.lower()
    if suffix in MJCF_SUFFIXES:
        kind = "mjcf"
    elif suffix in URDF_SUFFIXES:
        kind = "urdf"
    else:
        raise ModelFileError(
            f"model file {str(path)!r}: unknown extension {path.suffix!r}; expected .xml (MJCF) "
            "or .urdf (URDF)"
        )
    text = read_utf8(path, "model file")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelFileError(f"{path}: malformed XML ({exc})") from None
    check_text_numbers(root, path)
    if kind == "urdf":
        _refuse_xacro(root, path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError (or RuntimeError)
        raise ModelFileError(f"{path}: not a valid {kind.upper()} model: {exc}".strip()) from None
    if kind == "urdf":
        spec.compiler.fusestatic = False
    return spec, kind, _resolve_files(spec, path)


XACRO_NAMESPACE = "{http://www.ros.org/wiki/xacro}"


def _refuse_xacro(root, path: Path) -> None:
    """A URDF still holding xacro macros (``<xacro:...>`` elements or ``${...}`` values) would
    load as a robot without the parts the macros make: refuse it, saying how to expand it."""
    for element in root.iter():
        tag = element.tag if isinstance(element.tag, str) else ""
        unexpanded = tag.startswith(XACRO_NAMESPACE) or tag.startswith("xacro:")
        unexpanded = unexpanded or any("${" in v for v in element.attrib.values())
        if unexpanded:
            local = tag.removeprefix(XACRO_NAMESPACE).removeprefix("xacro:")
            what = f"<xacro:{local}>" if local != tag else f"<{tag}> with a ${{...}} value"
            raise ModelFileError(
                f"{path}: unexpanded xacro ({what}); expand it to a plain URDF first "
                f"(ROS 2: `xacro {path.name} > expanded.urdf`, ROS 1: `rosrun xacro xacro ...`)"
            )


def _package_roots(path: Path) -> list[Path]:
    """Where a ROS package may be: ROS_PACKAGE_PATH's folders, AMENT_PREFIX_PATH's share/,
    then the model file's folder and its ancestors (a description package's urdf/ folder)."""
    import os

    roots = [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    roots += [Path(d) / "share" for d in prefixes if d]
    return roots + list(path.resolve().parents)


def _resolve_files(spec: mujoco.MjSpec, path: Path) -> bool:
    """The files a model names made absolute (True if any was): ``package://PKG/rest`` (ROS)
    found as ``ROOT/PKG/rest`` or as ``rest`` in a folder named PKG among
    :func:`_package_roots`; relative names against the model's folder (and its ``meshdir`` or
    ``texturedir``), so that the model compiles from any working directory and from its saved
    XML. :class:`ModelFileError` naming the mesh and where it was looked for when a package is
    not found."""
    base = path.resolve().parent
    changed = False
    folders = [
        (spec.meshes, Path(spec.compiler.meshdir or "")),
        (spec.hfields, Path(spec.compiler.meshdir or "")),
        (spec.textures, Path(spec.compiler.texturedir or "")),
    ]
    for item, subdir in ((item, sub) for items, sub in folders for item in items):
        name = item.file
        if not name:
            continue
        if name.startswith("package://"):
            package, _, rest = name[len("package://") :].partition("/")
            roots = _package_roots(path)
            folders_found = [r / package for r in roots if (r / package).is_dir()]
            folders_found += [r for r in roots if r.name == package and r.is_dir()]
            hit = next((f / rest for f in folders_found if (f / rest).is_file()), None)
            if hit is None and folders_found:
                raise ModelFileError(
                    f"{path}: {name!r} (of {item.name!r}): the ROS package {package!r} is "
                    f"{folders_found[0]}, which has no file {rest!r}"
                )
            if hit is None:
                raise ModelFileError(
                    f"{path}: {name!r} (of {item.name!r}): the ROS package {package!r} was "
                    "not found (looked in ROS_PACKAGE_PATH, AMENT_PREFIX_PATH/share and the "
                    "folders above the model file); set ROS_PACKAGE_PATH to the folder holding "
                    "the package, or write the path relative to the model file"
                )
            item.file, changed = str(hit), True
        elif not Path(name).is_absolute():
            for candidate in (base / subdir / name, base / name):
                if candidate.is_file():
                    item.file, changed = str(candidate), True
                    break
    return changed


def _read_sidecar(path: Path) -> dict:
    if not path.is_file():
        raise ModelFileError(f"sidecar file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(read_utf8(path, "sidecar"))
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"sidecar {path}: not valid TOML ({exc})") from None
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ModelFileError(
            f"sidecar {path}: unknown key(s) {', '.join(sorted(unknown))}; allowed keys are "
            f"{', '.join(sorted(_TOP_KEYS))}"
        )
    return data


def _spec_body_names(spec: mujoco.MjSpec) -> list[str]:
    return [b.name for b in spec.bodies if b.name and b.name != "world"]


def _platform_name(spec: mujoco.MjSpec, given: str | None, source: str) -> str:
    """The platform body: as given, else "platform", else "base_link", else the only top body."""
    names = _spec_body_names(spec)
    if given is not None:
        if not isinstance(given, str) or spec.body(given) is None:
            raise ModelFileError(
                f"{source}: platform body {given!r} not found; bodies are: {', '.join(names)}"
            )
        return given
    if spec.body("platform") is not None:
        return "platform"
    if spec.body(REP105_PLATFORM) is not None:
        return REP105_PLATFORM
    top = [b for b in spec.worldbody.bodies]
    if len(top) == 1 and top[0].name:
        return top[0].name
    raise ModelFileError(
        f"{source}: cannot tell which body is the platform: there is no body named 'platform' "
        f"nor 'base_link', and {len(top)} top-level bodies "
        f"({', '.join(b.name or '?' for b in top)}); name it 'platform' or 'base_link', or give "
        'platform = "<body>" in a sidecar'
    )


def _ensure_free_joint(spec: mujoco.MjSpec, platform: str) -> bool:
    """Add a free joint "root" to the platform's top-level body if it has no joint at all."""
    body = spec.body(platform)
    while body.parent is not None and body.parent.name != "world":
        body = body.parent
    if len(body.joints) > 0:
        return False
    existing = {j.name for j in spec.joints}
    name = "root" if "root" not in existing else "hylos_root"
    keys = [(key, np.array(key.qpos), np.array(key.qvel)) for key in spec.keys]
    sizes = _state_sizes(spec) if keys else None
    body.add_freejoint(name=name)
    if sizes is not None:
        _keyframes_with_free_joint(spec, keys, sizes, name, body)
    return True


def _state_sizes(spec: mujoco.MjSpec) -> tuple[int, int] | None:
    """(nq, nv) of the model as written, or None if it does not compile (reported later)."""
    try:
        model = spec.compile()
    except Exception:
        return None
    return model.nq, model.nv


def _keyframes_with_free_joint(spec, keys, sizes, joint: str, body) -> None:
    """Keyframes written for the file without a floating base (``nq`` values) get the added free
    joint's values inserted where MuJoCo puts them: the body's own position and orientation
    (qpos) and zero velocity (qvel). MuJoCo would instead pad the end with zeros, shifting every
    joint value by seven (the nominal posture read from the wrong joints)."""
    model = spec.compile()
    adr_q = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])
    adr_v = int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])
    nq, nv = sizes
    pose = np.concatenate([np.asarray(body.pos, dtype=float), np.asarray(body.quat, dtype=float)])
    for key, qpos, qvel in keys:
        if qpos.size == nq:
            key.qpos = np.concatenate([qpos[:adr_q], pose, qpos[adr_q:]])
        if qvel.size == nv:
            key.qvel = np.concatenate([qvel[:adr_v], np.zeros(6), qvel[adr_v:]])


def _legs_by_naming_rules(
    model: mujoco.MjModel, platform: int, source: str, sidecar: str
) -> list[LegSpec]:
    """Legs and roles from the joint names (:mod:`hylos.model.naming`)."""
    hinge_or_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    groups: dict[str, list[tuple[str, str]]] = {}
    all_joints = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
        for j in range(model.njnt)
        if is_ancestor(model, platform, int(model.jnt_bodyid[j]))
        and int(model.jnt_bodyid[j]) != platform
    ]
    for j in range(model.njnt):
        body = int(model.jnt_bodyid[j])
        if body == platform or not is_ancestor(model, platform, body):
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
        if int(model.jnt_type[j]) not in hinge_or_slide:
            raise ModelFileError(
                f"{source}: joint {name or f'#{j}'!r} below the platform is a ball or free "
                "joint; leg joints must be hinges or slides"
            )
        parsed = leg_and_role(name) if name else None
        if parsed is None:
            bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            raise ModelFileError(
                f"{source}: joint {name or f'#{j} (unnamed)'!r} on body {bname!r} does not follow "
                "the naming rules ('<LEG>_<name>' as 'FL_hip', or ROS words as "
                "'front_left_wheel_joint'); rename it or " + sidecar_example(sidecar, all_joints)
            )
        groups.setdefault(parsed[0], []).append((name, parsed[1]))
    if not groups:
        pname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, platform)
        raise ModelFileError(f"{source}: no hinge or slide joints below the platform {pname!r}")
    legs = []
    for leg, pairs in groups.items():
        joints = [j for j, _ in pairs]
        roles = [r for _, r in pairs]
        if roles.count(WHEEL) != 1:
            found = "no wheel joint" if WHEEL not in roles else f"{roles.count(WHEEL)} wheel joints"
            raise ModelFileError(
                f"{source}: leg {leg} has {found} by the naming rules (exactly one joint named "
                f"'{leg}_..._wheel' or '..._wheel_joint'); its joints are: {', '.join(joints)}; "
                "rename them or " + sidecar_example(sidecar, joints)
            )
        legs.append(LegSpec(name=leg, joints=tuple(joints), roles=tuple(roles)))
    return legs


def _floats(value: object, key: str, where: str, allow_none: bool = False) -> tuple:
    if not isinstance(value, list):
        raise ModelFileError(f"{where}: {key} must be a list of numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            if allow_none and isinstance(v, str) and v.lower() in ("inf", "none", ""):
                out.append(None)
                continue
            raise ModelFileError(f"{where}: {key} contains {v!r}; expected numbers")
        out.append(float(v))
    return tuple(out)


def _legs_from_sidecar(tables: object, source: str) -> list[LegSpec]:
    if not isinstance(tables, list) or not tables:
        raise ModelFileError(f"{source}: [[legs]] must be one or more tables")
    legs = []
    for k, table in enumerate(tables):
        if not isinstance(table, dict):
            raise ModelFileError(f"{source}: legs entry {k} must be a table")
        unknown = set(table) - _LEG_KEYS
        if unknown:
            raise ModelFileError(
                f"{source}: leg {k}: unknown key(s) {', '.join(sorted(unknown))}; allowed keys "
                f"are {', '.join(sorted(_LEG_KEYS))}"
            )
        for key in ("name", "joints"):
            if key not in table:
                raise ModelFileError(f"{source}: leg {k} has no {key!r}")
        name = str(table["name"])
        where = f"{source}: leg {name}"
        joints = table["joints"]
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise ModelFileError(f"{where}: joints must be a list of joint names")
        if not joints:
            raise ModelFileError(f"{where}: joints is empty; list the leg's joints in order")
        for key in ("roles", "nominal", "speed_limits"):
            value = table.get(key)
            if isinstance(value, list) and len(value) != len(joints):
                raise ModelFileError(
                    f"{where}: {key} has {len(value)} entries for {len(joints)} joints "
                    f"({', '.join(joints)}); give one per joint, in the same order"
                )
        if "roles" in table:
            raw = table["roles"]
            if not isinstance(raw, list):
                raise ModelFileError(f"{where}: roles must be a list")
            roles = []
            for r in raw:
                if str(r).lower() not in _ROLE_ALIASES:
                    raise ModelFileError(
                        f"{where}: unknown role {r!r}; roles are posture, steering, wheel, passive"
                    )
                roles.append(_ROLE_ALIASES[str(r).lower()])
        else:
            roles = [role_from_name(j) for j in joints]
        radius = table.get("wheel_radius")
        if radius is not None and (
            isinstance(radius, bool) or not isinstance(radius, (int, float))
        ):
            raise ModelFileError(f"{where}: wheel_radius must be a number [m]")
        wheel_body = table.get("wheel_body")
        legs.append(
            LegSpec(
                name=name,
                joints=tuple(joints),
                roles=tuple(roles),
                wheel_body=None if wheel_body is None else str(wheel_body),
                wheel_radius=None if radius is None else float(radius),
                nominal=_floats(table["nominal"], "nominal", where) if "nominal" in table else None,
                qdot_max=(
                    _floats(table["speed_limits"], "speed_limits", where, allow_none=True)
                    if "speed_limits" in table
                    else None
                ),
            )
        )
    return legs


def load_vehicle_file(
    path: str | Path, sidecar: str | Path | None = None, name: str | None = None
) -> MujocoVehicle:
    """Load a vehicle from an MJCF or URDF file (see the module docstring for the rules).

    Parameters
    ----------
    path : str or Path
        The model file (``.xml``/``.mjcf`` MJCF or ``.urdf`` URDF).
    sidecar : str or Path, optional
        The sidecar TOML; default: ``<stem>.hylos.toml`` next to the model, if it exists.
    name : str, optional
        Vehicle name; default: sidecar ``name``, else the model's name, else the file stem.

    Returns
    -------
    MujocoVehicle
        With ``xml`` set to the MJCF text of the model as loaded (free joint included).

    Raises
    ------
    ModelFileError
        Missing or malformed file, or a model that does not follow the conventions.
    """
    path = Path(path)
    spec, kind, files_moved = _read_spec(path)
    side_path = Path(sidecar) if sidecar is not None else sidecar_path(path)
    data: dict = {}
    if sidecar is not None or side_path.is_file():
        data = _read_sidecar(side_path)
    source = f"{path}" + (f" (sidecar {side_path.name})" if data else "")
    text = read_utf8(path, "model file")

    platform = _platform_name(spec, data.get("platform"), source)
    modified = _ensure_free_joint(spec, platform) or files_moved
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo compiler errors are ValueError
        raise ModelFileError(f"{path}: MuJoCo cannot compile the model: {exc}".strip()) from None
    check_finite(model, source)
    check_no_closed_loops(model, source)
    xml = spec.to_xml() if (modified or kind == "urdf") else text

    platform_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, platform)
    try:
        check_mass_outside_platform(model, platform_id)
    except ModelFileError as exc:
        raise ModelFileError(f"{source}: {exc}") from None
    if "legs" in data:
        legs = _legs_from_sidecar(data["legs"], source)
    else:
        legs = _legs_by_naming_rules(model, platform_id, source, side_path.name)
    if kind == "urdf":
        limits = urdf_speed_limits(ET.fromstring(text), path)
        legs = [
            LegSpec(
                name=leg.name,
                joints=leg.joints,
                roles=leg.roles,
                wheel_body=leg.wheel_body,
                wheel_radius=leg.wheel_radius,
                nominal=leg.nominal,
                qdot_max=tuple(
                    (leg.qdot_max[k] if leg.qdot_max is not None else None) or limits.get(j)
                    for k, j in enumerate(leg.joints)
                ),
            )
            for leg in legs
        ]
    legs = apply_joint_tables(legs, data, model, source)

    cycle = data.get("support_cycle")
    cycle_idx: tuple[int, ...] | None = None
    if cycle is not None:
        leg_names = [leg.name for leg in legs]
        if not isinstance(cycle, list):
            raise ModelFileError(f"{source}: support_cycle must be a list of leg names")
        try:
            cycle_idx = tuple(leg_names.index(str(c)) for c in cycle)
        except ValueError:
            raise ModelFileError(
                f"{source}: support_cycle {cycle} names an unknown leg; legs are "
                f"{', '.join(leg_names)}"
            ) from None
    friction = data.get("friction")
    if friction is not None and (
        isinstance(friction, bool) or not isinstance(friction, (int, float))
    ):
        raise ModelFileError(f"{source}: friction must be a number")
    friction_source = "sidecar"
    if friction is None and kind == "urdf":
        wheel_links = _urdf_wheel_links(ET.fromstring(text), legs)
        friction = urdf_gazebo_friction(ET.fromstring(text), path, wheel_links)
        friction_source = "model file: <gazebo> mu1/mu2"

    model_name = spec.modelname if spec.modelname not in ("", "MuJoCo Model") else path.stem
    vname = name or data.get("name") or model_name
    vspec = VehicleSpec(
        platform=platform,
        legs=tuple(legs),
        name=str(vname),
        support_cycle=cycle_idx,
        friction=None if friction is None else float(friction),
        friction_source=friction_source,
        geom_friction_explicit=kind == "mjcf" and "friction" in text,
    )
    try:
        return MujocoVehicle(model, vspec, xml=xml)
    except ModelFileError as exc:
        raise ModelFileError(f"{source}: {exc}{_degree_hint(spec, kind, str(exc))}") from None


def _urdf_wheel_links(root, legs: list[LegSpec]) -> list[str]:
    """The child links of the legs' wheel joints in a URDF's parsed XML root."""
    child = {
        j.get("name"): (j.find("child").get("link") if j.find("child") is not None else None)
        for j in root.iter("joint")
    }
    out = []
    for leg in legs:
        for joint, role in zip(leg.joints, leg.roles, strict=True):
            if role == WHEEL and child.get(joint):
                out.append(child[joint])
    return out


def _degree_hint(spec: mujoco.MjSpec, kind: str, message: str) -> str:
    """A note for an MJCF read in degrees (MuJoCo's default, no ``<compiler angle="radian"/>``)
    when a hinge value fell outside its range: ranges written in radians become 57 x too narrow."""
    if kind != "mjcf" or not spec.compiler.degree or "outside its range" not in message:
        return ""
    return (
        ' (this MJCF has no <compiler angle="radian"/>, so MuJoCo reads its hinge ranges in '
        'degrees while keyframes stay in radians: add angle="radian" if the ranges are '
        "written in radians)"
    )
