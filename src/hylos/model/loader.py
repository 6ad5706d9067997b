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
       nominal = [0.0, -1.5708, 0.0]  # optional [rad or m]: keyframe "nominal", else qpos0
       speed_limits = [0.6, 0.6, 30]  # optional [rad/s or m/s]: URDF, actuators, else inf

2. **Naming rules** when there is no sidecar (or it has no ``[[legs]]``): the platform is the
   body named ``platform``, else the only top-level body; every hinge or slide below the
   platform is a leg joint named ``<LEG>_<something>`` (legs in the order their first joint
   appears in the model); in a leg, the joint whose name ends in ``_wheel`` is the wheel joint,
   one ending in ``_steer`` a steering joint, every other one a posture joint.

If the platform's top-level body has no joint, a free joint named ``root`` is added to it (a
URDF never has one), so the model can also be simulated. URDF files are compiled with
``fusestatic`` off (bodies joined by fixed joints are kept, so their names stay usable) and the
``<limit velocity>`` of URDF joints become speed limits unless the sidecar gives them.

Any problem (missing file, malformed XML/URDF/TOML, unknown body or joint, a leg without a wheel
or posture joint, a non-positive wheel radius, a nominal posture outside the limits ...) raises
:class:`~hylos.errors.ModelFileError` with a message saying what was wrong.
"""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco

from hylos.errors import ModelFileError
from hylos.model.mujoco_vehicle import LegSpec, MujocoVehicle, VehicleSpec, is_ancestor
from hylos.model.vehicle import POSTURE, STEERING, WHEEL

MJCF_SUFFIXES = (".xml", ".mjcf")
URDF_SUFFIXES = (".urdf",)
SIDECAR_SUFFIX = ".hylos.toml"
_TOP_KEYS = {"name", "platform", "friction", "support_cycle", "legs"}
_LEG_KEYS = {"name", "joints", "roles", "wheel_body", "wheel_radius", "nominal", "speed_limits"}
_ROLE_ALIASES = {"posture": POSTURE, "steering": STEERING, "steer": STEERING, "wheel": WHEEL}


def sidecar_path(model_path: str | Path) -> Path:
    """The default sidecar of a model file: ``<stem>.hylos.toml`` in the same folder."""
    p = Path(model_path)
    return p.with_name(p.stem + SIDECAR_SUFFIX)


def role_from_name(joint: str) -> str:
    """Role given by the naming rule: ``*_wheel`` wheel, ``*_steer`` steering, else posture."""
    if joint.endswith("_wheel"):
        return WHEEL
    if joint.endswith("_steer"):
        return STEERING
    return POSTURE


def _read_spec(path: Path) -> tuple[mujoco.MjSpec, str]:
    """Parse the model file into an MjSpec; return it and its kind ("mjcf" or "urdf")."""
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
    try:
        ET.parse(path)
    except ET.ParseError as exc:
        raise ModelFileError(f"{path}: malformed XML ({exc})") from None
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError (or RuntimeError)
        raise ModelFileError(f"{path}: not a valid {kind.upper()} model: {exc}".strip()) from None
    if kind == "urdf":
        spec.compiler.fusestatic = False
    return spec, kind


def _urdf_speed_limits(path: Path) -> dict[str, float]:
    """Joint name -> ``<limit velocity>`` [rad/s or m/s] from a URDF (positive values only)."""
    out: dict[str, float] = {}
    root = ET.parse(path).getroot()
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        name = joint.get("name")
        if limit is None or name is None or limit.get("velocity") is None:
            continue
        try:
            value = float(limit.get("velocity", "0"))
        except ValueError:
            raise ModelFileError(
                f"{path}: joint {name!r} has a non-numeric velocity limit {limit.get('velocity')!r}"
            ) from None
        if value > 0:
            out[name] = value
    return out


def _read_sidecar(path: Path) -> dict:
    if not path.is_file():
        raise ModelFileError(f"sidecar file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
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
    """The platform body: as given, else "platform", else the only top-level body."""
    names = _spec_body_names(spec)
    if given is not None:
        if not isinstance(given, str) or spec.body(given) is None:
            raise ModelFileError(
                f"{source}: platform body {given!r} not found; bodies are: {', '.join(names)}"
            )
        return given
    if spec.body("platform") is not None:
        return "platform"
    top = [b for b in spec.worldbody.bodies]
    if len(top) == 1 and top[0].name:
        return top[0].name
    raise ModelFileError(
        f"{source}: cannot tell which body is the platform: there is no body named 'platform' "
        f"and {len(top)} top-level bodies ({', '.join(b.name or '?' for b in top)}); name it "
        "'platform' or give platform = \"<body>\" in a sidecar"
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
    body.add_freejoint(name=name)
    return True


def _legs_by_naming_rules(model: mujoco.MjModel, platform: int, source: str) -> list[LegSpec]:
    hinge_or_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    groups: dict[str, list[str]] = {}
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
        prefix, sep, rest = name.partition("_")
        if not (prefix and sep and rest):
            bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            raise ModelFileError(
                f"{source}: joint {name or f'#{j} (unnamed)'!r} on body {bname!r} does not follow "
                "the naming rule '<LEG>_<name>' (e.g. 'FL_hip', 'FL_wheel'); rename it or describe "
                "the legs in a sidecar"
            )
        groups.setdefault(prefix, []).append(name)
    if not groups:
        pname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, platform)
        raise ModelFileError(f"{source}: no hinge or slide joints below the platform {pname!r}")
    legs = []
    for leg, joints in groups.items():
        roles = [role_from_name(j) for j in joints]
        if WHEEL not in roles:
            raise ModelFileError(
                f"{source}: leg {leg} has no wheel joint (a joint named '{leg}_..._wheel' or "
                f"'{leg}_wheel'); its joints are: {', '.join(joints)}"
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
        if "roles" in table:
            raw = table["roles"]
            if not isinstance(raw, list):
                raise ModelFileError(f"{where}: roles must be a list")
            roles = []
            for r in raw:
                if str(r).lower() not in _ROLE_ALIASES:
                    raise ModelFileError(
                        f"{where}: unknown role {r!r}; roles are posture, steering, wheel"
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
    spec, kind = _read_spec(path)
    side_path = Path(sidecar) if sidecar is not None else sidecar_path(path)
    data: dict = {}
    if sidecar is not None or side_path.is_file():
        data = _read_sidecar(side_path)
    source = f"{path}" + (f" (sidecar {side_path.name})" if data else "")

    platform = _platform_name(spec, data.get("platform"), source)
    modified = _ensure_free_joint(spec, platform)
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo compiler errors are ValueError
        raise ModelFileError(f"{path}: MuJoCo cannot compile the model: {exc}") from None
    xml = spec.to_xml() if (modified or kind == "urdf") else path.read_text()

    platform_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, platform)
    if "legs" in data:
        legs = _legs_from_sidecar(data["legs"], source)
    else:
        legs = _legs_by_naming_rules(model, platform_id, source)
    if kind == "urdf":
        limits = _urdf_speed_limits(path)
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

    model_name = spec.modelname if spec.modelname not in ("", "MuJoCo Model") else path.stem
    vname = name or data.get("name") or model_name
    vspec = VehicleSpec(
        platform=platform,
        legs=tuple(legs),
        name=str(vname),
        support_cycle=cycle_idx,
        friction=None if friction is None else float(friction),
    )
    try:
        return MujocoVehicle(model, vspec, xml=xml)
    except ModelFileError as exc:
        raise ModelFileError(f"{source}: {exc}") from None
