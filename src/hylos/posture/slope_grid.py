"""The criteria at the grid points of a slope map (Section 5.1, Fig. 8), batched over the grid.

:class:`PlaneStack` holds one plane per batch element; :func:`batch_criteria` evaluates
configurations on it (margin of any stability method, rho_max of Eq. 13 and, when asked, of the
traction-optimal forces); :func:`lumped_criteria` does the same from wheel centres alone (the
paper's telescopic, massless legs beyond the leg reach); :func:`first_crossing` turns a
criterion's margin along the slope axis into a limit slope.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.criteria.margins import axis_margins
from hylos.criteria.stability import ANGLE_METHODS, stability_margin, tipover_angles
from hylos.criteria.traction import traction_ratios
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.statics import applied_wrench, solve_contact_forces
from hylos.kinetostatics.traction_optimal import traction_optimal_forces
from hylos.kinetostatics.velocity import locomotion_matrices, stack_locomotion
from hylos.model.vehicle import ChainGeometry
from hylos.terrain.base import Terrain


class PlaneStack(Terrain):
    """A batch of planes through the origin, slope ``slopes[b]`` descending towards world +x.

    Queries must have the batch axis first: points of shape (B, ..., 2|3) [m].
    """

    name = "plane stack"
    planar = True  # one plane per batch element: its normal is the same everywhere

    def __init__(self, slopes: npt.ArrayLike) -> None:
        self.slopes = np.asarray(slopes, dtype=float)
        self._n = np.stack(
            [np.sin(self.slopes), np.zeros_like(self.slopes), np.cos(self.slopes)], -1
        )
        self._g = -np.tan(self.slopes)

    def _shape(self, a: np.ndarray, arr: np.ndarray) -> np.ndarray:
        return arr.reshape(arr.shape[:1] + (1,) * (a.ndim - 2) + arr.shape[1:])

    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        a = self._xy(xy)
        return self._shape(a, self._g) * a[..., 0]

    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        a = self._xy(xy)
        return np.broadcast_to(self._shape(a, self._n), a.shape[:-1] + (3,)).copy()


def first_crossing(slopes: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest slope before ``values`` (..., n_eta) first drops to <= 0, linearly interpolated.

    Returns (limit (...) [rad], bounded (...) bool). A criterion failing at the first grid slope
    gives that slope's value ... i.e. slopes[0]; one never failing gives slopes[-1], unbounded.
    """
    v = np.asarray(values, dtype=float)
    v = np.where(np.isnan(v), -np.inf, v)
    fail = v <= 0
    bounded = np.any(fail, axis=-1)
    k = np.argmax(fail, axis=-1)
    km = np.maximum(k - 1, 0)
    a = np.take_along_axis(v, km[..., None], -1)[..., 0]
    b = np.take_along_axis(v, k[..., None], -1)[..., 0]
    s0, s1 = slopes[km], slopes[k]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(np.isfinite(b) & (a > b), a / (a - b), 0.0)
    frac = np.clip(np.nan_to_num(frac), 0.0, 1.0)
    limit = np.where(k == 0, slopes[0], s0 + frac * (s1 - s0))
    limit = np.where(bounded, limit, slopes[-1])
    return limit, bounded


def lumped_criteria(vehicle, centers, pos, R, slopes, contact_model, stability_method, forces):
    """Margin (in the method's unit), rho_max (Eq. 13) and the traction-optimal rho_max (or
    None) from wheel centres alone (zero steering: axis = platform y), mass at G."""
    axis = np.broadcast_to(np.array([0.0, 1.0, 0.0]), centers.shape)
    chain = ChainGeometry(
        wheel_center=centers, wheel_axis=axis, wheel_rotation=np.empty(0), joint_axis=np.empty(0),
        joint_anchor=np.empty(0), joint_is_slide=np.empty(0), subtree_com=np.empty(0),
        subtree_mass=np.empty(0), com=np.zeros(centers.shape[:-2] + (3,)),
        mass=vehicle.total_mass,
    )  # fmt: skip
    terrain = PlaneStack(slopes)
    contact = contact_geometry(pos, R, chain, vehicle.wheel_radius, terrain, contact_model)
    w = applied_wrench(R, chain.com, chain.mass)
    L = stack_locomotion(locomotion_matrices(contact))
    f_mn = solve_contact_forces(L, w).forces
    rho_to = None
    if forces == "traction-optimal":
        rho_to = traction_optimal_forces(L, w, f_mn).rho_max
    f_w = np.einsum("...ij,...j->...i", R, w[..., :3])
    if stability_method in ANGLE_METHODS:
        theta = tipover_angles(
            contact.point_world, pos, f_w, vehicle.support_cycle, None, stability_method
        )
        m = stability_margin(theta)
    else:
        m = np.min(
            axis_margins(stability_method, contact.point_world, pos, f_w, vehicle.support_cycle),
            axis=-1,
        )
    return m, np.max(traction_ratios(f_mn), axis=-1), rho_to


def batch_criteria(vehicle, q, pos, R, terrain, contact_model, stability_method, forces):
    """Margin (in the method's unit), rho_max (Eq. 13) and the traction-optimal rho_max (or
    None) of configurations on ``terrain`` (a PlaneStack or one plane)."""
    from hylos.analysis import evaluate  # lazy: hylos.analysis imports hylos.posture

    ev = evaluate(
        vehicle, q, pos, R, terrain,
        contact_model=contact_model, stability_method=stability_method,
        allow_outside_limits=True,  # reachability is a criterion of its own here
        forces=forces,
    )  # fmt: skip
    rho_to = np.max(ev.rho, axis=-1) if forces == "traction-optimal" else None
    return ev.method_margin, np.max(ev.rho_min_norm, axis=-1), rho_to
