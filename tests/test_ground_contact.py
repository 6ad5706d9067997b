"""The ground-contact monitor: lost support (invalid run) and line support (tip-over)."""

from __future__ import annotations

import numpy as np
import pytest

from hylos.sim.ground_contact import INVALID, TIPPED, GroundContactMonitor

W = 117.7  # [N] Hylos' weight
R = np.full(4, 0.05)


def _monitor(**kw):
    args = dict(weight=W, n_wheels=4, min_wheels=3, hold=0.5, wheel_radius=R)
    args.update(kw)
    return GroundContactMonitor(**args)


def _run(monitor, forces, gaps, ticks=10, dt=0.1):
    out = None
    for k in range(ticks):
        out = monitor.update(k * dt, forces, lambda: gaps)
        if out is not None:
            return k * dt, out
    return None, out


def test_a_vehicle_on_its_wheels_is_left_alone_on_any_slope():
    for slope in (0.0, 0.3, 0.6):
        g = W * np.array([np.sin(slope), 0.0, np.cos(slope)])
        shares = np.array([0.1, 0.4, 0.2, 0.3])[:, None] * g  # any distribution of the weight
        assert _run(_monitor(), shares, np.zeros(4)) == (None, None)


def test_no_load_for_the_hold_time_is_an_invalid_run():
    t, (kind, reason) = _run(_monitor(), np.zeros((4, 3)), np.full(4, 1.0))
    assert kind == INVALID and "in the air" in reason
    assert t == pytest.approx(0.5)


def test_body_carrying_the_weight_is_an_invalid_run_even_with_wheels_touching():
    f = np.tile([0.0, 0.0, 0.1 * W / 4], (4, 1))  # the wheels carry 10 % of the weight
    kind, _ = _run(_monitor(), f, np.zeros(4))[1]
    assert kind == INVALID


def test_two_wheels_carrying_the_weight_with_the_others_lifted_is_a_tip_over():
    f = np.array([[0, 0, W / 2], [0, 0, 0], [0, 0, W / 2], [0, 0, 0]], dtype=float)
    t, (kind, reason) = _run(_monitor(), f, np.array([0.0, 0.02, 0.0, 0.02]))
    assert kind == TIPPED and "only 2 of 4 wheels" in reason
    # unloaded but still touching (a vehicle at the edge of tipping): not yet
    assert _run(_monitor(), f, np.array([0.0, 0.001, 0.0, 0.001])) == (None, None)


def test_a_short_loss_is_not_an_event_and_the_clock_restarts():
    m = _monitor()
    ok = np.tile([0.0, 0.0, W / 4], (4, 1))
    for k, f in enumerate([np.zeros((4, 3))] * 4 + [ok] + [np.zeros((4, 3))] * 4):
        assert m.update(0.1 * k, f, lambda: np.ones(4)) is None


def test_minimum_is_capped_at_the_wheel_count():
    m = _monitor(n_wheels=2, min_wheels=3, wheel_radius=np.full(2, 0.05))
    f = np.tile([0.0, 0.0, W / 2], (2, 1))
    assert _run(m, f, np.zeros(2)) == (None, None)
