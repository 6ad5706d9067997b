"""Contact, solver and actuator settings of the dynamic simulation, applied to an MjSpec.

Found by the holding study of ``tests/test_mujoco_sim.py::test_braked_hylos_holds_on_34deg``
(and ``benchmarks/bench_mujoco.py --study``): a braked 12 kg Hylos on a 34 deg slope, facing
downhill and sideways, settles and then must not creep. The numbers:

* **solver**: ``implicitfast`` at 2 ms, elliptic friction cone, ``impratio = 30`` (elliptic
  cones with a high impratio make friction "hard" relative to the normal force, which is what
  stops the slow creep of MuJoCo's soft friction; 10 left 0.06-0.25 mm/s, 30 leaves 0.02-0.08,
  100 0.006-0.02 mm/s; the pyramidal cone creeps 4 mm/s);
* **contacts**: ``condim = 3``, ``solref = (0.004, 1.0)`` — the time constant 4 ms is twice
  the time step (MuJoCo's recommended minimum for stability), critically damped;
  ``solimp = (0.95, 0.99, 0.001, 0.5, 2)`` — stiffer than the default (0.9, 0.95), so the
  wheels sink about 1 mm under load instead of several;
* **constraint Jacobian**: ``sparse`` (MuJoCo picks dense below 60 DOFs; Hylos has 22 in four
  independent leg branches): the same solution to rounding (same solver iterations and contacts
  on paper-sim-irregular) and about 25 % faster physics there (real-time factor of the
  physics replay 22-24 dense against 27-37 sparse, repeated alternately on a shared machine);
* **joints**: armature 0.01 kg m^2 on every actuated hinge (gearbox rotor inertia; it also keeps
  the light wheel and steering bodies well conditioned);
* **actuators** (as on Hylos): hip and knee are *velocity-commanded servos with position
  holding*: MuJoCo ``intvelocity`` (the command is a joint rate limited to the speed limit by
  ``ctrlrange``, integrated into a position set-point tracked with stiffness
  ``leg_kp = 2000 N m/rad``; a pure ``velocity`` actuator has a steady-state *speed* error
  under load, so the legs of a loaded robot would sag: 30 N at 0.2 m with kv = 100 gives
  0.06 rad/s of drift); wheels are *rate servos*, also ``intvelocity`` with
  ``wheel_kp = 100 N m/rad`` (a braked wheel, command 0, holds its angle instead of creeping
  at torque/kv); steering is a position servo ``steer_kp = 20 N m/rad``. Damping by
  ``dampratio = 1`` (MuJoCo computes kv from the joint's inertia).

Measured creep (platform speed from 1.5 s to 3.5 s after release, MuJoCo 4.0.1, 2 ms, the
generated Hylos MJCF with its 3 cm cylinder wheels): :data:`MEASURED_CREEP`. The MJCF's own
settings (velocity servos kv = 2 on the wheels, impratio 10, default solref/solimp) creep
43 mm/s facing downhill and 14 mm/s sideways, mostly through the wheel servo (0.82 N m of
holding torque per wheel at kv = 2 N m s/rad is 0.4 rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from hylos.errors import InvalidParameterError

if TYPE_CHECKING:  # mujoco itself is imported where a model is built (a faster start)
    import mujoco

#: actuator kinds assigned to joint roles.
ROLE_ACTUATORS = {"posture": "intvelocity", "wheel": "intvelocity", "steering": "position"}
#: activation (set-point) range given to intvelocity actuators of unlimited joints [rad].
UNLIMITED_ACTRANGE = 1.0e6


#: absolute bounds of a tyre's stiffness [N/m] (a soft toy to a stiff truck tyre); the bounds
#: one vehicle and time step can honour are narrower (TyreSettings.honoured_range)
TYRE_STIFFNESS_RANGE = (1.0e2, 1.0e8)
#: the largest static tyre sink under a wheel's share of the weight, as a fraction of r_w
TYRE_MAX_SINK = 0.2
#: the largest tyre-mode frequency times the time step accepted (measured on Hylos: 0.37 holds,
#: 0.40 rocks on the diagonals at 2 ms; 0.35 keeps a margin for other vehicles)
TYRE_MAX_OMEGA_DT = 0.35
GRAVITY_ACCEL = 9.81


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_range(label: str, value, bounds: tuple[float, float], unit: str) -> None:
    """Refuse a value that is not a finite number inside ``bounds`` (inclusive)."""
    lo, hi = bounds
    if not (_is_number(value) and lo <= value <= hi):
        u = f" {unit}" if unit else ""
        raise InvalidParameterError(
            f"{label} = {value!r}{u}: must be a finite number in [{lo:g}, {hi:g}]{u}"
        )


@dataclass(frozen=True)
class ContactSettings:
    """Solver and contact parameters (see the module docstring for the study)."""

    timestep: float = 0.002
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 30.0
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    condim: int = 3
    armature: float = 0.01
    iterations: int = 100
    tolerance: float = 1e-8
    jacobian: str = "sparse"

    def __post_init__(self) -> None:
        _check_range("timestep", self.timestep, (1e-5, 0.02), "s")
        if len(self.solref) != 2:
            raise InvalidParameterError(
                f"solref = {self.solref!r}: need [time constant [s], damping ratio]"
            )
        if not _is_number(self.solref[0]) or self.solref[0] < 2 * self.timestep:
            raise InvalidParameterError(
                f"solref time constant {self.solref[0]} s is below twice the time step "
                f"({2 * self.timestep} s); MuJoCo's soft contacts need >= 2 dt to be stable"
            )
        _check_range("solref time constant", self.solref[0], (2 * self.timestep, 1.0), "s")
        _check_range("solref damping ratio", self.solref[1], (0.01, 10.0), "")
        if len(self.solimp) != 5:
            raise InvalidParameterError(
                f"solimp = {self.solimp!r}: need [d0, dwidth, width [m], midpoint, power]"
            )
        _check_range("solimp d0", self.solimp[0], (1e-4, 0.9999), "")
        _check_range("solimp dwidth", self.solimp[1], (1e-4, 0.9999), "")
        _check_range("solimp width", self.solimp[2], (0.0, 0.1), "m")
        _check_range("solimp midpoint", self.solimp[3], (0.0, 1.0), "")
        _check_range("solimp power", self.solimp[4], (1.0, 10.0), "")
        _check_range("impratio", self.impratio, (1.0, 1000.0), "")
        _check_range("armature", self.armature, (0.0, 10.0), "kg m^2")
        _check_range("tolerance", self.tolerance, (0.0, 1e-2), "")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 10_000):
            raise InvalidParameterError(
                f"iterations = {self.iterations!r}: must be an integer in [1, 10000]"
            )
        if self.integrator not in _INTEGRATORS:
            raise InvalidParameterError(
                f"integrator {self.integrator!r}; choose one of {', '.join(_INTEGRATORS)}"
            )
        if self.cone not in _CONES:
            raise InvalidParameterError(f"cone {self.cone!r}; choose one of {', '.join(_CONES)}")
        if self.jacobian not in _JACOBIANS:
            raise InvalidParameterError(
                f"jacobian {self.jacobian!r}; choose one of {', '.join(_JACOBIANS)}"
            )
        if self.condim not in (1, 3, 4, 6):
            raise InvalidParameterError(f"condim = {self.condim}: must be 1, 3, 4 or 6")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class ActuatorSettings:
    """Servo gains of the simulated Hylos actuators (see the module docstring)."""

    leg_kp: float = 2000.0
    wheel_kp: float = 100.0
    steer_kp: float = 20.0
    dampratio: float = 1.0
    #: [N/m] servo stiffness of posture slides (leg_kp, in N m/rad, on a slide sagged 1.7 cm
    #: under 30 N): 1.5 mm under 30 N, of the order of a hinge leg's sag at its wheel
    slide_kp: float = 2.0e4

    def __post_init__(self) -> None:
        for label in ("leg_kp", "wheel_kp", "steer_kp"):
            _check_range(label, getattr(self, label), (1e-3, 1e9), "N m/rad")
        _check_range("slide_kp", self.slide_kp, (1e-3, 1e11), "N/m")
        _check_range("dampratio", self.dampratio, (0.0, 10.0), "")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TyreSettings:
    """A compliant tyre (radial spring-damper) between each wheel and the ground.

    MuJoCo's contacts with :class:`ContactSettings` are nearly rigid (about 1.6e6 N/m per
    Hylos wheel, 18 um of sink under 29 N); real Hylos has rubber tyres and the paper's
    simulator [7] modelled the wheel-ground interaction. A tyre is an explicit contact pair
    (wheel geom, terrain) whose normal row uses MuJoCo's *direct* reference
    ``solref = (-s, -b)`` with the impedance ``d`` beyond a penetration of ``onset``
    (``solimp = (0.01, d, onset, 0.5, 2)``). In MuJoCo's soft-constraint model the static force
    of such a row is ``f = (s r + b v) / R`` with ``R = (1 - d) / d * A_hat`` and ``K = s / d^2``,
    ``B = b / d`` (``A_hat`` the row's approximate inverse mass, ``body_invweight0`` of the
    wheel body), so::

        s = k (1 - d) A_hat,   b = c (1 - d) A_hat

    gives a tyre of stiffness ``k`` [N/m] and damping ``c`` [N s/m] in quasi-statics beyond
    ``onset`` (checked by ``tests/test_mujoco_sim.py``: sink = load / k). Below ``onset`` the
    impedance ramps up from 0.01, so the force grows from zero at first touch. With a constant
    impedance (``onset = 0``, the former law) MuJoCo carries most of the load at any
    penetration (measured: 23 N at 0-5 um, 31 N at 0.2-0.3 mm), so a wheel crossing zero
    penetration drops its whole load for a step: on paper-sim-irregular 3.2 % of the 2 ms steps
    had a wheel at 0 N (single steps, triggered where the wheel meets several heightfield
    triangles, see below), none with the 0.1 mm ramp. The friction rows keep the
    stiff ``solreffriction = ContactSettings.solref`` and the regulariser of impedance d, so
    the braked robot still holds on 34 deg. Dynamically, MuJoCo adds ``d / (1 - d)`` times the
    contact's effective mass to the tyre mode (``d = 0.9``: a tyre mode near 3 Hz instead of
    the ~9 Hz of a real 1e4 N/m tyre under a quarter of Hylos; a lower d would be closer but
    softens friction as 1/(1 - d)).

    Known limitation: MuJoCo makes one contact per heightfield prism the wheel overlaps, and
    each gets the full stiffness; a soft tyre sinks enough (3-6 mm) to touch one to three
    prisms, so on a *heightfield* the wheel load rings while rolling (measured: +-7 N per
    wheel at 0.3 m/s on a flat 4 cm grid, against 0.6 N with stiff contacts; on a MuJoCo
    plane 0.01 N). Where the contact count changes (a wheel on a crease between triangles) the
    wheel's stiffness jumps with it (measured 1e5 to 6e5 N/m, sink 0.21 to 0.04 mm); with the
    ``onset`` ramp this no longer lifts the wheel, but the load dips (on paper-sim-irregular to
    0.3 of the mean for 20-50 ms). Hence off by default.

    stiffness : k [N/m] per wheel (default 1.0e4: a small rover's rubber/foam tyre, 3 mm of
        deflection under a quarter of Hylos' 118 N).
    damping_ratio : zeta of MuJoCo's tyre mode: ``c = 2 zeta sqrt(k m_q / (1 - d))`` with
        m_q the vehicle's mass over the wheel count (:meth:`mode_mass`; without the
        ``1 / (1 - d)`` the mode is under-damped, zeta / sqrt(10) at d = 0.9, and the rolling
        robot's wheel loads ring by +-15 N on flat ground).
    impedance : d in (0, 1).
    onset : the penetration [m] over which the impedance ramps from 0.01 up to d (0: constant
        d). Default 0.1 mm, for 1e4-1e5 N/m tyres (under 1/10 of the sink under load); a wider
        ramp softens the lightly loaded wheels: at 0.3 mm the braked robot with 1e5 N/m tyres
        tips sideways on 34 deg (measured).
    """

    stiffness: float = 1.0e4
    damping_ratio: float = 1.0
    impedance: float = 0.9
    onset: float = 1.0e-4

    def __post_init__(self) -> None:
        _check_range("tyre stiffness", self.stiffness, TYRE_STIFFNESS_RANGE, "N/m")
        _check_range("tyre damping_ratio", self.damping_ratio, (0.0, 10.0), "")
        if not (_is_number(self.impedance) and 0.01 <= self.impedance <= 0.99):
            raise InvalidParameterError(
                f"tyre impedance = {self.impedance!r}: must be in [0.01, 0.99] (default 0.9)"
            )
        if not (math.isfinite(self.onset) and 0 <= self.onset <= 0.01):
            raise InvalidParameterError(
                f"tyre onset = {self.onset!r} m: the impedance ramp's width, in [0, 0.01] m "
                "(default 1e-4)"
            )

    def honoured_range(
        self, quarter_mass: float, wheel_radius: float, timestep: float
    ) -> tuple[float, float]:
        """The stiffnesses [N/m] that MuJoCo can honour for this vehicle and time step.

        Low end: the static sink under a wheel's share of the weight, ``m_q g / k``, at most
        :data:`TYRE_MAX_SINK` of the wheel radius (softer, the legs or body reach the ground
        and the tyre no longer carries the load: measured on Hylos, 100 N/m sank as far as
        1e-3 N/m). High end: the tyre mode ``omega = sqrt(k / m_mode)`` (:meth:`mode_mass`)
        resolved by the time step, ``omega dt <= TYRE_MAX_OMEGA_DT`` (measured on Hylos at rest
        on flat ground, 2 ms: 1e6 N/m, omega dt = 0.37, holds; 1.2e6 (0.40) rocks on the
        diagonals, 2.9 / 56 N; 3e6 (0.63) and stiffer throw the robot into the air; at 1 ms,
        4.8e6 (0.40) holds).
        """
        k_min = quarter_mass * GRAVITY_ACCEL / (TYRE_MAX_SINK * wheel_radius)
        k_max = self.mode_mass(quarter_mass) * (TYRE_MAX_OMEGA_DT / timestep) ** 2
        return k_min, k_max

    def check_honoured(self, quarter_mass: float, wheel_radius: float, timestep: float) -> None:
        """Refuse a stiffness outside :meth:`honoured_range`, naming the range."""
        k_min, k_max = self.honoured_range(quarter_mass, wheel_radius, timestep)
        if not k_min <= self.stiffness <= k_max:
            raise InvalidParameterError(
                f"tyre stiffness = {self.stiffness:g} N/m: this vehicle and time step honour "
                f"[{k_min:.3g}, {k_max:.3g}] N/m (softer: the static sink m g / (n k) would "
                f"exceed {TYRE_MAX_SINK:.0%} of the wheel radius {wheel_radius:g} m; stiffer: "
                f"the tyre mode is not resolved by the {timestep * 1e3:g} ms time step, "
                f"omega dt > {TYRE_MAX_OMEGA_DT:g}; reduce the timestep to allow stiffer tyres)"
            )

    def solref(self, inv_weight: float, quarter_mass: float) -> tuple[float, float]:
        """MuJoCo's direct ``(-s, -b)`` for a wheel of ``inv_weight`` A_hat [1/kg]."""
        c = 2.0 * self.damping_ratio * math.sqrt(self.stiffness * self.mode_mass(quarter_mass))
        scale = (1.0 - self.impedance) * inv_weight
        return (-self.stiffness * scale, -c * scale)

    def mode_mass(self, quarter_mass: float) -> float:
        """The mass [kg] of MuJoCo's tyre mode: ``m_q (1 + d / (1 - d)) = m_q / (1 - d)``."""
        return quarter_mass / (1.0 - self.impedance)

    def solimp(self) -> tuple[float, float, float, float, float]:
        """MuJoCo's ``solimp`` of the tyre rows: impedance from 0.01 (or d, if smaller) at
        zero penetration up to d at ``onset`` (constant d if ``onset`` is 0)."""
        d = self.impedance
        if self.onset == 0:
            return (d, d, 0.001, 0.5, 2.0)
        return (min(0.01, d), d, self.onset, 0.5, 2.0)

    def to_dict(self) -> dict:
        return asdict(self)


#: MuJoCo's enum member names of each setting (mujoco.mjtIntegrator, mjtCone, mjtJacobian)
_INTEGRATORS = {
    "euler": "mjINT_EULER",
    "implicit": "mjINT_IMPLICIT",
    "implicitfast": "mjINT_IMPLICITFAST",
    "rk4": "mjINT_RK4",
}
_CONES = {"pyramidal": "mjCONE_PYRAMIDAL", "elliptic": "mjCONE_ELLIPTIC"}
_JACOBIANS = {"dense": "mjJAC_DENSE", "sparse": "mjJAC_SPARSE", "auto": "mjJAC_AUTO"}

#: creep speed [m/s] of the braked Hylos on a 34 deg slope with the defaults above (heading
#: 0 = facing downhill, 90 = side slope), cylinder wheels; the sphere wheels of the engine's
#: default are checked in tests/test_mujoco_sim.py (< 0.2 mm/s).
MEASURED_CREEP: dict[str, float] = {
    "heading 0 deg": 2.1e-5,
    "heading 45 deg": 5.1e-5,
    "heading 90 deg": 7.7e-5,
    "heading 180 deg": 2.1e-5,
}


def apply_contact_settings(spec: mujoco.MjSpec, settings: ContactSettings | None = None) -> None:
    """Set the solver options of ``spec`` and the contact parameters of every colliding geom.

    Every geom with a nonzero ``contype`` or ``conaffinity`` gets ``condim``, ``solref`` and
    ``solimp``; every hinge and slide joint gets the armature (free joints are left alone).
    Call it after the terrain is added so that the terrain geom gets the same settings.
    """
    import mujoco

    s = settings if settings is not None else ContactSettings()
    spec.option.timestep = s.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, _INTEGRATORS[s.integrator])
    spec.option.cone = getattr(mujoco.mjtCone, _CONES[s.cone])
    spec.option.impratio = s.impratio
    spec.option.iterations = s.iterations
    spec.option.tolerance = s.tolerance
    spec.option.jacobian = getattr(mujoco.mjtJacobian, _JACOBIANS[s.jacobian])
    for g in spec.geoms:
        if g.contype or g.conaffinity:
            g.condim = s.condim
            g.solref = list(s.solref)
            g.solimp = list(s.solimp)
    for j in spec.joints:
        if j.type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            j.armature = s.armature


