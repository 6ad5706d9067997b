"""Placing a vehicle on a terrain: the platform height, pitch and roll that put wheels on it.

Given the joint configuration q, the platform's horizontal position (x, y) and its yaw, the
remaining pose (z, pitch, roll) is solved so that every wheel touches the terrain (zero gap,
see :mod:`hylos.kinetostatics.contact`). With four wheels and three unknowns this is a
least-squares problem; a configuration whose residual gaps are not zero cannot have all its
wheels on the ground and raises :class:`~hylos.errors.WheelsOffGroundError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields
from hylos.errors import InvalidParameterError, WheelsOffGroundError
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_gaps
from hylos.model.vehicle import Vehicle
from hylos.terrain.base import Terrain

GAP_TOLERANCE = 1e-7  #: [m] largest wheel gap accepted as "on the ground"
#: [m] largest |x|, |y| of a placement: beyond it doubles cannot resolve GAP_TOLERANCE
MAX_COORDINATE = 1e6


@dataclass(frozen=True)
class Pose:
    """Platform pose: origin G in world [m] and yaw, pitch, roll [rad] (Z-Y-X)."""

    position: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray

    def __post_init__(self) -> None:
        for name in ("position", "yaw", "pitch", "roll"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        freeze_array_fields(self)

    @property
    def rotation(self) -> np.ndarray:
        """R_world_platform, (..., 3, 3)."""
        return platform_to_world(self.yaw, self.pitch, self.roll)


def attitude_on_normal(normal: npt.ArrayLike, yaw: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(pitch, roll) that make the platform z axis parallel to ``normal`` at the given yaw.

    With n' = Rz(yaw)^t n: roll = asin(-n'_y), pitch = atan2(n'_x, n'_z). On a plane of slope
    eta_s at heading theta_s this gives roll = asin(sin theta_s sin eta_s), as Eq. (29), and
    pitch = atan(cos theta_s tan eta_s); Eq. (29)'s printed pitch asin(cos theta_s sin eta_s) is
    exact only at theta_s = 0 or pi/2 (it is the roll-then-pitch order).
    """
    n = np.asarray(normal, dtype=float)
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    nx = c * n[..., 0] + s * n[..., 1]
    ny = -s * n[..., 0] + c * n[..., 1]
    roll = np.arcsin(np.clip(-ny, -1.0, 1.0))
    pitch = np.arctan2(nx, n[..., 2])
    return pitch, roll


def place_on_terrain(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    terrain: Terrain,
    xy: npt.ArrayLike = (0.0, 0.0),
    yaw: npt.ArrayLike = 0.0,
    contact_model: str = "exact",
    tolerance: float = GAP_TOLERANCE,
    max_iterations: int = 30,
) -> Pose:
    """Solve (z, pitch, roll) so that all wheels touch ``terrain`` (batched Gauss-Newton).

    Parameters
    ----------
    q : (..., n_legs, n_joints) joint configuration.
    xy : (..., 2) horizontal position of the platform origin G in world [m].
    yaw : (...) [rad].

    Raises
    ------
    WheelsOffGroundError
        When the least-squares residual leaves some wheel more than ``tolerance`` off the
        ground; the message names the wheels and their gaps.
    """
    q = vehicle.check_q(q)
    batch = q.shape[:-2]
    xy, yaw = _check_placement_inputs(terrain, xy, yaw, batch)
    x, gaps = _fit_pose(vehicle, q, terrain, xy, yaw, contact_model, max_iterations)
    g = gaps(x)
    worst = np.max(np.abs(g))
    if not np.isfinite(worst):
        raise WheelsOffGroundError(
            f"cannot place {vehicle.name!r} on {getattr(terrain, 'name', 'the terrain')!r} here: "
            "the terrain's height or normal under the wheels is not finite (position too far "
            "from the origin, or outside the terrain?)"
        )
    if worst > tolerance:
        flat = g.reshape(-1, g.shape[-1])
        row = int(np.argmax(np.max(np.abs(flat), axis=-1)))
        detail = ", ".join(
            f"{name} {1000 * gap:+.2f} mm"
            for name, gap in zip(vehicle.leg_names, flat[row], strict=True)
        )
        raise WheelsOffGroundError(
            f"the wheels of {vehicle.name!r} cannot all touch the terrain in this configuration "
            f"(gaps after the best fit: {detail}; tolerance {1000 * tolerance:.1e} mm). Choose "
            "leg angles whose wheels fit the ground, e.g. the posture solver's, or a symmetric "
            "posture on a plane"
        )
    pos = np.concatenate([xy, x[..., :1]], axis=-1)
    return Pose(position=pos, yaw=np.asarray(yaw, float), pitch=x[..., 1], roll=x[..., 2])


