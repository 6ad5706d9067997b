"""``hylos analyze``: the kinetostatic analysis of one posture on a planar slope."""

from __future__ import annotations

import argparse
import json
import math
import sys

from hylos.analysis import analyze, nominal_on_slope
from hylos.cli.argtypes import angle_degrees, friction_coefficient, slope_degrees
from hylos.criteria.stability import STABILITY_METHODS
from hylos.errors import UnreachablePostureError
from hylos.kinetostatics.contact import CONTACT_MODELS
from hylos.kinetostatics.traction_optimal import FORCE_METHODS
from hylos.model.registry import get_vehicle

POSTURES = ("nominal", "suboptimal", "optimal")


def add_analyze_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "analyze",
        help="contact forces, traction and tip-over stability of a posture on a slope",
        description="Place a vehicle on a planar slope and print its contact forces, traction "
        "ratios rho_i (Eq. 11), tip-over angles theta_i and margin m_s (Eq. 10) and Phi (Eq. 12).",
    )
    p.add_argument("--slope", type=slope_degrees, default=0.0, help="slope eta_s [deg], in [0, 90)")
    p.add_argument(
        "--heading",
        type=angle_degrees,
        default=0.0,
        help="heading theta_s of the vehicle x axis from the downhill line of maximum slope [deg]",
    )
    p.add_argument("--robot", default="hylos", help="built-in name or MJCF/URDF/TOML file")
    p.add_argument("--friction", type=friction_coefficient, help="friction f_s (default: robot's)")
    p.add_argument("--posture", choices=POSTURES, default="nominal", help="posture to analyse")
    p.add_argument(
        "--stability",
        choices=STABILITY_METHODS,
        default="force-angle",
        help="tip-over margin to report: the angles force-angle (default) or axis-centre, or "
        "static [m], energy [J], energy-normalised [m] (docs/margins.md)",
    )
    p.add_argument(
        "--forces",
        choices=FORCE_METHODS,
        default="min-norm",
        help="contact forces: min-norm (Eq. 13, default) or traction-optimal (min max rho_i)",
    )
    p.add_argument("--contact", choices=CONTACT_MODELS, default="exact")
    p.add_argument("--lump-mass", action="store_true", help="all mass at G, as the paper does")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run_analyze)


def _posture(args: argparse.Namespace, vehicle, slope: float, heading: float, friction: float):
    if args.posture == "nominal":
        return nominal_on_slope(vehicle, slope, heading, args.contact)
    from hylos.cli.posture_commands import posture_for  # issue 3's module

    return posture_for(
        args.posture, vehicle, slope, heading, friction, contact_model=args.contact,
        stability_method=args.stability, lump_mass=args.lump_mass,
    )  # fmt: skip


def run_analyze(args: argparse.Namespace) -> int:
    vehicle = get_vehicle(args.robot)
    slope, heading = math.radians(args.slope), math.radians(args.heading)
    friction = vehicle.friction if args.friction is None else args.friction
    try:
        q, pose, terrain = _posture(args, vehicle, slope, heading, friction)
    except UnreachablePostureError as exc:  # NoAdmissiblePostureError included: a result
        # ("no admissible / reachable posture here"), not bad input: 3, as optimize's
        print(f"hylos: error: {exc}; exit status 3", file=sys.stderr)
        return 3
    result = analyze(
        vehicle,
        q,
        pose,
        terrain,
        friction=args.friction,  # None: the vehicle's, with its source
        contact_model=args.contact,
        stability_method=args.stability,
        lump_mass=args.lump_mass,
        forces=args.forces,
    )
    data = result.to_dict()  # "joints": the unit in each key (slides in m, hinges in rad)
    data["posture"] = args.posture
    source = getattr(vehicle, "nominal_source", None)  # file vehicles: where q_nominal is from
    if isinstance(source, str) and source:
        data["nominal_source"] = source
    data["slope_deg"] = args.slope
    data["heading_deg"] = args.heading
    if args.json:
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_table(data))
    return 0


def _r(x: float) -> float:
    """Round to the printed precision without showing a negative zero."""
    return round(x, 2) + 0.0


