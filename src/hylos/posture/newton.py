"""The Newton (damped least squares) inverse posture model of any vehicle on any terrain.

:func:`newton_inverse` solves the inverse posture equations of :mod:`hylos.posture.inverse`
(Eq. 15: every wheel on the ground, the mean contact height z_g, each wheelbase x_i) for the
posture joints and the platform height, with the Jacobian built from the vehicle's joint
screws: a hinge of axis a through o moves the wheel centre by ``a x (C - o)`` and the wheel
axis by ``a x sigma``; a slide of axis a moves the centre by a. The exact disk contact
``P = C - r_w u(sigma, n)`` follows (the terrain normal is frozen over one step; the true
residual is re-evaluated every iteration, so this only affects the rate of convergence).

Legs whose posture joints cannot move the wheel fore-aft (:func:`fore_aft_freedom`: e.g. a hip
hinge about the platform x axis and a lift slide) do not choose their wheelbase: x_i is where
the wheel touches its rim, ``C_x - r_w u_x``, set by the terrain's tilt in the platform frame
(0.1 m x sin 12 deg = 0.021 m for a 0.1 m wheel with a 12 deg up-slope). Their x_i equations
are left out (they have no joint to act on: only the wheel axis' tilt moves u_x, to second
order), and the wheelbase they reach is the posture's, not the one asked
(:func:`hylos.posture.inverse.posture_to_configuration` reports it).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.errors import SingularConfigurationError
from hylos.geometry.rotations import cross, platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.vehicle import POSTURE, STEERING, ChainGeometry, Vehicle
from hylos.posture.fast_chain import nominal_chain, posture_chain
from hylos.posture.newton_jit import compiled_newton_on_planes
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G
from hylos.terrain.base import Terrain


def _residual(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R: np.ndarray,
    terrain: Terrain,
    p: np.ndarray,
    contact_model: str,
    tracked: np.ndarray | None = None,
):
    """The posture equations F (..., 2n+1) [m]: wheelbases x_i (0 where ``tracked`` (n,) is
    False: legs that do not choose their wheelbase), gaps, mean contact height z_g."""
    chain = posture_chain(vehicle)(q)
    contact = contact_geometry(position, R, chain, vehicle.wheel_radius, terrain, contact_model)
    dx = contact.r[..., 0] - p[..., X_FIRST:]
    if tracked is not None:
        dx = np.where(tracked, dx, 0.0)
    F = np.concatenate(
        [
            dx,
            contact.gap,
            (contact.r[..., 2].mean(-1) - p[..., Z_G])[..., None],
        ],
        axis=-1,
    )
    return F, chain, contact


def _newton_jacobian(
    vehicle: Vehicle, chain, contact, R, free: np.ndarray, contact_model: str, tracked=None
):
    """d(residual)/d(posture joints, G_z), (..., 2n+1, n_free+1), from the joint screws
    (the wheelbase rows of legs not ``tracked`` (n,) are 0, as their residual)."""
    n = vehicle.n_legs
    n_p = contact.frame[..., 2, :]  # (..., n, 3) terrain normal, platform coordinates
    sigma = chain.wheel_axis  # (..., n, 3)
    a = chain.joint_axis  # (..., n, k, 3)
    lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
    dC = np.where(chain.joint_is_slide[..., None], a, cross(a, lever))
    dsig = np.where(chain.joint_is_slide[..., None], 0.0, cross(a, sigma[..., :, None, :]))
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
        if tracked is None or tracked[i]:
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


#: [m per rad or m] a posture joint moves its wheel centre along a platform axis if it does so
#: faster than this at the nominal configuration
FREEDOM_THRESHOLD = 1e-9


def _freedom(vehicle: Vehicle, free: np.ndarray, axis: int) -> np.ndarray:
    chain = nominal_chain(vehicle)
    a = chain.joint_axis
    lever = chain.wheel_center[:, None, :] - chain.joint_anchor
    dC = np.where(chain.joint_is_slide[..., None], a, cross(a, lever))
    return np.any(free & (np.abs(dC[..., axis]) > FREEDOM_THRESHOLD), axis=-1)


def _lateral_freedom(vehicle: Vehicle, free: np.ndarray) -> np.ndarray:
    """(n,) bool: legs whose posture joints move the wheel centre sideways (platform y)."""
    return _freedom(vehicle, free, 1)


def fore_aft_freedom(vehicle: Vehicle) -> np.ndarray:
    """(n,) bool: legs whose posture joints move the wheel centre fore-aft (platform x) at the
    nominal configuration, i.e. that choose their wheelbase x_i of Eq. (15). False for a leg of
    a hip hinge about x and a lift slide: its x_i follows the contact on the wheel's rim."""
    return _freedom(vehicle, vehicle.role_mask(POSTURE), 0)


