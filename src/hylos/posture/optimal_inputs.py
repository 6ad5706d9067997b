"""Input checks of :func:`hylos.posture.optimal.optimal_posture` that on-line solves repeat
every tick with the same values: done once per vehicle and value, then remembered.

An on-line caller (a controller at 10 Hz) passes the same bounds, clearance and joint margin
on every tick; only the terrain and the warm start change. These helpers check a value the
first time and keep the prepared result on the vehicle (keyed on the value's bytes and on the
identity of the vehicle's limit arrays, so a changed vehicle is checked again); the checks
and their messages are those of the first implementation, which runs whenever a value is new
or wrong.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.errors import InvalidParameterError
from hylos.model.vehicle import Vehicle
from hylos.posture.inverse import MAX_TILT, check_posture_vector
from hylos.posture.vector import PITCH, ROLL, Z_G, posture_names

#: prepared bounds remembered per vehicle (the oldest dropped beyond this)
MAX_REMEMBERED = 16


def _limits(vehicle: Vehicle) -> tuple:
    return (vehicle.q_nominal, vehicle.q_lower, vehicle.q_upper, vehicle.joint_roles)


def _fresh(hit, vehicle: Vehicle) -> bool:
    return hit is not None and all(a is b for a, b in zip(hit[0], _limits(vehicle), strict=True))


def require_posture_joints(vehicle: Vehicle) -> tuple[str, ...]:
    """The vehicle's posture names (roll, pitch, z_g, x_leg...); raises
    :class:`~hylos.errors.NoPostureJointsError` when it has no posture joint."""
    hit = vehicle.__dict__.get("_optimal_names")
    if not _fresh(hit, vehicle) or hit[2] != tuple(vehicle.leg_names):
        vehicle.require_posture_joints("posture optimisation")
        hit = (_limits(vehicle), posture_names(vehicle.leg_names), tuple(vehicle.leg_names))
        vehicle.__dict__["_optimal_names"] = hit
    return hit[1]


def prepared_bounds(vehicle: Vehicle, bounds, names: tuple[str, ...], default):
    """(lo, hi) of the optimiser: ``bounds`` (or ``default(vehicle)`` when None) checked (shape
    (m,), lower < upper, no NaN), roll and pitch capped at MAX_TILT and z_g below -1e-6 m; new
    arrays each call (the caller may write them). InvalidParameterError naming the posture
    components otherwise."""
    m = len(names)
    if bounds is None:
        key = None
    else:
        try:
            lo_in, hi_in = bounds
        except (TypeError, ValueError):
            lo_in = hi_in = None
        lo_a = np.asarray(lo_in, dtype=float) if lo_in is not None else np.empty(0)
        hi_a = np.asarray(hi_in, dtype=float) if hi_in is not None else np.empty(0)
        key = (lo_a.shape, hi_a.shape, lo_a.tobytes(), hi_a.tobytes())
    cache = vehicle.__dict__.setdefault("_optimal_bounds", {})
    hit = cache.get(key)
    if not _fresh(hit, vehicle):
        lo, hi = default(vehicle) if bounds is None else (lo_a, hi_a)
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if lo.shape != (m,) or hi.shape != (m,) or np.any(~(lo < hi)) or np.any(np.isnan(lo + hi)):
            raise InvalidParameterError(
                f"bounds must be two arrays of shape ({m},) with lower < upper for "
                f"{', '.join(names)}"
            )
        tilt_cap = np.full(m, np.inf)
        tilt_cap[[ROLL, PITCH]] = MAX_TILT
        lo, hi = np.maximum(lo, -tilt_cap), np.minimum(hi, tilt_cap)
        hi[Z_G] = min(hi[Z_G], -1e-6)
        if len(cache) >= MAX_REMEMBERED:
            cache.clear()
        hit = (_limits(vehicle), lo, hi, lo.tolist(), hi.tolist())
        cache[key] = hit
    return hit[1].copy(), hit[2].copy(), hit[3], hit[4]


def checked_start(vehicle: Vehicle, x0, lo_list, hi_list, names) -> np.ndarray:
    """x0 as a new float array (m,) inside the bounds, or InvalidParameterError (the messages
    of :func:`hylos.posture.inverse.check_posture_vector` and of the bounds)."""
    start = np.array(x0, dtype=float)
    m = len(names)
    if start.shape == (m,):
        values = start.tolist()
        if (
            all(math.isfinite(v) for v in values)
            and abs(values[ROLL]) <= MAX_TILT
            and abs(values[PITCH]) <= MAX_TILT
            and values[Z_G] < 0.0
            and all(a <= v <= b for a, v, b in zip(lo_list, values, hi_list, strict=True))
        ):
            return start
    start = check_posture_vector(vehicle, start).astype(float)
    if start.shape != (m,):
        raise InvalidParameterError(f"x0 has shape {start.shape}; expected ({m},)")
    lo, hi = np.asarray(lo_list), np.asarray(hi_list)
    out = np.nonzero((start < lo) | (start > hi))[0]
    if not out.size:
        return start
    k = int(out[0])
    raise InvalidParameterError(
        f"x0 {names[k]} = {start[k]:.4g} is outside the bounds [{lo[k]:.4g}, {hi[k]:.4g}]"
    )
