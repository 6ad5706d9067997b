"""The posture controller of Section 4.3 (Fig. 6): ``pdot = K_p (p* - p)``, Eq. (24).

What the controller sees is what the robot has (a :class:`SensorReading`): the inclinometer's
pitch and roll, the leg joint positions and, optionally, known terrain normals. From them it

1. estimates the contact normals: by default the paper's experimental estimator, the normal of
   the least-squares (average) plane of the contact points P_i (Section 4.3), computed in the
   platform frame from the leg kinematics (two fixed-point passes, since P_i depends on the
   normal through the disk contact); or uses the known normals (``normals="known"``);
2. measures the posture p = (roll, pitch, z_g, x_1..n) (Eq. 15; attitude from the
   inclinometer, z_g and x_i from the estimated contacts);
3. asks its :class:`PostureTarget` for p* (sub-optimal Eq. 28, fixed, or on-line optimal);
4. computes ``pdot = K_p (p* - p)`` (Eq. 24, K_p diagonal) and, with the trajectory inputs
   ``v_t = (v_x, v_y, yaw_rate)``, the joint rates and steering angles by Eq. (27), (22), (23)
   (:func:`hylos.control.inverse_velocity.posture_inverse_velocity`);
5. honours the actuator limits: if any joint rate exceeds its speed limit the *whole* rate
   command is scaled by one factor (its direction, hence pure rolling, is kept) and the
   saturation is reported; then each posture joint's rate is clipped so that it cannot pass its
   position limit within one control period (that leg then behaves as a rigid leg at its stop;
   reported as ``joint_limited``); steering angles are clipped to their range and to the
   steering speed times the period (``steering_limited``).

Sensor faults: a NaN or infinite reading raises :class:`~hylos.errors.SensorError`
(``on_bad_sensor="raise"``, default) or, with ``"hold"``, returns a command with every joint
rate zero and the steering held (``held=True``): never NaN to an actuator.

Load balancing (an extension beyond the paper, :mod:`hylos.control.load_balance`): when the
reading carries sensed wheel loads (``SensorReading.wheel_forces``) and ``twist_gain > 0``
(default :data:`~hylos.control.load_balance.DEFAULT_TWIST_GAIN`), each wheel is also asked to
move along its contact normal at ``s_i = k_w n (P f)_i / sum f`` (the loads in the support's
null space: for four legs the diagonal load difference on the twist mode (+1, -1, -1, +1)), so
that the unloaded diagonal extends until it carries its share. The paper's sensors
(inclinometer and encoders, no ``wheel_forces``) give exactly the paper's controller; a
simulator that senses the loads gets the balancing. ``twist_gain=0`` turns it off. Options,
off by default: ``twist_law="two-regime"`` (a fixed fast rate while a wheel is lifted) and an
integral term (``twist_integral_time`` > 0, clamped to ``twist_integral_limit``).

``mode="none"`` is the rigid nominal posture (no posture control): posture joint rates are zero,
only steering and wheel rates follow the trajectory.

All arrays may carry leading batch axes (several runs in lockstep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from hylos.control.fast import (
    COND_MAX,
    STEERING_TOL,
    FastPostureSolver,
    average_plane_normal_fast,
    fast_chain,
    platform_contact_geometry,
)
from hylos.control.inverse_velocity import (
    STEERING_METHODS,
    ZG_MODELS,
    InverseVelocity,
    platform_contacts,
    posture_inverse_velocity,
)
from hylos.control.load_balance import (
    DEFAULT_INTEGRAL_LIMIT,
    DEFAULT_LIFT_FRACTION,
    DEFAULT_LIFTED_GAIN,
    DEFAULT_TWIST_GAIN,
    DEFAULT_TWIST_LAW,
    TWIST_LAWS,
    n_pf_over_total,
    twist_rates,
    two_regime_twist_rates,
)
from hylos.errors import InvalidParameterError, SensorError
from hylos.kinetostatics.contact import ContactGeometry
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle
from hylos.posture.suboptimal import suboptimal_wheelbases
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts

NORMAL_ESTIMATORS = ("average-plane", "known")
MODES = ("posture", "none")
SENSOR_POLICIES = ("raise", "hold")
#: default diagonal gain of Eq. (24) for every posture component [1/s] (our assumption).
DEFAULT_GAIN = 2.0


# --- inputs and outputs ---------------------------------------------------------------------
@dataclass(frozen=True)
class SensorReading:
    """What the robot measures at one control tick (leading batch axes ``...`` allowed).

    Attributes
    ----------
    pitch, roll : (...) inclinometer angles [rad] (REP-103: pitch > 0 nose down, roll > 0 left
        side up).
    q : (..., n, k) joint positions [rad].
    normals : (..., n, 3) known terrain normals in *platform* coordinates, or None.
    time : [s].
    wheel_forces : (..., n) sensed normal contact forces [N] (>= 0; 0 for a wheel off the
        ground), e.g. MuJoCo contact sensors or the kinematic simulator's quasi-static forces;
        or None. Used only by the load-balancing (twist) extension of
        :class:`PostureController` (``twist_gain``); NaN/inf is a sensor fault like any other.
    """

    pitch: np.ndarray
    roll: np.ndarray
    q: np.ndarray
    normals: np.ndarray | None = None
    time: float = 0.0
    wheel_forces: np.ndarray | None = None


@dataclass(frozen=True)
class TargetInput:
    """What a posture target may use (platform frame; leading batch axes ``...``).

    p : (..., 3 + n) measured posture; q : (..., n, k); pitch, roll : (...);
    normals : (..., n, 3) the contact normals used by the controller; contact : the estimated
    contacts; chain : leg kinematics at q; time [s].
    """

    time: float
    p: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    q: np.ndarray
    normals: np.ndarray
    contact: ContactGeometry
    chain: ChainGeometry


@runtime_checkable
class PostureTarget(Protocol):
    """A posture target p*: called every control tick, returns (..., 3 + n) [rad, m].

    Implementations: :class:`SuboptimalTarget` (Eq. 28), :class:`FixedTarget`, and the on-line
    optimal target (``hylos.posture.optimal``, warm-started from its previous answer).
    """

    name: str

    def __call__(self, inp: TargetInput) -> np.ndarray: ...


def nominal_posture(vehicle: Vehicle) -> tuple[np.ndarray, float]:
    """(x_nominal (n,), z_g) of the nominal configuration on flat ground [m].

    For Hylos: x_n = +-(l_x + l_1) = +-0.30 m and z_g = -(l_2 + r_w) = -0.25 m (Section 5).
    """
    chain = vehicle.chain(vehicle.q_nominal)
    up = np.tile([0.0, 0.0, 1.0], (vehicle.n_legs, 1))
    c = platform_contacts(chain, vehicle.wheel_radius, up)
    return c.r[:, 0].copy(), float(c.r[:, 2].mean())


@dataclass
class SuboptimalTarget:
    """The sub-optimal posture of Section 4.4: roll 0, given pitch and z_g, Eq. (28) wheelbases.

    Parameters
    ----------
    x_nominal : (n,) algebraic nominal wheelbases [m] (front > 0, rear < 0).
    z_g : ground clearance [m] (negative).
    pitch : target pitch psi [rad] (0 levels the platform, as in the paper's experiments).
    use_measured_pitch : evaluate Eq. (28) at the measured pitch instead of the target pitch
        (balances the loads while the pitch is still converging).
    """

    x_nominal: np.ndarray
    z_g: float
    pitch: float = 0.0
    use_measured_pitch: bool = False
    name: str = "suboptimal"

    @classmethod
    def for_vehicle(
        cls, vehicle: Vehicle, z_g: float | None = None, pitch: float = 0.0, **kw
    ) -> SuboptimalTarget:
        """The paper's choice (Section 5): nominal wheelbases and clearance, zero pitch."""
        xn, zg = nominal_posture(vehicle)
        return cls(x_nominal=xn, z_g=zg if z_g is None else float(z_g), pitch=pitch, **kw)

    def __call__(self, inp: TargetInput) -> np.ndarray:
        batch = inp.p.shape[:-1]
        if not self.use_measured_pitch:  # constant: computed once per batch shape
            key = (batch, float(self.pitch), float(self.z_g), tuple(np.ravel(self.x_nominal)))
            cache = self.__dict__.get("_cache")
            if cache is None or cache[0] != key:
                cache = (key, self._compute(inp, batch, np.full(batch, self.pitch)))
                self.__dict__["_cache"] = cache
            return cache[1].copy()
        return self._compute(inp, batch, inp.pitch)

    def _compute(self, inp: TargetInput, batch: tuple, psi) -> np.ndarray:
        out = np.zeros(inp.p.shape)
        out[..., ROLL] = 0.0
        out[..., PITCH] = self.pitch
        out[..., Z_G] = self.z_g
        out[..., X_FIRST:] = suboptimal_wheelbases(self.x_nominal, np.full(batch, self.z_g), psi)
        return out


@dataclass
class FixedTarget:
    """A constant posture p* = (roll, pitch, z_g, x_1..n)."""

    p: np.ndarray
    name: str = "fixed"

    def __call__(self, inp: TargetInput) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.p, dtype=float), inp.p.shape).copy()