def format_table(d: dict) -> str:
    """Readable table of an analysis dict (see PostureAnalysis.to_dict)."""
    source = d.get("nominal_source")
    nominal_from = f" from {source}" if d["posture"] == "nominal" and source else ""
    lines = [
        f"{d['vehicle']} on a {d['slope_deg']:g} deg slope, heading {d['heading_deg']:g} deg, "
        f"{d['posture']} posture{nominal_from} (friction {d['friction']:g} "
        f"({d['friction_source']}), "
        f"stability: {d['stability_method']})",
        "",
        f"{'wheel':<6}{'f_t [N]':>10}{'f_l [N]':>10}{'f_n [N]':>10}{'|f_tl| [N]':>12}"
        f"{'rho':>8}  slipping",
    ]
    for w in d["wheels"]:
        rho = "inf" if w["rho"] is None else f"{w['rho']:.3f}"
        ft, fl, fn = (w[k] + 0.0 for k in ("traction_N", "lateral_N", "normal_N"))
        lines.append(
            f"{w['leg']:<6}{_r(ft):>10.2f}{_r(fl):>10.2f}{_r(fn):>10.2f}"
            f"{w['tangential_N']:>12.2f}{rho:>8}  {'YES' if w['slipping'] else 'no'}"
        )
    lines += _margin_lines(d)
    phi = "inf (not admissible)" if d["phi"] is None else f"{d['phi']:.4g}"
    rho_max = "inf" if d["rho_max"] is None else f"{d['rho_max']:.3f}"
    pose = d["pose"]
    lines += [
        "",
        f"stability margin m_s = {d['stability_margin_deg']:.2f} deg "
        f"({d['stability_margin_rad']:.4f} rad)",
        f"max traction ratio   = {rho_max} (limit f_s = {d['friction']:g})" + _min_norm_note(d),
        f"Phi (Eq. 12)         = {phi}",
        f"roll = {pose['roll_deg']:.2f} deg, pitch = {pose['pitch_deg']:.2f} deg, "
        f"mass = {d['total_mass_kg']:.2f} kg",
        f"verdict: {'stable' if d['stable'] else 'TIPS OVER'}, "
        f"{'controllable' if d['controllable'] else 'NOT controllable (slips)'}",
        "",
    ]
    if "effective_support" in d:
        lines[-1:-1] = _effective_lines(d)
    return "\n".join(lines)


def _effective_lines(d: dict) -> list[str]:
    """A vehicle with passive joints: what its m_s is taken over (docs/vehicle-files.md)."""
    vertices = ", ".join("+".join(v["wheels"]) for v in d["effective_support"]) or "none"
    out = [
        f"passive joints: m_s is taken over the effective support polygon ({vertices}; a "
        "wheel set carries its load at one point, the passive joints at zero torque); over "
        f"all contacts m_s would be {d['contact_margin_deg']:.2f} deg",
    ]
    if d["contact_margin_rad"] > 0 >= d["stability_margin_rad"]:
        out.append(
            "warning: the contacts' polygon would hold it, but a passive joint keeps the load "
            "from moving to the other wheels: it tips over"
        )
    return out


#: label and unit of each non-angle margin's JSON key (see hylos.analysis.MARGIN_KEYS)
_MARGIN_COLUMNS = {
    "stability_margin_m": ("static margin", "m"),
    "stability_margin_J": ("energy margin", "J"),
    "stability_margin_normalised_m": ("normalised energy margin", "m"),
}


def _margin_lines(d: dict) -> list[str]:
    """The tip-over axis table: theta [deg], and the chosen static/energy margin per axis."""
    key = next((k for k in _MARGIN_COLUMNS if k in d), None)
    effective = []
    if d.get("effective_tipover_axes"):
        effective = ["", f"{'effective tip-over axis':<24}{'theta [deg]':>12}"] + [
            f"{a['axis']:<24}{a['theta_deg']:>12.2f}" for a in d["effective_tipover_axes"]
        ]
    if key is None:
        lines = ["", f"{'tip-over axis':<14}{'theta [deg]':>12}"]
        return (
            lines
            + [f"{a['axis']:<14}{a['theta_deg']:>12.2f}" for a in d["tipover_axes"]]
            + effective
        )
    label, unit = _MARGIN_COLUMNS[key]
    per_axis = key.replace("stability_margin", "margin")
    lines = ["", f"{'tip-over axis':<14}{'theta [deg]':>12}{f'margin [{unit}]':>14}"]
    for a in d["tipover_axes"]:
        lines.append(f"{a['axis']:<14}{a['theta_deg']:>12.2f}{a[per_axis]:>14.4f}")
    where = "of the effective polygon" if effective else ""
    lines.append(f"{label} = {d[key]:.4f} {unit} (lowest axis{where and ' ' + where})")
    return lines + effective


def _min_norm_note(d: dict) -> str:
    """', min-norm forces (Eq. 13): X' after the traction-optimal max rho."""
    if d.get("forces_method") != "traction-optimal":
        return ""
    mn = d["rho_max_min_norm"]
    shown = "inf" if mn is None else f"{mn:.3f}"
    return f"; traction-optimal forces, min-norm (Eq. 13) would ask {shown}"
