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
residual above, with the Jacobian built from the vehicle's joint screws (:class:`ChainGeometry`):
a hinge of axis a through o moves the wheel centre by ``a x (C - o)`` and the wheel axis by
``a x sigma``, and the exact disk contact ``P = C - r_w u(sigma, n)`` follows (the terrain
normal is frozen over one step; the true residual is re-evaluated every iteration, so this only
affects the rate of convergence, not the answer).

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
    SingularConfigurationError,
    UnreachablePostureError,
    WheelsOffGroundError,
)
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import CONTACT_MODELS, contact_geometry
from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, HylosClosedForm
from hylos.model.vehicle import POSTURE, STEERING, Vehicle
from hylos.posture.fast_chain import nominal_chain, posture_chain
from hylos.posture.placement import GAP_TOLERANCE, Pose
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

INVERSE_METHODS = ("auto", "closed-form", "newton")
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
    """

    q: np.ndarray
    pose: Pose
    residual: np.ndarray
    method: str
    iterations: int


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


def _residual(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R: np.ndarray,
    terrain: Terrain,
    p: np.ndarray,
    contact_model: str,
):
    chain = posture_chain(vehicle)(q)
    contact = contact_geometry(position, R, chain, vehicle.wheel_radius, terrain, contact_model)
    F = np.concatenate(
        [
            contact.r[..., 0] - p[..., X_FIRST:],
            contact.gap,
            (contact.r[..., 2].mean(-1) - p[..., Z_G])[..., None],
        ],
        axis=-1,
    )
    return F, chain, contact


def _newton_jacobian(vehicle: Vehicle, chain, contact, R, free: np.ndarray, contact_model: str):
    """d(residual)/d(posture joints, G_z), (..., 2n+1, n_free+1), from the joint screws."""
    n = vehicle.n_legs
    n_p = contact.frame[..., 2, :]  # (..., n, 3) terrain normal, platform coordinates
    sigma = chain.wheel_axis  # (..., n, 3)
    a = chain.joint_axis  # (..., n, k, 3)
    lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
    dC = np.where(chain.joint_is_slide[..., None], a, np.cross(a, lever))
    dsig = np.where(chain.joint_is_slide[..., None], 0.0, np.cross(a, sigma[..., :, None, :]))
    if contact_model == "paper":
        dP = dC
    else:
        ns = np.sum(n_p * sigma, axis=-1)[..., None]  # (..., n, 1)
        w = n_p - ns * sigma
        wn = np.linalg.norm(w, axis=-1, keepdims=True)
        u = w / wn
        nds = np.einsum("...nj,...nkj->...nk", n_p, dsig)
        dw = -(nds[..., None] * sigma[..., :, None, :] + ns[..., None] * dsig)
        du = (dw - np.sum(dw * u[..., :, None, :], -1, keepdims=True) * u[..., :, None, :]) / wn[
            ..., None
        ]
        dP = dC - vehicle.wheel_radius[:, None, None] * du
    dx = dP[..., 0]  # (..., n, k)
    dgap = np.einsum("...nj,...nkj->...nk", n_p, dP)
    dz = dP[..., 2] / n
    batch = dx.shape[:-2]
    cols = [(i, j) for i, j in zip(*np.nonzero(free), strict=True)]
    Jac = np.zeros(batch + (2 * n + 1, len(cols) + 1))
    for c, (i, j) in enumerate(cols):
        Jac[..., i, c] = dx[..., i, j]
        Jac[..., n + i, c] = dgap[..., i, j]
        Jac[..., 2 * n, c] = dz[..., i, j]
    n_wz = np.einsum("...j,...nj->...n", R[..., 2, :], n_p)  # world z of the normal
    Jac[..., n : 2 * n, -1] = n_wz
    return Jac


#: weight of the redundancy tasks (lateral wheel positions [m], joint offsets [rad or m])
#: against the posture equations in the first stage of :func:`newton_inverse`
LATERAL_WEIGHT = 1.0
JOINT_WEIGHT = 1e-3
#: [rad or m] largest change of a posture joint (or of the platform height) in one iteration
MAX_STEP = 0.3
#: the platform-frame plane normals of :func:`newton_inverse` on planes are rounded to 1/NORMAL_GRID
NORMAL_GRID = 2.0**40
#: a stage of :func:`newton_inverse` is over for a batch element once an accepted step lowers
#: its cost by less than this fraction (stage 1: the tasks' optimum is not zero; stage 2: stalled)
STAGE1_RELATIVE_GAIN = 1e-10
#: [rad or m] ... or once its step is below this
STAGE1_STEP = 1e-12
#: stage 1 converges quadratically where the tasks can be met (their cost goes to 0) and only
#: linearly where they cannot (a leg stretched straight to keep its track: a singular optimum);
#: there it is cut after this many iterations (sub-millimetre from its limit) and stage 2
#: solves the posture equations from that point
STAGE1_MAX_ITERATIONS = 15


def _lateral_freedom(vehicle: Vehicle, free: np.ndarray) -> np.ndarray:
    """(n,) bool: legs whose posture joints move the wheel centre sideways (platform y)."""
    chain = nominal_chain(vehicle)
    a = chain.joint_axis
    lever = chain.wheel_center[:, None, :] - chain.joint_anchor
    dC = np.where(chain.joint_is_slide[..., None], a, np.cross(a, lever))
    return np.any(free & (np.abs(dC[..., 1]) > 1e-9), axis=-1)


def newton_inverse(
    vehicle: Vehicle,
    p: np.ndarray,
    terrain: Terrain,
    xy: npt.ArrayLike,
    yaw: npt.ArrayLike,
    contact_model: str = "exact",
    q0: npt.ArrayLike | None = None,
    z0: npt.ArrayLike | None = None,
    tolerance: float = 1e-12,
    max_iterations: int = 50,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Damped least squares on the inverse posture equations; batched, never raises.

    Legs with more posture joints than p fixes (p sets each wheel's x_i and, with the others,
    its height: 2 numbers per leg) leave a redundancy; it is resolved, not left to the start:
    each wheel centre keeps its nominal lateral position y_i in the platform frame (the
    vehicle's nominal track, where the legs can move it sideways, e.g. by hip abduction) and,
    if freedom remains, the posture joints stay closest to the nominal. Stage 1 solves the
    posture equations and these tasks together (weights :data:`LATERAL_WEIGHT`,
    :data:`JOINT_WEIGHT`); stage 2 solves the posture equations alone from there (minimum-norm
    steps), so they hold to ``tolerance`` even where a task conflicts with them. The answer
    then depends on p, not on the start ``q0`` (which only speeds it up).

    Returns (q, position, R, residual (...) max |F| of the posture equations, iterations).
    """
    p = np.asarray(p, dtype=float)
    batch = p.shape[:-1]
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), batch)
    xy = np.broadcast_to(np.asarray(xy, dtype=float), batch + (2,))
    R = platform_to_world(yaw, p[..., PITCH], p[..., ROLL])
    q_start = np.array(
        np.broadcast_to(vehicle.q_nominal if q0 is None else q0, batch + vehicle.q_nominal.shape),
        dtype=float,
    )
    if terrain.planar:
        return _newton_on_planes(
            vehicle, p, R, terrain, xy, contact_model, q_start, tolerance, max_iterations
        )
    if z0 is None:
        gz = terrain.height(xy) - p[..., Z_G]
    else:
        gz = np.broadcast_to(np.asarray(z0, dtype=float), batch).copy()
    position = np.concatenate([xy, gz[..., None]], axis=-1)
    q, position, F, it = _newton_solve(
        vehicle, p, R, terrain, position, contact_model, q_start, tolerance, max_iterations
    )
    return q, position, R, np.max(np.abs(F), axis=-1), it