#: [rad] bend given to the posture hinges of a leg that is singular at the nominal posture
BENT_START = 0.3


def _posture_groups(vehicle: Vehicle) -> list[tuple[np.ndarray, np.ndarray]]:
    """The legs grouped by their number m of posture joints: [(legs (L,), slots (L, m))], the
    posture slots of each leg in order. Cached per vehicle."""
    cached = vehicle.__dict__.get("_posture_groups")
    if cached is None:
        posture = vehicle.role_mask(POSTURE)
        count = posture.sum(axis=-1)
        cached = []
        for m in np.unique(count[count > 0]):
            legs = np.flatnonzero(count == m)
            cached.append((legs, np.argsort(~posture[legs], axis=-1, kind="stable")[:, :m]))
        vehicle.__dict__["_posture_groups"] = cached
    return cached


def leg_centre_singular_values(
    vehicle: Vehicle,
    q: np.ndarray | None,
    rank: np.ndarray | None = None,
    *,
    chain: ChainGeometry | None = None,
    directions: bool = False,
    largest: bool = False,
):
    """(sigma_r per leg (n,), rank (n,)): the r-th singular value of each leg's wheel-centre
    Jacobian over its posture joints [m/rad or 1] (platform frame), r = ``rank`` or the
    numerical rank at ``q`` (columns: :func:`hylos.control.inverse_velocity.center_columns`).

    ``chain`` (..., n, ...) instead of ``q``: that chain's legs (leading batch axes allowed;
    then ``rank`` must be given, (n,)). With ``directions``, (sigma_r (..., n), rank, sigma_1
    (..., n), v (..., n, k)): also the largest singular value and the unit joint-space
    direction v_i of sigma_r (zero off the posture joints; the one a singular leg cannot move
    its wheel centre along to first order). The SVD is taken over each leg's posture joints
    alone (legs grouped by their number of posture joints), so v_i never points along a joint
    that does not move the wheel centre (the wheel, the steering). ``largest`` alone: the same
    four with v None."""
    from hylos.control.inverse_velocity import center_columns

    cols = center_columns(vehicle.chain(q) if chain is None else chain)  # (..., n, k, 3)
    n, k = cols.shape[-3:-1]
    batch = cols.shape[:-3]
    s = np.zeros(batch + (n, 3))
    vec = np.zeros(batch + (n, 3, k)) if directions else None  # row j: s[..., j]'s direction
    for legs, slots in _posture_groups(vehicle):
        sub = cols[..., legs[:, None], slots, :]  # over the posture joints alone
        if not directions:
            sv = np.linalg.svd(sub, compute_uv=False)
            s[..., legs, : sv.shape[-1]] = sv
            continue
        u, sv, _ = np.linalg.svd(sub)
        c = sv.shape[-1]
        s[..., legs, :c] = sv
        rows = np.zeros(batch + (len(legs), c, k))
        rows[..., np.arange(len(legs))[:, None, None], np.arange(c)[None, :, None],
             slots[:, None, :]] = np.swapaxes(u[..., :c], -1, -2)  # fmt: skip
        vec[..., legs, :c, :] = rows
    if rank is None:
        rank = np.sum(s > 1e-6 * np.maximum(s[..., :1], 1e-12), axis=-1)
    rank = np.asarray(rank)
    idx = np.broadcast_to(np.maximum(rank - 1, 0), s.shape[:-1])[..., None]
    sig = np.where(rank > 0, np.take_along_axis(s, idx, axis=-1)[..., 0], np.inf)
    if not (directions or largest):
        return sig, rank
    v = np.take_along_axis(vec, idx[..., None], axis=-2)[..., 0, :] if directions else None
    return sig, rank, s[..., 0], v


