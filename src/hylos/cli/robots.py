"""``hylos robots`` and ``hylos model export-mjcf``."""

from __future__ import annotations

import argparse
import json
import sys

from hylos.model.mobility import mobility_index
from hylos.model.registry import builtin_robot_names, get_vehicle, vehicle_mjcf
from hylos.outputs import check_output_file, write_text


def add_robots_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("robots", help="list the built-in vehicles")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run_robots)


def add_model_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("model", help="vehicle model tools")
    sub = p.add_subparsers(dest="model_command", required=True, metavar="COMMAND")
    e = sub.add_parser("export-mjcf", help="write the MuJoCo MJCF model of a vehicle")
    e.add_argument("file", help="output .xml path")
    e.add_argument("--robot", default="hylos", help="built-in name or model file")
    e.add_argument(
        "--simulation",
        action="store_true",
        help="write the model as the MuJoCo engine simulates it: ground plane, contact settings, "
        "Hylos-like actuators and wheel force sensors",
    )
    e.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    e.set_defaults(func=run_export_mjcf)


def run_robots(args: argparse.Namespace) -> int:
    rows = []
    for name in builtin_robot_names():
        vehicle = get_vehicle(name)
        info = vehicle.describe()
        info["mobility_index"] = mobility_index(vehicle).m
        rows.append(info)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    head = f"{'name':<12}{'legs':>5}{'joints':>8}{'posture':>9}{'steer':>7}{'wheel':>7}"
    head += f"{'mass [kg]':>11}{'mobility':>10}"
    print(head)
    for r in rows:
        print(
            f"{r['name']:<12}{len(r['legs']):>5}{r['joints_total']:>8}{r['posture_joints']:>9}"
            f"{r['steering_joints']:>7}{r['wheel_joints']:>7}{r['mass_kg']:>11.2f}"
            f"{r['mobility_index']:>10}"
        )
    return 0


def run_export_mjcf(args: argparse.Namespace) -> int:
    """Write the MJCF of ``--robot`` to FILE atomically; an existing FILE needs ``--force``."""
    out = check_output_file(args.file, force=getattr(args, "force", False))
    text = vehicle_mjcf(args.robot)
    if args.simulation:
        from hylos.sim.mujoco.model_build import build_simulation_model
        from hylos.terrain.plane import PlaneTerrain

        vehicle = get_vehicle(args.robot, backend="mujoco")
        _, _, spec = build_simulation_model(vehicle, text, PlaneTerrain())
        text = spec.to_xml()
    write_text(out, text)
    print(f"wrote {out}")
    return 0
