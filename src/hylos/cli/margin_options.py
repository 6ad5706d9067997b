"""``--stability`` and ``--forces`` for ``hylos optimize`` and ``hylos slope-map`` (issue 16).

The optimiser's Phi (Eq. 12) needs tip-over angles: it uses the asked method when that is an
angle (force-angle, axis-centre) and the force-angle theta_i otherwise; the static or energy
margin and the traction-optimal rho_max of the optimum are then reported beside it.
"""

from __future__ import annotations

import argparse
import math

from hylos.criteria.stability import ANGLE_METHODS, STABILITY_METHODS
from hylos.kinetostatics.traction_optimal import FORCE_METHODS


def add_margin_flags(p: argparse.ArgumentParser, stability_note: str) -> None:
    """Add ``--stability`` and ``--forces`` (defaults: force-angle, min-norm)."""
    p.add_argument(
        "--stability",
        choices=STABILITY_METHODS,
        default="force-angle",
        help="tip-over margin: force-angle (default), axis-centre, static [m], energy [J], "
        f"energy-normalised [m]; {stability_note} (docs/margins.md)",
    )
    p.add_argument(
        "--forces",
        choices=FORCE_METHODS,
        default="min-norm",
        help="contact forces reported: min-norm (Eq. 13, default) or traction-optimal "
        "(min max rho_i; also the limit 'traction-optimal controllability' of a slope map)",
    )


def phi_stability(method: str) -> str:
    """The angle method Phi uses for ``method``."""
    return method if method in ANGLE_METHODS else "force-angle"


def optimum_margins(
    vehicle, res, terrain, method: str, forces: str, contact_model="exact", lump_mass=False
) -> dict:
    """Extra JSON keys of an optimum: the chosen static/energy margin and, with
    ``forces="traction-optimal"``, the traction-optimal max rho (the optimiser itself used
    Eq. 13's forces); evaluated with the optimiser's contact model and mass model."""
    from hylos.analysis import MARGIN_KEYS, evaluate

    extra: dict = {"stability_method": method, "forces_method": forces}
    if method in ANGLE_METHODS and forces == "min-norm":
        return extra
    ev = evaluate(
        vehicle, res.q, res.pose.position, res.pose.rotation, terrain,
        stability_method=method, forces=forces, allow_outside_limits=True,
        contact_model=contact_model, lump_mass=lump_mass,
    )  # fmt: skip
    if method in MARGIN_KEYS:
        extra[MARGIN_KEYS[method]] = float(ev.method_margin)
        extra["margin_unit"] = ev.margin_unit
    if forces == "traction-optimal":
        extra["rho_max_traction_optimal"] = _finite(float(ev.rho.max()))
        extra["rho_max_min_norm"] = _finite(float(ev.rho_min_norm.max()))
    return extra


def _finite(x: float) -> float | None:
    """x, or None (JSON null) for +inf: an unloaded wheel."""
    return x if math.isfinite(x) else None


def optimum_margin_lines(d: dict) -> list[str]:
    """Printed lines for :func:`optimum_margins`' keys."""
    from hylos.analysis import MARGIN_KEYS

    lines = []
    key = MARGIN_KEYS.get(d.get("stability_method", ""))
    if key and key in d:
        lines.append(f"{d['stability_method']} margin = {d[key]:.4f} {d['margin_unit']}")
    if d.get("forces_method") == "traction-optimal":
        rho = d["rho_max_traction_optimal"]
        shown = "inf (no distribution keeps every wheel loaded)" if rho is None else f"{rho:.4f}"
        lines.append(
            f"traction-optimal rho_max = {shown} (the optimum was found with Eq. 13's forces)"
        )
    return lines
