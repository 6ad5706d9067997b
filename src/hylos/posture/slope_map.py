"""Stability, controllability and leg-workspace limits on planar slopes (Section 5.1, Fig. 8).

On the slope of Fig. 7 (slope eta_s, descending towards world +x; the vehicle's yaw is its
heading theta_s), for each heading and each posture the map gives the largest slope at which the
posture is still

- stable: m_s > 0 (Eq. 10),
- controllable: rho_max < f_s (Eq. 11),
- reachable: every posture joint within the leg workspace (vehicle.q_lower/q_upper).

Postures (Section 5):

- ``"nominal"``: the rigid nominal posture (alpha = 0, beta = -pi/2), placed on the slope;
- ``"suboptimal"``: Section 4.4 with Section 5's choices, roll = pitch = 0, z_g = -(l_2 + r_w)
  and wheelbases from Eq. (28) with x_n = l_x + l_1 (for a generic vehicle: its nominal
  wheelbases and clearance on flat ground). Its stability and controllability are evaluated
  for the configuration the inverse model gives even outside the joint limits (the paper's
  "theoretically very important" limit) as long as each leg reaches its wheel; its workspace
  limit is where a joint first leaves its range;
- ``"optimal"``: :func:`hylos.posture.optimal.optimal_posture` at each grid point (SLSQP,
  warm-started from the previous slope of the same heading), always within the workspace.

A limit is found on the slope grid: the first grid slope where the criterion fails, with the
crossing placed by linear interpolation of the criterion's margin (m_s, f_s - rho_max, or the
smallest joint-limit margin) between it and the previous grid slope. When nothing fails up to
the largest slope of the grid the limit is that slope and ``*_bounded`` is False.

The nominal and sub-optimal postures are evaluated for the whole grid in one batched
:func:`hylos.analysis.evaluate` call (one plane per batch element).
"""

from __future__ import annotations

import math
import sys as _sys
import time
import types as _types
from collections.abc import Callable, Sequence

import numpy as np

from hylos import limits
from hylos.criteria.stability import ANGLE_METHODS, margin_unit
from hylos.errors import InvalidParameterError
from hylos.kinetostatics.traction_optimal import FORCE_METHODS
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams
from hylos.model.symmetry import is_mirror_symmetric
from hylos.model.vehicle import Vehicle
from hylos.posture.inverse import (
    PostureSolution,
    hylos_plane_ik,
    newton_inverse,
    posture_to_configuration,
)
from hylos.posture.joint_space import joint_space_needed
from hylos.posture.joint_space_level import level_grid
from hylos.posture.optimal import (
    OptimalPosture,
    default_clearance,
    default_posture_bounds,
    nominal_posture_vector,
)
from hylos.posture.optimal_map import (
    MAP_WARM_MULTISTART,
    WORKSPACE_TOLERANCE,
    heading_chains,
    limit_margin,
)
from hylos.posture.placement import place_on_terrain
from hylos.posture.slope_grid import PlaneStack, batch_criteria, first_crossing, lumped_criteria
from hylos.posture.slope_map_result import CRITERIA, POSTURES, TRACTION_OPTIMAL, SlopeMap
from hylos.posture.suboptimal import suboptimal_posture
from hylos.terrain.base import Terrain

__all__ = ["CRITERIA", "POSTURES", "TRACTION_OPTIMAL", "PlaneStack", "SlopeMap", "first_crossing"]
__all__ += ["slope_map", "suboptimal_on_slope", "check_grid"]

#: SLSQP tolerance on Phi for the optimal map (the limits agree with 1e-10 to 1e-3 deg, 3x faster)
MAP_TOLERANCE = 1e-6


def suboptimal_vector(vehicle: Vehicle, pitch: float = 0.0, z_g: float | None = None):
    """Section 5's sub-optimal posture vector (roll 0, Eq. 28 wheelbases)."""
    if isinstance(vehicle, HylosClosedForm):
        prm: HylosParams = vehicle.params
        xn = np.array([1.0, 1.0, -1.0, -1.0]) * prm.x_nominal
        zg = prm.z_nominal if z_g is None else z_g
        return suboptimal_posture(xn, zg, pitch)
    p0 = nominal_posture_vector(vehicle)
    return suboptimal_posture(p0[3:], p0[2] if z_g is None else z_g, pitch)


