"""Sidecar tables keyed by joint name: ``[nominal]`` and ``[speed_limits]``.

They set a few joints without rewriting the legs (which the naming rules may have found)::

    [nominal]            # [rad] for hinges, [m] for slides
    fl_hip_joint = 0.5
    fl_knee_joint = -1.0

    [speed_limits]       # [rad/s] or [m/s]; "inf" for none
    fl_knee_joint = 2.0

A joint not listed keeps its value from the leg's own ``nominal`` / ``speed_limits`` list, the
keyframe ``nominal`` (else ``home``), ``qpos0`` or the model file's limits. A joint both in a
table and in its leg's own list is refused (two values for one joint), as is a name that is not
a leg joint.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco

from hylos.errors import ModelFileError
from hylos.model.mujoco_vehicle import LegSpec, nominal_keyframe

#: top-level sidecar tables keyed by joint name
JOINT_TABLES = ("nominal", "speed_limits")


def _value(key: str, joint: str, value: object, where: str) -> float | None:
    if key == "speed_limits" and isinstance(value, str) and value.lower() in ("inf", "none"):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        unit = "a number [rad or m]" if key == "nominal" else 'a number > 0 [rad/s or m/s] or "inf"'
        raise ModelFileError(f"{where}: [{key}] {joint} = {value!r}; expected {unit}")
    if key == "speed_limits" and value <= 0:
        raise ModelFileError(
            f'{where}: [{key}] {joint} = {value!r}; a speed limit must be > 0 (or "inf")'
        )
    return float(value)


def _default_nominal(model: mujoco.MjModel, joints: tuple[str, ...]) -> list[float]:
    """The joints' values in the nominal keyframe (``nominal``, else ``home``), else ``qpos0``
    (the vehicle's rule, :func:`~hylos.model.mujoco_vehicle.nominal_keyframe`)."""
    key, _ = nominal_keyframe(model)
    qpos = model.key_qpos[key] if key >= 0 else model.qpos0
    out = []
    for j in joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        out.append(float(qpos[model.jnt_qposadr[jid]]) if jid >= 0 else 0.0)
    return out


def apply_joint_tables(
    legs: list[LegSpec], data: dict, model: mujoco.MjModel, where: str
) -> list[LegSpec]:
    """``legs`` with the sidecar's ``[nominal]`` / ``[speed_limits]`` applied (see the module
    docstring); ``data`` is the whole sidecar."""
    tables = {k: data[k] for k in JOINT_TABLES if k in data}
    if not tables:
        return legs
    known = [j for leg in legs for j in leg.joints]
    for key, table in tables.items():
        if not isinstance(table, dict):
            raise ModelFileError(
                f"{where}: {key} must be a table of joint = value, e.g. [{key}] then "
                f"{known[0] if known else 'joint'} = 0.5"
            )
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise ModelFileError(
                f"{where}: [{key}] names {', '.join(unknown)}, not a joint of the legs; the "
                f"legs' joints are {', '.join(known)}"
            )
    out = []
    for leg in legs:
        nominal_table = tables.get("nominal", {})
        speed_table = tables.get("speed_limits", {})
        changes: dict = {}
        if any(j in nominal_table for j in leg.joints):
            if leg.nominal is not None:
                raise ModelFileError(
                    f"{where}: leg {leg.name} has its own nominal list and [nominal] sets "
                    f"{', '.join(j for j in leg.joints if j in nominal_table)}; give each joint "
                    "one value"
                )
            values = _default_nominal(model, leg.joints)
            for k, j in enumerate(leg.joints):
                if j in nominal_table:
                    values[k] = _value("nominal", j, nominal_table[j], where)
            changes["nominal"] = tuple(values)
        if any(j in speed_table for j in leg.joints):
            given = list(leg.qdot_max) if leg.qdot_max is not None else [None] * len(leg.joints)
            for k, j in enumerate(leg.joints):
                if j in speed_table:
                    given[k] = _value("speed_limits", j, speed_table[j], where)
            changes["qdot_max"] = tuple(given)
        out.append(replace(leg, **changes) if changes else leg)
    return out


__all__ = ["JOINT_TABLES", "apply_joint_tables"]