class _PlanesThroughOrigin(Terrain):
    """One plane through the world origin per batch element, of unit normals ``normals``
    (B, 3); queries have the batch axis first, (B, ..., 2|3) [m]."""

    name = "planes through the origin"
    planar = True

    def __init__(self, normals: np.ndarray) -> None:
        self._n = normals

    def _per_element(self, a: np.ndarray, arr: np.ndarray) -> np.ndarray:
        return arr.reshape(arr.shape[:1] + (1,) * (a.ndim - 2) + arr.shape[1:])

    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        a = self._xy(xy)
        n = self._per_element(a, self._n)
        return -(n[..., 0] * a[..., 0] + n[..., 1] * a[..., 1]) / n[..., 2]

    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        a = self._xy(xy)
        return np.broadcast_to(self._per_element(a, self._n), a.shape[:-1] + (3,)).copy()


def mirror_of(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray] | None:
    """(sigma (n,), joint signs (n, k)) of a left/right symmetric vehicle
    (:mod:`hylos.model.symmetry`), else None; found once per vehicle."""
    cached = vehicle.__dict__.get("_mirror_of")
    if cached is None:
        from hylos.model.symmetry import joint_signs, mirror_pairs

        sigma = mirror_pairs(vehicle)
        cached = (
            (None,) if sigma is None else (np.array(sigma), joint_signs(vehicle, np.array(sigma)))
        )
        vehicle.__dict__["_mirror_of"] = cached
    return None if cached[0] is None else cached