def suboptimal_on_slope(
    vehicle: Vehicle,
    slope: float,
    heading: float,
    *,
    pitch: float = 0.0,
    z_g: float | None = None,
    check_limits: bool = True,
    contact_model: str = "exact",
) -> tuple[PostureSolution, Terrain]:
    """The sub-optimal posture (Section 4.4/5) on the slope of Fig. 7 [rad]; raises
    :class:`~hylos.errors.UnreachablePostureError` outside the leg workspace."""
    from hylos.analysis import check_slope, slope_terrain  # lazy: analysis imports hylos.posture

    check_slope(slope, heading)
    terrain = slope_terrain(slope)
    p = suboptimal_vector(vehicle, pitch, z_g)
    sol = posture_to_configuration(
        vehicle, p, terrain, (0.0, 0.0), heading, contact_model=contact_model,
        check_limits=check_limits,
    )  # fmt: skip
    return sol, terrain


def check_grid(
    vehicle: Vehicle,
    postures: Sequence[str],
    resolution: float,
    heading_resolution: float,
    max_slope: float,
    mirror: bool,
) -> None:
    """Refuse a slope-map grid beyond the resource limits of :mod:`hylos.limits`, before any
    allocation: the batched postures' memory (cells x legs x
    :data:`~hylos.limits.SLOPE_MAP_CELL_BYTES_PER_LEG`) within the memory budget, and at most
    :data:`~hylos.limits.MAX_OPTIMISATIONS` optimisations for the optimal posture. Steps [rad].
    """
    n_eta = math.floor(max_slope / resolution + 1e-9) + 1  # floats: no huge allocation yet
    n_th = 2 * math.pi / heading_resolution
    per_heading = 0.5 if mirror else 1.0  # mirrored: headings in [0, pi] only
    cells = (n_th * per_heading + 1) * n_eta
    legs = max(int(vehicle.n_legs), 1)
    res_deg, head_deg = math.degrees(resolution), math.degrees(heading_resolution)
    grid = (
        f"slope map of {n_th:.4g} headings x {n_eta:.4g} slopes (slope step {res_deg:.4g} deg, "
        f"heading step {head_deg:.4g} deg)"
    )

    def hint(max_cells: float) -> str:
        """The steps that fit in ``max_cells``, each with the other step kept."""
        out = []
        head_min = 360.0 * n_eta * per_heading / max(max_cells - n_eta, 1e-300)
        if max_cells > n_eta and head_min <= 90:
            out.append(f"a heading step >= {head_min:.3g} deg with this slope step")
        rows = max_cells / (n_th * per_heading + 1) - 1
        res_min = math.degrees(max_slope) / rows if rows > 0 else math.inf
        if res_min <= 30:
            out.append(f"a slope step >= {res_min:.3g} deg with this heading step")
        return "use " + (" or ".join(out) if out else "coarser slope and heading steps")

    batched = any(p in ("nominal", "suboptimal") for p in postures)
    fits = [limits.memory_budget() / (legs * limits.SLOPE_MAP_CELL_BYTES_PER_LEG)] * batched
    fits += [limits.MAX_OPTIMISATIONS] * ("optimal" in postures)
    if batched:
        limits.check_memory(
            grid, cells * legs * limits.SLOPE_MAP_CELL_BYTES_PER_LEG, hint(min(fits))
        )
    if "optimal" in postures:
        limits.check_count(
            f"{grid}: {cells:.4g} posture optimisations for the optimal posture",
            cells,
            limits.MAX_OPTIMISATIONS,
            hint(min(fits)) + ", or leave out the optimal posture",
        )


