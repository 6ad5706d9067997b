"""Checks a vehicle file must pass before hylos computes anything with it.

Each failure is one line of :class:`~hylos.errors.ModelFileError` naming the file and the
element: text that is not UTF-8, NaN or inf written in the file, non-finite numbers in the
compiled model (positions,
orientations, masses, inertias, geom sizes, joint axes and ranges, keyframes), and closed
kinematic loops (MuJoCo equality constraints, URDF ``<mimic>``), which the kinetostatics (a
platform with serial legs) cannot represent: refused rather than silently ignored.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from hylos._textfiles import read_utf8_text
from hylos.errors import ModelFileError

#: (compiled-model array, object type, what the value is) checked for finiteness.
_FINITE_FIELDS = (
    ("body_pos", mujoco.mjtObj.mjOBJ_BODY, "position"),
    ("body_quat", mujoco.mjtObj.mjOBJ_BODY, "orientation"),
    ("body_ipos", mujoco.mjtObj.mjOBJ_BODY, "centre of mass"),
    ("body_iquat", mujoco.mjtObj.mjOBJ_BODY, "inertia orientation"),
    ("body_mass", mujoco.mjtObj.mjOBJ_BODY, "mass"),
    ("body_inertia", mujoco.mjtObj.mjOBJ_BODY, "inertia"),
    ("geom_size", mujoco.mjtObj.mjOBJ_GEOM, "size"),
    ("geom_pos", mujoco.mjtObj.mjOBJ_GEOM, "position"),
    ("geom_quat", mujoco.mjtObj.mjOBJ_GEOM, "orientation"),
    ("geom_friction", mujoco.mjtObj.mjOBJ_GEOM, "friction"),
    ("jnt_pos", mujoco.mjtObj.mjOBJ_JOINT, "position"),
    ("jnt_axis", mujoco.mjtObj.mjOBJ_JOINT, "axis"),
    ("jnt_range", mujoco.mjtObj.mjOBJ_JOINT, "range"),
    ("qpos0", mujoco.mjtObj.mjOBJ_JOINT, "reference position"),
    ("actuator_ctrlrange", mujoco.mjtObj.mjOBJ_ACTUATOR, "ctrlrange"),
    ("actuator_gainprm", mujoco.mjtObj.mjOBJ_ACTUATOR, "gain"),
    ("actuator_biasprm", mujoco.mjtObj.mjOBJ_ACTUATOR, "bias"),
    ("actuator_gear", mujoco.mjtObj.mjOBJ_ACTUATOR, "gear"),
    ("key_qpos", mujoco.mjtObj.mjOBJ_KEY, "qpos"),
)
_KINDS = {
    mujoco.mjtObj.mjOBJ_BODY: "body",
    mujoco.mjtObj.mjOBJ_GEOM: "geom",
    mujoco.mjtObj.mjOBJ_JOINT: "joint",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "actuator",
    mujoco.mjtObj.mjOBJ_KEY: "keyframe",
}


def read_utf8(path: Path, what: str) -> str:
    """The text of ``path``, or :class:`ModelFileError` if it is not UTF-8 (or unreadable)."""
    return read_utf8_text(path, ModelFileError, what)


#: attributes that hold names, not numbers (a joint may be called "inf").
_NAME_ATTRIBUTES = frozenset(
    "name class childclass joint joint1 joint2 body body1 body2 link parent child material "
    "mesh texture file site tendon geom geom1 geom2 target actuator hfield objname model "
    "type key prefix".split()
)


def check_text_numbers(root, path: Path) -> None:
    """Refuse a NaN or inf written in any attribute (MuJoCo reads "nan" as "not given")."""
    parents = {child: parent for parent in root.iter() for child in parent}
    for element in root.iter():
        for attr, value in element.attrib.items():
            if attr in _NAME_ATTRIBUTES:
                continue
            for token in value.split():
                low = token.lower().lstrip("+-")
                if low not in ("nan", "inf", "infinity"):
                    continue
                if element.tag in ("limit",) and attr in ("velocity", "effort") and low != "nan":
                    continue  # an infinite URDF speed or effort limit means "none"
                label = element.get("name")
                where = f"<{element.tag}" + (f" name={label!r}" if label else "") + ">"
                owner = parents.get(element)
                while label is None and owner is not None and owner.get("name") is None:
                    owner = parents.get(owner)
                if label is None and owner is not None:
                    where += f" of <{owner.tag} name={owner.get('name')!r}>"
                raise ModelFileError(
                    f"{path}: {where} has {attr}={value!r}, which is not a finite number; "
                    "every number in the model must be finite"
                )


def _qpos_joint(model: mujoco.MjModel, adr: int) -> int:
    """The joint whose qpos block contains address ``adr``."""
    return int(np.searchsorted(model.jnt_qposadr, adr, side="right") - 1)


def check_finite(model: mujoco.MjModel, source: str) -> None:
    """Refuse NaN or inf anywhere the kinetostatics or the engines read from the model."""
    for field, objtype, what in _FINITE_FIELDS:
        values = np.asarray(getattr(model, field), dtype=float)
        if values.size == 0 or np.all(np.isfinite(values)):
            continue
        flat = values.reshape(values.shape[0], -1) if field != "qpos0" else values[:, None]
        row = int(np.argwhere(~np.all(np.isfinite(flat), axis=1))[0, 0])
        kind = _KINDS[objtype]
        if field == "qpos0":
            row = _qpos_joint(model, row)
        elif field == "key_qpos":
            bad_col = int(np.argwhere(~np.isfinite(flat[row]))[0, 0])
            joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, _qpos_joint(model, bad_col))
            key = mujoco.mj_id2name(model, objtype, row) or f"#{row}"
            raise ModelFileError(
                f"{source}: keyframe {key!r} has a non-finite qpos (joint {joint!r}); every "
                "number in the model must be finite"
            )
        name = mujoco.mj_id2name(model, objtype, row) or f"#{row} (unnamed)"
        shown = np.array2string(flat[row], precision=4, separator=", ")
        raise ModelFileError(
            f"{source}: {kind} {name!r} has a non-finite {what} {shown}; every number in the "
            "model must be finite"
        )


def check_no_closed_loops(model: mujoco.MjModel, source: str) -> None:
    """Refuse equality constraints: the kinetostatics would ignore the loop they close. Joint
    couplings (a differential between passive joints, a URDF mimic) pass here and are checked
    with the legs' roles (:mod:`hylos.model.passive_coupling`)."""
    loops = [e for e in range(model.neq) if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT)]
    if not loops:
        return
    first = loops[0]
    kinds = {
        int(mujoco.mjtEq.mjEQ_CONNECT): ("connect", mujoco.mjtObj.mjOBJ_BODY),
        int(mujoco.mjtEq.mjEQ_WELD): ("weld", mujoco.mjtObj.mjOBJ_BODY),
        int(mujoco.mjtEq.mjEQ_JOINT): ("joint", mujoco.mjtObj.mjOBJ_JOINT),
        int(mujoco.mjtEq.mjEQ_TENDON): ("tendon", mujoco.mjtObj.mjOBJ_TENDON),
    }
    kind, objtype = kinds.get(int(model.eq_type[first]), ("other", None))
    objs = ""
    if objtype is not None:
        names = [
            mujoco.mj_id2name(model, objtype, int(model.eq_obj1id[first])),
            mujoco.mj_id2name(model, objtype, int(model.eq_obj2id[first])),
        ]
        objs = " between " + " and ".join(repr(n) for n in names if n)
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, first)
    label = f" {name!r}" if name else ""
    raise ModelFileError(
        f"{source}: {len(loops)} equality constraint(s), e.g. {kind}{label}{objs} (a closed "
        "kinematic loop): the kinetostatics treat legs as serial chains and would ignore it, "
        "so the file is refused; remove the constraint (a differential between two passive "
        "joints is a joint equality: <equality><joint joint1 joint2 polycoef='0 -1 0 0 0'/>)"
    )


