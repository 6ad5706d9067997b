"""Re-resting the kinematic engine's samples with m_s < 0 on a four-wheel vehicle.

A rigid four-wheeler on rough ground rests on a tripod; rocking about a diagonal it can rest on
either tripod that contains it, and it rests on one whose centre-of-mass vertical falls inside
(the quasi-static support rule of :mod:`hylos.sim.kinematic`). So a logged stability margin
m_s < 0 (Eq. 10, gravity only) on such a vehicle is a real tip-over only if no tripod the
vehicle can rest on holds its centre of mass. The engine's support is one Gauss-Newton step
per sim step on a local disk contact (paper slip 7): on a heightfield whose cells are smaller
than the wheels (4 cm cells, 0.1 m wheels, rms 3 cm) its gaps are off the rim's true minimum by
millimetres at cell-edge ridges, and right after a tripod switch a "supporting" wheel can be
1-2 mm off the ground, which moves m_s by ~0.01 rad where the centre of mass is over the
rocking diagonal (measured on random-rough runs: every negative sample had a tripod with
m_s >= 0). :func:`rested_margins` checks each such sample: every tripod's exact rest from
the logged pose (Newton on (z, pitch, roll) until the three kept wheels' gaps of
:func:`hylos.kinetostatics.contact_geometry` are within :data:`REST_TOLERANCE`), valid where
the dropped wheel is not below the ground, and its m_s (:func:`quasi_static_criteria`).
"""

from __future__ import annotations

import contextlib

import numpy as np

from hylos.errors import HylosError
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.vehicle import Vehicle
from hylos.terrain.base import Terrain

#: [m] largest kept-wheel gap of a converged tripod rest (Newton's end test)
REST_TOLERANCE = 1e-9
#: [m] the dropped wheel's gap must be >= -DROPPED_TOLERANCE (the engine's tripod test, 1e-7)
DROPPED_TOLERANCE = 1e-7
#: Newton iterations per tripod rest
REST_ITERATIONS = 30
_STEP = 1e-7  # finite-difference step of the gap Jacobian [m], [rad]


def applies(vehicle: Vehicle) -> bool:
    """True for the vehicles the check covers: four wheels, no passive joints (their support
    settles the passive joints instead, :mod:`hylos.sim.passive_settle`)."""
    return vehicle.n_legs == 4 and not vehicle.passive_groups


