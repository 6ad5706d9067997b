"""Tip-over stability of a vehicle with passive joints: Eq. (10) on its effective support polygon.

The paper's margin m_s (Eq. 10, :mod:`hylos.criteria.stability`) takes the tip-over axes of the
polygon of all contacts: it assumes that the load of a wheel that unloads can shift to the
others, which a rigid body allows. A passive joint (a rocker, a bogie, an oscillating axle)
does not: the contact forces must also hold every passive joint at zero torque (Eq. 9 with
tau_passive = 0), ``P f = rhs`` (:func:`hylos.kinetostatics.statics.passive_constraints`, with
the linear couplings of a differential, :mod:`hylos.model.passive_coupling`). An oscillating
axle's two wheels, for one, can only push along lines through its pivot.

The support that remains. Let the contact forces be parallel to the net applied force f_r,
``f_i = lambda_i u`` with ``u = -f_r / |f_r|`` and ``lambda_i >= 0`` (f_n >= 0 on a slope up to
friction; this is the tip-over picture of Eq. 10: the ground's reaction is a force opposite
f_r through a point of the support). Their sum balances f_r when ``sum_i lambda_i = |f_r|``,
so the passive rows ``sum_i lambda_i P_i u_i = rhs`` become homogeneous::

    A lambda = 0,   A_i = P_i u_i - rhs / |f_r|,   lambda >= 0            (Eq. 9, tau_p = 0)

(``P_i`` the three columns of wheel i, ``u_i`` u in its contact frame). This is a polyhedral
cone. Its extreme rays are the "effective contacts": a set S of wheels whose columns A_S have a
one-dimensional null space spanned by a positive lambda (|S| <= rank A + 1, so they are
enumerated over the subsets of at most r + 1 wheels). Each carries its load at its centre of
pressure ``c_S = sum_S lambda_i P_i / sum_S lambda_i``. The forces that balance f_r with every
passive joint at rest are the non-negative combinations of the rays, so their resultant passes
through the convex hull of the c_S: the *effective support polygon* (an oscillating axle: the
two rear wheels and the point below its pivot, along f_r; a rigid vehicle, A empty: every
contact is a ray and the polygon is the contacts' own, so m_s is reproduced).

A neutral free motion - a combination of passive rows that whole-body equilibrium (Eq. 8)
already implies, such as rocker6's body turning about its rocker axle through its own centre of
mass - would read as a support line (m_s = 0 everywhere); :func:`without_neutral_rows` takes it
as held, as the kinematic engine (:mod:`hylos.sim.passive_settle`) and a differential do.

The margin is a sufficient condition, so it errs on the safe side: friction can spread the
lateral loads less evenly than parallel forces do, and a passive joint at its stop carries
torque one way (docs/vehicle-files.md compares it with MuJoCo runs).

:func:`effective_tipover_angles` applies Eq. (10) (force-angle or axis-centre, or a margin of
:mod:`hylos.criteria.margins`) to the tip-over axes of that polygon, its vertices
counter-clockwise seen along -u (from above). The margin is their minimum, as Eq. (10); it is
< 0 where the passive mechanism cannot hold the vehicle in static equilibrium, and an effective
support of one or two points (a line) has its two sides as axes (never > 0 but at balance).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from itertools import combinations

import numpy as np
import numpy.typing as npt

from hylos.criteria.margins import axis_margins
from hylos.criteria.stability import ANGLE_METHODS, tipover_angles

#: relative tolerance of the rank and positivity tests on A (scaled by its largest entry)
RAY_TOLERANCE = 1e-9
#: relative residual below which a dependent passive row is neutral (0 = 0), as the statics'
#: equilibrium test (:data:`hylos.kinetostatics.statics.EQUILIBRIUM_TOL`)
NEUTRAL_TOLERANCE = 1e-6
#: [m^2] a turn (cross product) within this of 0 is straight: the point stays a vertex
COLLINEAR = 1e-12
#: [m] effective contacts closer than this (seen along u) are one vertex of the polygon
MERGE_DISTANCE = 1e-9


@cache
def candidate_supports(n: int, r: int) -> tuple[tuple[int, ...], ...]:
    """Every set of at most r + 1 of the n wheels (an extreme ray's support, module docstring)."""
    return tuple(s for k in range(1, min(n, r + 1) + 1) for s in combinations(range(n), k))


@dataclass(frozen=True)
class EffectiveContacts:
    """The effective contacts of a batch: ``points`` (..., K, 3) their centres of pressure
    (NaN where not a ray), ``valid`` (..., K), ``loads`` (..., K, n) the shares lambda_i of
    each wheel (summing to 1), ``supports`` the K candidate wheel sets."""

    points: np.ndarray
    valid: np.ndarray
    loads: np.ndarray
    supports: tuple[tuple[int, ...], ...]


def without_neutral_rows(
    P: npt.ArrayLike, rhs: npt.ArrayLike, L: npt.ArrayLike, w: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """(P, rhs) with the combinations of passive rows that whole-body equilibrium implies
    zeroed: a neutral free motion (module docstring).

    A combination ``y^t P = z^t L^t`` is a motion of the passive joints with the wheels still:
    rocker6's body turning about its rocker axle through its own centre of mass. Its row
    ``y^t P f = y^t rhs`` is then the body's moment balance about that axis, ``0 = 0`` when
    consistent (``y^t (rhs - P L (L^t L)^-1 w) = 0``), and the ray test would read it as a
    support line. Like the kinematic engine (:mod:`hylos.sim.passive_settle`) and a
    differential, such a motion is taken as held; an inconsistent one (the body would swing,
    no equilibrium) is kept. ``L`` (..., 3n, 6), ``w`` (..., 6) as Eq. (8): ``L^t f = w``.
    """
    P = np.asarray(P, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    L = np.asarray(L, dtype=float)
    w = np.asarray(w, dtype=float)
    Lt = np.swapaxes(L, -1, -2)
    G = P @ L @ np.linalg.inv(Lt @ L)  # (..., r, 6)
    P_perp = P - G @ Lt  # the rows' parts outside the row space of L^t
    b_perp = rhs - np.einsum("...rk,...k->...r", G, w)
    U, s, _ = np.linalg.svd(P_perp, full_matrices=True)
    r = P.shape[-2]
    s = np.concatenate([s, np.zeros(s.shape[:-1] + (r - s.shape[-1],))], axis=-1)
    scale = np.max(np.abs(P), axis=(-2, -1), initial=0.0)[..., None]
    dependent = s <= RAY_TOLERANCE * np.maximum(scale, 1e-300)
    b_scale = np.linalg.norm(rhs, axis=-1) + np.linalg.norm(w, axis=-1)
    residual = np.abs(np.einsum("...rk,...r->...k", U, b_perp))
    neutral = dependent & (residual <= NEUTRAL_TOLERANCE * b_scale[..., None])
    keep = U * np.where(neutral, 0.0, 1.0)[..., None, :]
    project = keep @ np.swapaxes(U, -1, -2)
    return project @ P, np.einsum("...ij,...j->...i", project, rhs)


def ray_matrix(
    frames: npt.ArrayLike, P: npt.ArrayLike, rhs: npt.ArrayLike, net_force: npt.ArrayLike
) -> np.ndarray:
    """A (..., r, n) of the module docstring: frames (..., n, 3, 3) the contact frames (rows t,
    l, n in world), P (..., r, 3n) and rhs (..., r) the passive rows, net_force (..., 3) f_r."""
    frames = np.asarray(frames, dtype=float)
    n = frames.shape[-3]
    f = np.asarray(net_force, dtype=float)
    weight = np.linalg.norm(f, axis=-1)
    u = -f / weight[..., None]
    u_c = np.einsum("...nij,...j->...ni", frames, u)  # u in each contact frame
    P = np.asarray(P, dtype=float)
    P = P.reshape(P.shape[:-1] + (n, 3))
    A = np.einsum("...rni,...ni->...rn", P, u_c)
    return A - np.asarray(rhs, dtype=float)[..., None] / weight[..., None, None]


def effective_contacts(points: npt.ArrayLike, A: npt.ArrayLike) -> EffectiveContacts:
    """The extreme rays of {lambda >= 0, A lambda = 0} and their centres of pressure.

    points (..., n, 3) the contact points; A (..., r, n) from :func:`ray_matrix`.
    """
    pts = np.asarray(points, dtype=float)
    A = np.asarray(A, dtype=float)
    r, n = A.shape[-2:]
    batch = np.broadcast_shapes(pts.shape[:-2], A.shape[:-2])
    pts = np.broadcast_to(pts, batch + (n, 3))
    A = np.broadcast_to(A, batch + (r, n))
    scale = np.max(np.abs(A), axis=(-2, -1), initial=0.0)
    tol = RAY_TOLERANCE * np.maximum(scale, 1.0)
    supports = candidate_supports(n, r)
    K = len(supports)
    loads = np.zeros(batch + (K, n))
    valid = np.zeros(batch + (K,), dtype=bool)
    for c, S in enumerate(supports):
        k = len(S)
        cols = A[..., list(S)]  # (..., r, k)
        if k == 1:
            ok = np.linalg.norm(cols[..., 0], axis=-1) <= tol
            lam = np.ones(batch + (1,))
        else:
            _, s, vh = np.linalg.svd(cols, full_matrices=True)
            s = np.concatenate([s, np.zeros(batch + (k - s.shape[-1],))], axis=-1)
            lam = vh[..., k - 1, :]  # the null vector of the smallest singular value
            lam = lam * np.where(np.sum(lam, axis=-1, keepdims=True) < 0, -1.0, 1.0)
            lam = lam / np.sum(np.abs(lam), axis=-1, keepdims=True)
            ok = (s[..., k - 1] <= tol) & (s[..., k - 2] > tol)
            ok &= np.all(lam > RAY_TOLERANCE, axis=-1)
        valid[..., c] = ok
        with np.errstate(divide="ignore", invalid="ignore"):
            share = lam / np.sum(lam, axis=-1, keepdims=True)
        loads[..., c, list(S)] = np.where(ok[..., None], share, 0.0)
    cop = np.einsum("...kn,...nj->...kj", loads, pts)
    cop = np.where(valid[..., None], cop, np.nan)
    return EffectiveContacts(points=cop, valid=valid, loads=loads, supports=supports)


def _hull_cycle(xy: list) -> tuple[int, ...]:
    """Indices of the convex hull of the points xy (m (x, y) pairs, plain floats: this runs once
    per batch element), counter-clockwise (Andrew's monotone chain), the points on its edges
    kept as vertices (as a vehicle's support cycle keeps a middle wheel: the axis-centre angles
    depend on them), coincident ones once; one or two points as they are."""
    order = sorted(range(len(xy)), key=lambda i: xy[i])
    unique: list[int] = []
    for i in order:
        if (
            not unique
            or max(abs(xy[i][0] - xy[unique[-1]][0]), abs(xy[i][1] - xy[unique[-1]][1]))
            > MERGE_DISTANCE
        ):
            unique.append(i)
    if len(unique) < 3:
        return tuple(unique)

    def turn(o, a, b) -> float:
        (ox, oy), (ax, ay), (bx, by) = xy[o], xy[a], xy[b]
        return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)

    def chain(seq):
        out: list[int] = []
        for i in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], i) < -COLLINEAR:
                out.pop()
            out.append(i)
        return out

    lower, upper = chain(unique), chain(unique[::-1])
    hull = lower[:-1] + upper[:-1]
    if len(set(hull)) < len(hull):  # all on one line: its two ends, the line's two sides
        return (unique[0], unique[-1])
    return tuple(hull)


