"""The ``slope-map`` study: the limit slopes of Fig. 8 (Section 5.1) for each variant's vehicle.

A variant sets ``vehicle.name`` / ``vehicle.backend``, Hylos dimensions ``vehicle.l_y``,
``vehicle.l_1``, ... (:data:`hylos.sim.scenario_overrides.VEHICLE_PARAM_KEYS`, checked as the
parameter file would be) and the map's options ``slope_map.*`` (:data:`OPTIONS`). Its summary
(``DIR/runs/<id>/summary.json``, and the table's columns) gives, for each posture P and
criterion C (stability: m_s > 0, Eq. 10; controllability: rho_max < f_s, Eq. 11; workspace):

* ``P.C_worst_deg``: the smallest limit slope over the headings [deg], and
  ``P.C_worst_heading_deg`` where it is;
* ``P.C_at_0_deg`` / ``P.C_at_90_deg``: the limit at headings 0 and 90 deg;
* ``P.C_bounded``: False when the criterion never failed up to ``max_slope_deg`` (the limit
  is then the grid's end, a lower bound);
* ``P.usable_worst_deg``: the smallest over the headings of min(stability, controllability,
  workspace), the steepest slope on which the posture exists in the leg workspace, holds and
  is controllable in every heading (the sub-optimal posture's theoretical limits of Fig. 8
  lie beyond its workspace limit).

Nominal wheelbase: ``x_n = l_x + l_1`` (Section 5), so sweep ``vehicle.l_x`` (and ``l_1``) to
move it; ``slope_map.json`` of the map is written beside the summary.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

from hylos.errors import CampaignError

#: ``slope_map.*`` keys -> default.
OPTIONS: dict[str, Any] = {
    "resolution_deg": 2.0,
    "heading_resolution_deg": 15.0,
    "max_slope_deg": 60.0,
    "friction": None,  # the vehicle's f_s
    "postures": ["nominal", "suboptimal", "optimal"],
    "stability_method": "force-angle",
    "contact_model": "exact",
}
FILES = ("slope_map.json", "summary.json")


def prepare_base(data: dict, source: str, base_dir: Path) -> tuple[str, dict, str, str]:
    """(vehicle as named, base table {vehicle: {...}, slope_map: {...}}, source, hash)."""
    if "scenario" in data:
        raise CampaignError(
            f"{source}: scenario: a slope-map study has no scenario; name the vehicle with "
            '[set] "vehicle.name" (default hylos)'
        )
    table = {"vehicle": {"name": "hylos", "backend": "closed-form"}, "slope_map": dict(OPTIONS)}
    digest = hashlib.sha256(repr(sorted(table["slope_map"].items())).encode()).hexdigest()[:16]
    return "hylos", table, source, digest


def variant_options(base: dict, source: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The checked vehicle and map options of a variant."""
    from hylos.sim.scenario_overrides import VEHICLE_PARAM_KEYS, vehicle_params

    vehicle = dict(base["vehicle"])
    dims: dict[str, Any] = {}
    options = dict(base["slope_map"])
    for key, value in settings.items():
        section, _, name = key.partition(".")
        if section == "vehicle" and name in ("name", "backend"):
            vehicle[name] = value
        elif section == "vehicle" and name in VEHICLE_PARAM_KEYS:
            dims[name] = value
        elif section == "slope_map" and name in OPTIONS:
            options[name] = value
        else:
            valid = ["vehicle.name", "vehicle.backend"]
            valid += [f"vehicle.{k}" for k in VEHICLE_PARAM_KEYS]
            valid += [f"slope_map.{k}" for k in OPTIONS]
            raise CampaignError(f"{key}: unknown key for a slope-map study; valid keys: "
                                + ", ".join(valid))  # fmt: skip
    for key, hi in (("resolution_deg", 89), ("heading_resolution_deg", 180), ("max_slope_deg", 89)):
        v = options[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= hi:
            raise CampaignError(f"slope_map.{key}: {v!r} must be a number in (0, {hi}] deg")
    f = options["friction"]
    if f is not None and (isinstance(f, bool) or not isinstance(f, (int, float)) or f < 0):
        raise CampaignError(f"slope_map.friction: {f!r} must be a number >= 0")
    from hylos.posture.slope_map import POSTURES

    postures = options["postures"]
    if not isinstance(postures, list) or not postures or any(p not in POSTURES for p in postures):
        raise CampaignError(
            f"slope_map.postures: {postures!r} must be a list among {', '.join(POSTURES)}"
        )
    params = vehicle_params(str(vehicle["name"]), dims, source) if dims else None
    # not given: every posture the vehicle has (the nominal only without posture joints, as
    # `hylos slope-map` does; run_variant)
    given = "slope_map.postures" in settings
    return {"vehicle": vehicle, "params": params, "options": options, "postures_given": given}


def build_vehicle(spec: dict[str, Any]):
    from hylos.model.registry import get_vehicle

    params, vehicle = spec["params"], spec["vehicle"]
    if params is None:
        return get_vehicle(str(vehicle["name"]), backend=str(vehicle["backend"]))
    if vehicle["backend"] == "mujoco":
        from hylos.model.mjcf_hylos import hylos_mujoco_vehicle

        return hylos_mujoco_vehicle(params)
    from hylos.model.hylos_closed_form import HylosClosedForm

    return HylosClosedForm(params)


def summarize_map(smap) -> dict[str, Any]:
    """The summary numbers of a :class:`~hylos.posture.slope_map.SlopeMap` (module docstring)."""
    import numpy as np

    headings = np.degrees(np.asarray(smap.headings))
    out: dict[str, Any] = {"vehicle": smap.vehicle, "friction": float(smap.friction)}
    for k, posture in enumerate(smap.postures):
        entry: dict[str, Any] = {}
        for crit in ("stability", "controllability", "workspace"):
            row = np.degrees(np.asarray(smap.limits[crit][k], dtype=float))
            worst = int(np.argmin(row))
            entry[f"{crit}_worst_deg"] = float(row[worst])
            entry[f"{crit}_worst_heading_deg"] = float(headings[worst] % 360.0)
            entry[f"{crit}_at_0_deg"] = math.degrees(smap.limit(posture, crit, 0.0))
            entry[f"{crit}_at_90_deg"] = math.degrees(smap.limit(posture, crit, math.pi / 2))
            entry[f"{crit}_bounded"] = bool(np.all(smap.bounded[crit][k]))
        usable = np.minimum.reduce(
            [smap.limits[c][k] for c in ("stability", "controllability", "workspace")]
        )
        entry["usable_worst_deg"] = float(np.degrees(np.min(usable)))
        out[posture] = entry
    out["compute_time_s"] = float(sum(smap.compute_time.values()))
    return out


def run_variant(
    base: dict, source: str, settings: dict[str, Any], out: Path, command: list[str]
) -> dict[str, Any]:
    """Compute the variant's slope map into the run folder ``out``; its summary."""
    from hylos.outputs import RunFolder, write_json
    from hylos.posture.slope_map import slope_map

    spec = variant_options(base, source, settings)
    vehicle = build_vehicle(spec)
    opt = spec["options"]
    postures = tuple(opt["postures"])
    if not spec["postures_given"] and not vehicle.has_posture_joints:
        postures = ("nominal",)  # its sub-optimal and optimal postures are the nominal one
    with RunFolder(out, command, FILES) as run:
        smap = slope_map(
            vehicle,
            friction=opt["friction"],
            postures=postures,
            resolution=math.radians(opt["resolution_deg"]),
            heading_resolution=math.radians(opt["heading_resolution_deg"]),
            max_slope=math.radians(opt["max_slope_deg"]),
            stability_method=opt["stability_method"],
            contact_model=opt["contact_model"],
        )
        smap.write_json(run.path / "slope_map.json")
        summary = summarize_map(smap)
        write_json(run.path / "summary.json", summary)
        run.complete()
    return summary