def _newton_on_planes(vehicle, p, R, terrain, xy, contact_model, q0, tolerance, max_iterations):
    """:func:`newton_inverse` where each batch element stands on a plane: solved in the
    platform frame (R = I, the plane through the origin with the normal's platform coordinates
    n_p = R^t n), where the problem is the same for every heading with the same n_p.

    A left/right symmetric vehicle (:func:`mirror_of`) whose n_p has n_p,y > 0 is solved as its
    mirror image (legs swapped, p's wheelbases permuted, n_p,y < 0) and mapped back, so the
    inverse is mirror-equivariant by construction: the slope map's folded headings are the
    same numbers as the computed ones. The plane's offset c = n_p . r of the contacts is the
    same in the platform frame, so the platform height follows: G_z = h(xy) - c / n_z.
    """
    batch = p.shape[:-1]
    n_w = np.broadcast_to(terrain.normal(xy), batch + (3,))
    h = np.broadcast_to(terrain.height(xy), batch)
    n_p = np.einsum("...ji,...j->...i", R, n_w)  # R^t n
    mirror = mirror_of(vehicle)
    flip = np.zeros(batch, dtype=bool) if mirror is None else n_p[..., 1] > 0
    p_c, q_c, n_c = np.array(p), np.array(q0), np.array(n_p)
    if np.any(flip):
        sigma, sign = mirror
        p_c[flip, X_FIRST:] = p[flip][:, X_FIRST + sigma]
        q_c[flip] = sign[sigma] * q0[flip][:, sigma]  # the image: q'[j] = s[sigma j] q[sigma j]
        n_c[flip, 1] = -n_p[flip, 1]
    # n_p snapped to a 2^-40 grid: a heading and its mirror give n_p equal to rounding only
    # (1e-16), which the iteration can amplify where a leg is straight (a singular optimum of
    # stage 1); snapped, both are the same problem. It moves the plane by < 1e-12 rad.
    n_c = np.round(n_c * NORMAL_GRID) / NORMAL_GRID
    n_c = n_c / np.linalg.norm(n_c, axis=-1, keepdims=True)
    flat = int(np.prod(batch, dtype=int))
    planes = _PlanesThroughOrigin(n_c.reshape(flat, 3))
    eye = np.broadcast_to(np.eye(3), (flat, 3, 3))
    position = np.zeros((flat, 3))
    position[:, 2] = -p_c.reshape(flat, -1)[:, Z_G]
    q_c, position, F, it = _newton_solve(
        vehicle, p_c.reshape(flat, -1), eye, planes, position, contact_model,
        q_c.reshape((flat,) + q0.shape[-2:]), tolerance, max_iterations,
    )  # fmt: skip
    q = q_c.reshape(q0.shape)
    if np.any(flip):
        sigma, sign = mirror
        q[flip] = sign[sigma] * q[flip][:, sigma]  # the image of the image: back
    c = -n_c[..., 2] * position[:, 2].reshape(batch)  # plane offset n_p . r in the platform frame
    gz = h - c / n_w[..., 2]
    pos = np.concatenate([xy, gz[..., None]], axis=-1)
    return q, pos, R, np.max(np.abs(F), axis=-1).reshape(batch), it


