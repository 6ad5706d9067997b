"""The posture controller's steps for steered legs of a generic vehicle (not Hylos' closed
form): the steering range, the turn rate, the compensation of the steering's own wheel motion
and the steering look-ahead, in the order :meth:`hylos.control.controller.PostureController.
step` applies them after Eq. (27), (22), (23).

1. a wheel line beyond a steering joint's range (Eq. 19): the posture part of the command is
   slowed until it is not (:func:`~hylos.control.steering_range.range_limited_posture`,
   counted in the controller's ``range_ticks``);
2. the steering command of Eq. (19), at most the turn rate on legs of a limited range whose
   steering moves the contact (:func:`~hylos.control.steering_range.turn_limited`);
3. the legs take out the steering's own motion of the wheel (a tilted or offset steering
   axis, :func:`~hylos.control.leg_corrections.steering_compensation`);
4. under a guarded target, on vehicles whose steering moves the contact: the command judged
   one period ahead and its posture part slowed where the steering would cost m_s (Eq. 10)
   below the rigid posture's (:func:`~hylos.control.steering_margin.margin_limited_posture`,
   counted in ``margin_ticks``).

All under posture control only (``mode="posture"``); in rigid mode only the steering command
of Eq. (19). Split from :mod:`hylos.control.controller` (session 13), no change of behaviour.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hylos.control.leg_corrections import steering_compensation
from hylos.control.steering_margin import margin_limited_posture, steering_moves_contact
from hylos.control.steering_range import range_limited_posture, turn_limited


def set_steered_flags(ctl) -> None:
    """The controller's flags for this module (from its vehicle, target and role masks):
    ``_caster`` (steered legs of a generic vehicle), ``_ranged`` (some of a limited range),
    ``_look_ahead`` (a guarded target on a vehicle whose steering moves the contact)."""
    from hylos.control.guard import GuardedTarget
    from hylos.model.hylos_closed_form import HylosClosedForm

    v = ctl.vehicle
    ctl._caster = bool(ctl._has.any()) and not isinstance(v, HylosClosedForm)
    narrow = ctl._has & (ctl._hi_s - ctl._lo_s < np.pi)
    ctl._ranged = ctl._caster and bool(narrow.any())
    ctl._look_ahead = (
        ctl._caster and isinstance(ctl.target, GuardedTarget) and steering_moves_contact(v)
    )


def turned(ctl, q, chain, contact, inv):
    """The steering command of ``inv``; under posture control, legs of a limited range whose
    steering moves the contact turn at most the turn rate (step 2)."""
    steering = ctl._steering_command(q, inv)
    if ctl._ranged and ctl.mode == "posture":
        steering = turn_limited(ctl, q, chain, contact, steering)
    return steering


def compensated(ctl, chain, contact, q, inv, steering):
    """``inv`` with the legs taking out the steering's own motion of the wheel (step 3) under
    posture control; as it is otherwise."""
    if not (ctl._caster and ctl.mode == "posture"):
        return inv
    turn = (steering[0] - q[..., ctl._legs, ctl._slot]) / ctl.period
    dq = steering_compensation(chain, contact, inv.J_star, ctl._steer, turn)
    return replace(inv, qdot=inv.qdot + dq)


def steered_command(ctl, q, chain, contact, inv, solve, pitch, roll, pdot):
    """(inverse velocity, steering (angles, limited), s (...)) of one tick after steps 1-4:
    ``inv`` the tick's Eq. (27) solution, ``solve(s, passes)`` the same with the posture part
    times s, ``pdot`` (..., m) Eq. (24)'s rates before any factor; s the factor applied to the
    posture part (1: none)."""
    s = np.ones(q.shape[:-2])
    if ctl._ranged and ctl.mode == "posture":
        # a wheel line beyond the steering range: the posture part slowed until it is not
        inv, s = range_limited_posture(ctl, q, chain, inv, solve)
        ctl.range_ticks += int(np.any(s < 1.0))
    steering = turned(ctl, q, chain, contact, inv)
    inv = compensated(ctl, chain, contact, q, inv, steering)
    if ctl._look_ahead and ctl.mode == "posture":
        # the steering it asks for must not take the margin below the rigid posture's

        def command_of(s_try):
            inv_s = solve(s_try, ctl.iterations)
            steer_s = turned(ctl, q, chain, contact, inv_s)
            return compensated(ctl, chain, contact, q, inv_s, steer_s), steer_s

        inv, steering, s_m = margin_limited_posture(
            ctl, q, inv, steering, command_of, s, pitch, roll, pdot
        )
        ctl.margin_ticks += int(np.any(s_m < s))
        s = s_m
    return inv, steering, s
