"""Naming rules: legs and joint roles read from joint names, without a sidecar.

Accepted forms (case-insensitive, a trailing ``_joint``/``_jnt`` is ignored):

* ``<LEG>_<rest>`` with a short leg prefix: ``FL_hip``, ``fl_wheel_joint``, ``RR_lift`` (the
  prefix is the leg name, upper-cased if it was written in lower case);
* ROS-style words, either order: ``front_left_wheel_joint``, ``left_front_hip_joint``,
  ``rear_right_steer_joint``, ``middle_left_lift_joint``, ``back_...``, ``hind_...``,
  ``mid_...``, ``center_...``: leg names F/M/R (front, middle, rear) + L/R (left, right), so
  ``FL``, ``ML``, ``RR``; the pair may stand anywhere in the name
  (``wheel_front_left_joint``);
* a leg code after a first word of 4 letters or more: ``wheel_FL_joint``, ``wheel_rr``,
  ``knee_lf`` (codes of F/M/R/H/B + L/R in either order, upper-cased: ``FL``, ``LH``).

The role comes from the rest of the name: a word starting with ``steer`` makes a steering
joint, a word ``wheel`` a wheel joint, a word ``passive`` a passive joint; anything else
(``hip``, ``knee``, ``abduct``, ``lift``, ``slide`` ...) is a posture joint. Joints shared by
several legs (a rocker) cannot be read from names: describe them in a sidecar.
"""

from __future__ import annotations

from hylos.model.vehicle import PASSIVE, POSTURE, STEERING, WHEEL

_SIDES = {"left": "L", "right": "R"}
_ENDS = {
    "front": "F",
    "fore": "F",
    "rear": "R",
    "back": "R",
    "hind": "R",
    "middle": "M",
    "mid": "M",
    "center": "M",
    "centre": "M",
}
_JOINT_WORDS = ("joint", "jnt")
#: leg codes read anywhere in a name (F/M/R/H/B = front, middle, rear, hind, back; L/R)
_LEG_CODES = {a + b for a in "fmrhb" for b in "lr"} | {b + a for a in "fmh" for b in "lr"}


def _words(joint: str) -> list[str]:
    words = [w for w in joint.replace("-", "_").split("_") if w]
    while len(words) > 1 and words[-1].lower() in _JOINT_WORDS:
        words.pop()
    return words


def role_from_words(words: list[str]) -> str:
    """Role of a joint from the words of its name after the leg (see module docstring)."""
    low = [w.lower() for w in words]
    if any(w.startswith("steer") for w in low):
        return STEERING
    if any(w in ("wheel", "wheels") for w in low):
        return WHEEL
    if "passive" in low:
        return PASSIVE
    return POSTURE


def role_from_name(joint: str) -> str:
    """Role given by the naming rules: ``*_wheel`` wheel, ``*_steer`` steering, else posture."""
    parsed = leg_and_role(joint)
    if parsed is not None:
        return parsed[1]
    return role_from_words(_words(joint))


def leg_and_role(joint: str) -> tuple[str, str] | None:
    """(leg name, role) read from a joint name, or ``None`` if the name follows no rule."""
    words = _words(joint)
    low = [w.lower() for w in words]
    for i in range(len(words) - 1):  # an end word and a side word, either order, anywhere
        rest = words[:i] + words[i + 2 :]
        if not rest:
            break
        if low[i] in _ENDS and low[i + 1] in _SIDES:
            return _ENDS[low[i]] + _SIDES[low[i + 1]], role_from_words(rest)
        if low[i] in _SIDES and low[i + 1] in _ENDS:
            return _ENDS[low[i + 1]] + _SIDES[low[i]], role_from_words(rest)
    if len(words) >= 2 and len(words[0]) > 3:  # a leg code after a longer first word
        for i in range(1, len(words)):
            if low[i] in _LEG_CODES:
                return words[i].upper(), role_from_words(words[:i] + words[i + 1 :])
    if len(words) >= 2:
        leg = words[0]
        if leg.islower() and len(leg) <= 3:
            leg = leg.upper()
        return leg, role_from_words(words[1:])
    return None


def sidecar_example(sidecar: str, joints: list[str]) -> str:
    """A one-line example of a sidecar leg table using the model's own joint names."""
    names = ", ".join(f'"{j}"' for j in joints[:3]) or '"hip", "knee", "wheel"'
    roles = ", ".join('"posture"' for _ in joints[:3][:-1]) + ', "wheel"'
    return (
        f'describe the legs in the sidecar {sidecar}, e.g. [[legs]] name = "FL", '
        f"joints = [{names}], roles = [{roles.lstrip(', ')}] (one table per leg, roles "
        "posture/steering/wheel/passive; see docs/vehicle-files.md)"
    )
