"""``hylos optimize`` and ``hylos slope-map`` (issue 3), and :func:`posture_for` for analyze.

Register with ``add_optimize_parser(sub)`` and ``add_slope_map_parser(sub)``; handlers raise
:class:`~hylos.errors.HylosError` and leave the printing of errors to ``hylos.cli.main``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TextIO

import numpy as np

from hylos.analysis import check_slope, nominal_on_slope, slope_terrain
from hylos.cli.argtypes import (
    angle_degrees,
    friction_coefficient,
    output_folder,
    positive_float,
    slope_degrees,
)
from hylos.cli.margin_options import (
    add_margin_flags,
    optimum_margin_lines,
    optimum_margins,
    phi_stability,
)
from hylos.errors import InvalidParameterError, NoAdmissiblePostureError
from hylos.kinetostatics.contact import CONTACT_MODELS
from hylos.model.vehicle import Vehicle
from hylos.outputs import RunFolder, check_output_dir
from hylos.posture.ground_check import buried_joints, buried_text
from hylos.posture.optimal import METHODS, optimal_posture
from hylos.posture.slope_map import POSTURES, slope_map, suboptimal_on_slope
from hylos.progress import Progress


def posture_for(
    name: str,
    vehicle: Vehicle,
    slope: float,
    heading: float,
    friction: float | None = None,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    lump_mass: bool = False,
):
    """(q, pose, terrain) of posture ``name`` on the slope of Fig. 7 (slope, heading in rad).

    ``"nominal"``: the rigid nominal posture; ``"suboptimal"``: Section 4.4/5 (raises
    :class:`~hylos.errors.UnreachablePostureError` outside the leg workspace); ``"optimal"``:
    :func:`~hylos.posture.optimal.optimal_posture` (SLSQP), which refuses with
    :class:`~hylos.errors.NoAdmissiblePostureError` when it finds no admissible posture. The
    posture is built with the given contact model, stability method and mass model (the ones
    the analysis then reports).
    """
    if name not in POSTURES:
        raise InvalidParameterError(
            f"posture {name!r} unknown; choose one of {', '.join(POSTURES)}"
        )
    check_slope(slope, heading)
    if name == "nominal":
        return nominal_on_slope(vehicle, slope, heading, contact_model)
    if name == "suboptimal":
        sol, terrain = _suboptimal_within_reach(vehicle, slope, heading, contact_model)
        return sol.q, sol.pose, terrain
    terrain = slope_terrain(slope)
    res = optimal_posture(
        vehicle, terrain, heading, friction=friction, contact_model=contact_model,
        stability_method=phi_stability(stability_method), lump_mass=lump_mass,
    )  # fmt: skip
    if not res.admissible:
        raise NoAdmissiblePostureError(_not_admissible_text(res))
    buried = buried_joints(vehicle, res.q, res.pose.position, res.pose.rotation, terrain)
    if buried:
        raise NoAdmissiblePostureError(_buried_text(buried))
    # admissible: each joint bound met to the optimiser's feasibility tolerance (an answer at
    # a hard limit may be up to that beyond it); analysed at the limit (evaluate checks 1e-9)
    return np.clip(res.q, vehicle.q_lower, vehicle.q_upper), res.pose, terrain


def _suboptimal_within_reach(vehicle: Vehicle, slope: float, heading: float, contact_model: str):
    """The sub-optimal posture (level body, Eq. 28 wheelbases) at the nominal clearance; where
    the legs cannot reach it there, at the nearest clearance they can (what the controller's
    guard targets: :func:`hylos.posture.suboptimal_reach.reachable_posture`), said on stderr.
    Raises the nominal clearance's :class:`~hylos.errors.UnreachablePostureError` when no
    clearance realises it."""
    from hylos.errors import UnreachablePostureError
    from hylos.posture.slope_map import suboptimal_vector
    from hylos.posture.suboptimal_reach import reachable_posture
    from hylos.posture.vector import Z_G

    try:
        return suboptimal_on_slope(vehicle, slope, heading, contact_model=contact_model)
    except UnreachablePostureError as at_nominal:
        terrain = slope_terrain(slope)
        p = suboptimal_vector(vehicle)
        try:
            sol = reachable_posture(
                vehicle, p, terrain, (0.0, 0.0), heading, contact_model=contact_model
            )
        except UnreachablePostureError:
            raise at_nominal from None
        if sol.method == "joint-space":  # legs that cannot level the body here at all
            print(
                "hylos: the legs cannot level the body here (realisable postures: a manifold "
                "of p); the most level configuration they allow: roll "
                f"{math.degrees(float(sol.pose.roll)):.2f} deg, pitch "
                f"{math.degrees(float(sol.pose.pitch)):.2f} deg, z_g = {sol.p[Z_G]:.4f} m",
                file=sys.stderr,
            )
            return sol, terrain
        print(
            f"hylos: the sub-optimal posture at the nominal clearance z_g = {p[Z_G]:.4f} m is "
            f"outside the legs' workspace here; clearance adapted to z_g = {sol.p[Z_G]:.4f} m "
            "(the nearest the legs realise, as the posture controller's guard does)",
            file=sys.stderr,
        )
        return sol, terrain


def _buried_text(buried) -> str:
    return (
        f"the optimal posture found puts {buried_text(buried)}, which no vehicle can take (the "
        "optimiser keeps only the hips above a clearance); not admissible"
    )


def _not_admissible_text(res) -> str:
    return (
        "no posture within the leg workspace satisfies the constraints on this slope: "
        f"{res.failed_constraint} fails "
        f"(largest violation {res.max_violation:.3g}; status {res.status.value})"
    )


def _vehicle(name: str) -> Vehicle:
    from hylos.model.registry import get_vehicle

    return get_vehicle(name)


# --- hylos optimize ---------------------------------------------------------------------------
def add_optimize_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "optimize",
        help="optimal posture p* = argmin Phi (Eq. 12) on a slope, within the leg workspace",
        description="Find the posture vector p = (roll, pitch, z_g, x_i) (Eq. 15) that minimises "
        "Phi (Eq. 12, forces by Eq. 13) on a planar slope, within the leg workspace, and print "
        "it with the criteria at the optimum.",
    )
    p.add_argument(
        "--slope", type=slope_degrees, required=True, help="slope eta_s [deg], in [0, 90)"
    )
    p.add_argument(
        "--heading",
        type=angle_degrees,
        required=True,
        help="heading theta_s of the vehicle x axis from the downhill line of maximum slope [deg]",
    )
    p.add_argument("--robot", default="hylos", help="built-in name or MJCF/URDF/TOML file")
    p.add_argument("--friction", type=friction_coefficient, help="friction f_s (default: robot's)")
    p.add_argument("--method", choices=METHODS, default="slsqp", help="slsqp (default) or cg")
    add_margin_flags(p, "the force-angle theta_i enter Phi unless axis-centre is asked")
    p.add_argument("--contact", choices=CONTACT_MODELS, default="exact")
    p.add_argument("--lump-mass", action="store_true", help="all mass at G, as the paper does")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run_optimize)


def run_optimize(args: argparse.Namespace) -> int:
    vehicle = _vehicle(args.robot)
    slope, heading = math.radians(args.slope), math.radians(args.heading)
    check_slope(slope, heading)
    res = optimal_posture(
        vehicle, slope_terrain(slope), heading, friction=args.friction, method=args.method,
        contact_model=args.contact, stability_method=phi_stability(args.stability),
        lump_mass=args.lump_mass,
    )  # fmt: skip
    data = res.to_dict()
    data.update(vehicle=vehicle.name, slope_deg=args.slope, heading_deg=args.heading)
    data.update(
        optimum_margins(
            vehicle,
            res,
            slope_terrain(slope),
            args.stability,
            args.forces,
            contact_model=args.contact,
            lump_mass=args.lump_mass,
        )  # fmt: skip
    )
    buried = buried_joints(
        vehicle, res.q, res.pose.position, res.pose.rotation, slope_terrain(slope)
    )
    data["buried_joints"] = {name: depth for name, depth in buried}  # [m] below the ground
    if buried and data["admissible"]:
        data["admissible"] = False
        data["failed_constraint"] = f"{buried[0][0]} above the ground ({buried[0][1]:.3f} m below)"
    if args.json:
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_optimum(data, vehicle.leg_names))
    if not res.admissible:
        print(
            f"hylos: error: {_not_admissible_text(res)}; the best posture found is shown, it is "
            "not admissible; exit status 3",
            file=sys.stderr,
        )
        return 3
    if buried:
        print(f"hylos: error: {_buried_text(buried)}; exit status 3", file=sys.stderr)
        return 3
    return 0


def format_optimum(d: dict, legs: tuple[str, ...]) -> str:
    """A short human-readable report of :meth:`OptimalPosture.to_dict`."""
    lines = [
        f"{d['vehicle']} on a {d['slope_deg']:g} deg slope, heading {d['heading_deg']:g} deg",
        f"status: {d['status']} ({d['message']})",
        f"method: {d['method']}, {d['iterations']} iterations, {d['evaluations']} batched "
        f"evaluations, {1000 * d['solve_time_s']:.1f} ms",
        f"Phi = {d['phi']}" if d["phi"] is not None else "Phi = inf (not admissible)",
        *([f"NOT ADMISSIBLE: {d['failed_constraint']} fails"] if not d["admissible"] else []),
        "posture p*:",
    ]
    for key, val in d["posture"].items():
        name, unit = key.rsplit("_", 1)
        shown, unit = (math.degrees(val), "deg") if unit == "rad" else (val, unit)
        lines.append(f"  {name:>8s} = {shown:+.4f} {unit}")
    lines.append(
        f"stability margin m_s = {d['stability_margin_deg']:.2f} deg, rho_max = "
        f"{'inf (a wheel is unloaded)' if d['rho_max'] is None else round(d['rho_max'], 4)} (f_s = "
        f"{d['friction']:g}); stable: {d['stable']}, controllable: {d['controllable']}"
    )
    normals = ", ".join(f"{leg} {f:.1f}" for leg, f in zip(legs, d["normal_forces_N"], strict=True))
    lines.append(f"normal forces [N]: {normals}")
    lines.append("active workspace bounds: " + (", ".join(d["active_bounds"]) or "none"))
    lines += optimum_margin_lines(d)
    return "\n".join(lines) + "\n"


# --- hylos slope-map --------------------------------------------------------------------------
def add_slope_map_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "slope-map",
        help="stability / controllability / workspace limit slopes per heading (Fig. 8)",
        description="For each heading, the largest slope at which each posture is still stable "
        "(m_s > 0), controllable (rho_max < f_s) and within the leg workspace (Section 5.1, "
        "Fig. 8). Writes slope_limits.csv, slope_grid.csv, slope_map.json and slope_map.png.",
    )
    p.add_argument("--robot", default="hylos", help="built-in name or MJCF/URDF/TOML file")
    p.add_argument("--friction", type=friction_coefficient, help="friction f_s (default: robot's)")
    p.add_argument(
        "--postures",
        type=posture_list,
        default=None,
        help="comma-separated postures among nominal,suboptimal,optimal (default: all; the "
        "nominal only for a vehicle with no posture joints)",
    )
    p.add_argument("--resolution", type=positive_float, default=1.0, help="slope step [deg]")
    p.add_argument(
        "--heading-resolution", type=positive_float, default=5.0, help="heading step [deg]"
    )
    p.add_argument("--max-slope", type=positive_float, default=60.0, help="largest slope [deg]")
    add_margin_flags(p, "the stability limit is the same for all but axis-centre")
    p.add_argument("--out", required=True, type=output_folder, help="output directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_slope_map)


def posture_list(text: str) -> tuple[str, ...]:
    """argparse type: 'nominal,optimal' -> ('nominal', 'optimal'), names checked."""
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [n for n in names if n not in POSTURES]
    if not names or bad or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"postures {text!r}: give distinct names among {', '.join(POSTURES)}, comma-separated"
        )
    return names


class SlopeMapProgress:
    """The slope map's ``progress(posture, done, total)`` callback, drawn by
    :class:`hylos.progress.Progress` on stderr: one bar per posture (off a terminal, a line per
    10 % and per posture)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream
        self.bar: Progress | None = None

    def __call__(self, label: str, done: int, total: int) -> None:
        if self.bar is None or label != self.bar.label:
            self.close()
            self.bar = Progress(total, label, stream=self.stream)
        self.bar.set(done, total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_slope_map(args: argparse.Namespace) -> int:
    vehicle = _vehicle(args.robot)
    if not args.max_slope < 89.0:
        raise InvalidParameterError(f"--max-slope {args.max_slope:g}: must be below 89 deg")
    check_output_dir(args.out)
    postures = args.postures
    if postures is None:  # the default: every posture the vehicle has
        postures = POSTURES if vehicle.has_posture_joints else ("nominal",)
        if not vehicle.has_posture_joints:
            print(
                f"hylos: {vehicle.name!r} has no posture joints: mapping its nominal posture "
                "only (the sub-optimal and optimal postures are the nominal one)",
                file=sys.stderr,
            )
    with RunFolder(args.out, getattr(args, "argv", ()), SLOPE_MAP_FILES) as run:

        def write_partial(name: str, partial) -> None:
            # each finished posture's map is on disk before the next one starts: an
            # interrupted run keeps them (slope_map.json lists the postures still pending,
            # run.json says the run is not complete)
            if partial.pending:
                write_slope_map(partial, run.path)

        bar = None if args.no_progress else SlopeMapProgress()
        try:
            result = slope_map(
                vehicle,
                friction=args.friction,
                postures=postures,
                resolution=math.radians(args.resolution),
                heading_resolution=math.radians(args.heading_resolution),
                max_slope=math.radians(args.max_slope),
                progress=bar,
                on_posture_done=write_partial,
                stability_method=args.stability,
                forces=args.forces,
            )
        finally:
            if bar is not None:
                bar.close()
        paths = write_slope_map(result, run.path)
        run.complete()
    sys.stdout.write(format_limits(result))
    for path in paths:
        sys.stdout.write(f"wrote {path}\n")
    return 0


#: The files of ``hylos slope-map`` in its --out folder.
SLOPE_MAP_FILES = ("slope_limits.csv", "slope_grid.csv", "slope_map.json", "slope_map.png")


def write_slope_map(result, out: Path) -> tuple[Path, ...]:
    """Write :data:`SLOPE_MAP_FILES` into ``out`` (each atomically); returns their paths."""
    import matplotlib.pyplot as plt

    from hylos.report.slope_map_figure import slope_map_figure

    lim, grid = result.write_csv(out)
    js = result.write_json(out / "slope_map.json")
    fig_path = out / "slope_map.png"
    plt.close(slope_map_figure(result, fig_path))
    return lim, grid, js, fig_path


def format_limits(result) -> str:
    """Limits at theta_s = 0 and pi/2 (and the minimum over headings) per posture, in deg."""
    lines = [
        f"{result.vehicle}, f_s = {result.friction:g}: limit slopes [deg] "
        "(>= means not reached on the grid)",
        f"{'posture':>11s} {'criterion':>16s} {'theta=0':>8s} {'theta=90':>9s} {'min':>8s}",
    ]
    for k, name in enumerate(result.postures):
        for crit in result.criteria:
            lim = np.degrees(result.limits[crit][k])
            bnd = result.bounded[crit][k]

            def cell(j: int, lim=lim, bnd=bnd) -> str:
                return ("" if bnd[j] else ">=") + f"{lim[j]:.1f}"

            j90 = int(np.argmin(np.abs(result.headings - math.pi / 2)))
            lines.append(f"{name:>11s} {crit:>16s} {cell(0):>8s} {cell(j90):>9s} {lim.min():8.1f}")
    return "\n".join(lines) + "\n"