def _fit_pose(vehicle, q, terrain, xy, yaw, contact_model, max_iterations):
    """(x = (..., 3) the least-squares (z, pitch, roll) of the wheel gaps, gaps(x) -> (..., n)
    [m]) for :func:`place_on_terrain` and :func:`rest_on_terrain` (inputs checked)."""
    batch = q.shape[:-2]
    chain = vehicle.chain(q)
    pitch, roll = attitude_on_normal(terrain.normal(xy), yaw)
    R = platform_to_world(yaw, pitch, roll)
    # initial height: contacts straight below at the mean depth of the wheels
    depth = np.einsum("...ij,...nj->...ni", R, chain.wheel_center)[..., 2].mean(axis=-1)
    z = terrain.height(xy) - depth + vehicle.wheel_radius.mean()
    x = np.stack([z, pitch, roll], axis=-1)

    def gaps(x: np.ndarray) -> np.ndarray:
        pos = np.concatenate([xy, x[..., :1]], axis=-1)
        Rx = platform_to_world(yaw, x[..., 1], x[..., 2])
        return contact_gaps(pos, Rx, chain, vehicle.wheel_radius, terrain, contact_model)

    eps = 1e-7
    for _ in range(max_iterations):
        g = gaps(x)
        if (np.abs(g) < 1e-13).all():
            break
        Jac = np.empty(g.shape + (3,))
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = eps
            Jac[..., k] = (gaps(x + dx) - gaps(x - dx)) / (2 * eps)
        if not (np.isfinite(g).all() and np.isfinite(Jac).all()):
            break  # the terrain gave no finite height/normal here: reported below
        try:
            step = (
                np.linalg.lstsq(Jac, -g[..., None], rcond=None)[0][..., 0]
                if not batch
                else (_batched_lstsq(Jac, g))
            )
        except np.linalg.LinAlgError:
            break  # a singular fit: the gaps below say which wheels stay off the ground
        x = x + step
        if np.abs(step).max() < 1e-14:
            break
    return x, gaps


