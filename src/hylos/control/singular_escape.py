"""Legs singular where they stand: joint-space feedback toward the target configuration q*.

The velocity-level controller inverts each leg's J*_i (Eq. 22). Where the leg loses rank at
its current configuration (a straight knee: hip and knee move the wheel along the same line,
so no joint rate shortens the leg to first order), the pseudo-inverse gives the singular
direction no motion at all, and near it very large rates (which the speed limit then scales
the whole command down for): the leg never leaves the singularity, and a vehicle whose legs
hang straight at its nominal posture stayed rigid under posture control.

Such a leg is driven instead along its singular direction v_i (the joint-space direction that
does not move the wheel centre to first order: knee and hip together, which shortens the leg at
second order) by joint-space feedback toward the configuration q*_i that realises the target on
the ground plane (the guard's Newton solution, ``GuardedTarget.configuration``):
``K_q v_i . (q*_i - q_i)`` along v_i, K_q the mean wheelbase gain of Eq. (24) [1/s], which also
picks the bending side (q*'s branch). The other directions keep Eq. (22) (wheelbase, rolling,
the lateral hold on the nominal track, so that the leg does not lean before it has bent). How
singular a leg is: rho_i = sigma_r / sigma_1, the singular values of its wheel-centre Jacobian
over its posture joints (platform frame, :func:`hylos.posture.newton.leg_centre_singular_values`),
r the leg's full rank (its rank with the hinges bent, :func:`~hylos.posture.newton.newton_start`).
The laws are blended by w_i = :func:`escape_weight` (rho_i): the feedback alone along v_i at or
below :data:`ESCAPE_RATIO_LOW`, Eq. (22) alone at or above :data:`ESCAPE_RATIO_HIGH`, linear
between, so the command is continuous and the paper's law is untouched on a leg away from its
singularity (at their nominal postures Hylos' legs sit at rho = 0.38, the quadruped's at 0.26,
the zoo's at 0.15 (rover6) and above; tests/test_singular_escape.py).

A leg whose target is singular too (held at full extension, the downhill legs of a vehicle
levelling on a side slope) stays singular: it cannot realise its wheel's share of Eq. (24)'s
posture rate, so the others stall short of the target (measured: 1.3 deg of roll left on a
14.5 deg side slope). Once no leg is still to be bent, every posture joint of that run then
follows ``K_q (q* - q)`` near q* (fully at q*, not at all :data:`JOINT_SPACE_HINGE` away:
:func:`singular_leg_rates`), and the guard's q* (recomputed every tick on the current ground
estimate) is reached. The wheel rate keeps the contact rolling
without slip, and the actuator limits apply to the result as to any command (speed scaling,
joint stops).

Only a guarded target that says which configuration realises it (``configuration``; the
guard is every vehicle's default but Hylos' closed form, whose legs are never straight) around
the sub-optimal or a fixed posture gets the feedback; the others keep Eq. (22) alone. Not the
on-line optimal target: it moves every tick (wheelbases, clearance), and a leg held straight
cannot follow Eq. (27)'s demand along its own length, so the other legs moved as if it had and
a wheel lifted (the straight-leg URDF on a 14.5 deg side slope, kinematic engine: m_s from 0.37
to 0.10 rad within 0.1 s, below the rigid run's 0.18); it stays as rigid as before.
:func:`escaped_inverse` and :func:`escape_track` are the controller's
(:class:`~hylos.control.controller.PostureController`) use of it; the compiled and the
reference inverse velocity both pass through them (the escape is applied after either, in
NumPy, so they stay equal: tested).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from hylos.model.vehicle import ChainGeometry
from hylos.posture.vector import X_FIRST

if TYPE_CHECKING:
    from hylos.control.controller import PostureController
    from hylos.control.inverse_velocity import InverseVelocity

#: rho_i at or below which a leg follows the joint-space feedback alone [-] (a straight-knee
#: leg of two equal links: knee bent ~0.1 rad)
ESCAPE_RATIO_LOW = 0.02
#: rho_i at or above which a leg follows Eq. (22) alone [-] (that knee bent ~0.4 rad)
ESCAPE_RATIO_HIGH = 0.08
#: the joint-space feedback of every posture joint (:func:`singular_leg_rates`, step 2) acts
#: fully at q = q* and not at all once a hinge is this far from q* [rad] (or a slide [m]): a
#: straight-line step in joint space keeps the wheels on the ground only to first order
JOINT_SPACE_HINGE = 0.2
JOINT_SPACE_SLIDE = 0.02


def full_leg_rank(vehicle) -> np.ndarray:
    """Each leg's full rank (n,) int: the rank of its wheel-centre Jacobian over its posture
    joints with the hinges bent (:func:`~hylos.posture.newton.newton_start`); 0 for a leg
    without posture joints. Cached per vehicle."""
    cached = vehicle.__dict__.get("_full_leg_rank")
    if cached is None:
        from hylos.posture.newton import leg_centre_singular_values, newton_start

        cached = np.asarray(leg_centre_singular_values(vehicle, newton_start(vehicle))[1], int)
        vehicle.__dict__["_full_leg_rank"] = cached
    return cached


def singular_directions(
    vehicle, chain: ChainGeometry, directions: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
    """(rho (..., n), v (..., n, k)) of ``chain``'s legs: rho_i = sigma_r / sigma_1 of the
    leg's wheel-centre Jacobian over its posture joints, r its :func:`full_leg_rank`, and the
    unit joint-space direction v_i of sigma_r (zero off the posture joints;
    :func:`hylos.posture.newton.leg_centre_singular_values`). rho is inf for a leg of rank 0
    (nothing to escape). ``directions=False``: v is None (cheaper: the singular values
    alone)."""
    from hylos.posture.newton import leg_centre_singular_values

    rank = full_leg_rank(vehicle)
    sig_r, _, sig_1, v = leg_centre_singular_values(
        vehicle, None, rank, chain=chain, directions=directions, largest=True
    )
    ok = (rank > 0) & (sig_1 > 0.0) & np.isfinite(sig_r)
    rho = np.divide(sig_r, sig_1, out=np.full(np.shape(sig_r), np.inf), where=ok)
    return rho, v


def escape_weight(rho: np.ndarray) -> np.ndarray:
    """Weight in [0, 1] of the joint-space feedback per leg (..., n): 1 at or below
    ESCAPE_RATIO_LOW, 0 at or above ESCAPE_RATIO_HIGH, linear between."""
    x = (ESCAPE_RATIO_HIGH - np.asarray(rho, dtype=float)) / (ESCAPE_RATIO_HIGH - ESCAPE_RATIO_LOW)
    return np.clip(x, 0.0, 1.0)


def singular_leg_rates(
    qdot: np.ndarray,
    q: np.ndarray,
    q_star: np.ndarray,
    rho: np.ndarray,
    v: np.ndarray,
    rho_star: np.ndarray,
    posture: np.ndarray,
    slide: np.ndarray,
    wheel: np.ndarray,
    J_star: np.ndarray,
    gain: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(joint rates (..., n, k), w (..., n), W (...)): Eq. (22)'s rates ``qdot`` on the
    joint-space feedback toward q* where legs are singular (module docstring).

    1. Each leg's component along its singular direction v_i (:func:`singular_directions`) is
       replaced, by the weight w_i = :func:`escape_weight` of rho_i, with the feedback along
       it: ``qdot_i + w_i v_i (gain v_i . (q*_i - q_i) - v_i . qdot_i)``. The other directions
       keep Eq. (22) (the wheelbase and the lateral hold are still followed, and joints the
       target moves sideways, e.g. an abduction narrowing the track, are not pulled toward q*
       before the knee has bent).
    2. Where a leg stays singular because its target is singular too (a leg held at full
       extension: w*_i of ``rho_star``, q*'s rho, near 1), Eq. (24)'s law cannot bring the
       others to q* (the held leg cannot realise its wheel's share of the posture rate: on
       the straight-leg URDF of the tests the roll stalled 1.3 deg from the target): once no
       leg is still to be bent (``pending = max_i w_i (1 - w*_i)``), every posture joint of
       the run follows ``gain (q* - q)``, by the weight ``W = max_i w_i w*_i (1 - pending)
       (1 - d)``, d the largest |q* - q| of a posture joint over :data:`JOINT_SPACE_HINGE`
       (:data:`JOINT_SPACE_SLIDE` for a slide, ``slide`` (n, k) bool), clipped to [0, 1].

    The wheel rate then absorbs the change of the contact's rolling velocity (row t of J*_i
    (..., n, 3, k), Eq. 21), so the wheel still rolls without slip. ``posture``, ``wheel``
    (n, k) bool; q, q_star (..., n, k) [rad, m]; gain [1/s]. ``qdot`` itself where no leg
    needs it."""
    w = escape_weight(rho)
    if not np.any(w > 0.0):
        return qdot, w, np.zeros(w.shape[:-1])
    q_star = np.asarray(q_star, dtype=float)
    along = gain * np.sum(v * (q_star - q), axis=-1) - np.sum(v * qdot, axis=-1)
    out = qdot + (w * along)[..., None] * v
    w_star = escape_weight(rho_star)
    pending = np.max(w * (1.0 - w_star), axis=-1)
    scale = np.where(slide, JOINT_SPACE_SLIDE, JOINT_SPACE_HINGE)
    far = np.max(np.where(posture, np.abs(q_star - q) / scale, 0.0), axis=(-1, -2))
    W = np.max(w * w_star, axis=-1) * (1.0 - pending) * np.clip(1.0 - far, 0.0, 1.0)
    Wb = W[..., None, None]
    out = np.where(posture, (1.0 - Wb) * out + Wb * gain * (q_star - q), out)
    t_row = J_star[..., 0, :]  # rolling velocity of the contact per unit joint rate
    change = np.sum(np.where(wheel, 0.0, t_row * (out - qdot)), axis=-1)  # (..., n)
    t_wheel = np.sum(np.where(wheel, t_row, 0.0), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        correction = np.where(np.abs(t_wheel) > 1e-9, -change / t_wheel, 0.0)
    return np.where(wheel, out + correction[..., None], out), w, W


# --- the controller's use -------------------------------------------------------------------
def _target_configuration(ctl: PostureController, shape: tuple) -> np.ndarray | None:
    """The target's configuration q* of this tick (``GuardedTarget.configuration``) where it
    has one of the tick's shape and the controller controls the posture, else None."""
    from hylos.control.targets import FixedTarget, SuboptimalTarget

    q_star = getattr(ctl.target, "configuration", None)
    if ctl.mode != "posture" or q_star is None or np.shape(q_star) != shape:
        return None
    if not isinstance(getattr(ctl.target, "target", None), (SuboptimalTarget, FixedTarget)):
        return None  # a moving target (the on-line optimal): Eq. (22) alone (module docstring)
    return q_star


def _target_chain(ctl: PostureController, q_star: np.ndarray) -> tuple[ChainGeometry, np.ndarray]:
    """(chain at q*, rho at q*) of this tick's target configuration, computed once per tick
    (the compiled tree's chain with ``fast``, equal to ``vehicle.chain`` to 1e-12)."""
    cached = ctl._escape_star
    if cached is not None and cached[0] is q_star:
        return cached[1], cached[2]
    tree = ctl._tree if ctl.fast else None
    measured = tree.measure(q_star) if tree is not None else None
    star = measured[0] if measured is not None else ctl.vehicle.chain(q_star)
    rho_star = singular_directions(ctl.vehicle, star, directions=False)[0]
    ctl._escape_star = (q_star, star, rho_star)
    return star, rho_star


def singular_at_nominal(ctl: PostureController) -> bool:
    """True when a leg of the controller's vehicle is near singular at its nominal posture (a
    straight knee: :func:`escape_weight` > 0 there). Cached per vehicle."""
    return vehicle_singular_at_nominal(ctl.vehicle)


def vehicle_singular_at_nominal(v) -> bool:
    """:func:`singular_at_nominal` of a vehicle. Cached per vehicle."""
    cached = v.__dict__.get("_singular_at_nominal")
    if cached is None:
        rho, _ = singular_directions(v, v.chain(v.q_nominal), directions=False)
        cached = bool(np.any(escape_weight(rho) > 0.0))
        v.__dict__["_singular_at_nominal"] = cached
    return cached


def escaped_inverse(
    ctl: PostureController, q: np.ndarray, chain: ChainGeometry, inv: InverseVelocity
) -> InverseVelocity:
    """The tick's inverse velocity ``inv`` (compiled or reference, Eq. 22) with the legs that
    are singular where they stand on the joint-space feedback toward the target's
    configuration (:func:`singular_leg_rates`); ``inv`` itself where no leg is. Counted in
    ``ctl.escape_ticks`` (ticks with a leg on the feedback)."""
    q_star = _target_configuration(ctl, q.shape)
    if q_star is None:
        return inv
    rho, _ = singular_directions(ctl.vehicle, chain, directions=False)
    if not np.any(escape_weight(rho) > 0.0):
        return inv  # every leg away from its singularity (Hylos', the zoo's): Eq. (22) as is
    rho, v = singular_directions(ctl.vehicle, chain)
    _, rho_star = _target_chain(ctl, q_star)
    gain = float(np.mean(ctl.K[X_FIRST:]))
    qdot, _, _ = singular_leg_rates(
        inv.qdot,
        q,
        q_star,
        rho,
        v,
        rho_star,
        ctl._posture,
        chain.joint_is_slide,
        ctl._wheel,
        inv.J_star,
        gain,
    )
    ctl.escape_ticks += 1
    return replace(inv, qdot=qdot)


def escape_track(ctl: PostureController, chain: ChainGeometry, y_ref: np.ndarray) -> np.ndarray:
    """The lateral wheel positions (..., n) the lateral hold steers to [m, platform frame]:
    ``y_ref`` (the nominal track), except on a vehicle singular at its nominal posture, where
    the target configuration's track y*_i is blended in by ``1 - w_i`` (w_i the leg's
    :func:`escape_weight`): the guard's Newton may lean a leg sideways to realise the target,
    but a leg not yet bent out of its singularity keeps the nominal track (leaning it first
    narrows the support before the knee has levelled anything: measured, the reached posture's
    rho_max rose above the rigid run's and the guard reverted)."""
    q_star = _target_configuration(ctl, chain.joint_axis.shape[:-1])
    if q_star is None or not singular_at_nominal(ctl):
        return y_ref
    star, _ = _target_chain(ctl, q_star)
    w = escape_weight(singular_directions(ctl.vehicle, chain, directions=False)[0])
    return y_ref + (1.0 - w) * (star.wheel_center[..., 1] - y_ref)