def slope_map(
    vehicle: Vehicle,
    *,
    friction: float | None = None,
    postures: Sequence[str] = POSTURES,
    resolution: float = math.radians(1.0),
    heading_resolution: float = math.radians(5.0),
    max_slope: float = math.radians(60.0),
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    mirror: bool | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    optimizer_options: dict | None = None,
    on_posture_done: Callable[[str, SlopeMap], None] | None = None,
    stop_early: bool = True,
    forces: str = "min-norm",
    workers: int | None = None,
) -> SlopeMap:
    """Compute the Fig. 8 limits on a (slope, heading) grid.

    Parameters
    ----------
    friction : f_s (default: the vehicle's).
    postures : any of "nominal", "suboptimal", "optimal".
    resolution : slope step [rad]; the grid is 0, resolution, ..., max_slope.
    heading_resolution : heading step [rad]; headings 0 .. 2 pi (exclusive).
    max_slope : largest slope [rad], < 90 deg.
    Grids beyond the resource limits (:func:`check_grid`) raise
    :class:`~hylos.errors.ResourceLimitError` before any allocation.
    mirror : use the left/right symmetry of the vehicle (limits at -theta equal those at theta;
        only headings in [0, pi] are computed). Default: True when
        :func:`hylos.model.symmetry.is_mirror_symmetric` finds the legs pair up left/right
        (any vehicle: geometry, limits and masses checked).
    progress : called as progress(posture, done, total) while the optimal map is computed.
    optimizer_options : extra keyword arguments for :func:`optimal_posture`.
    on_posture_done : called as on_posture_done(posture, partial_map) as soon as a posture is
        finished, with the map of the postures finished so far (``partial_map.pending`` names
        the others), so a caller can write them before the slow optimal posture is done.
    stability_method : any of STABILITY_METHODS; ``margin`` holds its values (rad, m or J).
        The optimal posture minimises Phi with the force-angle theta_i unless an angle
        method is asked for (its margin is then evaluated at the optimum).
    forces : "min-norm" (Eq. 13) or "traction-optimal": the latter adds the limit
        TRACTION_OPTIMAL (max rho_i < f_s with the traction-optimal forces,
        :mod:`hylos.kinetostatics.traction_optimal`) and ``rho_max_traction_optimal``.

    The optimal posture of a heading is solved slope after slope by
    :func:`hylos.posture.optimal_map.heading_chain`: warm-started from the previous slope
    (a warm answer that is not admissible is solved again from every seed), and no solve once
    every criterion has failed (the limits are unchanged; ``computed`` is False there).
    ``stop_early=False`` solves every grid point. ``workers``: processes for the optimal
    posture's headings (:func:`hylos.posture.optimal_map.heading_chains`; None: one per CPU
    this process may use, 1: serial; the same map either way).
    """

    from hylos.analysis import slope_terrain  # lazy: hylos.analysis imports hylos.posture

    mu = vehicle.friction if friction is None else friction
    margin_unit(stability_method)  # refuses an unknown method
    if forces not in FORCE_METHODS:
        raise InvalidParameterError(
            f"forces {forces!r} unknown; choose one of {', '.join(FORCE_METHODS)}"
        )
    traction = forces == "traction-optimal"
    angle_method = stability_method if stability_method in ANGLE_METHODS else "force-angle"
    if not (isinstance(mu, (int, float)) and math.isfinite(mu) and mu >= 0):
        raise InvalidParameterError(f"friction = {friction!r}: need a finite number >= 0")
    for label, val, hi in (
        ("resolution", resolution, math.radians(30)),
        ("heading resolution", heading_resolution, math.radians(90)),
    ):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and 0 < val <= hi):
            shown = f"{math.degrees(val):.4g} deg" if isinstance(val, (int, float)) else repr(val)
            raise InvalidParameterError(
                f"{label} = {shown}: need a step in (0, {math.degrees(hi):.0f}] deg"
            )
    if not (isinstance(max_slope, (int, float)) and 0 < max_slope < math.radians(89.0)):
        raise InvalidParameterError(
            f"max slope = {math.degrees(max_slope):.4g} deg: must be in (0, 89) deg"
        )
    if workers is not None and not (
        isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1
    ):
        raise InvalidParameterError(f"workers = {workers!r}: need None or an integer >= 1")
    postures = tuple(postures)
    if (
        not postures
        or any(p not in POSTURES for p in postures)
        or len(set(postures)) != len(postures)
    ):
        raise InvalidParameterError(
            f"postures {', '.join(postures) or '(none)'}: choose distinct names among "
            f"{', '.join(POSTURES)}"
        )
    if set(postures) - {"nominal"}:
        vehicle.require_posture_joints(
            "a sub-optimal or optimal posture map",
            "map the nominal posture only (--postures nominal)",
        )
    if mirror is None:
        mirror = is_mirror_symmetric(vehicle)
    check_grid(vehicle, postures, resolution, heading_resolution, max_slope, bool(mirror))
    n_eta = int(math.floor(max_slope / resolution + 1e-9)) + 1
    slopes = np.arange(n_eta) * resolution
    n_th = int(round(2 * math.pi / heading_resolution))
    if abs(n_th * heading_resolution - 2 * math.pi) > 1e-9:
        raise InvalidParameterError(
            f"heading resolution {math.degrees(heading_resolution):.4g} deg must divide 360 deg"
        )
    headings = np.arange(n_th) * heading_resolution
    # headings actually computed, and the index each output heading copies
    if mirror:
        folded = np.minimum(np.arange(n_th), (n_th - np.arange(n_th)) % n_th)
        comp = np.unique(folded)
    else:
        folded = np.arange(n_th)
        comp = folded
    n_c = comp.size
    TH, ETA = np.meshgrid(headings[comp], slopes, indexing="ij")  # (n_c, n_eta)

    shape = (len(postures), n_c, n_eta)
    margin = np.full(shape, -np.inf)
    rho = np.full(shape, np.inf)
    work = np.full(shape, -np.inf)
    beyond = np.zeros(shape, dtype=bool)
    computed = np.ones(shape, dtype=bool)  # False: left out, cannot change the limits
    rho_to = np.full(shape, np.inf) if traction else None
    times: dict = {}
    pos_of = np.searchsorted(comp, folded)  # the computed heading each output heading copies

    def assemble(n_done: int) -> SlopeMap:
        """The map of the first ``n_done`` postures; limits per computed heading, unfolded."""
        sl = slice(0, n_done)
        limits, bounded = {}, {}
        for crit, vals in (
            ("stability", margin[sl]),
            ("controllability", mu - rho[sl]),
            ("workspace", work[sl] + WORKSPACE_TOLERANCE),
            *([(TRACTION_OPTIMAL, mu - rho_to[sl])] if traction else []),
        ):
            lim, bnd = first_crossing(slopes, vals)
            limits[crit], bounded[crit] = lim[:, pos_of], bnd[:, pos_of]
        return SlopeMap(
            vehicle=vehicle.name,
            friction=float(mu),
            postures=postures[:n_done],
            slopes=slopes,
            headings=headings,
            margin=margin[sl][:, pos_of],
            rho_max=rho[sl][:, pos_of],
            workspace_margin=work[sl][:, pos_of],
            beyond_reach=beyond[sl][:, pos_of],
            limits=limits,
            bounded=bounded,
            compute_time=dict(times),
            stability_method=stability_method,
            contact_model=contact_model,
            computed=computed[sl][:, pos_of],
            pending=postures[n_done:],
            rho_max_traction_optimal=rho_to[sl][:, pos_of] if traction else None,
        )

    for k, name in enumerate(postures):
        t0 = time.perf_counter()
        if name == "nominal":
            q = np.broadcast_to(vehicle.q_nominal, TH.shape + vehicle.q_nominal.shape)
            flat_q = q.reshape((-1,) + vehicle.q_nominal.shape)
            stack = PlaneStack(ETA.ravel())
            pose = place_on_terrain(
                vehicle, flat_q, stack, np.zeros((flat_q.shape[0], 2)), TH.ravel(), contact_model
            )
            m_s, r, r_to = batch_criteria(
                vehicle, flat_q, pose.position, pose.rotation, stack, contact_model,
                stability_method, forces,
            )  # fmt: skip
            margin[k] = m_s.reshape(TH.shape)
            rho[k] = r.reshape(TH.shape)
            if traction:
                rho_to[k] = r_to.reshape(TH.shape)
            work[k] = limit_margin(vehicle, q)
        elif name == "suboptimal":
            p = np.broadcast_to(suboptimal_vector(vehicle), TH.shape + (3 + vehicle.n_legs,))
            P = p.reshape(-1, p.shape[-1])
            eta = ETA.ravel()
            normal = np.stack([np.sin(eta), np.zeros_like(eta), np.cos(eta)], -1)
            if isinstance(vehicle, HylosClosedForm):
                ik = hylos_plane_ik(
                    vehicle, P, normal, np.zeros_like(eta), np.zeros((eta.size, 2)), TH.ravel(),
                    contact_model,
                )  # fmt: skip
                q, pos, R = ik.q, ik.position, ik.rotation
                exists = np.all(ik.reachable, axis=-1)
                lumped = ~exists
                if np.any(lumped):  # telescopic, massless legs beyond the two-link reach
                    m_l, r_l, r_l_to = lumped_criteria(
                        vehicle, ik.center[lumped], pos[lumped], R[lumped], eta[lumped],
                        contact_model, stability_method, forces,
                    )  # fmt: skip
                    lumped_margin = np.full(eta.shape, -np.inf)
                    lumped_rho = np.full(eta.shape, np.inf)
                    lumped_margin[lumped], lumped_rho[lumped] = m_l, r_l
                    lumped_rho_to = np.full(eta.shape, np.inf)
                    if traction:
                        lumped_rho_to[lumped] = r_l_to
            elif joint_space_needed(vehicle, contact_model):  # the most level reachable ones
                q, pos, R, exists = level_grid(vehicle, eta, TH.ravel(), contact_model)
                lumped = np.zeros_like(exists)
            else:
                q, pos, R, res, _ = newton_inverse(
                    vehicle, P, PlaneStack(eta), np.zeros((eta.size, 2)), TH.ravel(),
                    contact_model,
                )  # fmt: skip
                exists = res < 1e-9
                lumped = np.zeros_like(exists)
            # the criteria of the postures that exist (wheels on the ground), -inf / inf elsewhere
            m_s = np.full(eta.shape, -np.inf)
            r = np.full(eta.shape, np.inf)
            r_to = np.full(eta.shape, np.inf)
            if np.any(exists):
                m_s[exists], r[exists], r_to_e = batch_criteria(
                    vehicle, q[exists], pos[exists], R[exists], PlaneStack(eta[exists]),
                    contact_model, stability_method, forces,
                )  # fmt: skip
                if traction:
                    r_to[exists] = r_to_e
            if np.any(lumped):
                m_s = np.where(lumped, lumped_margin, m_s)
                r = np.where(lumped, lumped_rho, r)
                r_to = np.where(lumped, lumped_rho_to, r_to)
            margin[k] = m_s.reshape(TH.shape)
            rho[k] = r.reshape(TH.shape)
            if traction:
                rho_to[k] = r_to.reshape(TH.shape)
            beyond[k] = lumped.reshape(TH.shape)
            work[k] = np.where(exists, limit_margin(vehicle, q), -np.inf).reshape(TH.shape)
        else:
            opts = dict(optimizer_options or {})
            opts.setdefault("bounds", default_posture_bounds(vehicle))
            opts.setdefault("clearance", default_clearance(vehicle))
            opts.setdefault("tolerance", MAP_TOLERANCE)
            opts.update(contact_model=contact_model, stability_method=angle_method)
            warm_multistart = opts.pop("multistart", MAP_WARM_MULTISTART)
            done = [0]

            def counted(n: int = 1, done: list = done, name: str = name) -> None:
                done[0] += n
                if progress is not None:
                    progress(name, done[0], n_c * n_eta)

            extra_criteria = traction or angle_method != stability_method

            def at_optimum(res: OptimalPosture, slope: float) -> tuple[float, float]:
                """The asked margin and traction-optimal rho_max at an optimum (Phi used the
                force-angle theta_i and Eq. 13's forces)."""
                m_s, _, r_to = batch_criteria(
                    vehicle, res.q, res.pose.position, res.pose.rotation, slope_terrain(slope),
                    contact_model, stability_method, forces,
                )  # fmt: skip
                return float(m_s), float(r_to) if traction else math.nan

            def keep(j: int, chain, k: int = k) -> None:
                margin[k, j], rho[k, j], work[k, j] = chain.margin, chain.rho_max, chain.workspace
                computed[k, j] = chain.solved
                if traction:
                    rho_to[k, j] = chain.rho_traction

            heading_chains(
                vehicle, slopes, headings[comp], float(mu), opts, workers=workers,
                on_heading=keep, warm_multistart=warm_multistart, stop_early=stop_early,
                on_point=counted, criteria=at_optimum if extra_criteria else None,
            )  # fmt: skip
        times[name] = time.perf_counter() - t0
        if progress is not None and name != "optimal":
            progress(name, 1, 1)
        if on_posture_done is not None:
            on_posture_done(name, assemble(k + 1))
    return assemble(len(postures))


class _CallableSlopeMapModule(_types.ModuleType):
    """This module is both the module (``from hylos.posture.slope_map import SlopeMap``) and,
    called, :func:`slope_map`: so that ``from hylos.posture import slope_map;
    slope_map(vehicle)`` does what it reads."""

    def __call__(self, *args, **kwargs):
        return slope_map(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableSlopeMapModule
