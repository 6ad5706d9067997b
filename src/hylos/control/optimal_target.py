"""The on-line optimal posture target (Section 3.2, Eq. 12): warm-started, rate and tilt limited."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hylos.control.ground_plane import fit_plane_normal, plane_of_normal
from hylos.control.tick_io import TargetInput
from hylos.errors import InvalidParameterError
from hylos.model.vehicle import Vehicle
from hylos.posture.vector import PITCH, ROLL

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


@dataclass
class _RunState:
    """What :class:`OptimalTarget` remembers of one run of a batch."""

    warm: np.ndarray | None = None  #: the previous optimum p* (warm start)
    held: np.ndarray | None = None  #: the previous output (after the rate limit)
    time: float | None = None  #: time of the previous tick [s]
    switches: int = 0  #: ticks where the level-seeded solve replaced the warm-started one
    ticks: int = 0  #: warm-started ticks so far
    family_switches: int = 0  #: ticks where the global solve replaced the warm-started one


@dataclass
class OptimalTarget:
    """The on-line optimal posture p* = argmin Phi (Section 3.2, Eq. 12), warm-started.

    The robot does not know the terrain: each tick the target builds a local plane from what
    the controller estimated and calls :func:`hylos.posture.optimal.optimal_posture` on it at
    yaw 0 (a yaw-free world frame built from the measured pitch and roll), starting from its
    previous answer (cold start the first time and after :meth:`reset`). Each run of a batch
    keeps its own state. If a solve fails (status not converged) the best posture it returns
    is still used (always finite, see ``optimal_posture``). The warm-started solve stays in
    the family of local minima it is in (``multistart=False``: on side slopes Phi has two, the
    level body and the crouched one parallel to the ground, and more per choice of the wheels
    at their limits); a global solve (every seed and the screening grid, as a cold start)
    replaces it only when the warm answer is not admissible, or, every ``global_every`` ticks,
    when its Phi is lower by the relative ``switch_hysteresis`` (no chattering between
    near-equal families). On top of the bare optimum:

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
    switch_hysteresis : relative Phi gain [-], in [0, 1), the level-seeded or global answer
        needs to replace the warm-started one.
    global_every : None (default: only when the warm answer is not admissible) or every how
        many ticks a global solve is tried against the warm-started one (a cold solve: several
        times the cost of a warm one).
    time_budget : None or the wall-clock time [s] of each solve (``optimal_posture``'s
        anytime budget: the best admissible posture evaluated when it is spent).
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
    global_every: int | None = None
    time_budget: float | None = None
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
        g_every = self.global_every
        if g_every is not None and (
            isinstance(g_every, bool) or not isinstance(g_every, int) or g_every < 1
        ):
            raise InvalidParameterError(
                f"global_every = {g_every!r}: need None or a number of ticks >= 1"
            )
        tb = self.time_budget
        if tb is not None and (
            isinstance(tb, bool)
            or not isinstance(tb, (int, float))
            or not (math.isfinite(tb) and tb > 0)
        ):
            raise InvalidParameterError(f"time_budget = {tb!r}: need None or a time > 0 [s]")
        clash = {
            "joint_margin", "x0", "max_iterations", "method", "multistart", "time_budget",
        } & set(self.options)  # fmt: skip
        if clash:
            raise InvalidParameterError(
                f"options {sorted(clash)} are set by OptimalTarget's own fields; pass them as "
                "OptimalTarget(joint_margin=..., max_iterations=..., method=..., "
                "time_budget=...)"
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

    @property
    def family_switches(self) -> dict[int, int]:
        """Per run of the batch: ticks where the global solve replaced the warm-started one."""
        return {b: s.family_switches for b, s in self._state.items()}

    def _local_plane(self, inp_normals, r, pitch: float, roll: float):
        """The optimiser's plane (yaw-free world frame) from the platform-frame estimates."""
        from hylos.geometry.rotations import platform_to_world

        R = platform_to_world(0.0, pitch, roll)
        if self.plane == "contact-fit":
            n = fit_plane_normal(np.asarray(r, dtype=float) @ R.T)
        else:
            mean = np.asarray(inp_normals, dtype=float).mean(axis=0)
            n = R @ (mean / np.linalg.norm(mean))
        return plane_of_normal(n)

    def _optimum(self, plane, st: _RunState):
        kw = dict(
            max_iterations=self.max_iterations,
            method=self.method,
            joint_margin=self._margin,
            **self.options,
        )
        if self._bounds is not None:
            kw["bounds"] = self._bounds
        if self.time_budget is not None:
            kw["time_budget"] = self.time_budget
        if st.warm is None:
            return self._solve(self.vehicle, plane, 0.0, x0=None, **kw)
        st.ticks += 1
        res = self._solve(self.vehicle, plane, 0.0, x0=st.warm, multistart=False, **kw)
        every = self.global_every
        if not _admissible(res) or (every is not None and st.ticks % every == 0):
            alt = self._solve(self.vehicle, plane, 0.0, x0=None, **kw)
            if _admissible(alt) and (
                not _admissible(res) or _better(alt.phi, res.phi, self.switch_hysteresis)
            ):
                if np.max(np.abs(np.asarray(alt.p) - np.asarray(res.p))) > 1e-6:
                    st.family_switches += 1
                res = alt
        if self.level_restart:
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


def _is_numbers(x) -> bool:
    """True for a flat sequence of real numbers (not bools, not strings)."""
    try:
        items = list(x)
    except TypeError:
        return False
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items)


def _admissible(res) -> bool:
    """An optimiser answer is admissible: Phi finite and no constraint failed."""
    return bool(math.isfinite(res.phi) and not getattr(res, "failed_constraint", ""))


def _better(phi_new: float, phi_old: float, hysteresis: float) -> bool:
    """phi_new beats phi_old by the relative hysteresis: phi_new < (1 - h) phi_old (a finite
    phi_new always beats an infinite phi_old; an infinite phi_new never wins)."""
    if not math.isfinite(phi_new):
        return False
    if not math.isfinite(phi_old):
        return True
    return phi_new < (1.0 - hysteresis) * phi_old