#: plane models of :class:`OptimalTarget`
PLANE_MODELS = ("contact-fit", "mean-normal")
#: default rate limit of the optimal target: roll, pitch [rad/s], z_g, wheelbases [m/s]. For
#: Hylos 0.06 m/s is half the vertical wheel speed of a hip at its speed limit (l_1 x 0.6 rad/s
#: / 2), 0.2 rad/s about that speed over the half gauge; chosen by measurement (see OptimalTarget)
DEFAULT_MAX_RATE = (0.2, 0.2, 0.06, 0.06)
#: default largest |roll|, |pitch| of the optimal target [rad] (15 deg; see OptimalTarget)
DEFAULT_MAX_TILT = math.radians(15.0)
#: [m] default joint margin of OptimalTarget for slides (10 deg for hinges)
DEFAULT_SLIDE_MARGIN = 0.01


def _fit_plane_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the least-squares plane through points (n, 3), n >= 3, oriented +z.

    The smallest right singular vector of the centred points (total least squares); for points
    on a plane it is that plane's normal.
    """
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    n = vt[-1]
    return -n if n[2] < 0 else n


def _plane_of_normal(n: np.ndarray):
    """The :class:`~hylos.terrain.plane.PlaneTerrain` through the origin with unit normal n
    (world, z up): slope = acos(n_z) (capped at 1.5 rad), downhill azimuth = atan2(n_y, n_x)."""
    from hylos.terrain.plane import PlaneTerrain

    slope = float(np.arccos(np.clip(n[2], -1.0, 1.0)))
    azimuth = float(np.arctan2(n[1], n[0])) if slope > 1e-9 else 0.0
    return PlaneTerrain(slope=min(slope, 1.5), downhill_azimuth=azimuth)


@dataclass
class _RunState:
    """What :class:`OptimalTarget` remembers of one run of a batch."""

    warm: np.ndarray | None = None  #: the previous optimum p* (warm start)
    held: np.ndarray | None = None  #: the previous output (after the rate limit)
    time: float | None = None  #: time of the previous tick [s]
    switches: int = 0  #: ticks where the level-seeded solve replaced the warm-started one


@dataclass
class OptimalTarget:
    """The on-line optimal posture p* = argmin Phi (Section 3.2, Eq. 12), warm-started.

    The robot does not know the terrain: each tick the target builds a local plane from what
    the controller estimated and calls :func:`hylos.posture.optimal.optimal_posture` on it at
    yaw 0 (a yaw-free world frame built from the measured pitch and roll), starting from its
    previous answer (cold start the first time and after :meth:`reset`). Each run of a batch
    keeps its own state. If a solve fails (status not converged) the best posture it returns
    is still used (always finite, see ``optimal_posture``). On top of the bare optimum:

    * the plane is by default the least-squares plane of the contact points (``plane``), and
      the optimiser's joint limits are moved inwards by ``joint_margin``;
    * the roll and pitch of p* are bounded by ``max_tilt``: on a left-right height difference
      (a step, normals vertical) the contact plane reads as a steep side slope, and Phi's
      optimum there is the platform rolled parallel to it and crouched to the hip clearance,
      which on the dynamic engine lifts wheels;
    * optionally (``level_restart``), a second solve from the *level seed* (roll 0, pitch 0,
      nominal z_g and wheelbases) every tick: on side slopes Phi has two local minima and a
      warm start stays on the one it is on; the level-seeded answer replaces the warm-started
      one only when its Phi is lower by the relative ``switch_hysteresis`` (no chattering
      between two near-equal branches);
    * a rate limit on the output: each component of p* moves by at most ``max_rate`` times the
      time since the previous tick (from the measured p on the first tick), so that a few
      warm-started iterations that jump do not kick the legs: p*_0 = p measured,
      p*_k = p*_(k-1) + clip(p_opt,k - p*_(k-1), -max_rate dt_k, max_rate dt_k).

    The defaults were chosen by closed-loop measurement on the three built-in scenarios on both
    engines (``hylos simulate SCENARIO --controller optimal --engine mujoco|kinematic``).
    Against the bare optimum (``plane="mean-normal", joint_margin=0, max_rate=None,
    max_tilt=None``, the first version) they bring on MuJoCo, ``paper-sim-irregular``, the
    largest normal-force spread from 53 to 21 N, the share of samples with a wheel in the air
    from 61 to 9 % and with a joint at its limit from 78 to 2 %; on the kinematic engine the
    two experiment scenarios improve as much (spread 28 -> 6-9 N, m_s min 0.02-0.05 ->
    0.58-0.61 rad) and ``paper-sim-irregular`` keeps its spread (3.5 -> 4.3 N). The solves
    are also cheaper (the margin keeps them off the workspace corners). ``level_restart`` is
    off by default: with ``max_tilt`` it changed little and doubles the cost.

    Parameters
    ----------
    vehicle : the vehicle.
    max_iterations : solver iterations per solve (a small budget: it is warm-started).
    method : "slsqp" or "cg".
    options : further keyword arguments for ``optimal_posture`` (k_s, k_rho, clearance...;
        not ``joint_margin``, ``x0``, ``max_iterations``, ``method``: they are fields here).
    plane : the local plane the optimiser sees.
        ``"contact-fit"``: the least-squares plane of the estimated contact points P_i
        (``TargetInput.contact.r``): it holds the height differences between the wheels,
        e.g. a left-right step that leaves every normal vertical.
        ``"mean-normal"``: the plane normal to the mean of the controller's contact normals
        (the first version; blind to height differences).
    joint_margin : the posture-joint limits moved inwards for the optimiser
        (``optimal_posture(joint_margin=...)``): p* then never asks for a joint closer than
        this to its limit, so that the controller keeps leg travel to follow the terrain. A
        :class:`~hylos.posture.units.JointMargin` (hinge [rad], slide [m]), a (hinge, slide)
        pair or one number (hinges [rad], slides :data:`DEFAULT_SLIDE_MARGIN`). Default
        10 deg for hinges, :data:`DEFAULT_SLIDE_MARGIN` for slides.
    level_restart : also solve from the level seed every tick (see above; twice the cost).
    switch_hysteresis : relative Phi gain [-], in [0, 1), the level-seeded answer needs to
        replace the warm-started one.
    max_rate : None (no limit) or the largest rates of p* (roll [rad/s], pitch [rad/s],
        z_g [m/s], wheelbases x_i [m/s]); each > 0. Default :data:`DEFAULT_MAX_RATE`.
    max_tilt : None (the optimiser's own box, 70 deg) or the largest |roll| and |pitch| of p*
        [rad], in (0, pi/2]; default :data:`DEFAULT_MAX_TILT` (15 deg). Not together with
        ``options["bounds"]``.
    """

    vehicle: Vehicle
    max_iterations: int = 15
    method: str = "slsqp"
    options: dict = field(default_factory=dict)
    plane: str = "contact-fit"
    joint_margin: object = (math.radians(10.0), DEFAULT_SLIDE_MARGIN)
    level_restart: bool = False
    switch_hysteresis: float = 0.02
    max_rate: tuple[float, float, float, float] | None = DEFAULT_MAX_RATE
    max_tilt: float | None = DEFAULT_MAX_TILT
    name: str = "optimal"

    def __post_init__(self) -> None:
        try:
            from hylos.posture.optimal import nominal_posture_vector, optimal_posture
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise InvalidParameterError(
                f"the optimal posture target needs hylos.posture.optimal ({exc})"
            ) from None
        if self.plane not in PLANE_MODELS:
            raise InvalidParameterError(
                f"plane {self.plane!r} unknown; choose one of {', '.join(PLANE_MODELS)}"
            )
        if isinstance(self.max_iterations, bool) or not (
            isinstance(self.max_iterations, int) and self.max_iterations >= 1
        ):
            raise InvalidParameterError(
                f"max_iterations = {self.max_iterations!r}: need an integer >= 1"
            )
        from hylos.posture.units import JointMargin

        m = self.joint_margin
        if isinstance(m, (int, float)) and not isinstance(m, bool):
            m = (m, DEFAULT_SLIDE_MARGIN)
        m = JointMargin.of(m)
        self._margin = m
        if not isinstance(self.level_restart, bool):
            raise InvalidParameterError(
                f"level_restart = {self.level_restart!r}: need True or False"
            )
        h = self.switch_hysteresis
        if isinstance(h, bool) or not (isinstance(h, (int, float)) and 0.0 <= h < 1.0):
            raise InvalidParameterError(
                f"switch_hysteresis = {h!r}: need a relative gain in [0, 1) (e.g. 0.02 = 2 %)"
            )
        if self.max_rate is not None:
            rate = np.asarray(self.max_rate, dtype=float) if _is_numbers(self.max_rate) else None
            if rate is None or rate.shape != (4,) or not np.all(np.isfinite(rate) & (rate > 0)):
                raise InvalidParameterError(
                    f"max_rate = {self.max_rate!r}: need None or four rates > 0 "
                    "(roll [rad/s], pitch [rad/s], z_g [m/s], wheelbases [m/s])"
                )
        clash = {"joint_margin", "x0", "max_iterations", "method"} & set(self.options)
        if clash:
            raise InvalidParameterError(
                f"options {sorted(clash)} are set by OptimalTarget's own fields; pass them as "
                "OptimalTarget(joint_margin=..., max_iterations=..., method=...)"
            )
        if self.max_tilt is not None and (
            isinstance(self.max_tilt, bool)
            or not isinstance(self.max_tilt, (int, float))
            or not (0.0 < self.max_tilt <= 0.5 * math.pi)
        ):
            raise InvalidParameterError(
                f"max_tilt = {self.max_tilt!r}: need None or an angle in (0, pi/2] [rad]"
            )
        if self.max_tilt is not None and "bounds" in self.options:
            raise InvalidParameterError(
                "give either max_tilt or options['bounds'] (a full box on p), not both"
            )
        self._solve = optimal_posture
        # checks joint_margin against the vehicle's joint ranges (InvalidParameterError)
        from hylos.posture.optimal import _check_joint_margin

        _check_joint_margin(self.vehicle, m)
        self._level = np.array(nominal_posture_vector(self.vehicle), dtype=float)
        self._bounds = None
        if self.max_tilt is not None:
            from hylos.posture.optimal import default_posture_bounds

            lo, hi = default_posture_bounds(self.vehicle)
            tilt = [ROLL, PITCH]
            lo[tilt] = np.maximum(lo[tilt], -self.max_tilt)
            hi[tilt] = np.minimum(hi[tilt], self.max_tilt)
            self._bounds = (lo, hi)
        self._state: dict[int, _RunState] = {}
        self.last_results: list = []

    @classmethod
    def for_vehicle(cls, vehicle: Vehicle, **kw) -> OptimalTarget:
        return cls(vehicle=vehicle, **kw)

    def reset(self) -> None:
        """Forget every run's state: the next tick starts cold (no warm start, no rate memory)."""
        self._state = {}

    @property
    def switches(self) -> dict[int, int]:
        """Per run of the batch: ticks where the level-seeded solve was taken."""
        return {b: s.switches for b, s in self._state.items()}

    def _local_plane(self, inp_normals, r, pitch: float, roll: float):
        """The optimiser's plane (yaw-free world frame) from the platform-frame estimates."""
        from hylos.geometry.rotations import platform_to_world

        R = platform_to_world(0.0, pitch, roll)
        if self.plane == "contact-fit":
            n = _fit_plane_normal(np.asarray(r, dtype=float) @ R.T)
        else:
            mean = np.asarray(inp_normals, dtype=float).mean(axis=0)
            n = R @ (mean / np.linalg.norm(mean))
        return _plane_of_normal(n)

    def _optimum(self, plane, st: _RunState):
        kw = dict(
            max_iterations=self.max_iterations,
            method=self.method,
            joint_margin=self._margin,
            **self.options,
        )
        if self._bounds is not None:
            kw["bounds"] = self._bounds
        res = self._solve(self.vehicle, plane, 0.0, x0=st.warm, **kw)
        if self.level_restart and st.warm is not None:
            alt = self._solve(self.vehicle, plane, 0.0, x0=self._level, **kw)
            if _better(alt.phi, res.phi, self.switch_hysteresis):
                if np.max(np.abs(np.asarray(alt.p) - np.asarray(res.p))) > 1e-6:
                    st.switches += 1
                res = alt
        return res

    def _rate_limited(self, p_opt: np.ndarray, p_meas: np.ndarray, t: float, st: _RunState):
        """p*_k = p*_{k-1} + clip(p_opt - p*_{k-1}, -rate dt, rate dt), p*_0 = measured p."""
        if self.max_rate is None:
            return p_opt
        if st.held is None:  # first tick of the run: start where the robot is
            return p_meas.copy()
        dt = max(float(t) - float(st.time), 0.0)
        rate = np.asarray(self.max_rate, dtype=float)
        step = np.concatenate([rate[:3], np.full(p_opt.shape[-1] - 3, rate[3])]) * dt
        return st.held + np.clip(p_opt - st.held, -step, step)

    def __call__(self, inp: TargetInput) -> np.ndarray:
        shape = inp.p.shape
        flat_p = np.asarray(inp.p, dtype=float).reshape(-1, shape[-1])
        batch = shape[:-1]
        n = self.vehicle.n_legs
        normals = np.asarray(inp.normals, dtype=float).reshape(-1, n, 3)
        r = np.asarray(inp.contact.r, dtype=float).reshape(-1, n, 3)
        pitch = np.broadcast_to(np.asarray(inp.pitch, dtype=float), batch).reshape(-1)
        roll = np.broadcast_to(np.asarray(inp.roll, dtype=float), batch).reshape(-1)
        out = np.empty_like(flat_p)
        self.last_results = []
        for b in range(flat_p.shape[0]):
            st = self._state.setdefault(b, _RunState())
            plane = self._local_plane(normals[b], r[b], float(pitch[b]), float(roll[b]))
            res = self._optimum(plane, st)
            self.last_results.append(res)
            p_opt = np.array(res.p, dtype=float)
            st.warm = p_opt
            out[b] = self._rate_limited(p_opt, flat_p[b], float(inp.time), st)
            st.held = out[b].copy()
            st.time = float(inp.time)
        return out.reshape(shape)


#: tolerances of :class:`GuardedTarget`: the target must be worse than the rigid posture by
#: more than these to be replaced (m_s [rad], rho_max [-])
GUARD_MARGIN_TOLERANCE = 1e-3
GUARD_RHO_TOLERANCE = 1e-3


@dataclass
class GuardedTarget:
    """A posture target that is never worse than doing nothing (issue: never worse).

    Every tick, the wrapped target's p* and the rigid nominal posture are both placed on the
    current ground estimate (the least-squares plane of the estimated contact points P_i, in
    the yaw-free frame of the inclinometer) and compared by the stability margin m_s (Eq. 10)
    and the largest traction ratio rho_max (Eq. 11, forces of Eq. 13). Where p* has a lower
    m_s or a higher rho_max (beyond :data:`GUARD_MARGIN_TOLERANCE`,
    :data:`GUARD_RHO_TOLERANCE`), or cannot be realised (outside the workspace), the rigid
    posture's p is returned instead; this is counted (``guarded_ticks`` of ``ticks``), the
    last reason kept in ``last_reason``, and said once per run by a ``RuntimeWarning``.
    """

    vehicle: Vehicle
    target: PostureTarget
    margin_tolerance: float = GUARD_MARGIN_TOLERANCE
    rho_tolerance: float = GUARD_RHO_TOLERANCE
    guarded_ticks: int = 0
    ticks: int = 0
    last_reason: str = ""

    @property
    def name(self) -> str:
        return f"{getattr(self.target, 'name', type(self.target).__name__)} (guarded)"

    def reset(self) -> None:
        self.guarded_ticks = self.ticks = 0
        self.last_reason = ""
        if hasattr(self.target, "reset"):
            self.target.reset()

    def _criteria(self, q, pose, plane) -> tuple[float, float]:
        from hylos.posture.optimal import criteria_terms

        t = criteria_terms(self.vehicle, q, pose.position, pose.rotation, plane)
        rho = np.max(t.rho)
        return float(t.margin), float(rho) if np.isfinite(rho) else math.inf

    def _rigid(self, plane):
        from hylos.kinetostatics.contact import contact_geometry
        from hylos.posture.placement import place_on_terrain

        v = self.vehicle
        pose = place_on_terrain(v, v.q_nominal, plane, (0.0, 0.0), 0.0)
        contact = contact_geometry(
            pose.position, pose.rotation, v.chain(v.q_nominal), v.wheel_radius, plane
        )
        p = posture_from_contacts(pose.roll, pose.pitch, contact)
        return p, self._criteria(v.q_nominal, pose, plane)

    def _judge(self, p_star: np.ndarray, r: np.ndarray, pitch: float, roll: float):
        """(p to use, reason or "") for one run."""
        from hylos.errors import HylosError
        from hylos.geometry.rotations import platform_to_world
        from hylos.posture.inverse import posture_to_configuration

        R = platform_to_world(0.0, pitch, roll)
        plane = _plane_of_normal(_fit_plane_normal(np.asarray(r, dtype=float) @ R.T))
        try:
            p_rigid, (m_r, rho_r) = self._rigid(plane)
        except HylosError:
            return p_star, ""  # no rigid reference on this ground: nothing to compare with
        try:
            sol = posture_to_configuration(
                self.vehicle, p_star, plane, (0.0, 0.0), 0.0, check_limits=True
            )
            m_t, rho_t = self._criteria(sol.q, sol.pose, plane)
        except HylosError as exc:
            return p_rigid, f"target not realisable on this ground ({exc})"
        if m_t < m_r - self.margin_tolerance:
            return p_rigid, f"target m_s {m_t:.3f} rad < rigid {m_r:.3f} rad"
        if rho_t > rho_r + self.rho_tolerance:
            return p_rigid, f"target rho_max {rho_t:.3f} > rigid {rho_r:.3f}"
        return p_star, ""

    def __call__(self, inp: TargetInput) -> np.ndarray:
        p_star = np.array(self.target(inp), dtype=float)
        flat = p_star.reshape(-1, p_star.shape[-1])
        n = self.vehicle.n_legs
        r = np.asarray(inp.contact.r, dtype=float).reshape(-1, n, 3)
        batch = inp.p.shape[:-1]
        pitch = np.broadcast_to(np.asarray(inp.pitch, dtype=float), batch).reshape(-1)
        roll = np.broadcast_to(np.asarray(inp.roll, dtype=float), batch).reshape(-1)
        for b in range(flat.shape[0]):
            self.ticks += 1
            p_use, reason = self._judge(flat[b], r[b], float(pitch[b]), float(roll[b]))
            if reason:
                if self.guarded_ticks == 0:
                    import warnings

                    warnings.warn(
                        f"posture target {getattr(self.target, 'name', self.target)!r}: "
                        f"{reason} at t = {float(inp.time):.2f} s; the controller keeps the "
                        "rigid posture while the target is worse (counted in guarded_ticks)",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                self.guarded_ticks += 1
                self.last_reason = reason
                flat[b] = p_use
        return flat.reshape(p_star.shape)


def _is_numbers(x) -> bool:
    """True for a flat sequence of real numbers (not bools, not strings)."""
    try:
        items = list(x)
    except TypeError:
        return False
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items)


def _better(phi_new: float, phi_old: float, hysteresis: float) -> bool:
    """phi_new beats phi_old by the relative hysteresis: phi_new < (1 - h) phi_old (a finite
    phi_new always beats an infinite phi_old; an infinite phi_new never wins)."""
    if not math.isfinite(phi_new):
        return False
    if not math.isfinite(phi_old):
        return True
    return phi_new < (1.0 - hysteresis) * phi_old


@dataclass(frozen=True)
class ControlCommand:
    """One control tick's output (leading batch axes ``...``).

    Attributes
    ----------
    time : [s]
    qdot : (..., n, k) joint rate commands [rad/s] (posture joints and wheels; steering 0).
    steering : (..., n) steering angle commands [rad].
    p, p_target, p_error : (..., 3 + n) measured posture, target, target - measured.
    pdot : (..., 3 + n) the posture rate asked by Eq. (24).
    v_t : (..., 3) trajectory inputs.
    normals : (..., n, 3) contact normals used (platform frame).
    scale : (...) the speed-limit scaling factor applied to the whole command (1: none).
    speed_saturated : (...) True where scale < 1.
    joint_limited : (..., n, k) True where a joint rate was clipped at a position limit.
    steering_limited : (..., n) True where a steering angle was clipped (range or speed).
    singular : (..., n) legs solved with the damped fallback.
    held : (...) True where a bad sensor value made the controller hold.
    twist_rate : (..., n) load-balancing normal rates s_i asked of the wheels, after the speed
        scaling [m/s] (0 without wheel loads or with ``twist_gain=0``).
    load_imbalance : (...) the sensed load imbalance on the twist mode (four wheels: the
        diagonal load difference over the total, in [-1, 1]; 0 without wheel loads).
    """

    time: float
    qdot: np.ndarray
    steering: np.ndarray
    p: np.ndarray
    p_target: np.ndarray
    p_error: np.ndarray
    pdot: np.ndarray
    v_t: np.ndarray
    normals: np.ndarray
    scale: np.ndarray
    speed_saturated: np.ndarray
    joint_limited: np.ndarray
    steering_limited: np.ndarray
    singular: np.ndarray
    held: np.ndarray
    twist_rate: np.ndarray | None = None
    load_imbalance: np.ndarray | None = None


# --- the normal estimator of Section 4.3 ----------------------------------------------------
def average_plane_normal(
    chain: ChainGeometry, wheel_radius: npt.ArrayLike, iterations: int = 2
) -> np.ndarray:
    """Unit normal (..., 3), platform frame, of the average plane of the contact points.

    The least-squares plane through the P_i (smallest singular vector of the centred points),
    oriented along +z of the platform; P_i from the disk contact with the previous estimate
    (starting from the platform z axis).
    """
    batch = chain.wheel_center.shape[:-2]
    n = np.broadcast_to(np.array([0.0, 0.0, 1.0]), batch + (3,))
    for _ in range(max(iterations, 1)):
        nn = np.broadcast_to(n[..., None, :], chain.wheel_center.shape)
        r = platform_contacts(chain, wheel_radius, nn).r
        centred = r - r.mean(axis=-2, keepdims=True)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        n = vt[..., -1, :]
        n = n * np.where(n[..., 2:3] < 0, -1.0, 1.0)
    return n


# --- the controller -------------------------------------------------------------------------
@dataclass
class PostureController:
    """Eq. (24) posture control with the inverse velocity model; see the module docstring.

    Parameters
    ----------
    vehicle : the vehicle model.
    target : a :class:`PostureTarget` (default: the sub-optimal posture of the vehicle).
    gains : diagonal of K_p, (3 + n,) or one number [1/s] (default 2.0 for every component).
    rate_hz : control rate (10 Hz as in the paper); the joint-limit look-ahead is 1/rate_hz.
    mode : "posture" (control) or "none" (rigid nominal posture: legs locked).
    normals : "average-plane" (paper's estimator, default) or "known" (reading.normals).
    zg_model : v_z from z_g_dot, "exact" (default) or "paper" (Eq. 26).
    singular : "damped" (default here: a singular leg is solved by damped least squares and
        reported) or "raise".
    on_bad_sensor : "raise" (SensorError) or "hold".
    iterations : steering/contact fixed-point passes in the inverse model.
    steering : "auto" (closed form for Hylos), "closed-form" or "generic" (Eq. 19 solved from
        the steering joint screw).
    twist_gain : k_w [m/s] of the load balancing (module docstring, extension beyond the
        paper); acts only on readings with ``wheel_forces``; 0 turns it off. In the
        two-regime law, the gain while every wheel is loaded.
    twist_law : "proportional" (``s = k_w n P f / sum f`` always) or "two-regime" (a fixed
        rate ``max(twist_lifted_gain, twist_gain)`` per leg while a wheel is lifted).
    twist_lifted_gain : per-leg normal rate [m/s] of the lifted regime (two-regime law).
    twist_lift_fraction : a wheel whose load is below this fraction of the mean is lifted.
    twist_integral_time : T_i [s] of the optional integral term (0: none; see
        :mod:`hylos.control.load_balance`); stateful, cleared by :meth:`reset`.
    twist_integral_limit : the integral term's largest per-leg rate [m/s] (anti-windup).
    fast : use the fused per-tick computations of :mod:`hylos.control.fast` (default); False
        runs the general reference functions (same results to rounding; slower). With
        ``fast`` and Hylos' closed form, a constant target (sub-optimal or fixed) and the
        proportional twist law, the usual tick runs compiled (:mod:`hylos.control.jit`;
        ``HYLOS_JIT=0`` turns it off); anything unusual (a joint reaching a limit, a singular
        leg, a bad sensor value) takes the general path.
    guard : wrap the target in a :class:`GuardedTarget` (never a target worse than the rigid
        posture on the current ground; counted in ``target.guarded_ticks``). None (default):
        on for every vehicle but Hylos' closed form, whose paper target runs on the compiled
        tick (which has no guard); True/False force it.
    """

    vehicle: Vehicle
    target: PostureTarget | None = None
    gains: float | npt.ArrayLike = DEFAULT_GAIN
    rate_hz: float = 10.0
    mode: str = "posture"
    normals: str = "average-plane"
    zg_model: str = "exact"
    singular: str = "damped"
    on_bad_sensor: str = "raise"
    iterations: int = 4
    steering: str = "auto"
    twist_gain: float = DEFAULT_TWIST_GAIN
    twist_law: str = DEFAULT_TWIST_LAW
    twist_lifted_gain: float = DEFAULT_LIFTED_GAIN
    twist_lift_fraction: float = DEFAULT_LIFT_FRACTION
    twist_integral_time: float = 0.0
    twist_integral_limit: float = DEFAULT_INTEGRAL_LIMIT
    fast: bool = True
    guard: bool | None = None
    K: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for value, choices, what in (
            (self.mode, MODES, "controller mode"),
            (self.normals, NORMAL_ESTIMATORS, "normal estimator"),
            (self.zg_model, ZG_MODELS, "z_g model"),
            (self.on_bad_sensor, SENSOR_POLICIES, "bad-sensor policy"),
            (self.singular, ("raise", "damped"), "singular policy"),
            (self.steering, STEERING_METHODS, "steering method"),
            (self.twist_law, TWIST_LAWS, "twist law"),
        ):
            if value not in choices:
                raise InvalidParameterError(
                    f"{what} {value!r} unknown; choose one of {', '.join(choices)}"
                )
        if not (isinstance(self.rate_hz, (int, float)) and math.isfinite(self.rate_hz)):
            raise InvalidParameterError(f"control rate {self.rate_hz!r}: need a number of Hz")
        if self.rate_hz <= 0:
            raise InvalidParameterError(f"control rate {self.rate_hz} Hz: must be > 0")
        m = 3 + self.vehicle.n_legs
        try:
            K = np.broadcast_to(np.asarray(self.gains, dtype=float), (m,)).copy()
        except (ValueError, TypeError):
            K = np.full(m, np.nan)
        if not np.all(np.isfinite(K)) or np.any(K < 0):
            raise InvalidParameterError(
                f"posture gains K_p must be {m} finite numbers >= 0 [1/s] (roll, pitch, z_g, "
                f"x_1..x_{self.vehicle.n_legs}); got {self.gains!r}"
            )
        self.K = K
        tg = self.twist_gain
        if not (isinstance(tg, (int, float)) and math.isfinite(tg) and tg >= 0):
            raise InvalidParameterError(
                f"twist_gain = {tg!r}: need a finite number >= 0 [m/s] (0 turns the load "
                "balancing off)"
            )
        for name, lo, hi in (
            ("twist_lifted_gain", 0.0, math.inf),
            ("twist_lift_fraction", 0.0, 1.0),
            ("twist_integral_time", 0.0, math.inf),
            ("twist_integral_limit", 0.0, math.inf),
        ):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi):
                raise InvalidParameterError(
                    f"{name} = {x!r}: need a finite number in [{lo:g}, {hi:g}] (see "
                    "hylos.control.load_balance)"
                )
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise InvalidParameterError(
                f"iterations = {self.iterations!r}: the steering fixed point needs an integer "
                ">= 1 (passes of Eq. 19/23 per tick; 4 by default)"
            )
        self._twist_int: np.ndarray | None = None
        if self.target is None:
            self.target = SuboptimalTarget.for_vehicle(self.vehicle)
        if not callable(self.target):
            raise InvalidParameterError("posture target must be callable (a PostureTarget)")
        from hylos.model.hylos_closed_form import HylosClosedForm

        if self.guard is None:
            self.guard = not isinstance(self.vehicle, HylosClosedForm)
        if not isinstance(self.guard, bool):
            raise InvalidParameterError(f"guard = {self.guard!r}: need None, True or False")
        if self.guard and self.mode == "posture" and not isinstance(self.target, GuardedTarget):
            self.target = GuardedTarget(self.vehicle, self.target)
        v = self.vehicle
        self._posture = v.role_mask(POSTURE)
        self._steer = v.role_mask(STEERING)
        self._wheel = v.role_mask(WHEEL)
        self._last_steering: np.ndarray | None = None
        self._solver = FastPostureSolver(v)
        self._rw = np.asarray(v.wheel_radius, dtype=float)[:, None]
        with np.errstate(divide="ignore"):
            self._inv_qmax = np.where(v.qdot_max > 0, 1.0 / v.qdot_max, np.inf)
        self._legs = np.arange(v.n_legs)
        self._slot = np.argmax(self._steer, axis=-1)
        self._has = self._steer.any(axis=-1)
        self._lo_s = v.q_lower[self._legs, self._slot]
        self._hi_s = v.q_upper[self._legs, self._slot]
        self._jit = self._jit_constants()
        # legs that move their wheel sideways (e.g. hip abduction): p does not fix the wheels'
        # lateral positions, so the platform is kept centred over its nominal track
        from hylos.posture.inverse import _lateral_freedom

        lateral = _lateral_freedom(v, self._posture)
        self._lateral = lateral if lateral.any() else None
        self._y_ref = v.chain(v.q_nominal).wheel_center[:, 1]

    def _hold_track(self, inv, chain: ChainGeometry):
        """Joint rates in the null space of J*_i (Eq. 21) that bring each wheel centre back to
        its nominal lateral position y_i in the platform frame, at the wheelbase gain:
        ``dq_i = N_i c_i (c_i^T N_i c_i)^-1 (-K_x (y_i - y_i,nominal))``, ``N_i = I - J*^+ J*``,
        ``c_i = d y_i / d q_i``. Eq. (22) leaves that freedom (rolling t, normal n and
        wheelbase x rows only) to the minimum-norm solution, which lets a leg with hip
        abduction drift sideways to its limit; the correction does not change the t, n, x
        rates (to first order)."""
        a, anchor = chain.joint_axis, chain.joint_anchor
        lever = chain.wheel_center[..., :, None, :] - anchor
        cy = np.where(chain.joint_is_slide, a[..., 1], np.cross(a, lever)[..., 1])
        cy = np.where(self._posture, cy, 0.0)  # (..., n, k)
        J = inv.J_star  # (..., n, 3, k)
        proj = np.eye(J.shape[-1]) - np.linalg.pinv(J) @ J
        nc = np.einsum("...ij,...j->...i", proj, cy)
        gain = float(np.mean(self.K[X_FIRST:]))
        err = chain.wheel_center[..., 1] - self._y_ref
        den = np.sum(cy * nc, axis=-1)
        ok = self._lateral & (den > 1e-9)
        rate = np.where(ok, -gain * err / np.where(ok, den, 1.0), 0.0)
        dq = np.where(self._posture | self._wheel, nc * rate[..., None], 0.0)
        from dataclasses import replace

        return replace(inv, qdot=inv.qdot + dq)

    def _jit_key(self) -> tuple:
        """What decides whether the compiled tick applies (checked every tick: the controller
        is a mutable dataclass)."""
        return (
            type(self.target),
            getattr(self.target, "use_measured_pitch", False),
            self.twist_law,
            self.steering,
            self.fast,
            type(self.vehicle),
        )

    def _jit_constants(self) -> dict | None:
        """The compiled tick's constant inputs when it applies to this controller, else None."""
        from hylos.model.hylos_closed_form import SIGN_X, SIGN_Y, HylosClosedForm

        self._jit_for = self._jit_key()
        target = self.target
        constant = type(target) is FixedTarget or (
            type(target) is SuboptimalTarget and not target.use_measured_pitch
        )
        v = self.vehicle
        if not (
            self.fast
            and constant
            and type(v) is HylosClosedForm
            and self.steering in ("auto", "closed-form")
            and self.twist_law == "proportional"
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
            "inv_qmax": np.ascontiguousarray(self._inv_qmax, dtype=float),
            "qdot_max": np.ascontiguousarray(v.qdot_max, dtype=float),
            "lo_s": np.ascontiguousarray(self._lo_s, dtype=float),
            "hi_s": np.ascontiguousarray(self._hi_s, dtype=float),
            "no_normals": np.zeros((1, 4, 3)),
            "no_forces": np.zeros((1, 4)),
        }
        self._jit = consts
        try:  # load (or compile) the kernel now, not at the first tick of a timed loop
            up = np.tile([0.0, 0.0, 1.0], (v.n_legs, 1))
            nominal = SensorReading(np.asarray(0.0), np.asarray(0.0), v.q_nominal, normals=up)
            self._compiled_step(nominal, np.zeros(3))  # None (declined) is fine here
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
            self._jit = None
            self._last_steering = None
            self._twist_int = None
        return consts

    @property
    def period(self) -> float:
        """Control period 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz

    def reset(self) -> None:
        """Forget the steering memory (and the target's warm start, if it has ``reset``)."""
        self._last_steering = None
        self._twist_int = None
        reset = getattr(self.target, "reset", None)
        if callable(reset):
            reset()

    # ------------------------------------------------------------------------------------
    def _check_reading(self, reading: SensorReading) -> tuple[np.ndarray, ...]:
        v = self.vehicle
        q = np.asarray(reading.q, dtype=float)
        pitch = np.asarray(reading.pitch, dtype=float)
        roll = np.asarray(reading.roll, dtype=float)
        if q.shape[-2:] != (v.n_legs, v.n_joints):
            raise InvalidParameterError(
                f"joint positions have shape {q.shape}; expected (..., {v.n_legs}, {v.n_joints})"
            )
        normals = None
        if self.normals == "known":
            if reading.normals is None:
                raise InvalidParameterError(
                    "normal estimator 'known' needs reading.normals (platform frame); pass them "
                    "or use normals='average-plane'"
                )
            normals = np.asarray(reading.normals, dtype=float)
        return q, pitch, roll, normals

    def _check_forces(self, reading: SensorReading) -> np.ndarray | None:
        """The wheel loads (..., n) [N] when the load balancing uses them, else None."""
        f = getattr(reading, "wheel_forces", None)
        if f is None or self.twist_gain <= 0 or self.mode != "posture":
            return None
        f = np.asarray(f, dtype=float)
        if f.shape[-1:] != (self.vehicle.n_legs,):
            raise InvalidParameterError(
                f"wheel_forces have shape {f.shape}; expected (..., {self.vehicle.n_legs}) "
                f"normal loads [N] (legs {', '.join(self.vehicle.leg_names)})"
            )
        return f

    def _bad(self, q, pitch, roll, normals, forces=None) -> np.ndarray:
        batch = q.shape[:-2]
        bad = ~np.isfinite(pitch) | ~np.isfinite(roll) | ~np.all(np.isfinite(q), axis=(-1, -2))
        if normals is not None:
            bad = bad | ~np.all(np.isfinite(normals), axis=(-1, -2))
        if forces is not None:
            bad = bad | ~np.all(np.isfinite(forces), axis=-1)
        bad = bad | (np.abs(pitch) >= np.pi / 2) | (np.abs(roll) >= np.pi)
        return np.broadcast_to(bad, batch)

    def _twist(
        self, r: np.ndarray, forces: np.ndarray, bad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Load-balancing normal rates (..., n) [m/s] and imbalance (...) of the chosen law,
        plus the optional integral term (not integrated on a bad reading; the term clamped to
        ``twist_integral_limit`` per leg)."""
        k_w = self.twist_gain
        if self.twist_law == "two-regime":
            s, imbalance, _ = two_regime_twist_rates(
                r, forces, k_w, self.twist_lifted_gain, self.twist_lift_fraction
            )
        else:
            s, imbalance = twist_rates(r, forces, k_w)
        Ti = self.twist_integral_time
        if Ti > 0:
            u = n_pf_over_total(r, forces)  # n P f / sum f, the proportional law's s / k_w
            acc = self._twist_int
            if acc is None or acc.shape != s.shape:
                acc = np.zeros(s.shape)
            # anti-windup: clamped so that the term never asks more than the limit per leg
            lim = self.twist_integral_limit * Ti / k_w
            acc = np.clip(acc + np.where(bad[..., None], 0.0, u * self.period), -lim, lim)
            self._twist_int = acc
            s = s + k_w / Ti * acc
        return s, imbalance

    def step(self, reading: SensorReading, v_t: npt.ArrayLike) -> ControlCommand:
        """One control tick: the joint rate and steering commands for ``reading``.

        Parameters
        ----------
        reading : the sensors (see :class:`SensorReading`).
        v_t : (..., 3) trajectory inputs (v_x, v_y [m/s, platform frame], yaw_rate [rad/s]).
        """
        v = self.vehicle
        if self._jit is not None and self._jit_for != self._jit_key():
            self._jit = self._jit_constants()  # target, law or options changed since
        if self._jit is not None:
            cmd = self._compiled_step(reading, v_t)
            if cmd is not None:
                return cmd
        q, pitch, roll, known = self._check_reading(reading)
        batch = q.shape[:-2]
        v_t = np.broadcast_to(np.asarray(v_t, dtype=float), batch + (3,))
        if not np.all(np.isfinite(v_t)):
            raise InvalidParameterError("trajectory inputs v_t contain NaN or inf")
        forces = self._check_forces(reading)
        bad = self._bad(q, pitch, roll, known, forces)
        if np.any(bad):
            if self.on_bad_sensor == "raise":
                raise SensorError(
                    "a sensor value is NaN, infinite or out of range (inclinometer pitch within "
                    "+-90 deg, roll within +-180 deg, finite joint positions, normals and wheel "
                    "forces); the controller refuses to act on it (use on_bad_sensor='hold' to "
                    "hold instead)"
                )
            # hold: compute on a sanitized copy, then zero the bad runs' commands
            q = np.where(bad[..., None, None], v.q_nominal, q)
            pitch = np.where(bad, 0.0, pitch)
            roll = np.where(bad, 0.0, roll)
            if known is not None:
                known = np.where(bad[..., None, None], np.array([0.0, 0.0, 1.0]), known)
            if forces is not None:
                forces = np.where(bad[..., None], 0.0, forces)
        q_check = v.check_q(q)
        fast = self.fast
        chain = fast_chain(v, q_check) if fast else v.chain(q_check)
        if known is None:
            if fast:
                n_est = average_plane_normal_fast(chain.wheel_center, chain.wheel_axis, self._rw)
            else:
                n_est = average_plane_normal(chain, v.wheel_radius)
            normals = np.broadcast_to(n_est[..., None, :], chain.wheel_center.shape).copy()
        else:
            normals = known / np.linalg.norm(known, axis=-1, keepdims=True)
        if fast:
            contact = platform_contact_geometry(
                chain.wheel_center, chain.wheel_axis, self._rw, normals
            )
        else:
            contact = platform_contacts(chain, v.wheel_radius, normals)
        p = posture_from_contacts(roll, pitch, contact)
        inp = TargetInput(reading.time, p, pitch, roll, q_check, normals, contact, chain)
        p_star = np.asarray(self.target(inp), dtype=float)
        if p_star.shape != p.shape or not np.all(np.isfinite(p_star)):
            raise InvalidParameterError(
                f"posture target {getattr(self.target, 'name', self.target)!r} returned "
                f"{p_star.shape} (finite: {bool(np.all(np.isfinite(p_star)))}); expected a "
                f"finite {p.shape} array"
            )
        error = p_star - p
        pdot = self.K * error if self.mode == "posture" else np.zeros_like(error)
        if forces is not None:
            s_twist, imbalance = self._twist(contact.r, forces, bad)
        else:
            s_twist, imbalance = None, np.zeros(batch)
        if fast:
            inv = self._solver.solve(
                q_check,
                chain,
                normals,
                pdot,
                v_t,
                pitch,
                roll,
                normal_rate=s_twist,
                zg_model=self.zg_model,
                singular=self.singular,
                steering=self.steering,
                iterations=self.iterations,
            )
        else:
            inv = posture_inverse_velocity(
                v,
                q_check,
                pdot,
                v_t,
                pitch,
                roll,
                normals,
                zg_model=self.zg_model,
                singular=self.singular,
                steering=self.steering,
                iterations=self.iterations,
                normal_rate=s_twist,
            )
        if self._lateral is not None and self.mode == "posture":
            inv = self._hold_track(inv, chain)
        return self._limit(
            reading.time,
            q_check,
            inv,
            p,
            p_star,
            pdot,
            v_t,
            normals,
            bad,
            imbalance if forces is not None else None,
        )

    def _compiled_step(self, reading: SensorReading, v_t) -> ControlCommand | None:
        """The usual tick by the compiled kernel (:mod:`hylos.control.jit`), or None when the
        general path must decide: unexpected shapes, any NaN, inf or out-of-range value (the
        general path raises or holds), a joint reaching a limit, a singular leg. Nothing of
        the controller's state is changed then."""
        k = self._jit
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
        use_known = self.normals == "known"
        kn = k["no_normals"]
        if use_known:
            if reading.normals is None:
                return None
            kn = np.asarray(reading.normals, dtype=float)
            if kn.shape != batch + (4, 3):
                return None
            kn = np.ascontiguousarray(kn.reshape(B, 4, 3))
        f = getattr(reading, "wheel_forces", None)
        use_forces = f is not None and self.twist_gain > 0 and self.mode == "posture"
        fb = k["no_forces"]
        if use_forces:
            f = np.asarray(f, dtype=float)
            if f.shape != batch + (4,):
                return None
            fb = np.ascontiguousarray(f.reshape(B, 4))
        p_star = self.target(
            TargetInput(reading.time, np.zeros(batch + (7,)), pb, rb, q, None, None, None)
        )
        p_star = np.asarray(p_star, dtype=float)
        if p_star.shape != batch + (7,):
            return None  # the general path raises the named error
        acc = self._twist_int  # the general path restarts it when the batch shape changes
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
            np.ascontiguousarray(p_star.reshape(B, 7)), self.K, self.mode == "posture",
            k["geom"], k["rw"], k["sign_x"], k["sign_y"], k["q_lower"], k["q_upper"],
            k["inv_qmax"], k["qdot_max"], k["lo_s"], k["hi_s"], self.period,
            self.zg_model != "paper", int(self.iterations), STEERING_TOL, COND_MAX,
            float(self.twist_gain), float(self.twist_integral_time),
            float(self.twist_integral_limit), np.ascontiguousarray(acc_in, dtype=float),
            out_qdot, out_steer, out_p, out_n, out_pdot, out_scale, out_twist, out_imb,
            out_slim, out_jlim, out_acc,
        )  # fmt: skip
        if status != 0:
            return None
        if use_forces and self.twist_integral_time > 0:
            self._twist_int = out_acc[0] if one else out_acc
        if one:
            out_qdot, out_steer, out_p, out_n, out_pdot = (
                out_qdot[0], out_steer[0], out_p[0], out_n[0], out_pdot[0]
            )  # fmt: skip
            out_twist, out_slim, out_jlim = out_twist[0], out_slim[0], out_jlim[0]
            out_scale, out_imb = out_scale[0], out_imb.reshape(())  # as the general path
        self._last_steering = out_steer.copy()
        return ControlCommand(
            time=float(reading.time),
            qdot=out_qdot,
            steering=out_steer,
            p=out_p,
            p_target=p_star,
            p_error=p_star - out_p,
            pdot=out_pdot,
            v_t=vb[0] if one else vb,
            normals=out_n,
            scale=out_scale,
            speed_saturated=out_scale < 1.0,
            joint_limited=out_jlim,
            steering_limited=out_slim,
            singular=np.zeros(batch + (4,), dtype=bool),
            held=np.zeros(batch, dtype=bool),
            twist_rate=out_twist,
            load_imbalance=out_imb if use_forces else np.zeros(batch),
        )

    def _speed_scale(self, qdot: np.ndarray) -> np.ndarray:
        """Largest factor <= 1 that brings every joint rate within its speed limit, (...).

        ``min(1, min_j qdot_max_j / |qdot_j|) = 1 / max(1, max_j |qdot_j| / qdot_max_j)``.
        """
        m = np.max(np.abs(qdot) * self._inv_qmax, axis=(-1, -2))
        return 1.0 / np.maximum(m, 1.0)

    def _joint_limits(
        self, q: np.ndarray, qdot: np.ndarray, inv: InverseVelocity, scale: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stop posture joints at their limits while the wheels keep rolling on the ground.

        A joint that would pass a limit within one period gets the rate that just reaches it;
        the other active joints of its leg are re-solved from the t and n rows of Eq. (18)
        (rolling and contact kept; that leg's wheelbase row is dropped). A leg with all its
        posture joints stopped cannot keep its contact by itself: the platform's (v_z, w_x,
        w_y) are then changed as little as possible (lengths weighted by 0.3 m) so that its
        contact row holds, and the legs are solved again. At most n_legs passes.
        """
        v = self.vehicle
        dt = self.period
        hi = (v.q_upper - q) / dt
        lo = (v.q_lower - q) / dt
        fixed = np.zeros(qdot.shape, dtype=bool)
        if not np.any(self._posture & ((qdot > hi + 1e-12) | (qdot < lo - 1e-12))):
            return qdot, fixed  # nothing reaches a limit within the period (usual case)
        active = self._posture | self._wheel
        fixed_rate = np.zeros(qdot.shape)
        v_p = inv.v_p * scale[..., None]
        xdot = inv.xdot * scale[..., None]
        s_n = inv.normal_rate * scale[..., None]  # load-balancing normal rates (n row rhs)
        twist_q = inv.N * s_n[..., None]
        J2 = inv.J_star[..., :2, :]  # t and n rows of J_i (active columns)
        L2 = inv.L_star[..., :2, :]
        arg_of = lambda vp: np.concatenate(  # noqa: E731
            [np.broadcast_to(vp[..., None, :], xdot.shape + (6,)), xdot[..., None]], axis=-1
        )
        length = 0.3
        for _ in range(v.n_legs + 1):
            over = self._posture & ~fixed & ((qdot > hi + 1e-12) | (qdot < lo - 1e-12))
            if not np.any(over):
                break
            fixed = fixed | over
            fixed_rate = np.where(over, np.clip(qdot, lo, hi), fixed_rate)
            locked_leg = np.all(fixed | ~self._posture, axis=-1)  # (..., n)
            if np.any(locked_leg):
                # platform correction: L_i[n] v_p = J_i[n] qdot_fixed for the locked legs
                cols = [2, 3, 4]
                A = L2[..., 1, :6][..., cols] * np.array([1.0, 1 / length, 1 / length])
                r = np.einsum("...nk,...nk->...n", J2[..., 1, :], fixed_rate) - s_n
                r = r - np.einsum("...nj,...j->...n", L2[..., 1, :6], v_p)
                A = np.where(locked_leg[..., None], A, 0.0)
                r = np.where(locked_leg, r, 0.0)
                u = np.einsum("...in,...n->...i", np.linalg.pinv(A), r)
                v_p = v_p.copy()
                v_p[..., cols] += u * np.array([1.0, 1 / length, 1 / length])
                qdot = np.einsum("...nkj,...nj->...nk", inv.M, arg_of(v_p)) + twist_q
            # leg re-solve on the free active joints (t and n rows)
            free = active & ~fixed
            rhs = np.einsum("...nij,...nj->...ni", L2, arg_of(v_p))
            rhs[..., 1] += s_n
            rhs = rhs - np.einsum("...nik,...nk->...ni", J2, np.where(fixed, fixed_rate, 0.0))
            Jf = np.where(free[..., None, :], J2, 0.0)
            sol = np.einsum("...nki,...ni->...nk", np.linalg.pinv(Jf), rhs)
            touched = np.any(fixed, axis=-1, keepdims=True)
            resolved = np.where(fixed, fixed_rate, np.where(free, sol, 0.0))
            qdot = np.where(touched, resolved, np.where(fixed, fixed_rate, qdot))
        return qdot, fixed

    def _limit(
        self,
        time: float,
        q: np.ndarray,
        inv: InverseVelocity,
        p: np.ndarray,
        p_star: np.ndarray,
        pdot: np.ndarray,
        v_t: np.ndarray,
        normals: np.ndarray,
        bad: np.ndarray,
        imbalance: np.ndarray | None = None,
    ) -> ControlCommand:
        v = self.vehicle
        qdot = inv.qdot.copy()
        if self.mode == "none":
            qdot = np.where(self._posture, 0.0, qdot)
        # 1) speed limits: one factor for the whole command (direction kept)
        scale = self._speed_scale(qdot)
        qdot = qdot * scale[..., None, None]
        # 2) position limits of the posture joints within one period, keeping the contacts
        limited = np.zeros(qdot.shape, dtype=bool)
        if self.mode == "posture":
            qdot, limited = self._joint_limits(q, qdot, inv, scale)
            if np.any(limited):
                extra = self._speed_scale(qdot)
                qdot = qdot * extra[..., None, None]
                scale = scale * extra
        # safety net: never command a posture joint past its limit within one period
        dt = self.period
        hi = np.maximum((v.q_upper - q) / dt, 0.0)
        lo = np.minimum((v.q_lower - q) / dt, 0.0)
        clipped = np.clip(qdot, lo, hi)
        limited = limited | (self._posture & (clipped != qdot))
        qdot = np.where(self._posture, clipped, qdot)
        # 3) steering: range and speed
        legs, slot, has = self._legs, self._slot, self._has
        current = q[..., legs, slot]
        want = inv.steering
        rate = v.qdot_max[legs, slot] * dt
        cmd = np.clip(want, self._lo_s, self._hi_s)
        cmd = np.clip(cmd, current - rate, current + rate)
        steering_limited = has & (np.abs(cmd - want) > 1e-12)
        cmd = np.where(has, cmd, current)
        # hold on bad sensors: nothing moves
        held = np.asarray(bad)
        if np.any(held):
            qdot = np.where(held[..., None, None], 0.0, qdot)
            last = self._last_steering
            keep = current if last is None or np.shape(last) != np.shape(cmd) else last
            cmd = np.where(held[..., None], keep, cmd)
        self._last_steering = cmd.copy()
        if not (np.all(np.isfinite(qdot)) and np.all(np.isfinite(cmd))):  # pragma: no cover
            raise SensorError("the controller produced a non-finite command; refusing to send it")
        return ControlCommand(
            time=float(time),
            qdot=qdot,
            steering=cmd,
            p=p,
            p_target=p_star,
            p_error=p_star - p,
            pdot=pdot,
            v_t=v_t,
            normals=normals,
            scale=scale,
            speed_saturated=scale < 1.0,
            joint_limited=limited,
            steering_limited=steering_limited,
            singular=inv.damped,
            held=held,
            twist_rate=np.where(held[..., None], 0.0, inv.normal_rate * scale[..., None]),
            load_imbalance=(
                np.zeros(held.shape) if imbalance is None else np.where(held, 0.0, imbalance)
            ),
        )