def urdf_speed_limits(root, path: Path) -> dict[str, float]:
    """Joint name -> ``<limit velocity>`` [rad/s or m/s] from a URDF's parsed XML root.

    ``velocity = 0`` (or inf) means no limit; NaN, negative or non-numeric values are refused.
    """
    out: dict[str, float] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        name = joint.get("name")
        if limit is None or name is None or limit.get("velocity") is None:
            continue
        text = limit.get("velocity", "0")
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if np.isnan(value) or value < 0:
            raise ModelFileError(
                f"{path}: joint {name!r} has <limit velocity={text!r}>; a speed limit must be a "
                "number >= 0 (0 or omitted: no limit)"
            )
        if 0 < value < np.inf:
            out[name] = value
    return out


def urdf_gazebo_friction(root, path: Path, links: list[str]) -> float | None:
    """The smallest ``<gazebo reference=LINK><mu1>``/``<mu2>`` of the wheel ``links`` (the ROS
    convention for a URDF's friction, read by Gazebo), or ``None`` if none of them has one.

    A value that is not a finite number >= 0 is refused (:class:`ModelFileError`)."""
    wanted = set(links)
    values = []
    for gazebo in root.iter("gazebo"):
        if gazebo.get("reference") not in wanted:
            continue
        for tag in ("mu1", "mu2"):
            element = gazebo.find(tag)
            if element is None:
                continue
            text = (element.text or "").strip()
            try:
                value = float(text)
            except ValueError:
                value = float("nan")
            if not (np.isfinite(value) and value >= 0):
                raise ModelFileError(
                    f"{path}: <gazebo reference={gazebo.get('reference')!r}> has <{tag}>{text}"
                    f"</{tag}>; a friction coefficient must be a finite number >= 0"
                )
            values.append(value)
    return min(values) if values else None
