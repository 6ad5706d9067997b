"""The optimal posture in joint space, for vehicles whose posture map has rank < dim p.

The optimiser of :mod:`hylos.posture.optimal` searches the posture vector p = (phi, psi, z_g,
x_i) of Eq. (15) and maps it to a configuration by the inverse posture model. That needs every
p near the optimum to be realisable: the legs must set each wheelbase and, with the body's
height and attitude, keep every wheel on the ground. A vehicle with fewer posture joints than
that (four legs of one pitch hip each: 4 joints + z, roll, pitch = 7 variables, 4 contacts, 3
free; or wheels fixed to the body) realises only a lower-dimensional manifold of p-space: every
finite-difference step off it is unreachable, the solver cannot move, and the nominal came back
"converged".

:func:`posture_rank` detects the class: at the nominal configuration on flat ground, the rank
of the realisable directions of p, d p / d v restricted to the tangent space of the contact
constraints (v = the posture joints and the body's z, roll, pitch; p's components that the
inverse model leaves free, the wheelbases of legs without fore-aft freedom, not counted). When
it is less than the number of p's components the legs choose, :func:`joint_space_optimum`
solves argmin Phi (Eq. 12, forces by Eq. 13) over v instead, with the same inequality rows as
:class:`~hylos.posture.optimal_problem.PostureProblem` (posture joints within their limits
moved inwards by joint_margin, hip clearance, theta_i > 0, f_n > 0, the other joints'
clearance) and one equality per wheel: its exact disk-terrain contact gap is 0 (the contact
model of the rest of the code). SLSQP (scipy) from the rigid nominal placed on the terrain and
from the most level configuration (:mod:`hylos.posture.joint_space_level`); the answer is
projected back on the contacts (Gauss-Newton, 1e-12 m), and reported CONVERGED only at an
admissible KKT point of this problem (reduced on the contacts' tangent space). Its p is
computed from the answer's contacts (Eq. 15).

Yaw and (x, y) stay fixed, as in p-space. Gradients: central finite differences (all
perturbed configurations of one gradient in one batched evaluation).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from hylos.errors import HylosError
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.vehicle import POSTURE, STEERING, Vehicle
from hylos.posture.fast_chain import posture_chain
from hylos.posture.newton import fore_aft_freedom
from hylos.posture.optimal_problem import (
    LOG_OFFSET,
    PostureProblem,
    _vehicle_data,
    set_workspace_rows,
)
from hylos.posture.optimal_result import OptimizationStatus
from hylos.posture.stationarity import kkt_residual
from hylos.posture.vector import posture_from_contacts, posture_names
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

#: a singular value of the realisable directions counts below this share of the largest
RANK_TOLERANCE = 1e-6
#: [m] largest contact gap of an answer (after the projection on the contacts)
CONTACT_TOLERANCE = 1e-9
#: SLSQP works on v / SCALE (measured on two such vehicles, 8 slopes: 0.3 and 1 reach the same
#: optima; 0.02, the p-space solver's SLSQP_SCALE, stops at its first tiny step where Phi is flat)
SCALE = 0.3
#: [rad, m] the step of the starts beside the nominal along the contacts' tangent space
TANGENT_STEP = 0.05
#: answers remembered per vehicle for warm starts (:func:`joint_space_optimum`'s x0)
WARM_MEMORY = 8
#: [rad, m] largest |p - x0| of a remembered answer used as a warm start
WARM_DISTANCE = 0.2
#: largest constraint violation of an admissible answer [rad, m or share of the weight]
FEASIBILITY = 1e-6


def null_space(A: np.ndarray) -> np.ndarray:
    """An orthonormal basis (m, m - rank) of the null space of A (k, m) (SVD; rank: singular
    values above RANK_TOLERANCE x the largest)."""
    _, s, vt = np.linalg.svd(np.asarray(A, dtype=float))
    rank = int(np.sum(s > RANK_TOLERANCE * max(float(s[0]) if s.size else 0.0, 1e-300)))
    return vt[rank:].T.copy()


def flat_nominal(vehicle: Vehicle, contact_model: str = "exact"):
    """(q (n, k), Pose): the nominal joints placed on flat ground at the origin, yaw 0 (None
    where they cannot touch it with every wheel)."""
    from hylos.posture.placement import place_on_terrain

    try:
        pose = place_on_terrain(
            vehicle, vehicle.q_nominal, PlaneTerrain(), contact_model=contact_model
        )
    except HylosError:
        return None
    return np.array(vehicle.q_nominal, dtype=float), pose


def posture_rank(vehicle: Vehicle, contact_model: str = "exact") -> tuple[int, int]:
    """(rank of the realisable directions of p at the nominal, number of p's components the
    legs choose: 3 + the legs with fore-aft freedom); module docstring. Cached per vehicle
    and nominal joints; (m, m) where the nominal does not stand on flat ground."""
    cache = vehicle.__dict__.setdefault("_joint_space_rank", {})
    hit = cache.get(contact_model)
    if hit is not None and hit[0] is vehicle.q_nominal:
        return hit[1]
    tracked = fore_aft_freedom(vehicle)
    chosen = 3 + int(tracked.sum())
    base = flat_nominal(vehicle, contact_model)
    result = (chosen, chosen)
    if base is not None and vehicle.role_mask(POSTURE).any():
        try:
            result = (_realisable_rank(vehicle, base, tracked, contact_model), chosen)
        except (HylosError, np.linalg.LinAlgError, ValueError):
            pass  # no rank at the nominal: the p-space solver, as before
    cache[contact_model] = (vehicle.q_nominal, result)
    return result


def _realisable_rank(vehicle: Vehicle, base, tracked: np.ndarray, contact_model: str) -> int:
    """The rank of d p / d v (p's chosen components) on the contacts' tangent space at the
    configuration ``base`` (q, Pose) on flat ground (central differences)."""
    prob = JointSpaceProblem.bare(vehicle, PlaneTerrain(), contact_model)
    V = prob.difference_postures(prob.variables(*base))
    t = prob.contact_terms(V)
    _, hjac = prob.differences(np.zeros(V.shape[0]), t["h"])
    keep = np.concatenate([[True, True, True], tracked])
    _, pjac = prob.differences(np.zeros(V.shape[0]), t["p"][:, keep])
    Z = null_space(hjac)
    s = np.linalg.svd(pjac @ Z, compute_uv=False) if Z.size else np.zeros(0)
    return int(np.sum(s > RANK_TOLERANCE * max(float(s[0]) if s.size else 0.0, 1e-12)))


def joint_space_needed(vehicle: Vehicle, contact_model: str = "exact") -> bool:
    """True when the realisable postures at the nominal are fewer dimensions than the p
    components the legs choose (:func:`posture_rank`): optimise in joint space."""
    rank, chosen = posture_rank(vehicle, contact_model)
    return rank < chosen


class JointSpaceProblem(PostureProblem):
    """Phi, g >= 0 and the contact gaps h = 0 over v = (posture joints, z, roll, pitch)
    (module docstring), batched; the rows of g are PostureProblem's (its :meth:`terms`)."""

    def __init__(
        self, vehicle, terrain, xy, yaw, k_s, k_rho, contact_model, stability_method,
        lump_mass, clearance, joint_margin, p_bounds=None,
    ) -> None:  # fmt: skip
        # PostureProblem's attributes without its p-space machinery (kernels, Newton warm start)
        self.vehicle = vehicle
        self.clearance = clearance
        self.joint_margin = joint_margin.hinge
        static = _vehicle_data(vehicle, joint_margin)
        self.hips = static["hips"]
        self.terrain = terrain
        self.xy = np.asarray(xy, dtype=float)
        self.yaw = float(yaw)
        self.k_s, self.k_rho = k_s, k_rho
        self.contact_model = contact_model
        self.stability_method = stability_method
        self.lump_mass = lump_mass
        self.closed = False
        set_workspace_rows(self, vehicle, static)
        self.evaluations = 0
        self.forward_differences = False
        self.exact_gradients = False
        self._kernel_prm = None
        self._tree = None
        self.n_joints = int(self.free.sum())
        q0 = np.array(vehicle.q_nominal, dtype=float)
        q0[vehicle.role_mask(STEERING)] = 0.0  # zero steering, as the inverse posture model
        self._q_base = q0
        #: the box on p (lower, upper) as rows p - lower >= 0, upper - p >= 0 (finite entries),
        #: the last rows of g (optimal_posture's ``bounds``: e.g. the controller's max tilt)
        self.p_lo = self.p_hi = None
        self.n_pbound = 0
        if p_bounds is not None:
            self.p_lo, self.p_hi = (np.asarray(b, dtype=float) for b in p_bounds)
            self.n_pbound = int(np.isfinite(self.p_lo).sum() + np.isfinite(self.p_hi).sum())

    @classmethod
    def bare(cls, vehicle: Vehicle, terrain: Terrain, contact_model: str) -> JointSpaceProblem:
        """A problem for geometry alone (contacts and p; unit weights, no clearance)."""
        from hylos.posture.units import JointMargin

        return cls(
            vehicle, terrain, (0.0, 0.0), 0.0, 1.0, 1.0, contact_model, "force-angle", False,
            -np.inf, JointMargin(),
        )  # fmt: skip

    def variables(self, q: np.ndarray, pose) -> np.ndarray:
        """v = (posture joints, z, roll, pitch) of a configuration q (n, k) at a Pose."""
        z, roll, pitch = float(pose.position[2]), float(pose.roll), float(pose.pitch)
        return np.concatenate([np.asarray(q, dtype=float)[self.free], [z, roll, pitch]])

    def configurations(self, V: np.ndarray):
        """v (B, m) -> q (B, n, k), position (B, 3), R (B, 3, 3), ok (B,) (all True)."""
        V = np.asarray(V, dtype=float)
        batch = V.shape[:-1]
        q = np.array(np.broadcast_to(self._q_base, batch + self._q_base.shape))
        q[..., self.free] = V[..., : self.n_joints]
        nj = self.n_joints
        pos = np.concatenate([np.broadcast_to(self.xy, batch + (2,)), V[..., nj : nj + 1]], axis=-1)
        R = platform_to_world(np.full(batch, self.yaw), V[..., nj + 2], V[..., nj + 1])
        return q, pos, R, np.ones(batch, dtype=bool)

    def contact_terms(self, V: np.ndarray) -> dict:
        """The contacts of v (B, m): gaps h (B, n) [m] and the posture vector p (B, 3 + n)
        of Eq. (15) they make."""
        q, pos, R, _ = self.configurations(V)
        chain = posture_chain(self.vehicle)(q)
        contact = contact_geometry(
            pos, R, chain, self.vehicle.wheel_radius, self.terrain, self.contact_model
        )
        nj = self.n_joints
        p = posture_from_contacts(V[..., nj + 1], V[..., nj + 2], contact)
        return {"h": contact.gap, "p": p}

    def terms(self, V: np.ndarray) -> dict:
        """PostureProblem's values and rows at v (B, m), the box rows on p appended to g, and
        the contacts' gaps h and posture p (:meth:`contact_terms`)."""
        t = super().terms(V)
        c = self.contact_terms(V)
        t.update(h=c["h"], p=c["p"])
        if self.n_pbound:
            lo, hi = self.p_lo, self.p_hi
            rows = [(c["p"] - lo)[..., np.isfinite(lo)], (hi - c["p"])[..., np.isfinite(hi)]]
            t["g"] = np.concatenate([t["g"], *rows], axis=-1)
        return t

    def constraint_names(self) -> tuple[str, ...]:
        """Names of the entries of g (PostureProblem's, then the box on p)."""
        names = super().constraint_names()
        if not self.n_pbound:
            return names
        labels = posture_names(tuple(self.vehicle.leg_names))
        lo = [f"{n} >= {b:.4g}" for n, b in zip(labels, self.p_lo, strict=True) if np.isfinite(b)]
        hi = [f"{n} <= {b:.4g}" for n, b in zip(labels, self.p_hi, strict=True) if np.isfinite(b)]
        return names + tuple(lo + hi)

    def with_gradient(self, v: np.ndarray) -> dict:
        """Values at v and their central-difference Jacobians (one batch of 2 m + 1)."""
        V = self.difference_postures(np.asarray(v, dtype=float))
        t = self.terms(V)
        c = t
        phi = t["phi_ext"]
        grad, gjac = self.differences(phi, t["g"])
        _, hjac = self.differences(phi, c["h"])
        return {
            "phi": float(t["phi"][0]), "phi_ext": float(phi[0]), "grad": grad,
            "log_phi": math.log(float(phi[0]) + LOG_OFFSET),
            "log_grad": grad / (float(phi[0]) + LOG_OFFSET),
            "g": t["g"][0], "gjac": gjac, "h": c["h"][0], "hjac": hjac, "p": c["p"][0],
            "q": t["q"][0], "pos": t["pos"][0], "ev": t["ev"],
        }  # fmt: skip

    def on_contacts(self, v: np.ndarray, iterations: int = 20) -> np.ndarray | None:
        """v moved onto the contact manifold (h = 0): Gauss-Newton minimum-norm steps; None
        where it does not converge to :data:`CONTACT_TOLERANCE`."""
        v = np.array(v, dtype=float)
        for _ in range(iterations):
            V = self.difference_postures(v)
            h = self.contact_terms(V)["h"]
            if np.max(np.abs(h[0])) < 1e-12:
                return v
            _, hjac = self.differences(np.zeros(V.shape[0]), h)
            v = v - np.linalg.lstsq(hjac, h[0], rcond=None)[0]
        h = self.contact_terms(v[None])["h"][0]
        return v if np.max(np.abs(h)) < CONTACT_TOLERANCE else None

    def reduced_kkt(self, r: dict) -> float:
        """The KKT residual (:func:`~hylos.posture.stationarity.kkt_residual`) on the tangent
        space of the contacts: Z^t grad log Phi against Z^t of the active rows' gradients."""
        Z = null_space(r["hjac"])
        if Z.size == 0:
            return 0.0
        k = Z.shape[1]
        inf = np.full(k, np.inf)
        return kkt_residual(Z.T @ r["log_grad"], r["g"], r["gjac"] @ Z, np.zeros(k), -inf, inf)


def solve_joint_space(prob: JointSpaceProblem, start: np.ndarray, max_iterations, tolerance):
    """scipy SLSQP on log(Phi_ext) with g >= 0 and h = 0 from ``start`` (scaled v).
    Returns (v, scipy status, message, iterations)."""
    from scipy.optimize import minimize  # (lazy: the kinematic runs never need scipy.optimize)

    cache: dict = {}

    def at(y):
        key = y.tobytes()
        if key not in cache:
            if len(cache) > 32:
                cache.clear()
            cache[key] = prob.with_gradient(y * SCALE)
        return cache[key]

    res = minimize(
        lambda y: at(y)["log_phi"],
        start / SCALE,
        jac=lambda y: at(y)["log_grad"] * SCALE,
        method="SLSQP",
        constraints=[
            {"type": "ineq", "fun": lambda y: at(y)["g"], "jac": lambda y: at(y)["gjac"] * SCALE},
            {"type": "eq", "fun": lambda y: at(y)["h"], "jac": lambda y: at(y)["hjac"] * SCALE},
        ],
        options={"maxiter": max_iterations, "ftol": tolerance},
    )
    return np.asarray(res.x, dtype=float) * SCALE, int(res.status), str(res.message), int(res.nit)


def nominal_start(prob: JointSpaceProblem) -> np.ndarray | None:
    """v of the rigid nominal placed on the terrain (None where it cannot touch it)."""
    from hylos.posture.placement import place_on_terrain

    try:
        pose = place_on_terrain(
            prob.vehicle, prob._q_base, prob.terrain, prob.xy, prob.yaw, prob.contact_model
        )
    except HylosError:
        return None
    return prob.variables(prob._q_base, pose)


def joint_space_starts(prob: JointSpaceProblem, nominal: np.ndarray | None):
    """The starts [(label, v)]: the rigid nominal placed on the terrain (``nominal``,
    :func:`nominal_start`), the configurations :data:`TANGENT_STEP` from it along each free
    direction of the contacts (both ways) and the most level configuration
    (:func:`hylos.posture.joint_space_level.level_configuration`), where they exist."""
    from hylos.posture.joint_space_level import level_configuration

    starts = []
    if nominal is not None:
        starts.append(("nominal", nominal))
        # a symmetric nominal can be a stationary point that is no minimum (mixed6 at 25/90):
        # starts a step away along each direction the contacts leave free
        for k, t in enumerate(null_space(prob.with_gradient(nominal)["hjac"]).T):
            for sign in (1.0, -1.0):
                v = prob.on_contacts(nominal + sign * TANGENT_STEP * t)
                if v is not None:
                    starts.append((f"nominal {'+-'[sign < 0]}t{k + 1}", v))
    level = level_configuration(prob)
    if level is not None:
        starts.append(("level", level))
    return starts


def _solved(prob, label: str, v0: np.ndarray, max_iterations: int, tolerance: float, runs) -> None:
    """Append the start v0 and SLSQP's answer from it (on the contacts) to ``runs``
    [(label, v, record, scipy status or None, message, iterations, KKT residual)]."""
    runs.append((label, v0, prob.with_gradient(v0), None, "start", 0, np.inf))
    v, status, message, iters = solve_joint_space(prob, v0, max_iterations, tolerance)
    v = prob.on_contacts(v) if np.all(np.isfinite(v)) else None
    if v is not None:
        r = prob.with_gradient(v)
        runs.append((f"{label} (solved)", v, r, status, message, iters, prob.reduced_kkt(r)))


def _warm_start(prob, x0) -> np.ndarray | None:
    """The configuration of the remembered answer (:data:`WARM_MEMORY`, same yaw) whose p is
    nearest x0 (within :data:`WARM_DISTANCE`), moved onto this terrain's contacts; or None."""
    memo = prob.vehicle.__dict__.get("_joint_space_answers", [])
    x0 = np.asarray(x0, dtype=float)
    near = [
        (float(np.max(np.abs(p - x0))), v)
        for yaw, p, v in memo
        if abs(yaw - prob.yaw) < 1e-12 and p.shape == x0.shape
    ]
    if not near:
        return None
    d, v = min(near, key=lambda item: item[0])
    return prob.on_contacts(v) if d < WARM_DISTANCE else None


def _remember(prob, result) -> None:
    """Keep the answer's (yaw, p, v) for warm starts (the last WARM_MEMORY)."""
    if not result.admissible:
        return
    memo = prob.vehicle.__dict__.setdefault("_joint_space_answers", [])
    memo.append((prob.yaw, np.array(result.p), prob.variables(result.q, result.pose)))
    del memo[:-WARM_MEMORY]


def warm_hint(vehicle: Vehicle, x0, lo, hi, lo_list, hi_list, names) -> np.ndarray:
    """x0 checked as optimal_posture checks it, except that a finite x0 of the right shape is
    clipped into the box: a joint-space answer's p (from its contacts) meets its box only to
    FEASIBILITY, and x0 is only a hint here (:func:`_warm_start`)."""
    from hylos.posture.optimal_inputs import checked_start

    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (len(names),) and np.all(np.isfinite(arr)):
        return np.clip(arr, lo, hi)
    return checked_start(vehicle, x0, lo_list, hi_list, names)


def _noted(result, method: str):
    """The result, its message saying that SLSQP ran where "cg" was asked."""
    if method != "cg":
        return result
    note = "method cg has no joint-space form (contact equalities): SLSQP was used; "
    return dataclasses.replace(result, message=note + result.message)


def joint_space_optimum(
    vehicle: Vehicle,
    terrain: Terrain,
    yaw: float,
    *,
    xy,
    friction: float,
    k_s: float,
    k_rho: float,
    max_iterations: int,
    tolerance: float,
    contact_model: str,
    stability_method: str,
    lump_mass: bool,
    clearance: float,
    joint_margin,
    time_budget: float | None = None,
    x0=None,
    multistart: bool | None = None,
    method: str = "slsqp",
    bounds=None,
):
    """argmin Phi in joint space (module docstring), as an
    :class:`~hylos.posture.optimal_result.OptimalPosture` (inputs checked by the caller,
    :func:`hylos.posture.optimal.optimal_posture`).

    ``x0`` (a p, e.g. the previous slope's optimum in a slope map): where it is (near) the p
    of a remembered answer at this yaw, that answer's configuration, moved onto the contacts,
    is the first start; its run is returned alone when it converges admissible and
    stationary no worse than the nominal (unless ``multistart`` is True), else every start
    runs. ``bounds``: a box (lower, upper) on p, rows of g (the answer's p is within it to
    :data:`FEASIBILITY`). ``time_budget`` [s]: no further start once spent (the first always
    runs). ``method`` "cg" (the paper's unconstrained CG) has no form with the contact
    equalities: SLSQP runs, and the message says so."""
    from hylos.posture.joint_space_result import joint_space_result

    t0 = time.perf_counter()
    prob = JointSpaceProblem(
        vehicle, terrain, xy, yaw, k_s, k_rho, contact_model, stability_method, lump_mass,
        clearance, joint_margin, bounds,
    )  # fmt: skip
    runs: list = []
    warm = None if x0 is None else _warm_start(prob, x0)
    key = None
    if warm is not None and multistart is not True and terrain.planar:
        # the same warm solve asked again (a slope map's check from the previous optimum
        # meets the remembered configuration its extrapolated solve started from)
        key = (
            terrain.normal(prob.xy).tobytes(), float(terrain.height(prob.xy)),
            prob.xy.tobytes(), prob.yaw, warm.tobytes(), k_s, k_rho, clearance,
            joint_margin.hinge, joint_margin.slide, contact_model, stability_method,
            lump_mass, tolerance, None if bounds is None else np.asarray(bounds).tobytes(),
        )  # fmt: skip
        last = vehicle.__dict__.get("_joint_space_last")
        if last is not None and last[0] == key:
            return _noted(last[1], method)
    nominal = nominal_start(prob)
    if warm is not None and multistart is not True and nominal is not None:
        _solved(prob, "x0 (remembered configuration)", warm, max_iterations, tolerance, runs)
        r = prob.with_gradient(nominal)
        runs.append(("nominal", nominal, r, None, "start", 0, np.inf))
        result = joint_space_result(prob, runs, friction, t0)
        if result.converged and result.phi <= r["phi"]:
            _remember(prob, result)
            if key is not None:
                vehicle.__dict__["_joint_space_last"] = (key, result)
            return _noted(result, method)
        runs = runs[:-1]
    elif warm is not None:
        _solved(prob, "x0 (remembered configuration)", warm, max_iterations, tolerance, runs)
    starts = joint_space_starts(prob, nominal)
    spent = 0
    for label, v0 in starts:
        if runs and time_budget is not None and time.perf_counter() - t0 > time_budget:
            break
        _solved(prob, label, v0, max_iterations, tolerance, runs)
        spent += 1
    result = joint_space_result(prob, runs, friction, t0)
    if spent < len(starts):  # as optimal_posture's anytime solve: said, not CONVERGED
        result = dataclasses.replace(
            result, status=OptimizationStatus.TIME_BUDGET,
            message=f"time budget {1e3 * float(time_budget):.3g} ms spent after {spent} of "
            f"{len(starts)} starts: returned the best posture evaluated; {result.message}",
        )  # fmt: skip
    _remember(prob, result)
    return _noted(result, method)


__all__ = [
    "JointSpaceProblem", "joint_space_needed", "joint_space_optimum", "posture_rank",
    "solve_joint_space",
]  # fmt: skip