def apply_actuator_settings(
    spec: mujoco.MjSpec,
    joint_roles: Iterable[tuple[str, str]],
    speed_limits: dict[str, float],
    settings: ActuatorSettings | None = None,
) -> dict[str, str]:
    """Replace the actuators of the vehicle's joints by Hylos-like servos.

    Parameters
    ----------
    spec : the model being built.
    joint_roles : (joint name, role) pairs, role in "posture", "steering", "wheel".
    speed_limits : joint name -> speed limit [rad/s] (the ``ctrlrange`` of rate commands).
    settings : gains.

    Returns
    -------
    dict joint name -> actuator name (``{joint}_act``). Existing actuators on those joints are
    deleted first; the command of posture and wheel actuators is a joint rate [rad/s], of
    steering actuators an angle [rad].
    """
    import mujoco

    a = settings if settings is not None else ActuatorSettings()
    roles = dict(joint_roles)
    joints = {j.name: j for j in spec.joints}
    for name in roles:
        if name not in joints:
            raise InvalidParameterError(
                f"joint {name!r} is not in the model; joints are: {', '.join(sorted(joints))}"
            )
    for act in list(spec.actuators):
        if act.target in roles:
            spec.delete(act)
    out: dict[str, str] = {}
    for name, role in roles.items():
        if role not in ROLE_ACTUATORS:
            continue
        j = joints[name]
        act = spec.add_actuator(name=f"{name}_act", target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        lo, hi = (float(j.range[0]), float(j.range[1]))
        has_range = j.limited == mujoco.mjtLimited.mjLIMITED_TRUE or (
            j.limited == mujoco.mjtLimited.mjLIMITED_AUTO and hi > lo
        )
        if ROLE_ACTUATORS[role] == "position":
            act.set_to_position(kp=a.steer_kp, dampratio=a.dampratio)
            if has_range:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.ctrlrange = [lo, hi]
        else:
            slide = j.type == mujoco.mjtJoint.mjJNT_SLIDE
            kp = (a.slide_kp if slide else a.leg_kp) if role == "posture" else a.wheel_kp
            act.set_to_intvelocity(kp=kp, dampratio=a.dampratio)
            act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.actrange = [lo, hi] if has_range else [-UNLIMITED_ACTRANGE, UNLIMITED_ACTRANGE]
            v = float(speed_limits.get(name, math.inf))
            if math.isfinite(v):
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.ctrlrange = [-v, v]
        out[name] = act.name
    return out


# --- the load-balancing (twist) loop on these settings ----------------------------------------
#: loop gain g = k_w n k_c T / sum f aimed at by :func:`stable_twist_gain` (stable for g < 2,
#: see :mod:`hylos.control.load_balance`; with the period-averaged load sensor the closed loop
#: is z^2 + (g/2 - 1) z + g/2 = 0: g = 0.5 gives poles of modulus 0.5, well damped).
DEFAULT_TWIST_LOOP_GAIN = 0.5


def leg_normal_stiffness(
    vehicle, actuators: ActuatorSettings | None = None, q: np.ndarray | None = None
) -> np.ndarray:
    """(n_legs,) stiffness [N/m] of each leg's position servos seen at its wheel along the
    platform z axis (the contact normal on flat ground), at configuration q (default nominal).

    Each posture joint j is a servo of stiffness ``leg_kp`` [N m/rad] (``slide_kp`` [N/m] for a
    slide);
    with ``J_ij = d z_i / d q_ij`` (the wheel centre's height in the platform frame, central
    differences on ``vehicle.chain``) the compliance is ``c_i = sum_j J_ij^2 / kp``. For Hylos
    at the nominal posture only the hip moves the wheel vertically (lever l_1 = 0.2 m):
    ``2000 / 0.2^2 = 5.0e4 N/m``.
    """
    a = actuators if actuators is not None else ActuatorSettings()
    from hylos.model.vehicle import POSTURE

    q0 = np.array(vehicle.q_nominal if q is None else q, dtype=float)
    posture = vehicle.role_mask(POSTURE)
    h = 1e-6
    comp = np.zeros(vehicle.n_legs)
    for j in range(vehicle.n_joints):
        if not np.any(posture[:, j]):
            continue
        qp, qm = q0.copy(), q0.copy()
        qp[:, j] += h
        qm[:, j] -= h
        dz = (vehicle.chain(qp).wheel_center[:, 2] - vehicle.chain(qm).wheel_center[:, 2]) / (2 * h)
        kp = np.where(np.asarray(vehicle.chain(q0).joint_is_slide)[:, j], a.slide_kp, a.leg_kp)
        comp += np.where(posture[:, j], dz**2 / kp, 0.0)
    with np.errstate(divide="ignore"):
        return np.where(comp > 0, 1.0 / np.maximum(comp, 1e-300), np.inf)


def twist_stiffness(
    vehicle, actuators: ActuatorSettings | None = None, tyre_stiffness: float | None = None
) -> float:
    """Effective contact stiffness k_c [N/m] per wheel of the twist loop: each leg's servo
    stiffness (:func:`leg_normal_stiffness`) in series with the tyre's (``tyre_stiffness``;
    None: MuJoCo's rigid-like contact, about 1.6e6 N/m for Hylos with :class:`ContactSettings`,
    neglected), averaged over the legs. Measured in MuJoCo by
    ``tests/test_mujoco_sim.py::test_twist_stiffness_matches_the_measured_one``.
    """
    k_leg = leg_normal_stiffness(vehicle, actuators)
    comp = 1.0 / k_leg
    if tyre_stiffness is not None:
        comp = comp + 1.0 / tyre_stiffness
    return float(np.mean(1.0 / comp))


def stable_twist_gain(
    stiffness: float,
    total_load: float,
    period: float,
    n_wheels: int = 4,
    loop_gain: float = DEFAULT_TWIST_LOOP_GAIN,
) -> float:
    """The twist gain k_w [m/s] giving the loop gain ``g = k_w n k_c T / sum f`` (stability
    rule of :mod:`hylos.control.load_balance`, stable for g < 2).

    Parameters
    ----------
    stiffness : k_c [N/m] per wheel (:func:`twist_stiffness`).
    total_load : sum of the normal loads [N] (the weight m g on flat ground).
    period : control period T [s].
    n_wheels : n.
    loop_gain : g, in (0, 2).
    """
    for label, value in (("stiffness", stiffness), ("total_load", total_load), ("period", period)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"{label} = {value!r}: must be a finite number > 0")
    if not 0 < loop_gain < 2:
        raise InvalidParameterError(f"loop_gain = {loop_gain!r}: must be in (0, 2) (stability)")
    return loop_gain * total_load / (n_wheels * stiffness * period)
