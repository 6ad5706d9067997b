"""The result of a slope map (Fig. 8): its limits, the grid values they come from, and its files.

:class:`SlopeMap` is what :func:`hylos.posture.slope_map.slope_map` returns; ``to_dict`` is the
content of ``slope_map.json``, ``write_csv`` writes ``slope_limits.csv`` and ``slope_grid.csv``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hylos.criteria.stability import margin_unit
from hylos.errors import InvalidParameterError
from hylos.outputs import atomic_open, write_json

POSTURES = ("nominal", "suboptimal", "optimal")
CRITERIA = ("stability", "controllability", "workspace")
#: the extra limit of ``forces="traction-optimal"``: max rho_i < f_s with those forces
TRACTION_OPTIMAL = "traction-optimal controllability"


@dataclass(frozen=True)
class SlopeMap:
    """Limits of Fig. 8 and the grid values they come from.

    Attributes
    ----------
    vehicle : vehicle name; friction: f_s.
    postures : names, the first axis of every array below.
    slopes : (n_eta,) grid slopes eta_s [rad]; headings: (n_theta,) theta_s [rad].
    margin : (n_post, n_theta, n_eta) the stability margin in the method's unit (m_s [rad] for
        the angles, [m] static, [J] energy; -inf where the posture does not exist).
    rho_max : (n_post, n_theta, n_eta) (inf where a wheel is unloaded or the posture is absent).
    workspace_margin : (n_post, n_theta, n_eta) smallest joint-limit margin [rad] (< 0 outside).
    beyond_reach : (n_post, n_theta, n_eta) bool, True where a leg of the sub-optimal posture
        cannot reach its wheel and the criteria come from the contacts alone with the whole mass
        at G (the paper's model of Section 3.2: telescopic, massless legs).
    limits : {criterion: (n_post, n_theta) largest slope [rad]} for stability, controllability,
        workspace.
    bounded : {criterion: (n_post, n_theta) bool} False where nothing failed on the grid.
    compute_time : {posture: seconds}.
    computed : (n_post, n_theta, n_eta) bool, False where the optimal posture was not solved
        because every criterion had already failed at a smaller slope of that heading (the
        limits are first crossings: larger slopes cannot change them); margin, rho_max and
        workspace_margin are NaN there ("nan" in slope_grid.csv).
    pending : postures asked for but not computed yet (a partial map given to
        ``on_posture_done``; empty for a finished map).
    rho_max_traction_optimal : (n_post, n_theta, n_eta) max rho_i of the traction-optimal
        forces (``forces="traction-optimal"``), else None; its limit is TRACTION_OPTIMAL.
    """

    vehicle: str
    friction: float
    postures: tuple[str, ...]
    slopes: np.ndarray
    headings: np.ndarray
    margin: np.ndarray
    rho_max: np.ndarray
    workspace_margin: np.ndarray
    beyond_reach: np.ndarray
    limits: dict
    bounded: dict
    compute_time: dict
    stability_method: str = "force-angle"
    contact_model: str = "exact"
    computed: np.ndarray | None = None
    pending: tuple[str, ...] = ()
    rho_max_traction_optimal: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.computed is None:
            object.__setattr__(self, "computed", np.ones(np.shape(self.margin), dtype=bool))
        object.__setattr__(self, "pending", tuple(self.pending))
        names = ("slopes", "headings", "margin", "rho_max", "workspace_margin", "beyond_reach")
        for name in (*names, "computed", "rho_max_traction_optimal"):
            if getattr(self, name) is None:
                continue
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("limits", "bounded"):
            d = {}
            for k, v in getattr(self, name).items():
                arr = np.array(v)
                arr.setflags(write=False)
                d[k] = arr
            object.__setattr__(self, name, d)
        object.__setattr__(self, "compute_time", dict(self.compute_time))

    @property
    def criteria(self) -> tuple[str, ...]:
        """The limits this map holds: CRITERIA, then TRACTION_OPTIMAL when it was asked for."""
        return tuple(c for c in (*CRITERIA, TRACTION_OPTIMAL) if c in self.limits)

    def limit(self, posture: str, criterion: str, heading: float) -> float:
        """The limit slope [rad] of ``posture`` for ``criterion`` at the grid heading nearest to
        ``heading`` [rad]."""
        if posture not in self.postures:
            raise InvalidParameterError(
                f"posture {posture!r} not in this map; it has {', '.join(self.postures)}"
            )
        if criterion not in self.criteria:
            raise InvalidParameterError(
                f"criterion {criterion!r} unknown; choose one of {', '.join(self.criteria)}"
            )
        d = np.abs((self.headings - heading + np.pi) % (2 * np.pi) - np.pi)
        return float(self.limits[criterion][self.postures.index(posture), int(np.argmin(d))])

    def to_dict(self) -> dict:
        """JSON-friendly content: settings, per-heading limits [deg], timings."""
        out = {
            "vehicle": self.vehicle,
            "friction": self.friction,
            "stability_method": self.stability_method,
            "margin_unit": margin_unit(self.stability_method),
            "forces": "traction-optimal" if TRACTION_OPTIMAL in self.limits else "min-norm",
            "contact_model": self.contact_model,
            "slopes_deg": np.degrees(self.slopes).tolist(),
            "headings_deg": np.degrees(self.headings).tolist(),
            "compute_time_s": self.compute_time,
            "postures_pending": list(self.pending),
            "grid_points_not_computed": {
                name: int(np.count_nonzero(~self.computed[k]))
                for k, name in enumerate(self.postures)
            },
            "limits_deg": {},
        }
        for k, name in enumerate(self.postures):
            out["limits_deg"][name] = {
                crit: {
                    "limit": np.degrees(self.limits[crit][k]).tolist(),
                    "bounded": self.bounded[crit][k].tolist(),
                }
                for crit in self.criteria
            }
        return out

    def write_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, self.to_dict())  # atomic, strict JSON (non-finite as null)
        return path

    def write_csv(self, directory: str | Path) -> tuple[Path, Path]:
        """Write ``slope_limits.csv`` (one row per posture and heading) and ``slope_grid.csv``
        (one row per posture, heading and slope) into ``directory``; angles in degrees."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        lim_path, grid_path = d / "slope_limits.csv", d / "slope_grid.csv"
        with atomic_open(lim_path, "w", newline="") as fh:
            w = csv.writer(fh)
            head = ["posture", "heading_deg"]
            for c in self.criteria:
                head += [f"{c.replace(' ', '_')}_limit_deg", f"{c.replace(' ', '_')}_bounded"]
            w.writerow(head)
            for k, name in enumerate(self.postures):
                for j, th in enumerate(self.headings):
                    row = [name, f"{math.degrees(th):.6g}"]
                    for c in self.criteria:
                        row += [
                            f"{math.degrees(self.limits[c][k, j]):.6g}",
                            int(self.bounded[c][k, j]),
                        ]
                    w.writerow(row)
        with atomic_open(grid_path, "w", newline="") as fh:
            w = csv.writer(fh)
            traction = self.rho_max_traction_optimal
            w.writerow(
                ["posture", "heading_deg", "slope_deg",
                 f"margin_{margin_unit(self.stability_method)}", "rho_max", "workspace_rad"]
                + ["rho_max_traction_optimal"] * (traction is not None)
            )  # fmt: skip
            for k, name in enumerate(self.postures):
                for j, th in enumerate(self.headings):
                    for i, eta in enumerate(self.slopes):
                        w.writerow(
                            [
                                name,
                                f"{math.degrees(th):.6g}",
                                f"{math.degrees(eta):.6g}",
                                f"{self.margin[k, j, i]:.9g}",
                                f"{self.rho_max[k, j, i]:.9g}",
                                f"{self.workspace_margin[k, j, i]:.9g}",
                            ]
                            + ([] if traction is None else [f"{traction[k, j, i]:.9g}"])
                        )
        return lim_path, grid_path
