"""The inverse posture model: posture vector p (Eq. 15) -> joint configuration q and pose.

Given p = (phi, psi, z_g, x_1, ..., x_n), the platform's horizontal position (x, y) and yaw,
and a terrain, find the joints q and the platform height so that

- every wheel touches the terrain (zero gap, exact disk-plane contact by default),
- the platform roll and pitch are p's phi and psi,
- the mean contact height in the platform frame is z_g (Section 4.1, ``z_g = sum z_i / n``),
- each contact's wheelbase coordinate r_i . x equals x_i.

That is 2n + 1 equations; the unknowns are the posture joints and the platform height. Steering
joints are held at 0 and wheel spins at the nominal (they do not move the contact of a wheel
at zero steering). Two solvers:

``"closed-form"`` (Hylos on a plane). With zero steering the wheel axis is the platform y axis,
so the exact contact offset is ``-r_w u`` with ``u = (n_x, 0, n_z)/|(n_x, 0, n_z)|`` (n the
terrain normal in platform coordinates), the same for every wheel. The plane in platform
coordinates is ``n . r = c``, which with ``r_i = (x_i, s_y l_y, z_i)`` and ``mean z_i = z_g``
gives every z_i and c; the wheel centre ``C_i = r_i + r_w u`` then fixes the two-link planar
IK of each leg in its sagittal plane (Eq. B-1, corrected; see
:mod:`hylos.model.hylos_closed_form`)::

    X = s_x C_x - l_x = l_1 cos a + l_2 cos(a + b),   Z = C_z = l_1 sin a + l_2 sin(a + b)
    cos b = (X^2 + Z^2 - l_1^2 - l_2^2) / (2 l_1 l_2),  b on the branch of the nominal knee,
    a = atan2(Z, X) - atan2(l_2 sin b, l_1 + l_2 cos b)

No iteration is needed on a plane: the contact offset depends only on the attitude.

``"newton"`` (any vehicle, any terrain): damped least squares (Levenberg-Marquardt) on the
residual above, with the Jacobian built from the vehicle's joint screws
(:mod:`hylos.posture.newton`).

A leg whose posture joints cannot move its wheel fore-aft (a hip hinge about x and a lift
slide, :func:`~hylos.posture.newton.fore_aft_freedom`) does not choose its wheelbase: x_i is
where the wheel touches its rim, set by the terrain's tilt in the platform frame. Its x_i
equation is left out; :attr:`PostureSolution.p` is the posture reached (with those legs'
x_i), and ``fixed_wheelbases="refuse"`` raises where it differs from the one asked.

The forward map (q, pose) -> p is :func:`configuration_to_posture`; the round trip
p -> q -> p holds to 1e-9 (tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos.errors import (
    InvalidParameterError,
    UnreachablePostureError,
    WheelsOffGroundError,
)
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import CONTACT_MODELS, contact_geometry
from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, HylosClosedForm
from hylos.model.vehicle import Vehicle
from hylos.posture.newton import (  # noqa: F401  (re-exported: the solver's public names)
    _residual,
    fore_aft_freedom,
    mirror_of,
    newton_inverse,
)
from hylos.posture.placement import GAP_TOLERANCE, Pose
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

INVERSE_METHODS = ("auto", "closed-form", "newton")
#: what :func:`posture_to_configuration` does with legs that do not choose their wheelbase
FIXED_WHEELBASES = ("follow", "refuse")
#: [rad] largest |roll| or |pitch| accepted in a posture vector.
MAX_TILT = math.radians(85.0)


@dataclass(frozen=True)
class PostureSolution:
    """A joint configuration and pose realising a posture vector on a terrain.

    Attributes
    ----------
    q : (..., n_legs, n_joints) joint values [rad]; steering 0.
    pose : platform pose (origin G in world [m], yaw/pitch/roll [rad]).
    residual : (...) largest |equation residual| [m] (gaps, wheelbases, z_g).
    method : "closed-form" or "newton".
    iterations : Newton iterations (0 for the closed form).
    p : (..., 3 + n_legs) the posture reached (Eq. 15): the one asked, except the wheelbases of
        the legs in ``fixed_wheelbase``, which the contact geometry sets.
    fixed_wheelbase : (n_legs,) True for legs whose posture joints cannot move the wheel
        fore-aft (:func:`~hylos.posture.newton.fore_aft_freedom`).
    """

    q: np.ndarray
    pose: Pose
    residual: np.ndarray
    method: str
    iterations: int
    p: np.ndarray | None = None
    fixed_wheelbase: np.ndarray | None = None


@dataclass(frozen=True)
class HylosIK:
    """Batched, non-raising closed-form IK of Hylos on a plane (see module docstring).

    Attributes
    ----------
    q : (..., 4, 4) joints [rad] (cos b clipped to [-1, 1] where out of reach).
    position : (..., 3) platform origin G in world [m].
    rotation : (..., 3, 3) R_world_platform.
    cos_knee : (..., 4) cos b before clipping; |cos b| > 1 means the wheel is out of reach.
    center : (..., 4, 3) wheel centres in platform coordinates [m].
    """

    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    cos_knee: np.ndarray
    center: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        """(..., 4) True where the two-link leg reaches its wheel centre."""
        return np.abs(self.cos_knee) <= 1.0


def check_posture_vector(vehicle: Vehicle, p: npt.ArrayLike) -> np.ndarray:
    """Return p as a float array (..., 3 + n_legs) or raise :class:`InvalidParameterError`."""
    arr = np.asarray(p, dtype=float)
    n = X_FIRST + vehicle.n_legs
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InvalidParameterError(
            f"posture vector has shape {arr.shape}; expected (..., {n}) = (roll, pitch, z_g, "
            + ", ".join(f"x_{leg}" for leg in vehicle.leg_names)
            + ")"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            "posture vector contains NaN or inf; every entry must be finite"
        )
    tilt = np.abs(arr[..., [ROLL, PITCH]])
    if np.any(tilt > MAX_TILT):
        raise InvalidParameterError(
            f"posture roll/pitch of {np.degrees(tilt.max()):.1f} deg: must be within "
            f"+-{math.degrees(MAX_TILT):.0f} deg"
        )
    if np.any(arr[..., Z_G] >= 0):
        raise InvalidParameterError(
            f"posture z_g = {arr[..., Z_G].max():.3g} m: must be negative (contacts below G)"
        )
    return arr


def _check_common(terrain: Terrain, contact_model: str) -> None:
    if not isinstance(terrain, Terrain):
        raise InvalidParameterError(
            f"terrain must be a hylos Terrain, not {type(terrain).__name__}"
        )
    if contact_model not in CONTACT_MODELS:
        raise InvalidParameterError(
            f"contact model {contact_model!r} unknown; choose one of {', '.join(CONTACT_MODELS)}"
        )


def hylos_plane_ik(
    vehicle: HylosClosedForm,
    p: np.ndarray,
    normal_world: npt.ArrayLike,
    height_at_xy: npt.ArrayLike,
    xy: npt.ArrayLike,
    yaw: npt.ArrayLike,
    contact_model: str = "exact",
) -> HylosIK:
    """Closed-form inverse posture model of Hylos on a plane; batched, never raises.

    Parameters
    ----------
    p : (..., 7) posture vectors (validated by the caller).
    normal_world : (3,) or (..., 3) unit plane normal (world).
    height_at_xy : (...) plane height below the platform origin's (x, y) [m].
    xy : (..., 2) platform origin (x, y) in world [m].
    yaw : (...) [rad].
    """
    prm = vehicle.params
    p = np.asarray(p, dtype=float)
    batch = p.shape[:-1]
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), batch)
    R = platform_to_world(yaw, p[..., PITCH], p[..., ROLL])
    n_w = np.broadcast_to(np.asarray(normal_world, dtype=float), batch + (3,))
    n_p = np.einsum("...ji,...j->...i", R, n_w)  # R^T n
    if contact_model == "paper":
        u = np.zeros(batch + (3,))
        u[..., 2] = 1.0
    else:
        h = np.hypot(n_p[..., 0], n_p[..., 2])
        u = np.stack([n_p[..., 0] / h, np.zeros(batch), n_p[..., 2] / h], axis=-1)
    x = p[..., X_FIRST:]
    y = np.broadcast_to(SIGN_Y * prm.l_y, x.shape)
    # plane n . r = c in platform coordinates; mean z_i = z_g fixes c (Section 4.1)
    c = n_p[..., 2] * p[..., Z_G] + n_p[..., 0] * x.mean(-1) + n_p[..., 1] * y.mean(-1)
    z = (c[..., None] - n_p[..., 0:1] * x - n_p[..., 1:2] * y) / n_p[..., 2:3]
    r = np.stack([x, y, z], axis=-1)
    center = r + prm.r_w * u[..., None, :]
    X = SIGN_X * center[..., 0] - prm.l_x
    Z = center[..., 2]
    l1, l2 = prm.l_1, prm.l_2
    cos_b = (X**2 + Z**2 - l1**2 - l2**2) / (2 * l1 * l2)
    knee_sign = -1.0 if vehicle.q_nominal[0, 1] < 0 else 1.0
    beta = knee_sign * np.arccos(np.clip(cos_b, -1.0, 1.0))
    alpha = np.arctan2(Z, X) - np.arctan2(l2 * np.sin(beta), l1 + l2 * np.cos(beta))
    alpha = (alpha + np.pi) % (2 * np.pi) - np.pi
    q = np.zeros(batch + (4, 4))
    q[..., 0] = alpha
    q[..., 1] = beta
    q[..., 3] = vehicle.q_nominal[:, 3]
    xy = np.broadcast_to(np.asarray(xy, dtype=float), batch + (2,))
    gz = np.asarray(height_at_xy, dtype=float) - c / n_w[..., 2]
    position = np.concatenate([xy, gz[..., None]], axis=-1)
    return HylosIK(q=q, position=position, rotation=R, cos_knee=cos_b, center=center)


def _raise_out_of_reach(vehicle: HylosClosedForm, ik: HylosIK) -> None:
    bad = ~ik.reachable
    if not np.any(bad):
        return
    idx = tuple(np.argwhere(bad)[0])
    leg = idx[-1]
    prm = vehicle.params
    X = SIGN_X[leg] * ik.center[idx + (0,)] - prm.l_x
    dist = float(np.hypot(X, ik.center[idx + (2,)]))
    raise UnreachablePostureError(
        f"leg {vehicle.leg_names[leg]}: its wheel centre would be {dist:.4f} m from the hip, "
        f"outside the two-link reach [{abs(prm.l_1 - prm.l_2):.3f}, {prm.l_1 + prm.l_2:.3f}] m; "
        "ask for a posture with smaller |x_i| or |z_g|, or a gentler slope"
    )


def posture_to_configuration(
    vehicle: Vehicle,
    p: npt.ArrayLike,
    terrain: Terrain,
    xy: npt.ArrayLike = (0.0, 0.0),
    yaw: npt.ArrayLike = 0.0,
    *,
    contact_model: str = "exact",
    method: str = "auto",
    q0: npt.ArrayLike | None = None,
    check_limits: bool = True,
    tolerance: float = 1e-11,
    max_iterations: int = 50,
    fixed_wheelbases: str = "follow",
) -> PostureSolution:
    """The inverse posture model: p (Eq. 15) -> joints q and platform pose on ``terrain``.

    Parameters
    ----------
    vehicle : any :class:`Vehicle`; Hylos on a :class:`PlaneTerrain` uses the closed form.
    p : (..., 3 + n_legs) posture vector(s) (roll [rad], pitch [rad], z_g [m], x_i [m]).
    terrain : world terrain.
    xy : (..., 2) platform origin (x, y) in world [m].
    yaw : (...) platform yaw [rad].
    contact_model : "exact" (disk-plane) or "paper" (Appendix B-1).
    method : "auto" (closed form when available, else Newton), "closed-form" or "newton".
    q0 : Newton's starting joints (default: the nominal configuration).
    check_limits : raise when the solution leaves the leg workspace (vehicle limits).
    tolerance : largest accepted residual [m] (gaps, wheelbases, z_g).
    fixed_wheelbases : legs without fore-aft freedom (their x_i follows the contact geometry):
        ``"follow"`` accepts the wheelbases they reach (in the solution's ``p``); ``"refuse"``
        raises :class:`UnreachablePostureError` where one differs from the asked x_i by more
        than ``tolerance``.

    Raises
    ------
    InvalidParameterError
        Malformed p, method or contact model.
    UnreachablePostureError
        A leg cannot reach its wheel, or a joint leaves its workspace; the message names the
        leg and the limit (or, with ``fixed_wheelbases="refuse"``, the leg whose wheelbase
        cannot be chosen).
    """
    p = check_posture_vector(vehicle, p)
    _check_common(terrain, contact_model)
    if method not in INVERSE_METHODS:
        raise InvalidParameterError(
            f"inverse method {method!r} unknown; choose one of {', '.join(INVERSE_METHODS)}"
        )
    if fixed_wheelbases not in FIXED_WHEELBASES:
        raise InvalidParameterError(
            f"fixed_wheelbases = {fixed_wheelbases!r}; choose one of {', '.join(FIXED_WHEELBASES)}"
        )
    closed_ok = isinstance(vehicle, HylosClosedForm)
    if method == "closed-form" and not closed_ok:
        raise InvalidParameterError(
            f"the closed-form inverse exists only for the Hylos closed-form model, not "
            f"{vehicle.name!r} ({vehicle.backend}); use method='newton'"
        )
    batch = p.shape[:-1]
    xy_arr = np.broadcast_to(np.asarray(xy, dtype=float), batch + (2,))
    yaw_arr = np.broadcast_to(np.asarray(yaw, dtype=float), batch)
    use_closed = closed_ok and method in ("auto", "closed-form")
    q_start = q0
    z_start = None
    if use_closed:
        plane = isinstance(terrain, PlaneTerrain)
        n_w = terrain.normal(xy_arr)
        ik = hylos_plane_ik(
            vehicle, p, n_w, terrain.height(xy_arr), xy_arr, yaw_arr, contact_model
        )  # exact on a plane; on other terrains: the tangent plane at xy (Newton's start)
        _raise_out_of_reach(vehicle, ik)
        if plane:
            F, _, _ = _residual(vehicle, ik.q, ik.position, ik.rotation, terrain, p, contact_model)
            res = np.max(np.abs(F), axis=-1)
            q, position, iters, used = ik.q, ik.position, 0, "closed-form"
        else:
            q_start, z_start = ik.q, ik.position[..., 2]
    if not use_closed or not isinstance(terrain, PlaneTerrain):
        if q_start is not None:
            q_start = vehicle.check_q(q_start)
        q, position, _, res, iters = newton_inverse(
            vehicle, p, terrain, xy_arr, yaw_arr, contact_model, q_start, z_start,
            tolerance=0.1 * tolerance, max_iterations=max_iterations,
        )  # fmt: skip
        used = "newton"
    if not np.all(res <= tolerance):
        worst = float(np.max(res))
        raise UnreachablePostureError(
            f"no configuration of {vehicle.name!r} realises this posture on {terrain.name!r}: "
            f"residual {worst:.3g} m after {iters} Newton iterations (tolerance {tolerance:.1e} "
            "m); the legs cannot reach the requested wheelbases and ground clearance"
        )
    pose = Pose(
        position=position,
        yaw=np.array(yaw_arr, dtype=float),
        pitch=np.array(p[..., PITCH]),
        roll=np.array(p[..., ROLL]),
    )
    fixed = ~fore_aft_freedom(vehicle)
    chain = vehicle.chain(q)
    contact = contact_geometry(
        position, pose.rotation, chain, vehicle.wheel_radius, terrain, contact_model
    )
    reached = np.array(p)
    reached[..., X_FIRST:] = np.where(fixed, contact.r[..., 0], p[..., X_FIRST:])
    if fixed_wheelbases == "refuse":
        off = np.abs(reached[..., X_FIRST:] - p[..., X_FIRST:])
        if np.any(off > tolerance):
            leg = int(np.argmax(np.max(off.reshape(-1, vehicle.n_legs), axis=0)))
            raise UnreachablePostureError(
                f"leg {vehicle.leg_names[leg]} of {vehicle.name!r} has no posture joint that "
                f"moves its wheel fore-aft: its wheelbase on {terrain.name!r} is "
                f"{float(np.ravel(reached[..., X_FIRST + leg])[0]):.4f} m, not the "
                f"{float(np.ravel(p[..., X_FIRST + leg])[0]):.4f} m asked; ask for that "
                "wheelbase, or use fixed_wheelbases='follow'"
            )
    if check_limits:
        vehicle.check_limits(q)
    return PostureSolution(
        q=q, pose=pose, residual=res, method=used, iterations=int(iters), p=reached,
        fixed_wheelbase=fixed,
    )  # fmt: skip


def configuration_to_posture(
    vehicle: Vehicle,
    q: npt.ArrayLike,
    pose: Pose,
    terrain: Terrain,
    *,
    contact_model: str = "exact",
    require_contact: bool = True,
    tolerance: float = GAP_TOLERANCE,
) -> np.ndarray:
    """The forward posture map (q, pose) -> p of Eq. (15), via :func:`posture_from_contacts`.

    Raises :class:`WheelsOffGroundError` when ``require_contact`` and some wheel's gap exceeds
    ``tolerance`` [m] (p is defined for wheels on the ground).
    """
    _check_common(terrain, contact_model)
    q = vehicle.check_q(q)
    chain = vehicle.chain(q)
    contact = contact_geometry(
        pose.position, pose.rotation, chain, vehicle.wheel_radius, terrain, contact_model
    )
    if require_contact and np.any(np.abs(contact.gap) > tolerance):
        worst = int(np.argmax(np.max(np.abs(contact.gap.reshape(-1, vehicle.n_legs)), axis=0)))
        raise WheelsOffGroundError(
            f"wheel {vehicle.leg_names[worst]} is {1000 * np.max(np.abs(contact.gap)):.3g} mm off "
            "the terrain: the posture vector is defined for wheels on the ground (place the "
            "vehicle with place_on_terrain first)"
        )
    return posture_from_contacts(pose.roll, pose.pitch, contact)