def _newton_solve(vehicle, p, R, terrain, position, contact_model, q0, tolerance, max_iterations):
    """The two stages of :func:`newton_inverse` from (q0, position) with the attitude R fixed;
    returns (q, position, F, iterations)."""
    batch = p.shape[:-1]
    free = vehicle.role_mask(POSTURE)
    q = np.array(q0, dtype=float)
    q[..., vehicle.role_mask(STEERING)] = 0.0
    n = vehicle.n_legs
    lateral = _lateral_freedom(vehicle, free)
    n_unknowns = int(free.sum()) + 1
    redundant = n_unknowns > 2 * n + 1 + int(lateral.sum())
    tasks = bool(lateral.any() or redundant)
    y_ref = nominal_chain(vehicle).wheel_center[:, 1]
    q_ref = vehicle.q_nominal[free]

    def residual(q, position, with_tasks):
        F, chain, contact = _residual(vehicle, q, position, R, terrain, p, contact_model)
        if not with_tasks:
            return F, F, chain, contact
        extra = [LATERAL_WEIGHT * (chain.wheel_center[..., lateral, 1] - y_ref[lateral])]
        if redundant:
            extra.append(JOINT_WEIGHT * (q[..., free] - q_ref))
        return F, np.concatenate([F, *extra], axis=-1), chain, contact

    def jacobian(chain, contact, with_tasks):
        J = _newton_jacobian(vehicle, chain, contact, R, free, contact_model)
        if not with_tasks:
            return J
        rows = [J]
        a = chain.joint_axis
        lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
        dCy = np.where(chain.joint_is_slide, a[..., 1], np.cross(a, lever)[..., 1])
        cols = [(i, j) for i, j in zip(*np.nonzero(free), strict=True)]
        Jy = np.zeros(J.shape[:-2] + (n, J.shape[-1]))
        for c, (i, j) in enumerate(cols):
            Jy[..., i, c] = dCy[..., i, j]
        rows.append(LATERAL_WEIGHT * Jy[..., lateral, :])
        if redundant:
            Jq = np.zeros(J.shape[:-2] + (len(cols), J.shape[-1]))
            Jq[..., np.arange(len(cols)), np.arange(len(cols))] = JOINT_WEIGHT
            rows.append(Jq)
        return np.concatenate(rows, axis=-2)

    it = 0
    for with_tasks in (True, False) if tasks else (False,):
        F, Fa, chain, contact = residual(q, position, with_tasks)
        cost = np.sum(Fa**2, axis=-1)
        lam = np.full(batch, 1e-6)
        done = np.zeros(batch, dtype=bool)  # per element: converged (or stalled) in this stage
        for _ in range(
            min(max_iterations, STAGE1_MAX_ITERATIONS) if with_tasks else max_iterations
        ):
            done |= np.max(np.abs(Fa), axis=-1) < tolerance
            if np.all(done):
                break
            it += 1
            J = jacobian(chain, contact, with_tasks)
            JT = np.swapaxes(J, -1, -2)
            grad = (JT @ Fa[..., None])[..., 0]
            A = JT @ J + lam[..., None, None] * np.eye(J.shape[-1])
            step = -np.linalg.solve(A, grad[..., None])[..., 0]
            big = np.max(np.abs(step), axis=-1, keepdims=True)  # a trust region of MAX_STEP
            step = step * np.minimum(1.0, MAX_STEP / np.maximum(big, 1e-300))
            if with_tasks:  # at the optimum already (a warm start): nothing left to gain
                done |= np.max(np.abs(step), axis=-1) < STAGE1_STEP
            step = np.where(done[..., None], 0.0, step)
            q_new = q.copy()
            q_new[..., free] = q[..., free] + step[..., :-1]
            pos_new = position.copy()
            pos_new[..., 2] += step[..., -1]
            try:
                F_new, Fa_new, chain_new, contact_new = residual(q_new, pos_new, with_tasks)
            except SingularConfigurationError:  # a trial step turned a wheel axis vertical
                lam = lam * 10.0
                continue
            cost_new = np.sum(Fa_new**2, axis=-1)
            better = (cost_new < cost) & ~done
            # stage 1 has a non-zero optimum: it stops where it no longer improves (stage 2
            # finishes the equations); stage 2 stops so where no configuration meets them (the
            # residual stays above the tolerance: the caller reports it)
            gain = cost - cost_new
            done |= better & (gain <= STAGE1_RELATIVE_GAIN * cost)
            done |= ~better & (lam > 1e8)
            lam = np.where(better, np.maximum(lam * 0.1, 1e-14), lam * 10.0)
            if np.all(better):
                q, position, F, Fa, cost = q_new, pos_new, F_new, Fa_new, cost_new
                chain, contact = chain_new, contact_new
            elif np.any(better):
                q = np.where(better[..., None, None], q_new, q)
                position = np.where(better[..., None], pos_new, position)
                F, Fa, chain, contact = residual(q, position, with_tasks)
                cost = np.sum(Fa**2, axis=-1)
    return q, position, F, it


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

    Raises
    ------
    InvalidParameterError
        Malformed p, method or contact model.
    UnreachablePostureError
        A leg cannot reach its wheel, or a joint leaves its workspace; the message names the
        leg and the limit.
    """
    p = check_posture_vector(vehicle, p)
    _check_common(terrain, contact_model)
    if method not in INVERSE_METHODS:
        raise InvalidParameterError(
            f"inverse method {method!r} unknown; choose one of {', '.join(INVERSE_METHODS)}"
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
    if check_limits:
        vehicle.check_limits(q)
    pose = Pose(
        position=position,
        yaw=np.array(yaw_arr, dtype=float),
        pitch=np.array(p[..., PITCH]),
        roll=np.array(p[..., ROLL]),
    )
    return PostureSolution(q=q, pose=pose, residual=res, method=used, iterations=int(iters))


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
