"""Scenario overrides by dotted key (``hylos simulate --set KEY=VALUE``, campaign variants).

A setting ``KEY=VALUE`` replaces one key of the scenario's TOML table before it is validated,
so an override is checked exactly like the same key written in the file (unknown key, bad
value: :class:`~hylos.errors.ScenarioError` naming the key):

* ``KEY`` is the dotted path of the file's key: ``motion.heading_deg``, ``controller.type``,
  ``sim.engine``, ``terrain.slope_deg``, ``duration``, ``mujoco.video.fps``; ``vehicle.l_1``
  etc. are the Hylos dimensions of the parameter TOML (:data:`VEHICLE_PARAM_KEYS`).
* ``VALUE`` is a TOML value (``20``, ``0.25``, ``true``, ``[0.1, 0.2]``, ``"text"``); a bare
  word that is not TOML is taken as a string (``controller.type=suboptimal``).
* Setting ``terrain.type`` to another type starts a fresh ``[terrain]`` table: the base's
  terrain keys belong to its type.

Hylos dimensions in ``[vehicle]`` (``l_1 = 0.25``) are applied to the vehicle's parameter file
(the built-in ``hylos.toml``, or the ``.toml`` that ``[vehicle] name`` names) and checked as
that file would be (:func:`vehicle_params`).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from hylos.errors import HylosError, ScenarioError

#: ``[vehicle]`` key -> (section, key) of the Hylos parameter TOML (model/data/hylos.toml).
VEHICLE_PARAM_KEYS: dict[str, tuple[str, str]] = {
    **{k: ("geometry", k) for k in ("l_x", "l_y", "l_1", "l_2", "r_w")},
    **{k: ("geometry", k) for k in ("wheel_width", "platform_height")},
    "m_platform": ("mass", "platform"),
    "m_link_1": ("mass", "link_1"),
    "m_link_2": ("mass", "link_2"),
    "m_wheel": ("mass", "wheel"),
    **{k: ("limits", k) for k in ("alpha", "beta", "steering")},  # [min_deg, max_deg]
    **{k: ("limits", k) for k in ("leg_speed", "steering_speed", "wheel_speed")},
    "friction": ("ground", "friction"),
}


def parse_setting(text: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> (key, value): VALUE read as TOML, else as a plain string."""
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(
            f"--set {text!r}: expected KEY=VALUE with a dotted key, e.g. motion.heading_deg=90"
        )
    key, _, raw = text.partition("=")
    key = key.strip()
    check_key(key)
    raw = raw.strip()
    if not raw:
        raise ScenarioError(f"--set {key}=: the value is empty; e.g. {key}=1.0")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: controller.type=suboptimal
    return key, value


def check_key(key: str) -> None:
    """A dotted key ``a.b.c`` of non-empty parts."""
    if not isinstance(key, str) or not key or any(not part.strip() for part in key.split(".")):
        raise ScenarioError(
            f"setting key {key!r} is not a dotted key like motion.heading_deg or duration"
        )


def apply_settings(data: dict, settings: Mapping[str, Any]) -> dict:
    """A deep copy of the scenario table ``data`` with each dotted key of ``settings`` set."""
    out = copy.deepcopy(data)
    for key, value in settings.items():
        check_key(key)
        parts = key.split(".")
        if parts[0] == "terrain" and parts[1:] == ["type"]:
            base = out.get("terrain")
            if not isinstance(base, dict) or base.get("type") != value:
                out["terrain"] = {}  # the base's keys belong to its terrain type
        table = out
        for i, part in enumerate(parts[:-1]):
            sub = table.get(part)
            if sub is None:
                sub = table[part] = {}
            if not isinstance(sub, dict):
                where = ".".join(parts[: i + 1])
                raise ScenarioError(
                    f"--set {key}: {where} is a value, not a table, so it has no key "
                    f"{parts[i + 1]!r}"
                )
            table = sub
        table[parts[-1]] = copy.deepcopy(value)
    return out


def settings_from_args(texts: Iterable[str]) -> dict[str, Any]:
    """``--set`` arguments -> {dotted key: value} (a key given twice: the last one wins)."""
    out: dict[str, Any] = {}
    for text in texts:
        key, value = parse_setting(text)
        out[key] = value
    return out


def vehicle_params(vehicle: str, settings: Mapping[str, Any], source: str):
    """The :class:`~hylos.model.params.HylosParams` of ``vehicle`` ("hylos" or a Hylos parameter
    ``.toml``) with the ``[vehicle]`` dimension keys of ``settings`` applied, checked as the
    parameter file would be; a :class:`ScenarioError` naming the key otherwise."""
    from hylos._textfiles import read_toml_text
    from hylos.model.params import params_from_dict

    first = next(iter(settings))
    if vehicle.lower() == "hylos":
        text = resources.files("hylos.model.data").joinpath("hylos.toml").read_text("utf-8")
        where = "built-in hylos.toml"
    elif Path(vehicle).suffix.lower() == ".toml" and Path(vehicle).is_file():
        text = read_toml_text(Path(vehicle), ScenarioError)
        where = vehicle
    else:
        raise ScenarioError(
            f"{source}: vehicle.{first}: Hylos dimensions apply to Hylos only (vehicle 'hylos' "
            f"or a Hylos parameter .toml), not to {vehicle!r}"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: vehicle: {where}: not valid TOML ({exc})") from None
    for key, value in settings.items():
        section, name = VEHICLE_PARAM_KEYS[key]
        table = data.setdefault(section, {})
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: vehicle: {where}: [{section}] must be a table")
        table[name] = value
    keys = ", ".join(f"vehicle.{k}" for k in settings)
    try:
        return params_from_dict(data, f"{source}: {keys} (applied to {where})")
    except HylosError as exc:
        raise ScenarioError(str(exc)) from None