def rested_margins(
    vehicle: Vehicle,
    terrain: Terrain,
    q: np.ndarray,
    position: np.ndarray,
    yaw: np.ndarray,
    pitch: np.ndarray,
    roll: np.ndarray,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
) -> tuple[np.ndarray, np.ndarray]:
    """(margin (S,), tripod (S,)) of S samples (q (S, 4, k), position (S, 3), yaw/pitch/roll
    (S,)): the largest m_s [rad] of the tripods the vehicle can rest on at the sample's joints,
    horizontal position and yaw (module docstring), and the wheel that tripod lifts; -inf and
    -1 where no tripod rest converged with its dropped wheel above the ground."""
    from hylos.sim.kinematic_log import quasi_static_criteria  # (imports this module's users)

    q = np.asarray(q, dtype=float)
    S = q.shape[0]
    best = np.full(S, -np.inf)
    which = np.full(S, -1)
    if S == 0:
        return best, which
    n = vehicle.n_legs
    # the S x 4 tripod problems at once: row s * 4 + k drops wheel k of sample s
    qq = np.repeat(q, n, axis=0)
    xy = np.repeat(np.asarray(position, dtype=float)[:, :2], n, axis=0)
    yy = np.repeat(np.asarray(yaw, dtype=float), n)
    x = np.stack([np.asarray(a, dtype=float) for a in (position[:, 2], pitch, roll)], axis=-1)
    x = np.repeat(x, n, axis=0)
    drop = np.tile(np.arange(n), S)
    keep = np.array([[i for i in range(n) if i != k] for k in range(n)])[drop]  # (S n, 3)
    chain = vehicle.chain(qq)
    rows = np.arange(S * n)[:, None]

    def gaps(x: np.ndarray) -> np.ndarray:
        pos = np.concatenate([xy, x[:, :1]], axis=-1)
        R = platform_to_world(yy, x[:, 1], x[:, 2])
        return contact_geometry(pos, R, chain, vehicle.wheel_radius, terrain, contact_model).gap

    done = np.zeros(S * n, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(REST_ITERATIONS):
            g = gaps(x)
            gk = g[rows, keep]  # (S n, 3)
            done = np.all(np.abs(gk) <= REST_TOLERANCE, axis=-1)
            if np.all(done | ~np.isfinite(gk).all(axis=-1)):
                break
            J = np.empty((S * n, 3, 3))
            for a in range(3):
                dx = np.zeros(3)
                dx[a] = _STEP
                J[:, :, a] = (gaps(x + dx)[rows, keep] - gaps(x - dx)[rows, keep]) / (2 * _STEP)
            ok = np.isfinite(J).all(axis=(1, 2)) & (np.abs(np.linalg.det(J)) > 1e-12)
            step = np.zeros((S * n, 3))
            step[ok] = np.linalg.solve(J[ok], gk[ok][..., None])[..., 0]
            x = np.where((done | ~ok)[:, None], x, x - step)
        g = gaps(x)
    valid = done & (g[np.arange(S * n), drop] >= -DROPPED_TOLERANCE)
    if not np.any(valid):
        return best, which
    idx = np.flatnonzero(valid)
    in_contact = np.ones((len(idx), n), dtype=bool)
    in_contact[np.arange(len(idx)), drop[idx]] = False
    pos = np.concatenate([xy[idx], x[idx, :1]], axis=-1)
    R = platform_to_world(yy[idx], x[idx, 1], x[idx, 2])
    m = quasi_static_criteria(
        vehicle,
        qq[idx],
        pos,
        R,
        terrain,
        in_contact,
        contact_model=contact_model,
        stability_method=stability_method,
    )["margin"]
    for j, r in enumerate(idx.tolist()):
        s = r // n
        if m[j] > best[s]:
            best[s], which[s] = float(m[j]), int(drop[r])
    return best, which


def run_checks(
    vehicle: Vehicle,
    terrain: Terrain,
    data: dict,
    *,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
) -> list[dict] | None:
    """Per run of a kinematic batch's logged channels ``data`` ((B, T, ...): time, q,
    position, yaw, pitch, roll, margin), the check of its samples with m_s < 0
    (:func:`rested_margins`, all runs' samples at once); None where it does not apply
    (:func:`applies`). Each run's dict: ``negative_samples``; ``tipped_samples``, those
    where no tripod the vehicle can rest on holds its centre of mass (m_s < 0 there too, or
    no rest found); ``first_tipped_time_s`` (None: none); ``rested_min_rad``, the smallest
    re-rested m_s of the negative samples (None: none); ``margin_rested_min_rad``, the run's
    m_s minimum with its negative samples' m_s re-rested."""
    if not applies(vehicle):
        return None
    margin = np.asarray(data["margin"], dtype=float)
    B, T = margin.shape
    neg = np.argwhere(margin < 0)  # (N, 2): run, sample
    rested = np.empty(0)
    if len(neg):
        b, t = neg[:, 0], neg[:, 1]
        rested = np.full(len(neg), -np.inf)  # no rest found (e.g. off the terrain): as logged
        with contextlib.suppress(HylosError):
            rested, _ = rested_margins(
                vehicle,
                terrain,
                np.asarray(data["q"])[b, t],
                np.asarray(data["position"])[b, t],
                np.asarray(data["yaw"])[b, t],
                np.asarray(data["pitch"])[b, t],
                np.asarray(data["roll"])[b, t],
                contact_model=contact_model,
                stability_method=stability_method,
            )
    out = []
    for run in range(B):
        mine = neg[:, 0] == run if len(neg) else np.zeros(0, dtype=bool)
        logged = margin[run, neg[mine, 1]] if len(neg) else np.zeros(0)
        r = np.where(np.isfinite(rested[mine]), rested[mine], logged) if len(neg) else logged
        tipped = np.flatnonzero(mine)[r < 0] if len(r) else np.zeros(0, dtype=int)
        m = margin[run].copy()
        m[neg[mine, 1]] = r
        out.append(
            {
                "negative_samples": int(np.count_nonzero(mine)),
                "tipped_samples": int(len(tipped)),
                "first_tipped_time_s": float(np.asarray(data["time"])[run, neg[tipped[0], 1]])
                if len(tipped)
                else None,
                "rested_min_rad": float(np.min(r)) if len(r) else None,
                "margin_rested_min_rad": float(np.min(m)) if T else None,
            }
        )
    return out
