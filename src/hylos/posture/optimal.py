"""The optimal posture p* = argmin Phi(p) within the leg workspace, Section 3.2 (Eq. 12, 13).

Decision variables: the posture vector p = (phi, psi, z_g, x_1..x_n) of Eq. (15) itself. The
inverse posture model (:mod:`hylos.posture.inverse`) maps every p to the one configuration with
all wheels on the ground, so the contact conditions are eliminated: searching p (7 numbers for
Hylos, its posture mobilities of Section 4.1) instead of (q, pose) (8 joints + 3 pose with four
contact equations) removes the equality constraints and the steering/wheel joints, which do not
change Phi. Yaw and (x, y) belong to the trajectory, not the posture, and stay fixed. No further
reduction by symmetry: on a slope at a general heading the optimum is not left/right symmetric.

Objective: Phi of Eq. (12) with the contact forces of Eq. (13), computed by
:func:`criteria_terms` (:func:`hylos.analysis.evaluate` without the Jacobians and torques).
Phi is +inf where some theta_i <= 0 or f_n <= 0 (not admissible); the solvers see a finite
extension (each 1/theta^2 and 1/f_n^2 continued below a small floor by its second-order Taylor
polynomial), equal to Phi wherever the admissibility
constraints below hold, so line searches never meet inf. Friction does not enter Eq. (12); it
only decides whether the optimum is controllable (max rho_i < f_s).

Constraints (all as g(p) >= 0): the leg workspace through the inverse model (each posture joint
within vehicle.q_lower/q_upper; Hylos knees on cos(beta), smooth beyond the two-link reach), a
ground clearance of the hips (see ``clearance``), theta_i >= THETA_FLOOR and f_n,i >= a small
positive load.

Scaling: the solvers minimise log(Phi_ext + 1e-9), which has the same minimisers and KKT points
(multipliers scaled by 1/Phi) but keeps the gradient of order one whether Phi is 3 or 2e4 (a
wheel close to lifting); the tolerance is then relative on Phi.

Gradients: for Hylos' closed form on a plane, exact, from one compiled kernel
(:mod:`hylos.posture.phi_kernel`: complex step, no BLAS, so the answer is the same for any
thread count); for other vehicles and terrains, finite differences (step 1e-6), all postures
of one gradient in one batched call (leading batch axis): central (2 m + 1 postures), or forward
(m + 1) where ``forward_differences`` asks it and the inverse is the Newton model (a slope map's
warm solves, :mod:`hylos.posture.optimal_map`).

Starts (cold): the named seeds of :mod:`hylos.posture.seeds` (level, sub-optimal, nominal and
the two crouched ones) and the :data:`SCREENED_STARTS` best admissible postures of a fixed
screening grid (:func:`~hylos.posture.seeds.screen_postures`): Phi has two families of local
minima on side slopes (the level body; the crouched body parallel to the ground) and, within
the latter, one per choice of the wheels at their limits. With exact gradients every start
runs :data:`SCOUT_ITERATIONS` iterations and the :data:`SCOUTS_CONTINUED` best continue to
convergence; otherwise
every start runs to convergence. The best admissible answer is kept.

Methods: ``"slsqp"`` (the constraints above exactly: with exact gradients the compiled SQP of
:mod:`hylos.posture.sqp`, no Python per iteration, tested equal to scipy's SLSQP, which runs
otherwise and wherever the compiled one gives up: the readable reference path) and ``"cg"``
(the paper's conjugate gradient, scipy CG, which is unconstrained: the constraints enter
through an exterior
quadratic penalty raised in three rounds, so CG's optimum may violate an active bound by up to
``CG_FEASIBILITY`` [rad]).

A solver run that stops at a posture which is not a KKT point is restarted from it; asked for a
tolerance looser than the default (:data:`POLISH_TOLERANCE`), that restart, and a warm start's
continuation before any other start, use the default one (a loose stop can fall short of the
stationarity test).

The result never holds a non-finite posture: when a solver fails, the best admissible posture it
evaluated (or the start) is returned with a status that says so.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import TextIO

import numpy as np
import numpy.typing as npt

from hylos.errors import InvalidParameterError
from hylos.kinetostatics.contact import CONTACT_MODELS
from hylos.model.vehicle import Vehicle
from hylos.posture import local_solvers as _local
from hylos.posture.joint_space import joint_space_needed, joint_space_optimum, warm_hint
from hylos.posture.kkt_jit import compiled_kkt_residual as _compiled_kkt
from hylos.posture.local_solvers import compiled_sqp as _compiled_sqp
from hylos.posture.local_solvers import feasibility_phase as _feasibility_phase
from hylos.posture.local_solvers import penalised_cg as _penalised_cg
from hylos.posture.local_solvers import slsqp as _slsqp
from hylos.posture.optimal_inputs import checked_start, prepared_bounds, require_posture_joints
from hylos.posture.optimal_problem import (
    CLEARANCE_SHARE,
    FD_STEP,
    LOAD_FLOOR,
    LOG_OFFSET,
    NEWTON_ITERATIONS,
    THETA_FLOOR,
    CriteriaTerms,
    PostureProblem,
    _floor_inverse_square,  # noqa: F401 (tests)
    criteria_terms,
    default_clearance,
    default_posture_bounds,
)
from hylos.posture.optimal_problem import kernel_record as _kernel_record
from hylos.posture.optimal_result import (
    IterationRecord,
    OptimalPosture,
    OptimizationStatus,
    build_result,
)
from hylos.posture.optimal_starts import (  # noqa: F401 (the multistart's budgets, re-exported)
    FEASIBILITY,
    RESTARTS,
    SCOUT_ITERATIONS,
    SCOUTS_CONTINUED,
    SCREEN_REFINE,
    SCREENED_STARTS,
    OutOfTime,
    Run,
    run_score,
    screened_seeds,
)
from hylos.posture.optimal_starts import strict as _strict
from hylos.posture.optimal_starts import violation as _violation
from hylos.posture.seeds import nominal_posture_vector, posture_seeds
from hylos.posture.sqp import sqp_ready
from hylos.posture.stationarity import STATIONARITY_TOLERANCE, is_stationary, kkt_residual
from hylos.posture.units import JointMargin
from hylos.terrain.base import Terrain

METHODS = ("slsqp", "cg")
__all__ = [
    "CLEARANCE_SHARE", "FD_STEP", "LOAD_FLOOR", "LOG_OFFSET", "NEWTON_ITERATIONS", "THETA_FLOOR",
    "CriteriaTerms", "IterationRecord", "METHODS", "OptimalPosture", "OptimizationStatus",
    "PostureProblem", "criteria_terms", "default_clearance", "default_posture_bounds",
    "nominal_posture_vector", "optimal_posture",
]  # fmt: skip
CG_FEASIBILITY = 1e-4  #: [rad] the same for the penalised CG
#: a warm solve whose first run is good returns at once (False: through every check; tests)
QUICK_WARM_ANSWER = True
#: [-] the default stopping tolerance: a solve asked for a looser one that stops at a posture
#: that is not stationary continues from it at this one (once), as its restarts do
POLISH_TOLERANCE = 1e-10


def _check_joint_margin(vehicle: Vehicle, joint_margin: object) -> JointMargin:
    """joint_margin as a :class:`JointMargin`, each value below half the narrowest finite range
    of its joint type (InvalidParameterError otherwise). A margin once accepted for a vehicle's
    limits is remembered (on-line solves ask the same every tick)."""
    margin = JointMargin.of(joint_margin)
    limits = (vehicle.q_lower, vehicle.q_upper)
    ok = vehicle.__dict__.setdefault("_accepted_joint_margins", {})
    hit = ok.get((margin.hinge, margin.slide))
    if hit is None or hit[0] is not limits[0] or hit[1] is not limits[1]:
        margin.check(vehicle)
        ok[(margin.hinge, margin.slide)] = limits
    return margin


def optimal_posture(
    vehicle: Vehicle,
    terrain: Terrain,
    yaw: float = 0.0,
    *,
    xy: npt.ArrayLike = (0.0, 0.0),
    friction: float | None = None,
    k_s: float = 1.0,
    k_rho: float = 1.0,
    method: str = "slsqp",
    x0: npt.ArrayLike | None = None,
    bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    callback: Callable[[IterationRecord], None] | None = None,
    record_history: bool = False,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    lump_mass: bool = False,
    clearance: float | None = None,
    joint_margin: float | tuple[float, float] | JointMargin = 0.0,
    output: TextIO | None = None,
    multistart: bool | None = None,
    time_budget: float | None = None,
    forward_differences: bool = False,
) -> OptimalPosture:
    """p* = argmin Phi(p) (Eq. 12, forces by Eq. 13) within the leg workspace.

    Parameters
    ----------
    vehicle, terrain : the robot and the ground (world frame, z up).
    yaw : platform yaw [rad]; on :func:`hylos.analysis.slope_terrain` it is the heading theta_s.
    xy : platform origin (x, y) in world [m].
    friction : f_s for the ``controllable`` verdict (default: the vehicle's); not in Phi.
    k_s, k_rho : weights of Eq. (12), >= 0, not both zero.
    method : "slsqp" (constrained, default) or "cg" (the paper's conjugate gradient, penalised).
    x0 : (3 + n,) warm start p; default (cold): every admissible seed of
        :func:`hylos.posture.seeds.posture_seeds` (level body, sub-optimal Eq. 28, rigid
        nominal), the best optimum kept.
    bounds : (lower, upper) box on p; default :func:`default_posture_bounds`.
    max_iterations, tolerance : solver budget and its stopping tolerance on Phi.
    callback : called with an :class:`IterationRecord` after every iteration.
    record_history : keep the records in the result.
    clearance : smallest height [m] of every hip (first joint anchor, a corner of the platform)
        above the terrain, measured vertically; default :func:`default_clearance`. Without it
        Phi is lowest with the body dragged on the ground (a lower centre of mass always widens
        the tip-over angles), which the paper leaves to the supervisor (Section 4.4).
    joint_margin : every finite posture-joint limit is moved inwards by this much for the
        optimiser (p* keeps its joints that far inside the vehicle's limits, so a controller
        tracking p* keeps some leg travel); 0: the vehicle's limits. A
        :class:`~hylos.posture.units.JointMargin` (hinge [rad], slide [m]), a (hinge, slide)
        pair, or one number for the hinges [rad] (slides then 0). Each must be less than half
        of every finite range of its joint type. ``active`` names the moved limits.
    output : a stream to print one line per iteration to (None: silent).
    multistart : None (default): cold solves run from every seed; a warm solve (x0) runs from
        the seeds too only when its own answer is not a converged, admissible, stationary
        posture. True: x0 and every seed; False: x0 (or the first admissible seed) only.
        Whatever the starts, an answer that is not stationary (KKT residual) is restarted
        from itself up to :data:`RESTARTS` times and never reported CONVERGED.
    time_budget : None (no limit) or the wall-clock time [s] the solve may take (an anytime
        solver: once it is spent, no further iteration or start is begun, and the best
        admissible posture evaluated so far is returned with status TIME_BUDGET; the checks
        of the answer come on top, about one evaluation).
    forward_differences : finite-difference gradients (vehicles solved by the Newton inverse)
        by forward differences, m + 1 postures per gradient instead of the 2 m + 1 of central
        ones. The Newton's answers carry its tolerance (|F| < 1e-12 m), so at the step 1e-6
        central differences are no more accurate than forward ones (measured: within 7e-4 of
        the largest entry), and each posture costs a Newton solve: half the time of a
        gradient. Ignored where the gradients are exact or the inverse is in closed form.

    Raises
    ------
    InvalidParameterError
        Bad weights, friction, method, bounds, x0 or joint_margin (checked before any work).
    """
    t_start = time.perf_counter()
    names = require_posture_joints(vehicle)
    if method not in METHODS:
        raise InvalidParameterError(
            f"method {method!r} unknown; choose one of {', '.join(METHODS)}"
        )
    if contact_model not in CONTACT_MODELS:
        raise InvalidParameterError(
            f"contact model {contact_model!r} unknown; choose one of {', '.join(CONTACT_MODELS)}"
        )
    for label, w in (("k_s", k_s), ("k_rho", k_rho)):
        if not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0):
            raise InvalidParameterError(f"{label} = {w!r}: need a finite weight >= 0")
    if k_s == 0 and k_rho == 0:
        raise InvalidParameterError("k_s and k_rho are both 0: Phi would be constant")
    mu = vehicle.friction if friction is None else friction
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu >= 0):
        raise InvalidParameterError(f"friction = {friction!r}: need a finite number >= 0")
    if not (isinstance(yaw, (int, float)) and math.isfinite(yaw)):
        raise InvalidParameterError(f"yaw = {yaw!r}: need a finite angle [rad]")
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise InvalidParameterError(f"max_iterations = {max_iterations!r}: need an integer >= 1")
    if time_budget is not None and not (
        isinstance(time_budget, (int, float))
        and not isinstance(time_budget, bool)
        and math.isfinite(time_budget)
        and time_budget > 0
    ):
        raise InvalidParameterError(
            f"time_budget = {time_budget!r}: need None or a positive time [s]"
        )
    deadline = None if time_budget is None else t_start + float(time_budget)
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise InvalidParameterError(f"tolerance = {tolerance!r}: need a positive number")
    lo, hi, lo_list, hi_list = prepared_bounds(vehicle, bounds, names, default_posture_bounds)
    xy_arr = np.asarray(xy, dtype=float)
    if xy_arr.shape != (2,) or not np.all(np.isfinite(xy_arr)):
        raise InvalidParameterError(f"xy = {xy!r}: need two finite numbers [m]")
    h_min = default_clearance(vehicle) if clearance is None else clearance
    if not (isinstance(h_min, (int, float)) and math.isfinite(h_min)):
        raise InvalidParameterError(f"clearance = {clearance!r}: need a finite height [m]")
    margin = _check_joint_margin(vehicle, joint_margin)
    if joint_space_needed(vehicle, contact_model):  # posture map of rank < dim p: joint space
        return joint_space_optimum(
            vehicle, terrain, float(yaw), xy=xy_arr, friction=mu, k_s=k_s, k_rho=k_rho,
            max_iterations=max_iterations, tolerance=tolerance, contact_model=contact_model,
            stability_method=stability_method, lump_mass=lump_mass, clearance=float(h_min),
            joint_margin=margin, time_budget=time_budget, multistart=multistart, method=method,
            x0=None if x0 is None else warm_hint(vehicle, x0, lo, hi, lo_list, hi_list, names),
            bounds=None if bounds is None else (lo, hi),
        )  # fmt: skip
    prob = PostureProblem(
        vehicle, terrain, xy_arr, float(yaw), float(k_s), float(k_rho), contact_model,
        stability_method, lump_mass, float(h_min), margin,
        forward_differences=bool(forward_differences),
    )  # fmt: skip

    # --- starting points ----------------------------------------------------------------------
    if x0 is not None:
        start = checked_start(vehicle, x0, lo_list, hi_list, names)
    if multistart is not None and not isinstance(multistart, bool):
        raise InvalidParameterError(f"multistart = {multistart!r}: need None, True or False")

    feas_tol = FEASIBILITY if method == "slsqp" else CG_FEASIBILITY
    compiled = method == "slsqp" and prob.exact_gradients and _local.COMPILED_SQP and sqp_ready()
    #: the best strictly admissible posture evaluated, with its record: the Newton inverse's
    #: answer at a posture depends on its start (the problem's warm start), so a re-evaluation
    #: later in the solve may land on another branch of the legs (a knee beyond its limit)
    best: dict = {"p": None, "phi": np.inf, "viol": np.inf, "r": None}
    cache: dict = {}

    clock = {"armed": deadline is not None}

    def out_of_time() -> bool:
        return bool(clock["armed"] and time.perf_counter() > deadline)

    def at(x: np.ndarray, timed: bool = True) -> dict:
        key = x.tobytes()
        if timed and key not in cache and out_of_time():
            raise OutOfTime
        if key not in cache:
            if len(cache) > 64:
                cache.clear()
            r = prob.with_gradient(np.clip(x, lo, hi))
            cache[key] = r
            viol = _violation(r["g"], prob.n_bounds)
            # fallback candidates must be strictly admissible: a point 1e-7 outside an active
            # bound has a (spuriously) lower Phi than the solver's optimum on it
            if np.isfinite(r["phi"]) and viol <= 1e-12 and r["phi"] < best["phi"]:
                best.update(p=np.clip(x, lo, hi).copy(), phi=r["phi"], viol=viol, r=r)
        return cache[key]

    def peek(x: np.ndarray) -> dict:  # never out of time: checks of answers
        return at(x, False)

    history: list[IterationRecord] = []
    n_iter = [0]

    records = callback is not None or record_history or output is not None

    def on_iteration(xk: np.ndarray) -> None:
        n_iter[0] += 1
        r = at(np.asarray(xk, dtype=float))
        rec = IterationRecord(
            iteration=n_iter[0],
            phi=r["phi"],
            p=xk,
            max_violation=_violation(r["g"], prob.n_bounds),
            elapsed=time.perf_counter() - t_start,
        )
        if record_history:
            history.append(rec)
        if output is not None:
            print(
                f"iter {rec.iteration:3d}  Phi {rec.phi:12.6g}  violation {rec.max_violation:.2e}",
                file=output,
            )
        if callback is not None:
            callback(rec)

    def solve_from(label: str, x_start: np.ndarray, budget: int, tol: float = tolerance) -> Run:
        done = n_iter[0]
        try:
            status = None
            if compiled:
                if out_of_time():
                    raise OutOfTime
                x, status, message, iters, (final, (p_best, phi_best)) = _compiled_sqp(
                    prob, x_start, lo, hi, budget, tol,
                    out_of_time if clock["armed"] else None, on_iteration if records else None,
                )  # fmt: skip
                if phi_best < best["phi"]:
                    best.update(p=p_best, phi=phi_best, viol=0.0, r=None)
                if final is not None:
                    cache[np.clip(x, lo, hi).tobytes()] = _kernel_record(*final)
                n_iter[0] += 0 if records else iters
                if status is OptimizationStatus.TIME_BUDGET:
                    raise OutOfTime
            if status is None:
                at(x_start)
            if status is None and method == "slsqp":  # the reference path (or its fallback)
                x, status, message, iters = _slsqp(
                    at, x_start, lo, hi, budget, tol, on_iteration if records else None
                )
            elif status is None:
                x, status, message, iters = _penalised_cg(
                    at, x_start, lo, hi, budget, tol, on_iteration
                )
        except OutOfTime:
            x = best["p"] if best["p"] is not None else x_start
            status, iters = OptimizationStatus.TIME_BUDGET, n_iter[0] - done
            message = (
                f"time budget {1e3 * float(time_budget):.3g} ms spent: returned the best "
                "admissible posture evaluated (not converged)"
            )
        if not np.all(np.isfinite(x)):
            x, status = x_start, OptimizationStatus.STALLED
            message = f"solver returned a non-finite posture ({message}); kept the start"
        return Run(label, np.clip(x, lo, hi), status, message, int(iters))

    def admissible(x: np.ndarray) -> bool:
        r = at(x, False)
        return bool(np.isfinite(r["phi"]) and _violation(r["g"], prob.n_bounds) <= feas_tol)

    residuals: dict = {}

    def stationarity(x: np.ndarray) -> float:
        key = x.tobytes()
        if key not in residuals:
            r = at(x, False)
            compiled_kkt = _compiled_kkt() if compiled else None
            residuals[key] = (kkt_residual if compiled_kkt is None else compiled_kkt)(
                r["log_grad"], r["g"], r["gjac"], np.ascontiguousarray(x), lo, hi
            )
        return residuals[key]

    def quick_answer(run: Run) -> OptimalPosture | None:
        """The result of a warm solve whose first run is a converged, admissible, stationary
        posture no worse than the best point evaluated: what the checks below conclude then
        (the same result, tested), without their bookkeeping. None otherwise."""
        r = cache.get(run.x.tobytes())
        if run.status is not OptimizationStatus.CONVERGED or r is None:
            return None
        viol = _violation(r["g"], prob.n_bounds)
        phi = r["phi"]
        if not (math.isfinite(phi) and viol <= feas_tol) or not is_stationary(stationarity(run.x)):
            return None
        if best["p"] is not None and phi > best["phi"] + 1e-9 * abs(best["phi"]):
            return None
        return build_result(
            prob, run.x, r, viol, feas_tol, run.status, run.message, method, run.iterations, yaw,
            mu, names, history, residuals[run.x.tobytes()], runs, t_start,
        )  # fmt: skip

    def converged_admissible(run: Run) -> bool:
        return run.status is OptimizationStatus.CONVERGED and admissible(run.x)

    def good(run: Run) -> bool:
        return (
            run.status is OptimizationStatus.CONVERGED
            and admissible(run.x)
            and is_stationary(stationarity(run.x))
        )

    runs: list[Run] = []
    scouted_iterations = 0
    # admissible starts, the last resort (x0's admissibility checked only when it is needed)
    kept_starts: list[tuple[str, np.ndarray]] = []
    x0_kept = x0 is not None
    if x0 is not None:
        runs.append(solve_from("x0", start, max_iterations))
        if tolerance > POLISH_TOLERANCE and not good(runs[0]) and converged_admissible(runs[0]):
            # a loose tolerance can stop short of a KKT point: the same start's run continued
            # at the default tolerance, before any other start (its iterations summed)
            more_run = solve_from("x0", runs[0].x, max_iterations, POLISH_TOLERANCE)
            if good(more_run):
                runs[0] = dataclasses.replace(
                    more_run, iterations=runs[0].iterations + more_run.iterations
                )
        if QUICK_WARM_ANSWER and compiled and not records and multistart is not True:
            answer = quick_answer(runs[0])
            if answer is not None:
                return answer
    more = multistart is True or (multistart is None and not good(runs[0])) if runs else True
    if x0 is None or (more and not out_of_time()):
        from hylos.control.guard_jit import placement_ready  # (hylos.control imports this)

        seeds = posture_seeds(
            vehicle, terrain, xy_arr, float(yaw), contact_model, lo, hi,
            admissible=lambda p: _strict(prob, p), compiled=compiled and placement_ready(),
        )  # fmt: skip
        ok_seeds = [(s, p) for s, p in seeds if _strict(prob, p)]
        if not out_of_time():
            ok_seeds += screened_seeds(prob, seeds, ok_seeds, lo, hi)
        if not ok_seeds and x0 is None:
            least = min(seeds, key=lambda s: _violation(prob.terms(s[1][None])["g"][0], 0))
            ok_seeds = [("feasibility phase", _feasibility_phase(prob, least[1], lo, hi))]
        if multistart is False and len(ok_seeds) > 1:  # the seed of lowest Phi only
            phis = [prob.values(p[None])[0][0] for _, p in ok_seeds]
            ok_seeds = [ok_seeds[int(np.argmin(phis))]]
        kept_starts += [(s, p) for s, p in ok_seeds if s != "feasibility phase" or _strict(prob, p)]
        if prob.exact_gradients and len(ok_seeds) > 1:
            # scouting: a few iterations from every start, then the best one to convergence
            scouts = [
                solve_from(label, p, SCOUT_ITERATIONS) for label, p in ok_seeds if not out_of_time()
            ]
            # the SCOUTS_CONTINUED best scouts continue to convergence (one alone could end at
            # a non-stationary point while the next one reaches the best family: 35/90)
            ranked = sorted(scouts, key=lambda run: run_score(peek, admissible, run))
            for lead in ranked[:SCOUTS_CONTINUED]:
                if lead.status is not OptimizationStatus.MAX_ITERATIONS or out_of_time():
                    continue
                # the continued run replaces its scout (it may end a rounding above it)
                scouted_iterations += lead.iterations
                scouts = [run for run in scouts if run is not lead]
                scouts.append(solve_from(f"{lead.seed} (continued)", lead.x, max_iterations))
            runs += scouts
        else:
            for label, p in ok_seeds:
                if not out_of_time():
                    runs.append(solve_from(label, p, max_iterations))

    def score(run: Run) -> tuple:
        return run_score(peek, admissible, run)

    if not runs:  # the budget ended before any start ran
        fallback = start if x0 is not None else np.clip(nominal_posture_vector(vehicle), lo, hi)
        if x0_kept and _strict(prob, start):
            kept_starts.insert(0, ("x0", start))
        x0_kept = False
        p = best["p"] if best["p"] is not None else (kept_starts or [("", fallback)])[0][1]
        runs.append(
            Run(
                "best evaluated",
                p,
                OptimizationStatus.TIME_BUDGET,
                f"time budget {1e3 * float(time_budget):.3g} ms spent before a start ran",
                0,
            )
        )
    chosen = min(runs, key=score)
    # a solver that claims convergence at a non-stationary point (or stalls) gets a fresh start
    # from its own answer: a new quasi-Newton model, the same point
    for _ in range(RESTARTS):
        unfinished = (OptimizationStatus.MAX_ITERATIONS, OptimizationStatus.TIME_BUDGET)
        if good(chosen) or chosen.status in unfinished or out_of_time():
            break
        if not admissible(chosen.x):
            break
        again = solve_from(  # (a loose tolerance restarts at the default one)
            f"{chosen.seed} (restarted)", chosen.x, max_iterations, min(tolerance, POLISH_TOLERANCE)
        )
        runs.append(again)
        if score(again) <= score(chosen) or good(again):
            chosen = again if peek(again.x)["phi"] <= peek(chosen.x)["phi"] * (1 + 1e-9) else chosen
        if not good(again):
            break
    if not admissible(chosen.x) and x0_kept and _strict(prob, start):
        kept_starts.insert(0, ("x0", start))
    if not admissible(chosen.x) and kept_starts:
        label, p = min(kept_starts, key=lambda s: peek(s[1])["phi"])
        chosen = Run(
            f"{label} (start kept)", p, OptimizationStatus.STALLED,
            f"no solver run ended admissible ({chosen.message}); kept the best admissible start",
            0,
        )  # fmt: skip
    x_final, status, message = chosen.x, chosen.status, chosen.message
    iterations = scouted_iterations + sum(run.iterations for run in runs)
    if len(runs) > 1:
        tried = ", ".join(r.seed for r in runs)
        message = f"{message} (best of {len(runs)} starts: {tried}; kept {chosen.seed})"

    # --- verify, fall back if needed ------------------------------------------------------------
    def best_record() -> dict:
        """The record of best["p"] as it was evaluated (re-evaluated where none was kept),
        cached again for the checks that follow."""
        if best["r"] is None:
            return peek(best["p"])
        cache[best["p"].tobytes()] = best["r"]
        return best["r"]

    r = peek(x_final)
    viol = _violation(r["g"], prob.n_bounds)
    if not (np.isfinite(r["phi"]) and viol <= feas_tol):
        if best["p"] is not None:
            x_final = best["p"]
            r = best_record()
            viol = _violation(r["g"], prob.n_bounds)
            if status is OptimizationStatus.CONVERGED:
                status = OptimizationStatus.STALLED
            message = (
                f"{message}; the solver's last point was not admissible, returned the best "
                "admissible posture it evaluated"
            )
        else:
            spent = status is OptimizationStatus.TIME_BUDGET or out_of_time()
            status = OptimizationStatus.TIME_BUDGET if spent else OptimizationStatus.INFEASIBLE
            message = (
                f"{message}; no admissible posture (all wheels loaded, theta_i > 0, joints "
                f"within limits) was found{' within the time budget' if spent else ''}: "
                f"largest violation {viol:.3g}"
            )
    if best["p"] is not None and r["phi"] > best["phi"] + 1e-9 * abs(best["phi"]):
        # SLSQP's merit function may end above a point it visited (e.g. the start): keep the best
        x_final = best["p"]
        r = best_record()
        viol = _violation(r["g"], prob.n_bounds)
        message = f"{message}; returned the best admissible posture evaluated (lower Phi)"
    residual = stationarity(x_final)
    if status is OptimizationStatus.CONVERGED and not is_stationary(residual):
        status = OptimizationStatus.STALLED
        message = (
            f"{message}; the solver reported convergence but the posture is not stationary "
            f"(KKT residual {residual:.2g} > {STATIONARITY_TOLERANCE:g})"
        )
    return build_result(
        prob, x_final, r, viol, feas_tol, status, message, method, iterations, yaw, mu, names,
        history, residual, runs, t_start,
    )  # fmt: skip