def rest_on_terrain(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    terrain: Terrain,
    xy: npt.ArrayLike = (0.0, 0.0),
    yaw: float = 0.0,
    contact_model: str = "exact",
    max_gap: float | None = None,
    tolerance: float = GAP_TOLERANCE,
) -> tuple[Pose, np.ndarray]:
    """A starting pose for a dynamic engine on ground the wheels cannot all touch at ``q``.

    (pose, gaps (n_legs,) [m]): :func:`place_on_terrain`'s pose (gaps 0) where every wheel can
    touch; else its least-squares fit raised along the world z until no wheel is below the
    ground, then lowered as far as the wheels let it (the smallest sum of gaps with none below
    the ground: it rests on three wheels or more, the others in the air): a rigid four-wheeler
    on rough ground, a six-wheeler with fixed middle wheels. The engine lets the vehicle settle
    onto the wheels that carry it. Raises :class:`WheelsOffGroundError` where the configuration
    cannot put every wheel on the ground's tangent plane under the vehicle (a leg out of place:
    the error names it, as :func:`place_on_terrain`'s), or a wheel would hang more than
    ``max_gap`` [m] (default: the smallest wheel diameter) above the ground.
    """
    try:
        return place_on_terrain(vehicle, q, terrain, xy, yaw, contact_model, tolerance), np.zeros(
            vehicle.n_legs
        )
    except WheelsOffGroundError as exc:
        error = exc
    q = vehicle.check_q(q)
    if q.ndim != 2:
        raise InvalidParameterError("rest_on_terrain places one vehicle: q (n_legs, n_joints)")
    xy_a, yaw_a = _check_placement_inputs(terrain, xy, yaw, ())
    n = np.asarray(terrain.normal(xy_a), dtype=float)
    if np.all(np.isfinite(n)):  # the configuration itself must fit the ground's tangent plane
        from hylos.terrain.plane import PlaneTerrain

        slope = math.acos(float(np.clip(n[2], -1.0, 1.0)))
        plane = PlaneTerrain(slope, math.atan2(float(n[1]), float(n[0])) if slope else 0.0)
        place_on_terrain(vehicle, q, plane, xy_a, yaw_a, contact_model, tolerance)
    x, gaps = _fit_pose(vehicle, q, terrain, xy_a, yaw_a, contact_model, 30)
    n_z = max(float(n[2]), 0.1)

    def lifted(x: np.ndarray) -> np.ndarray:
        for _ in range(20):  # the gaps are along the local normals: a few rounds
            g = gaps(x)
            if not np.all(np.isfinite(g)):
                raise error
            if np.min(g) >= -tolerance:
                break
            x = x + np.array([-np.min(g) / n_z, 0.0, 0.0])
        return x

    x = lifted(x)
    # then lowered onto the ground as far as the wheels let it: min sum of gaps with every gap
    # >= 0 (linearised, small steps): a vertex of that problem rests on three wheels or more
    from scipy.optimize import linprog

    for _ in range(10):
        g = gaps(x)
        J = np.empty((g.size, 3))
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = 1e-7
            J[:, k] = (gaps(x + dx) - gaps(x - dx)) / 2e-7
        trust = [(-0.01, 0.01), (-0.05, 0.05), (-0.05, 0.05)]  # [m], [rad], [rad]
        lp = linprog(J.sum(axis=0), A_ub=-J, b_ub=g, bounds=trust, method="highs")
        if lp.status != 0 or float(np.max(np.abs(lp.x))) < 1e-12:
            break
        x = lifted(x + lp.x)
    g = gaps(x)
    limit = 2 * float(np.min(vehicle.wheel_radius)) if max_gap is None else float(max_gap)
    if np.min(g) < -tolerance or np.max(g) > limit:
        raise error
    pos = np.concatenate([xy_a, x[..., :1]], axis=-1)
    pose = Pose(position=pos, yaw=np.asarray(yaw_a, float), pitch=x[..., 1], roll=x[..., 2])
    return pose, np.maximum(g, 0.0)


def _check_placement_inputs(
    terrain: Terrain, xy: npt.ArrayLike, yaw: npt.ArrayLike, batch: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """xy (batch + (2,)) and yaw (batch) as float arrays, or :class:`InvalidParameterError`."""
    if not isinstance(terrain, Terrain):
        raise InvalidParameterError(
            f"terrain must be a hylos Terrain, not {type(terrain).__name__}"
        )
    try:
        xy_arr = np.asarray(xy, dtype=float)
        yaw_arr = np.asarray(yaw, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"xy = {xy!r}, yaw = {yaw!r}: need numbers (xy [m] of shape (..., 2), yaw [rad])"
        ) from None
    if xy_arr.ndim < 1 or xy_arr.shape[-1] != 2:
        raise InvalidParameterError(f"xy has shape {xy_arr.shape}; expected (..., 2) [m]")
    try:
        xy_arr = np.broadcast_to(xy_arr, batch + (2,))
        yaw_arr = np.broadcast_to(yaw_arr, batch)
    except ValueError:
        raise InvalidParameterError(
            f"xy {xy_arr.shape} and yaw {yaw_arr.shape} do not match the joints' batch shape "
            f"{batch}"
        ) from None
    if not (np.all(np.isfinite(xy_arr)) and np.all(np.isfinite(yaw_arr))):
        raise InvalidParameterError("xy and yaw must be finite numbers (m, rad)")
    if np.any(np.abs(xy_arr) > MAX_COORDINATE):
        raise InvalidParameterError(
            f"xy = {np.max(np.abs(xy_arr)):.3g} m from the origin: placements are solved within "
            f"{MAX_COORDINATE:.0e} m of it (farther, doubles cannot resolve the "
            f"{GAP_TOLERANCE:.0e} m contact tolerance); move the terrain's origin closer"
        )
    return xy_arr, yaw_arr


def _batched_lstsq(A: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Least-squares step -A^+ g for stacks of small matrices (Gauss-Newton normal equations)."""
    AtA = np.swapaxes(A, -1, -2) @ A + 1e-15 * np.eye(A.shape[-1])
    return -np.linalg.solve(AtA, (np.swapaxes(A, -1, -2) @ g[..., None]))[..., 0]


def settle_on_terrain(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    terrain: Terrain,
    xy: npt.ArrayLike = (0.0, 0.0),
    yaw: float = 0.0,
    contact_model: str = "exact",
    tolerance: float = GAP_TOLERANCE,
    max_iterations: int = 40,
) -> tuple[np.ndarray, Pose]:
    """:func:`place_on_terrain` with the passive joints free (rocker-bogie, oscillating axle):
    (q with the passive joints settled, pose) of one placement, every wheel on ``terrain``.

    Unknowns (z, pitch, roll, one angle per passive joint, ``Vehicle.passive_groups``);
    Gauss-Newton on the wheel gaps, minimum-norm steps; the motion the contacts leave free
    (rocker6: the body turning about the rocker axle through its centre of mass) takes the
    passive joints back towards their nominal values, as a differential would
    (:mod:`hylos.sim.passive_settle`, the kinematic engine's rule). A vehicle without passive
    joints is placed by :func:`place_on_terrain`. Raises :class:`WheelsOffGroundError` where
    the wheels cannot all touch with the passive joints inside their limits.
    """
    q = np.array(vehicle.check_q(q), dtype=float)
    groups = tuple(vehicle.passive_groups)
    if q.ndim != 2 or not groups:
        return q, place_on_terrain(vehicle, q, terrain, xy, yaw, contact_model, tolerance)
    xy_a, yaw_a = _check_placement_inputs(terrain, xy, yaw, ())
    first = [g[0] for g in groups]
    nominal = np.array([vehicle.q_nominal[leg, slot] for leg, slot in first])
    lower = np.array([vehicle.q_lower[leg, slot] for leg, slot in first])
    upper = np.array([vehicle.q_upper[leg, slot] for leg, slot in first])
    # unknowns: the independent passive values phi, theta = T phi + t0 (a differential)
    T, t0 = vehicle.passive_basis
    T_pinv = np.linalg.pinv(T)
    phi_nominal = T_pinv @ (nominal - t0)
    start = place_on_terrain(vehicle, q, terrain, xy_a, yaw_a, contact_model, tolerance=np.inf)
    theta_q = np.array([q[g] for g in first])
    x = np.concatenate([[start.position[2], start.pitch, start.roll], T_pinv @ (theta_q - t0)])

    def theta_of(x: np.ndarray) -> np.ndarray:
        return T @ x[3:] + t0

    def config(x: np.ndarray) -> np.ndarray:
        out = q.copy()
        for value, g in zip(theta_of(x), groups, strict=True):
            for leg, slot in g:
                out[leg, slot] = value
        return out

    def gaps(x: np.ndarray) -> np.ndarray:
        pos = np.array([xy_a[0], xy_a[1], x[0]])
        R = platform_to_world(yaw_a, x[1], x[2])
        chain = vehicle.chain(config(x))
        return contact_gaps(pos, R, chain, vehicle.wheel_radius, terrain, contact_model)

    eps = 1e-7
    for _ in range(max_iterations):
        g = gaps(x)
        J = np.empty(g.shape + x.shape)
        for k in range(x.size):
            dx = np.zeros(x.size)
            dx[k] = eps
            J[:, k] = (gaps(x + dx) - gaps(x - dx)) / (2 * eps)
        Jp = np.linalg.pinv(J, rcond=1e-10)
        e = np.zeros(x.size)
        e[3:] = phi_nominal - x[3:]
        step = -Jp @ g + (e - Jp @ (J @ e))  # minimum norm, then the free motion to nominal
        x = x + step
        if np.max(np.abs(step)) < 1e-13:
            break
    g = gaps(x)
    theta = theta_of(x)
    inside = np.all((theta >= lower - 1e-9) & (theta <= upper + 1e-9))
    if not (np.max(np.abs(g)) <= tolerance and inside):
        detail = ", ".join(
            f"{name} {1000 * gap:+.2f} mm" for name, gap in zip(vehicle.leg_names, g, strict=True)
        )
        raise WheelsOffGroundError(
            f"the wheels of {vehicle.name!r} cannot all touch the terrain here, even with its "
            f"passive joints free{'' if inside else ' (a passive joint at its limit)'}: gaps "
            f"after the best fit {detail}"
        )
    pose = Pose(
        position=np.array([xy_a[0], xy_a[1], x[0]]),
        yaw=np.asarray(yaw_a, float),
        pitch=np.asarray(x[1]),
        roll=np.asarray(x[2]),
    )
    return config(x), pose