def _seen_from_above(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """points (B, K, 3) in planes normal to ``up`` (B, 3) (unit): coordinates (B, K, 2) along
    (e1, e2) with e1 x e2 = up (counter-clockwise seen from above stays so)."""
    seed = np.where(np.abs(up[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = seed - np.sum(seed * up, axis=-1, keepdims=True) * up
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(up, e1)
    return np.stack([np.einsum("bkj,bj->bk", points, e1), np.einsum("bkj,bj->bk", points, e2)], -1)


@dataclass(frozen=True)
class EffectiveMargin:
    """Eq. (10) on the effective support polygon: ``theta`` (..., K) in the method's unit, at
    slot k the axis that starts at effective contact k (candidate ``contacts.supports[k]``),
    +inf where k is no vertex (so that min and Eq. 12's sum ignore it); ``cycles`` per batch
    element (flattened) the candidate indices of its polygon's vertices, in order. With no
    vertex at all, slot 0 holds the no-equilibrium value (-pi)."""

    contacts: EffectiveContacts
    theta: np.ndarray
    cycles: tuple[tuple[int, ...], ...]
    extra: np.ndarray | None = None

    @property
    def margin(self) -> np.ndarray:
        return np.min(self.theta, axis=-1)


def effective_tipover_angles(
    contact_points: npt.ArrayLike,
    A: npt.ArrayLike,
    com: npt.ArrayLike,
    net_force: npt.ArrayLike,
    net_moment: npt.ArrayLike | None = None,
    method: str = "force-angle",
    extra_method: str | None = None,
) -> EffectiveMargin:
    """Eq. (10) per tip-over axis of the effective support polygon (module docstring).

    contact_points (..., n, 3), A (..., r, n) (:func:`ray_matrix`), com and net_force (..., 3),
    net_moment (..., 3) or None, all in one frame (world usually). ``method``: an angle of
    :data:`~hylos.criteria.stability.ANGLE_METHODS` or a margin of
    :mod:`hylos.criteria.margins` (static, energy: gravity alone); ``extra_method`` a second
    one on the same polygon (``EffectiveMargin.extra``).
    """
    eff = effective_contacts(contact_points, A)
    batch = eff.valid.shape[:-1]
    K = eff.valid.shape[-1]
    flat_pts = eff.points.reshape(-1, K, 3)
    flat_valid = eff.valid.reshape(-1, K)
    com = np.broadcast_to(np.asarray(com, dtype=float), batch + (3,)).reshape(-1, 3)
    f = np.broadcast_to(np.asarray(net_force, dtype=float), batch + (3,)).reshape(-1, 3)
    moment = None
    if net_moment is not None:
        moment = np.broadcast_to(np.asarray(net_moment, dtype=float), batch + (3,)).reshape(-1, 3)
    B = flat_valid.shape[0]
    cycles = []
    # each polygon's axes as point pairs (B, K, 2, 3), slot k = the axis starting at vertex k
    # (to the next vertex: ``after``); the other slots are set to +inf afterwards
    after = np.broadcast_to(np.arange(K), (B, K)).copy()
    on_axis = np.zeros((B, K), dtype=bool)
    special: dict[int, tuple[int, ...]] = {}  # no or one vertex
    up = -f / np.linalg.norm(f, axis=-1, keepdims=True)
    xy = _seen_from_above(np.where(flat_valid[..., None], flat_pts, 0.0), up).tolist()
    valid = flat_valid.tolist()
    for b in range(B):
        idx = [k for k in range(K) if valid[b][k]]
        local = _hull_cycle([xy[b][k] for k in idx]) if idx else ()
        cycle = tuple(idx[i] for i in local)
        cycles.append(cycle)
        if len(cycle) < 2:
            special[b] = cycle
            continue
        after[b, list(cycle)] = cycle[1:] + cycle[:1]
        on_axis[b, list(cycle)] = True
    start = np.where(on_axis[..., None], flat_pts, 0.0)
    end = np.take_along_axis(flat_pts, after[..., None], axis=1)
    end = np.where(on_axis[..., None], end, 0.0)
    end[..., 0] += ~on_axis  # a unit segment where there is no axis (no NaN, set to +inf)
    pairs = np.stack([start, end], axis=-2)
    moment_k = None if moment is None else np.broadcast_to(moment[:, None], (B, K, 3))
    com_k, f_k = np.broadcast_to(com[:, None], (B, K, 3)), np.broadcast_to(f[:, None], (B, K, 3))
    out = []
    for name in (method, extra_method):
        if name is None:
            out.append(None)
            continue
        if name in ANGLE_METHODS:  # Eq. (10) on axis 0 -> 1 of each pair
            t = tipover_angles(pairs, com_k, f_k, (0, 1), moment_k, name)[..., 0]
        else:
            t = axis_margins(name, pairs, com_k, f_k, (0, 1))[..., 0]
        t = np.where(on_axis, t, np.inf)
        for b, cycle in special.items():
            t[b, list(cycle) or [0]] = _degenerate_value(
                name, flat_pts[b, list(cycle)], com[b], f[b]
            )
        out.append(t.reshape(batch + (K,)))
    return EffectiveMargin(contacts=eff, theta=out[0], cycles=tuple(cycles), extra=out[1])


def _degenerate_value(method: str, pts: np.ndarray, com: np.ndarray, force: np.ndarray) -> float:
    """The margin of an effective support of no point (no equilibrium with the passive joints
    at rest: -pi, or -inf m, J) or one point (minus the angle between f_r and the line from
    the COM to it: it balances there at best; the non-angle margins: 0 on it, else -inf)."""
    if len(pts) == 0:
        return -np.pi if method in ANGLE_METHODS else -np.inf
    angle = _off_line_angle(pts[0], com, force)
    if method in ANGLE_METHODS:
        return -angle
    return 0.0 if angle <= 0 else -np.inf


def _off_line_angle(point: np.ndarray, com: np.ndarray, force: np.ndarray) -> float:
    """Angle between f_r and the line from the COM to a single support point [rad], >= 0."""
    h = point - com
    c = np.dot(h, force) / (np.linalg.norm(h) * np.linalg.norm(force))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))
