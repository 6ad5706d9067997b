"""The usual controller tick on the compiled kernel (:mod:`hylos.control.jit`), Hylos' closed form.

:func:`compiled_constants` decides whether the compiled tick applies to a
:class:`~hylos.control.controller.PostureController` (a constant target, the proportional twist
law, Hylos' closed-form model) and loads the kernel; :func:`compiled_step` runs one tick on it
or returns None where the general path must decide. Same commands as the NumPy path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hylos.control.inverse_velocity import COND_MAX, STEERING_TOL
from hylos.control.targets import FixedTarget, SuboptimalTarget
from hylos.control.tick_io import ControlCommand, SensorReading, TargetInput

if TYPE_CHECKING:
    from hylos.control.controller import PostureController


def compiled_key(ctl: PostureController) -> tuple:
    """What decides whether the compiled tick applies (checked every tick: the controller
    is a mutable dataclass)."""
    return (
        type(ctl.target),
        getattr(ctl.target, "use_measured_pitch", False),
        ctl.twist_law,
        ctl.steering,
        ctl.fast,
        type(ctl.vehicle),
        ctl.normals,
    )


def compiled_constants(ctl: PostureController) -> dict | None:
    """The compiled tick's constant inputs when it applies to this controller, else None."""
    from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, HylosClosedForm

    ctl._jit_for = compiled_key(ctl)
    target = ctl.target
    constant = type(target) is FixedTarget or (
        type(target) is SuboptimalTarget and not target.use_measured_pitch
    )
    v = ctl.vehicle
    if not (
        ctl.fast
        and constant
        and ctl.normals != "estimated"
        and type(v) is HylosClosedForm
        # "generic": Eq. (19) solved about Hylos' steering axis, which is orthogonal to the
        # wheel axis, has Eq. (23)'s roots: the closed form gives its angles (to 1e-13, tested)
        and ctl.steering in ("auto", "closed-form", "generic")
        and ctl.twist_law == "proportional"
    ):
        return None
    from hylos.control.jit import compiled_tick

    kernel = compiled_tick()
    if kernel is None:
        return None
    p = v.params
    consts = {
        "kernel": kernel,
        "geom": np.array([p.l_x, p.l_y, p.l_1, p.l_2], dtype=float),
        "rw": np.ascontiguousarray(v.wheel_radius, dtype=float),
        "sign_x": np.ascontiguousarray(SIGN_X, dtype=float),
        "sign_y": np.ascontiguousarray(SIGN_Y, dtype=float),
        "q_lower": np.ascontiguousarray(v.q_lower, dtype=float),
        "q_upper": np.ascontiguousarray(v.q_upper, dtype=float),
        "inv_qmax": np.ascontiguousarray(ctl._inv_qmax, dtype=float),
        "qdot_max": np.ascontiguousarray(v.qdot_max, dtype=float),
        "lo_s": np.ascontiguousarray(ctl._lo_s, dtype=float),
        "hi_s": np.ascontiguousarray(ctl._hi_s, dtype=float),
        "no_normals": np.zeros((1, 4, 3)),
        "no_forces": np.zeros((1, 4)),
    }
    ctl._jit = consts
    try:  # load (or compile) the kernel now, not at the first tick of a timed loop
        up = np.tile([0.0, 0.0, 1.0], (v.n_legs, 1))
        # writable arrays, as in a run (a read-only q would compile a second kernel)
        q0 = np.array(v.q_nominal, dtype=float)
        nominal = SensorReading(np.asarray(0.0), np.asarray(0.0), q0, normals=up)
        compiled_step(ctl, nominal, np.zeros(3))  # None (declined) is fine here
    except Exception as exc:  # noqa: BLE001 - a numba failure: the general path stays
        import warnings

        warnings.warn(
            f"the compiled controller tick failed ({type(exc).__name__}: {exc}); using the "
            "NumPy path (same commands, slower). Set HYLOS_JIT=0 to silence this.",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    finally:
        ctl._jit = None
        ctl._last_steering = None
        ctl._twist_int = None
    return consts


def compiled_step(ctl: PostureController, reading: SensorReading, v_t) -> ControlCommand | None:
    """The usual tick by the compiled kernel (:mod:`hylos.control.jit`), or None when the
    general path must decide: unexpected shapes, any NaN, inf or out-of-range value (the
    general path raises or holds), a joint reaching a limit, a singular leg. Nothing of
    the controller's state is changed then."""
    k = ctl._jit
    q = np.asarray(reading.q, dtype=float)
    one = q.shape == (4, 4)
    if not (one or (q.ndim == 3 and q.shape[1:] == (4, 4))):
        return None
    B = 1 if one else q.shape[0]
    batch = () if one else (B,)

    def rows(x, per_run):
        """(B, *per_run) C-contiguous from an array of shape per_run (shared by every run)
        or batch + per_run; None for any other shape (the general path decides)."""
        a = np.asarray(x, dtype=float)
        if a.shape == batch + per_run:
            return np.ascontiguousarray(a.reshape((B,) + per_run))
        if a.shape == per_run:
            return np.ascontiguousarray(np.broadcast_to(a, (B,) + per_run))
        return None

    qb = np.ascontiguousarray(q.reshape(B, 4, 4))
    pb, rb, vb = rows(reading.pitch, ()), rows(reading.roll, ()), rows(v_t, (3,))
    if pb is None or rb is None or vb is None:
        return None
    use_known = ctl.normals == "known"
    kn = k["no_normals"]
    if use_known:
        if reading.normals is None:
            return None
        kn = np.asarray(reading.normals, dtype=float)
        if kn.shape != batch + (4, 3):
            return None
        kn = np.ascontiguousarray(kn.reshape(B, 4, 3))
    f = getattr(reading, "wheel_forces", None)
    use_forces = f is not None and ctl.twist_gain > 0 and ctl.mode == "posture"
    fb = k["no_forces"]
    if use_forces:
        f = np.asarray(f, dtype=float)
        if f.shape != batch + (4,):
            return None
        fb = np.ascontiguousarray(f.reshape(B, 4))
    p_star = ctl.target(
        TargetInput(reading.time, np.zeros(batch + (7,)), pb, rb, q, None, None, None)
    )
    p_star = np.asarray(p_star, dtype=float)
    if p_star.shape != batch + (7,):
        return None  # the general path raises the named error
    acc = ctl._twist_int  # the general path restarts it when the batch shape changes
    acc_in = np.zeros((B, 4)) if acc is None or acc.shape != batch + (4,) else acc.reshape(B, 4)
    out_qdot = np.empty((B, 4, 4))
    out_steer = np.empty((B, 4))
    out_p = np.empty((B, 7))
    out_n = np.empty((B, 4, 3))
    out_pdot = np.empty((B, 7))
    out_scale = np.empty(B)
    out_twist = np.empty((B, 4))
    out_imb = np.empty(B)
    out_slim = np.empty((B, 4), dtype=np.bool_)
    out_jlim = np.empty((B, 4, 4), dtype=np.bool_)
    out_acc = np.empty((B, 4))
    status = k["kernel"](
        qb, pb, rb, vb, kn, use_known, fb, use_forces,
        np.ascontiguousarray(p_star.reshape(B, 7)), ctl.K, ctl.mode == "posture",
        k["geom"], k["rw"], k["sign_x"], k["sign_y"], k["q_lower"], k["q_upper"],
        k["inv_qmax"], k["qdot_max"], k["lo_s"], k["hi_s"], ctl.period,
        ctl.zg_model != "paper", int(ctl.iterations), STEERING_TOL, COND_MAX,
        float(ctl.twist_gain), float(ctl.twist_integral_time),
        float(ctl.twist_integral_limit), np.ascontiguousarray(acc_in, dtype=float),
        out_qdot, out_steer, out_p, out_n, out_pdot, out_scale, out_twist, out_imb,
        out_slim, out_jlim, out_acc,
    )  # fmt: skip
    if status != 0:
        return None
    if use_forces and ctl.twist_integral_time > 0:
        ctl._twist_int = out_acc[0] if one else out_acc
    if one:
        out_qdot, out_steer, out_p, out_n, out_pdot = (
            out_qdot[0], out_steer[0], out_p[0], out_n[0], out_pdot[0]
        )  # fmt: skip
        out_twist, out_slim, out_jlim = out_twist[0], out_slim[0], out_jlim[0]
        out_scale, out_imb = out_scale[0], out_imb.reshape(())  # as the general path
    ctl._last_steering = out_steer.copy()
    no_damped, no_hold = np.zeros(batch + (4,), dtype=bool), np.zeros(batch, dtype=bool)
    return ControlCommand.of(
        reading.time, out_qdot, out_steer, out_p, p_star, out_pdot, vb[0] if one else vb, out_n,
        out_scale, (out_jlim, out_slim), no_damped, no_hold, out_twist,
        out_imb if use_forces else np.zeros(batch),
    )  # fmt: skip
