"""The optimal posture along the slopes of one heading, for a slope map (Section 5.1, Fig. 8).

:func:`heading_chain` solves :func:`hylos.posture.optimal.optimal_posture` (Eq. 12) slope after
slope on the plane of Fig. 7, warm-started along the slopes, and gives the three criteria
of :mod:`hylos.posture.slope_map` at each slope: m_s (Eq. 10), rho_max (Eq. 11) and the
smallest joint-limit margin. The limits are first crossings, so one shortcut leaves the
limits exactly as the full chain gives them: once every criterion has failed at some slope,
the larger slopes are not solved (NaN, ``solved`` False).

Warm starts: from the optimum extrapolated linearly from the two previous slopes' optima
(:data:`MAP_WARM_EXTRAPOLATE`; the optimum moves smoothly with the slope, so SLSQP starts next
to it), checked by :data:`MAP_SCOUT_ITERATIONS` iterations from the previous optimum at every
:data:`MAP_SCOUT_EVERY`-th slope (continued where they reach a lower Phi: the extrapolation can
keep an active set one slope too long); where the extrapolated solve is not admissible, the
previous optimum alone, then the seeds. Measured (quadruped, 5 headings 60-180 deg x 61 slopes,
one process): 21.2 s CPU from the previous optimum alone, 2.3 s extrapolated without the check,
6.9 s with it; Phi per cell 0.47-1.26 x the earlier path's (6 of 305 cells above 1.05 x, 19
below 0.95 x, mean log -0.019: its long warm solves land in other local minima, either way);
rover6 the same Phi.

Past the heading's controllability limit (:data:`MAP_PAST_CONTROLLABILITY`) the warm solves
run at most :data:`MAP_PAST_ITERATIONS` iterations (stability and the workspace only ask there
whether an admissible posture exists). Measured (5 headings 0-180 deg x 61 slopes, one
process, before / after): quadruped 7.48 / 6.15 s CPU, rover6 3.42 / 2.72 s, lf6 (an unseen
12-joint six-wheeler) 29.3 / 28.1 s, the same limits; quad_steer at 90 deg 22.0 / 14.8 s.

Measured and left out: an admissibility probe beyond the controllability limit (one solver
iteration from the previous optimum instead of a solve; stability and the workspace only ask
there whether an admissible posture exists) gave the same limits but cost 26 % more CPU on
Hylos' default map (the probe often fails and the slope is solved anyway) and nothing on the
quadruped at heading 90 deg (its stability limit there is its controllability limit).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hylos.model.vehicle import POSTURE, Vehicle
from hylos.posture.optimal import OptimalPosture, optimal_posture
from hylos.posture.optimal_result import OptimizationStatus

WORKSPACE_TOLERANCE = 1e-6  #: [rad, m] a joint this close to its limit counts as within it
#: ``multistart`` of a warm-started map solve: False keeps an admissible answer of the warm start
#: even when SLSQP stalled short of stationarity (the seeds are run only when it is not
#: admissible); None ran the seeds after every stall: 5-10x the time on the quadruped, whose
#: finite-difference gradients often stall SLSQP a little away from the optimum
MAP_WARM_MULTISTART: bool | None = False
#: a warm-started map solve's gradients by forward differences (``optimal_posture``'s
#: ``forward_differences``: half the postures per gradient); the cold solves keep central ones
#: (measured: from the seeds at the quadruped's 40 deg / 120 deg, forward ones ended with no
#: admissible run, Phi 26.0 against 14.2). False: central everywhere, the earlier path
MAP_WARM_FORWARD = True
#: a warm solve starts from the optimum extrapolated linearly along the slopes from the two
#: previous ones (both admissible), clipped to the box, instead of the previous optimum alone;
#: where that solve is not admissible the previous optimum is the start, then the seeds (False:
#: the previous optimum alone, the earlier path; the benchmark compares both)
MAP_WARM_EXTRAPOLATE = True
#: SLSQP iterations of the check of an extrapolated start's optimum from the previous optimum
#: (measured on rover6, 5 headings x 61 slopes: with 12 every cell's Phi as the earlier path's;
#: with 6 or 8 up to 1.25 / 1.22 x at a few cells; without the check up to 2.9 x)
MAP_SCOUT_ITERATIONS = 12
#: the check runs after every MAP_SCOUT_EVERY-th admissible extrapolated solve, and after each
#: one following a check that lowered Phi by more than MAP_SCOUT_GAIN (a share of it); such a
#: check also runs the one left out at the slope before (where the chain may have met the
#: lower branch first), so that slope gets the optimum a check there gives. 1: every slope
#: (the earlier path). Measured (5 headings 0-180 deg x 61 slopes, one process, 1 / 2):
#: quadruped 6.50 / 4.27 s CPU, rover6 (7 headings) 4.38 / 3.01 s, slider4 4.51 / 3.21 s,
#: lf6 30.1 / 29.8 s, the same limits; Phi per cell rover6 within 5e-7, slider4 6e-6, the
#: quadruped 0.81-1.30 x (mean log -0.008: other local minima, either way)
MAP_SCOUT_EVERY = 2
MAP_SCOUT_GAIN = 1e-3
#: past a heading's controllability limit (:func:`past_limit`) a slope's warm solves (and the
#: continuation of their check) run at most :data:`MAP_PAST_ITERATIONS` iterations: an
#: unfinished run returns the best admissible posture it evaluated, and the limits left there,
#: stability and the workspace, only ask whether an admissible posture exists; the cold solve
#: from every seed keeps its budget. Measured and left out: no check there, or the seed of
#: lowest Phi alone before every seed: each kept a worse chain, whose later slopes then had no
#: admissible posture (rover6 at 45 deg: stability limit 41 -> 39 deg; lf6 at 180 deg: 59 ->
#: 55 deg). False: every slope solved alike, the earlier path
MAP_PAST_CONTROLLABILITY = True
MAP_PAST_ITERATIONS = 30


@dataclass
class ChainResult:
    """Criteria along the slopes of one heading, (n_eta,) each: margin m_s [rad] (-inf where
    no admissible posture was found, NaN where left out), rho_max (inf / NaN), workspace
    joint-limit margin [rad or m] (-inf / NaN), solved (the optimum was computed there), and
    the flat-ground optimum (shared by every heading); rho_traction: the traction-optimal
    rho_max at the optima (inf / NaN) when ``criteria`` gave it; phi: Phi (Eq. 12) of the
    optimum (inf where not admissible, NaN where left out)."""

    margin: np.ndarray
    rho_max: np.ndarray
    workspace: np.ndarray
    solved: np.ndarray
    flat: OptimalPosture | None
    rho_traction: np.ndarray | None = None
    phi: np.ndarray | None = None


def admissible(res: OptimalPosture) -> bool:
    """A posture the optimiser accepts: constraints met to 1e-6, Phi finite."""
    return res.max_violation <= 1e-6 and math.isfinite(res.phi)


def limit_margin(vehicle: Vehicle, q: np.ndarray) -> np.ndarray:
    """Smallest distance of a posture joint to its limits [rad or m], (...)."""
    free = vehicle.role_mask(POSTURE)
    qf = q[..., free]
    lo = vehicle.q_lower[free]
    hi = vehicle.q_upper[free]
    m = np.minimum(
        np.where(np.isfinite(lo), qf - lo, np.inf), np.where(np.isfinite(hi), hi - qf, np.inf)
    )
    return np.min(m, axis=-1, initial=np.inf)  # inf: no posture joint, no workspace limit


def all_crossed(*values: np.ndarray) -> bool:
    """True when each criterion's margin (n_eta_so_far,) has dropped to <= 0 (or NaN) once:
    its first crossing, hence its limit, is then known."""
    return all(bool(np.any(~(np.asarray(v) > 0))) for v in values)


def past_limit(criteria, friction: float, rho: np.ndarray) -> bool:
    """True when the heading's controllability limit is known from the slopes so far
    (``rho`` their rho_max, inf where not admissible: f_s - rho_max has dropped to <= 0
    once) and the chain records the optimum's own force-angle margin (``criteria`` None;
    :data:`MAP_PAST_CONTROLLABILITY`): the larger slopes' stability and workspace limits
    then only ask whether an admissible posture exists (an admissible posture has
    theta_i >= THETA_FLOOR and its joints within their limits)."""
    if not MAP_PAST_CONTROLLABILITY or criteria is not None or rho.size == 0:
        return False
    return bool(np.any(~(friction - rho > 0)))


def _extrapolated(prev, before, slopes: np.ndarray, i: int, bounds) -> np.ndarray | None:
    """The warm start of slope i: the optima at slopes i - 1 and i - 2 extrapolated linearly
    to slopes[i] (:data:`MAP_WARM_EXTRAPOLATE`; None where there is no such pair), clipped to
    the box ``bounds`` (lower, upper) when given."""
    if not MAP_WARM_EXTRAPOLATE or prev is None or before is None or i < 2:
        return None
    t = (slopes[i] - slopes[i - 1]) / (slopes[i - 1] - slopes[i - 2])
    guess = prev.p + t * (prev.p - before.p)
    if bounds is not None:
        guess = np.clip(guess, np.asarray(bounds[0], float), np.asarray(bounds[1], float))
    return guess if np.all(np.isfinite(guess)) else None


def _scouted(vehicle, terrain, heading, prev, res, warm, common) -> OptimalPosture:
    """The extrapolated start's optimum ``res`` checked against the previous optimum's start:
    :data:`MAP_SCOUT_ITERATIONS` iterations from ``prev.p`` and, where they reach a lower Phi,
    that run continued to convergence; the lowest admissible answer is kept. (Following the
    extrapolation alone keeps the active set of the previous slopes one slope too long: rover6
    at 120 deg, 30-32 deg, converged at Phi 16.98 / 20.56 instead of 15.01 / 17.08.)"""
    budget = {**common, "max_iterations": MAP_SCOUT_ITERATIONS}
    scout = optimal_posture(vehicle, terrain, heading, x0=prev.p, **warm, **budget)
    if not (admissible(scout) and scout.phi < res.phi * (1 - 1e-9)):
        return res
    if scout.status is OptimizationStatus.MAX_ITERATIONS:
        more = optimal_posture(vehicle, terrain, heading, x0=scout.p, **warm, **common)
        if admissible(more) and more.phi <= scout.phi:
            return more
    return scout


def heading_chain(
    vehicle: Vehicle,
    slopes: np.ndarray,
    heading: float,
    friction: float,
    solve_options: dict,
    *,
    flat: OptimalPosture | None = None,
    warm_multistart: bool | None = MAP_WARM_MULTISTART,
    stop_early: bool = True,
    on_point: Callable[[int], None] | None = None,
    criteria: Callable[[OptimalPosture, float], tuple[float, float]] | None = None,
) -> ChainResult:
    """The optimal posture's criteria at each slope [rad] of ``slopes`` for ``heading`` [rad]
    (the module docstring); ``flat``: the optimum at slope 0 when already known;
    ``on_point(n)`` is called as n more grid points are done; ``criteria(optimum, slope)``,
    when given, returns (margin, traction-optimal rho_max) to record instead of the optimum's
    force-angle margin (another stability method, or ``forces="traction-optimal"``); the early
    stop then waits for the traction-optimal limit too."""
    from hylos.analysis import slope_terrain  # lazy: hylos.analysis imports hylos.posture

    n = slopes.size
    margin, rho = np.full(n, np.nan), np.full(n, np.nan)
    work, solved = np.full(n, np.nan), np.zeros(n, dtype=bool)
    rho_t, phi = np.full(n, np.nan), np.full(n, np.nan)
    common = dict(friction=friction, **solve_options)
    prev: OptimalPosture | None = None
    before: OptimalPosture | None = None  # the optimum before prev (None: not admissible)
    wait = 0  # extrapolated solves left before the next check (MAP_SCOUT_EVERY)
    skipped = None  # (slope index, terrain, previous optimum, options) of a check left out

    def record(j: int, res: OptimalPosture) -> None:
        ok = admissible(res)
        margin[j] = res.margin if ok else -np.inf
        rho[j] = res.rho_max if ok else np.inf
        work[j] = limit_margin(vehicle, res.q) if ok else -np.inf
        rho_t[j] = np.inf
        phi[j] = res.phi if ok else np.inf
        if ok and criteria is not None:
            margin[j], rho_t[j] = criteria(res, float(slopes[j]))

    for i in range(n):
        terrain = slope_terrain(float(slopes[i]))
        solved[i] = True
        if i == 0 and flat is not None:
            res = flat  # flat ground: the heading does not matter
        else:
            res = None
            # past the heading's controllability limit: short warm solves
            past = past_limit(criteria, friction, rho[:i])
            cap = min(int(common.get("max_iterations", MAP_PAST_ITERATIONS)), MAP_PAST_ITERATIONS)
            budget = {**common, "max_iterations": cap} if past else common
            guess = _extrapolated(prev, before, slopes, i, solve_options.get("bounds"))
            warm = dict(multistart=warm_multistart, forward_differences=MAP_WARM_FORWARD)
            if guess is not None:
                res = optimal_posture(vehicle, terrain, heading, x0=guess, **warm, **budget)
            if prev is not None and res is not None and admissible(res):
                if MAP_SCOUT_ITERATIONS > 0 and wait == 0:
                    checked = _scouted(vehicle, terrain, heading, prev, res, warm, budget)
                    gained = checked.phi < res.phi * (1 - MAP_SCOUT_GAIN)
                    wait = 0 if gained else MAP_SCOUT_EVERY - 1
                    res = checked
                    if gained and skipped is not None and skipped[0] == i - 1:
                        # the check of the slope before, left out there, done now
                        j, at_j, prev_j, warm_j, budget_j = skipped
                        redo = _scouted(vehicle, at_j, heading, prev_j, prev, warm_j, budget_j)
                        if redo is not prev:
                            prev = redo
                            record(j, redo)
                    skipped = None
                elif wait > 0:
                    wait -= 1
                    skipped = (i, terrain, prev, warm, budget)
            elif prev is not None:  # warm start from the previous slope alone
                res = optimal_posture(vehicle, terrain, heading, x0=prev.p, **warm, **budget)
            if res is None or not admissible(res):  # cold: every seed
                res = optimal_posture(vehicle, terrain, heading, **common)
        if i == 0:
            flat = res
        ok = admissible(res)
        before = prev if prev is not None and admissible(prev) and ok else None
        prev = res
        record(i, res)
        if on_point is not None:
            on_point(1)
        traction = () if criteria is None else (friction - rho_t[: i + 1],)
        if stop_early and all_crossed(
            margin[: i + 1],
            friction - rho[: i + 1],
            work[: i + 1] + WORKSPACE_TOLERANCE,
            *traction,
        ):
            if on_point is not None and i + 1 < n:
                on_point(n - 1 - i)  # the larger slopes cannot change the limits: left out
            break
    rho_t = rho_t if criteria is not None else None
    return ChainResult(margin, rho, work, solved, flat, rho_t, phi)


def default_workers(n_headings: int) -> int:
    """Processes for :func:`heading_chains`: the CPUs this process may use, at most one per
    heading; 1 (serial) where processes cannot be forked."""
    import os
    import sys

    if sys.platform != "linux":
        return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - other platforms
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, n_headings))


#: the arguments of the running :func:`heading_chains` (read by forked workers, not pickled)
_JOB: dict = {}


def _chain_of(j: int) -> ChainResult:
    job = _JOB
    return heading_chain(
        job["vehicle"], job["slopes"], float(job["headings"][j]), job["friction"],
        job["solve_options"], flat=job["flat"], **job["options"],
    )  # fmt: skip


def heading_chains(
    vehicle: Vehicle,
    slopes: np.ndarray,
    headings: np.ndarray,
    friction: float,
    solve_options: dict,
    *,
    workers: int | None = None,
    on_heading: Callable[[int, ChainResult], None] | None = None,
    **options,
) -> list[ChainResult]:
    """:func:`heading_chain` for every heading [rad] of ``headings`` (``options`` passed on),
    on ``workers`` processes (None: :func:`default_workers`; 1: serial, in this process).

    The flat-ground optimum (slope 0, shared by every heading) is solved first, here, by the
    call the first heading's chain makes; then each heading is solved from it alone, so the
    answer is the same serial or parallel (tested). ``on_heading(j, chain)`` is called in
    this process as each heading is done (in completion order when parallel); ``on_point``
    in ``options`` is called here too, with a heading's points once it is done."""
    on_point = options.pop("on_point", None)
    n_h = len(headings)
    first = heading_chain(
        vehicle, slopes[:1], float(headings[0]), friction, solve_options, stop_early=False,
        **{k: v for k, v in options.items() if k != "stop_early"},
    )  # fmt: skip
    workers = default_workers(n_h) if workers is None else max(1, int(workers))
    chains: list[ChainResult | None] = [None] * n_h

    def done(j: int, chain: ChainResult) -> None:
        chains[j] = chain
        if on_point is not None:
            on_point(int(slopes.size))
        if on_heading is not None:
            on_heading(j, chain)

    _JOB.clear()
    _JOB.update(
        vehicle=vehicle, slopes=slopes, headings=headings, friction=friction,
        solve_options=solve_options, flat=first.flat, options=options,
    )  # fmt: skip
    try:
        if workers <= 1 or n_h < 2:
            for j in range(n_h):
                done(j, _chain_of(j))
        else:
            _run_pool(workers, n_h, done)
    finally:
        _JOB.clear()
    return [c for c in chains if c is not None]


def _run_pool(workers: int, n_h: int, done: Callable[[int, ChainResult], None]) -> None:
    """Every heading on a pool of forked processes (they inherit :data:`_JOB`)."""
    import concurrent.futures as cf
    import multiprocessing

    from hylos._workers import worker_signals

    pool = cf.ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("fork"), initializer=worker_signals
    )
    try:
        futures = {pool.submit(_chain_of, j): j for j in range(n_h)}
        for fut in cf.as_completed(futures):
            done(futures[fut], fut.result())
    except BaseException:
        # a Ctrl-C or SIGTERM (or a failed heading): stop the headings still running now (a
        # heading can take minutes; waiting for them kept the workers, and the parent, alive)
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