def newton_start(vehicle: Vehicle) -> np.ndarray:
    """Newton's default start (n, k): the nominal configuration, except for legs that are
    singular there (a straight knee: the wheel-centre Jacobian over the posture joints has a
    lower rank than with the hinges bent), whose posture hinges are bent by
    :data:`BENT_START` (within their limits). From a straight knee Newton cannot bend it (the
    leg length does not change to first order) and shortens the leg with the other joints, or
    stalls. Cached per vehicle."""
    cached = vehicle.__dict__.get("_newton_start")
    if cached is not None:
        return cached
    q = np.array(vehicle.q_nominal, dtype=float)
    hinge = vehicle.role_mask(POSTURE) & ~np.asarray(vehicle.chain(q).joint_is_slide)
    bent = np.clip(q + BENT_START * hinge, vehicle.q_lower, vehicle.q_upper)
    singular = (
        leg_centre_singular_values(vehicle, q)[1] < leg_centre_singular_values(vehicle, bent)[1]
    )
    start = np.where(singular[:, None], bent, q)
    vehicle.__dict__["_newton_start"] = start
    return start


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

    The wheelbases x_i of legs without :func:`fore_aft_freedom` are not equations (their
    entries of p are not used; the contact geometry sets them).

    Returns (q, position, R, residual (...) max |F| of the posture equations, iterations).
    """
    p = np.asarray(p, dtype=float)
    batch = p.shape[:-1]
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), batch)
    xy = np.broadcast_to(np.asarray(xy, dtype=float), batch + (2,))
    R = platform_to_world(yaw, p[..., PITCH], p[..., ROLL])
    q_start = np.array(
        np.broadcast_to(
            newton_start(vehicle) if q0 is None else q0, batch + vehicle.q_nominal.shape
        ),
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
    A vehicle whose legs are a kinematic tree runs :func:`_newton_solve`'s algorithm compiled
    (:mod:`hylos.posture.newton_jit`, each element on its own; the iteration count returned is
    then the largest element's).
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
    args = (p_c.reshape(flat, -1), position, contact_model, q_c.reshape((flat,) + q0.shape[-2:]))
    solved = compiled_newton_on_planes(  # the same algorithm compiled (tree vehicles)
        vehicle, args[0], n_c.reshape(flat, 3), *args[1:], tolerance, max_iterations
    )
    if solved is None:
        solved = _newton_solve(vehicle, args[0], eye, planes, *args[1:], tolerance, max_iterations)
    q_c, position, F, it = solved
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
    fore_aft = fore_aft_freedom(vehicle)
    tracked = None if fore_aft.all() else fore_aft  # the x_i equations that have joints
    n_unknowns = int(free.sum()) + 1
    redundant = n_unknowns > n + 1 + int(fore_aft.sum()) + int(lateral.sum())
    tasks = bool(lateral.any() or redundant)
    y_ref = nominal_chain(vehicle).wheel_center[:, 1]
    q_ref = vehicle.q_nominal[free]

    def residual(q, position, with_tasks):
        F, chain, contact = _residual(vehicle, q, position, R, terrain, p, contact_model, tracked)
        if not with_tasks:
            return F, F, chain, contact
        extra = [LATERAL_WEIGHT * (chain.wheel_center[..., lateral, 1] - y_ref[lateral])]
        if redundant:
            extra.append(JOINT_WEIGHT * (q[..., free] - q_ref))
        return F, np.concatenate([F, *extra], axis=-1), chain, contact

    def jacobian(chain, contact, with_tasks):
        J = _newton_jacobian(vehicle, chain, contact, R, free, contact_model, tracked)
        if not with_tasks:
            return J
        rows = [J]
        a = chain.joint_axis
        lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
        dCy = np.where(chain.joint_is_slide, a[..., 1], cross(a, lever)[..., 1])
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
