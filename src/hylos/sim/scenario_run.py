"""Building a scenario's controller and running it on the kinematic engine.

Re-exported by :mod:`hylos.sim.scenario` (``build_controller``, ``optimal_target``,
``run_kinematic``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hylos.errors import ScenarioError
from hylos.sim.scenario_checks import bad as _bad
from hylos.sim.scenario_checks import set_faults

if TYPE_CHECKING:
    from hylos.sim.scenario import Scenario


def build_controller(sc: Scenario, vehicle):
    """The :class:`~hylos.control.controller.PostureController` the scenario asks for."""
    from hylos.control import FixedTarget, PostureController, SuboptimalTarget

    if sc.controller != "none" and not vehicle.has_posture_joints:
        raise _bad(
            sc.source,
            "controller.type",
            f"{sc.controller!r}: {vehicle.name!r} has no posture joints, so there is no posture "
            'to control; use type = "none" (rigid)',
        )
    if sc.controller in ("none", "suboptimal"):
        target = SuboptimalTarget.for_vehicle(vehicle, z_g=sc.z_g, pitch=sc.pitch)
    elif sc.controller == "fixed":
        if len(sc.posture) != 3 + vehicle.n_legs:
            raise _bad(
                sc.source,
                "controller.posture",
                f"needs {3 + vehicle.n_legs} numbers for {vehicle.name!r}",
            )
        target = FixedTarget(np.asarray(sc.posture, dtype=float))
    else:
        target = optimal_target(vehicle, sc)
    gains = sc.gains
    if isinstance(gains, tuple) and len(gains) != 3 + vehicle.n_legs:
        raise _bad(
            sc.source,
            "controller.gains",
            f"needs {3 + vehicle.n_legs} numbers (roll, pitch, z_g, x_i) for {vehicle.name!r}",
        )
    kw = {
        key: value
        for key, value in (
            ("twist_gain", sc.twist_gain),
            ("twist_integral_time", sc.twist_integral_time),
            ("twist_integral_limit", sc.twist_integral_limit),
        )
        if value is not None
    }
    return PostureController(
        vehicle,
        target=target,
        gains=gains,
        rate_hz=sc.rate_hz,
        mode="none" if sc.controller == "none" else "posture",
        normals=sc.normals,
        zg_model=sc.zg_model,
        **kw,
    )


def optimal_target(vehicle, sc: Scenario | None = None):
    """The on-line optimal posture target (needs ``hylos.posture.optimal``), with the
    scenario's ``[controller] joint_margin_deg`` / ``joint_margin_m`` when given."""
    try:
        import hylos.posture.optimal  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ScenarioError(
            "controller type 'optimal' needs hylos.posture.optimal (the posture optimiser), "
            f"which is not available in this installation ({exc}); use 'suboptimal'"
        ) from None
    from hylos.control import DEFAULT_SLIDE_MARGIN, OptimalTarget
    from hylos.errors import InvalidParameterError

    if sc is None or sc.joint_margin == (None, None):
        return OptimalTarget.for_vehicle(vehicle)
    hinge, slide = sc.joint_margin
    default = OptimalTarget.__dataclass_fields__["joint_margin"].default
    margin = (
        default[0] if hinge is None else hinge,
        DEFAULT_SLIDE_MARGIN if slide is None else slide,
    )
    try:
        return OptimalTarget.for_vehicle(vehicle, joint_margin=margin)
    except InvalidParameterError as exc:
        key = "joint_margin_m" if "slide" in str(exc) else "joint_margin_deg"
        raise _bad(sc.source, f"controller.{key}", str(exc)) from None


def planned_course(sc: Scenario) -> dict[str, float]:
    """The log ``meta`` keys of the planned course (read by :func:`hylos.sim.summary.course`):
    ``planned_duration_s`` [s], ``commanded_speed_m_s`` [m/s] (|(speed, lateral)|) and
    ``commanded_yaw_rate_rad_s`` [rad/s], ``heading_gain_1_s`` [1/s] (> 0: the initial heading
    is held, so the yaw rate only offsets it)."""
    import math

    return {
        "planned_duration_s": float(sc.duration),
        "commanded_speed_m_s": float(math.hypot(sc.speed, sc.lateral)),
        "commanded_yaw_rate_rad_s": float(sc.yaw_rate),
        "heading_gain_1_s": float(sc.heading_gain),
    }


def run_kinematic(sc: Scenario):
    """Run a scenario on the kinematic engine; returns its :class:`~hylos.sim.log.SimLog`."""
    from hylos.sim.kinematic import KinematicConfig, KinematicSimulator

    vehicle = sc.build_vehicle()
    terrain = sc.build_terrain()
    controller = build_controller(sc, vehicle)
    config = KinematicConfig(
        dt=sc.dt,
        log_hz=sc.log_hz,
        contact_tolerance=sc.contact_tolerance,
        inclinometer_noise=sc.inclinometer_noise,
        seed=sc.seed,
    )
    sim = KinematicSimulator(vehicle, terrain, controller, config)
    meta = {"scenario": sc.name, "scenario_source": sc.source, "seed": sc.seed}
    meta |= planned_course(sc)
    ignored = set_faults(sc)
    if ignored:  # said once, in the summary and in the CLI's output (its "notes")
        meta["summary_extra"] = {
            "faults_ignored": ignored,
            "notes": [
                f"warning: the kinematic engine ignores [mujoco.faults] ({', '.join(ignored)}); "
                "run with --engine mujoco to simulate them"
            ],
        }
    return sim.run(
        sc.duration,
        [sc.speed, sc.lateral, sc.yaw_rate],
        xy=sc.start,
        yaw=sc.heading,
        meta=meta,
        heading_gain=sc.heading_gain,
    )
