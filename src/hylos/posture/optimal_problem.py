"""Phi (Eq. 12), the constraints of the optimal posture and their finite-difference Jacobians.

:func:`criteria_terms` gives contacts, forces (Eq. 13) and criteria (Eq. 10-12) of a batch of
configurations; :class:`PostureProblem` maps posture vectors p (Eq. 15) through the inverse
model and evaluates Phi's finite extension and g(p) >= 0 (leg workspace, hip clearance,
theta_i, f_n, the other joints' clearance, the steering axes' tilt) for
:func:`hylos.posture.optimal.optimal_posture` (see its module docstring);
:func:`default_posture_bounds` and :func:`default_clearance` are its default box and hip
clearance (the other joints' rows: :func:`hylos.posture.ground_check.joint_clearances`; the
steering rows, on vehicles whose steering moves the contact only:
:func:`hylos.posture.steering_tilt.steering_rows_of`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hylos.criteria.objective import objective
from hylos.criteria.stability import stability_margin, tipover_angles
from hylos.criteria.traction import traction_ratios
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.evaluation_jit import compiled_criteria
from hylos.kinetostatics.statics import GRAVITY, applied_wrench
from hylos.kinetostatics.velocity import locomotion_matrices, stack_locomotion
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.vehicle import POSTURE, STEERING, Vehicle
from hylos.posture import phi_kernel as pk
from hylos.posture.fast_chain import posture_chain
from hylos.posture.ground_check import joint_clearances
from hylos.posture.inverse import (
    hylos_plane_ik,
    newton_inverse,
)
from hylos.posture.phi_kernel import kernel_parameters
from hylos.posture.seeds import nominal_posture_vector
from hylos.posture.steering_tilt import steering_rows_of
from hylos.posture.units import JointMargin, joint_is_slide, joint_value_text
from hylos.posture.vector import PITCH, ROLL, Z_G
from hylos.terrain.base import Terrain
from hylos.terrain.plane import PlaneTerrain

THETA_FLOOR = 1e-3  #: [rad] smallest tip-over angle the optimiser accepts (theta_i > 0)
LOAD_FLOOR = 1e-4  #: smallest normal load accepted, as a share of the weight (f_n > 0)
FD_STEP = 1e-6  #: finite-difference step on p [rad, m]
#: Newton iterations of the inverse model per stage in an evaluation of Phi: from the warm start
#: a reachable posture converges in < 10; an unreachable one (infeasible for the optimiser
#: anyway) would use the whole default budget of 50
NEWTON_ITERATIONS = 20
#: use the compiled exact-gradient kernel where it applies (False: finite differences
#: everywhere, the earlier path; the benchmarks compare both in one process)
EXACT_GRADIENTS = True
LOG_OFFSET = 1e-9  #: the solvers minimise log(Phi + LOG_OFFSET): same minimisers, Phi spans 1e0-1e5
#: the steering-tilt rows (hylos.posture.steering_tilt) where they apply (False: none, the
#: problem of session 12; the tests and benchmarks compare both)
STEER_TILT_ROWS = True


def _floor_inverse_square(x: np.ndarray, floor: float) -> np.ndarray:
    """1/x^2 for x >= floor, continued below by its 2nd-order Taylor polynomial (finite, C^2)."""
    d = x - floor
    taylor = 1 / floor**2 - 2 * d / floor**3 + 3 * d**2 / floor**4
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(x >= floor, 1.0 / np.maximum(x, floor) ** 2, taylor)


def _rotated(pos: np.ndarray, R: np.ndarray, a: np.ndarray) -> np.ndarray:
    """World points pos + R a (..., K, 3) of platform-frame points a ((K, 3) or (..., K, 3)),
    positions pos (..., 3), R_world_platform (..., 3, 3): each R a summed left to right, as the
    compiled kernel of :mod:`hylos.posture.tree_problem` does (the same bits there; einsum's
    order of sums depends on the shapes)."""
    R = R[..., None, :, :]
    return np.stack(
        [
            pos[..., None, c]
            + (R[..., c, 0] * a[..., 0] + R[..., c, 1] * a[..., 1] + R[..., c, 2] * a[..., 2])
            for c in range(3)
        ],
        axis=-1,
    )


def default_posture_bounds(vehicle: Vehicle, samples: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """A box on p that contains the leg workspace: |roll|, |pitch| <= 70 deg; z_g and each x_i
    within the range of the wheel's lowest point (centre -+ r_w) over a grid of ``samples`` values
    per posture joint spanning its limits (zero steering), widened by 2 r_w [m]. Computed once
    per vehicle, ``samples`` and joint limits (new arrays each call).
    """
    key = f"_default_posture_bounds_{samples}"
    hit = vehicle.__dict__.get(key)
    limits = (vehicle.q_nominal, vehicle.q_lower, vehicle.q_upper)
    if hit is None or any(a is not b for a, b in zip(hit[0], limits, strict=True)):
        hit = (limits, _default_posture_bounds(vehicle, samples))
        vehicle.__dict__[key] = hit
    return hit[1][0].copy(), hit[1][1].copy()


def _joint_grid(vehicle: Vehicle, samples: int) -> np.ndarray:
    """Configurations (S, n, k): ``samples`` values per posture joint spanning its limits (the
    same on every leg), zero steering, the other joints nominal."""
    free = vehicle.role_mask(POSTURE)
    k = int(free.sum(axis=1).max())
    if k == 0:
        return np.array(vehicle.q_nominal, dtype=float)[None]
    lo_q = np.where(np.isfinite(vehicle.q_lower), vehicle.q_lower, vehicle.q_nominal - np.pi)
    hi_q = np.where(np.isfinite(vehicle.q_upper), vehicle.q_upper, vehicle.q_nominal + np.pi)
    t = np.stack(np.meshgrid(*([np.linspace(0.0, 1.0, samples)] * k), indexing="ij"), -1)
    t = t.reshape(-1, k)
    q = np.broadcast_to(vehicle.q_nominal, (t.shape[0],) + free.shape).copy()
    q[..., vehicle.role_mask(STEERING)] = 0.0
    for leg in range(vehicle.n_legs):
        slots = np.nonzero(free[leg])[0]
        span = hi_q[leg, slots] - lo_q[leg, slots]
        q[:, leg, slots] = lo_q[leg, slots] + t[:, : len(slots)] * span
    return q


def _default_posture_bounds(vehicle: Vehicle, samples: int) -> tuple[np.ndarray, np.ndarray]:
    c = vehicle.chain(_joint_grid(vehicle, samples)).wheel_center  # (S, n, 3)
    rw = vehicle.wheel_radius
    pad = 2 * rw
    x_lo, x_hi = c[..., 0].min(0) - rw - pad, c[..., 0].max(0) + rw + pad
    z_lo = float(np.mean(c[..., 2].min(0) - rw - pad))
    z_hi = float(np.mean(c[..., 2].max(0) + rw + pad))
    tilt = math.radians(70.0)
    lo = np.concatenate([[-tilt, -tilt, z_lo], x_lo])
    hi = np.concatenate([[tilt, tilt, min(z_hi, -1e-3)], x_hi])
    return lo, hi


#: default hip clearance, as a share of the hips' height above flat ground in the nominal posture
CLEARANCE_SHARE = 0.4


def default_clearance(vehicle: Vehicle) -> float:
    """``CLEARANCE_SHARE`` x the nominal hip height above flat ground [m] (Hylos: 0.10 m).
    Computed once per vehicle and nominal joints (on-line solves ask it every tick)."""
    hit = vehicle.__dict__.get("_default_clearance")
    key = (vehicle.q_nominal, getattr(vehicle, "params", None))
    if hit is None or any(a is not b for a, b in zip(hit[0], key, strict=True)):
        p = nominal_posture_vector(vehicle)
        hips = vehicle.chain(vehicle.q_nominal).joint_anchor[:, 0, 2]
        hit = (key, CLEARANCE_SHARE * float(np.min(hips - p[Z_G])))
        vehicle.__dict__["_default_clearance"] = hit
    return hit[1]


@dataclass(frozen=True)
class CriteriaTerms:
    """The part of :class:`hylos.analysis.Evaluation` that Phi needs (batched)."""

    forces: np.ndarray
    rho: np.ndarray
    theta: np.ndarray
    margin: np.ndarray
    phi: np.ndarray


def criteria_terms(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R_world_platform: np.ndarray,
    terrain: Terrain,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    lump_mass: bool = False,
    k_s: float = 1.0,
    k_rho: float = 1.0,
) -> CriteriaTerms:
    """Contacts, forces (Eq. 13), criteria (Eq. 10-12): :func:`hylos.analysis.evaluate`
    without the leg Jacobians, joint torques and the conditioning check (the on-line path).

    Shapes as in :func:`~hylos.analysis.evaluate`; the tests check that both agree. Runs
    compiled where :func:`hylos.kinetostatics.evaluation_jit.compiled_criteria` applies (same
    numbers to 1e-9; where the contacts cannot balance the weight: NaN forces, Phi = inf).
    A vehicle with passive joints gets evaluate()'s own terms (its statics and effective
    support polygon, :mod:`hylos.posture.passive_terms`).
    """
    if vehicle.passive_groups:
        from hylos.posture.passive_terms import passive_criteria_terms

        return passive_criteria_terms(
            vehicle, q, position, R_world_platform, terrain, contact_model, stability_method,
            lump_mass, k_s, k_rho,
        )  # fmt: skip
    fast = compiled_criteria(
        vehicle, q, position, R_world_platform, terrain, contact_model, stability_method,
        lump_mass, k_s, k_rho, strict=False,
    )  # fmt: skip
    if fast is not None:
        return CriteriaTerms(fast.forces, fast.rho, fast.theta, fast.margin, fast.phi)
    chain = posture_chain(vehicle)(q)
    contact = contact_geometry(
        position, R_world_platform, chain, vehicle.wheel_radius, terrain, contact_model
    )
    L = stack_locomotion(locomotion_matrices(contact))
    com_p = np.zeros_like(chain.com) if lump_mass else chain.com
    w = applied_wrench(R_world_platform, com_p, chain.mass)
    Lt = np.swapaxes(L, -1, -2)
    x = np.linalg.solve(Lt @ L, w[..., None])  # f = L (L^t L)^-1 w_t, Eq. (13)
    forces = (L @ x)[..., 0].reshape(L.shape[:-2] + (-1, 3))
    rho = traction_ratios(forces)
    com_w = position + np.einsum("...ij,...j->...i", R_world_platform, com_p)
    f_w = np.einsum("...ij,...j->...i", R_world_platform, w[..., :3])
    theta = tipover_angles(
        contact.point_world, com_w, f_w, vehicle.support_cycle, None, stability_method
    )
    return CriteriaTerms(
        forces=forces,
        rho=rho,
        theta=theta,
        margin=stability_margin(theta),
        phi=objective(theta, rho, k_s, k_rho),
    )


def _vehicle_data(vehicle: Vehicle, margin: JointMargin) -> dict:
    """What PostureProblem needs of the vehicle alone (hips, the optimiser's joint limits and
    their names, the weight [N]), computed once per vehicle, joint margin and nominal joints."""
    key = (float(margin.hinge), float(margin.slide))
    cache = vehicle.__dict__.setdefault("_posture_problem_data", {})
    hit = cache.get(key)
    if hit is not None and hit[0] is vehicle.q_nominal:
        return hit[1]
    nominal = vehicle.chain(vehicle.q_nominal)
    free = vehicle.role_mask(POSTURE)
    # the optimiser's workspace: the posture-joint limits moved inwards by joint_margin
    inward = margin.per_joint(vehicle)[free]
    lo = vehicle.q_lower[free] + inward
    hi = vehicle.q_upper[free] - inward
    lo_mask, hi_mask = np.isfinite(lo), np.isfinite(hi)
    legs = np.nonzero(free)[0]
    slots = np.nonzero(free)[1]
    names = [vehicle.joint_names[i][j] for i, j in zip(legs, slots, strict=True)]
    slide = joint_is_slide(vehicle)[free]
    lo_names = [
        f"{n} >= {joint_value_text(v, s)}" for n, v, s in zip(names, lo, slide, strict=True)
    ]
    hi_names = [
        f"{n} <= {joint_value_text(v, s)}" for n, v, s in zip(names, hi, slide, strict=True)
    ]
    bound_names = tuple(
        [n for n, m in zip(lo_names, lo_mask, strict=True) if m]
        + [n for n, m in zip(hi_names, hi_mask, strict=True) if m]
    )
    for a in (lo, hi, lo_mask, hi_mask, free):
        a.setflags(write=False)
    data = {
        "hips": nominal.joint_anchor[:, 0, :], "free": free, "lo": lo, "hi": hi,
        "lo_mask": lo_mask, "hi_mask": hi_mask, "bound_names": bound_names,
        "weight": float(nominal.mass) * GRAVITY,
    }  # fmt: skip
    cache[key] = (vehicle.q_nominal, data)
    return data


def set_workspace_rows(problem, vehicle: Vehicle, static: dict) -> None:
    """The vehicle's rows of g on ``problem`` (PostureProblem and the joint-space problem):
    the posture joints' bounds (``static`` = :func:`_vehicle_data`), the weight [N] and load
    floor, and the other joints' clearance rows (the last rows of g, joint_clearances)."""
    problem.free = static["free"]
    problem.lo_mask, problem.hi_mask = static["lo_mask"], static["hi_mask"]
    problem.q_lo_all, problem.q_hi_all = static["lo"], static["hi"]
    problem.bound_names = static["bound_names"]
    problem.n_bounds = len(problem.bound_names)
    problem.weight = static["weight"]
    problem.load_floor = LOAD_FLOOR * problem.weight / vehicle.n_legs
    rows = joint_clearances(vehicle)
    problem.joint_legs, problem.joint_slots, problem.joint_clearance, problem.joint_names = rows


class PostureProblem:
    """Phi, the constraints and their finite-difference Jacobians, batched (internal)."""

    #: the steering-tilt rows (the last rows of g), or None (hylos.posture.steering_tilt)
    steer_rows = None

    def __init__(
        self,
        vehicle: Vehicle,
        terrain: Terrain,
        xy: np.ndarray,
        yaw: float,
        k_s: float,
        k_rho: float,
        contact_model: str,
        stability_method: str,
        lump_mass: bool,
        clearance: float,
        joint_margin: JointMargin | None = None,
        exact_gradients: bool = True,
        forward_differences: bool = False,
    ) -> None:
        self.vehicle = vehicle
        self.clearance = clearance
        margin = JointMargin() if joint_margin is None else joint_margin
        self.joint_margin = margin.hinge  # the Hylos knees (hinges) in the closed form
        static = _vehicle_data(vehicle, margin)
        #: the first joint anchor of each leg is fixed on the platform (platform coordinates)
        self.hips = static["hips"]
        self.terrain = terrain
        self.xy = xy
        self.yaw = yaw
        self.k_s, self.k_rho = k_s, k_rho
        self.contact_model = contact_model
        self.stability_method = stability_method
        self.lump_mass = lump_mass
        self.closed = isinstance(vehicle, HylosClosedForm) and isinstance(terrain, PlaneTerrain)
        self.normal = terrain.normal(xy)
        self.height = terrain.height(xy)
        set_workspace_rows(self, vehicle, static)
        if STEER_TILT_ROWS and not self.closed:
            self.steer_rows = steering_rows_of(vehicle, terrain, xy, yaw, contact_model)
        self.evaluations = 0
        self._q_warm: np.ndarray | None = None
        #: the finite differences' scheme: forward (m + 1 postures per gradient) where asked
        #: and the inverse is the Newton model, else central (2 m + 1); see optimal_posture
        self.forward_differences = bool(forward_differences) and not self.closed
        #: the compiled exact-gradient kernel's parameters (Hylos on a plane), else None
        prm = kernel_parameters(self) if exact_gradients and EXACT_GRADIENTS else None
        if prm is not None and not pk.kernel_ready():  # never wait for the compiler
            pk.compile_in_background()
            prm = None
        self._kernel_prm = prm
        self.exact_gradients = self._kernel_prm is not None
        #: a tree vehicle on a plane: the same values and finite differences in one compiled
        #: call (hylos.posture.tree_problem), else None
        self._tree = None
        if prm is None and not self.closed:
            from hylos.posture.tree_problem import tree_evaluator

            self._tree = tree_evaluator(self)
            if self._tree is not None and self.steer_rows is not None:
                self.steer_rows.append_to(self._tree, self)

    def constraint_names(self) -> tuple[str, ...]:
        """Names of the entries of g (the order of :meth:`terms`)."""
        legs, cycle = self.vehicle.leg_names, self.vehicle.support_cycle
        axes = [f"{legs[a]}-{legs[b]}" for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True)]
        if self.vehicle.passive_groups:  # theta per effective contact (posture.passive_terms)
            from hylos.posture.passive_terms import effective_axis_names

            axes = [f"{name} (effective support)" for name in effective_axis_names(self.vehicle)]
        return (
            self.bound_names
            + tuple(f"{leg} hip clearance >= {self.clearance:.3f} m" for leg in legs)
            + tuple(f"tip-over angle about {axis} > 0" for axis in axes)
            + tuple(f"{leg} normal force f_n > 0" for leg in legs)
            + self.joint_clearance_names()
            + (() if self.steer_rows is None else self.steer_rows.names)
        )

    def joint_clearance_names(self) -> tuple[str, ...]:
        """Names of the other joints' clearance rows (the last entries of g)."""
        return tuple(
            f"{name} ground clearance >= {c:.3f} m"
            for name, c in zip(self.joint_names, self.joint_clearance, strict=True)
        )

    def joint_heights(self, q: np.ndarray, pos: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Heights [m] of the clearance-checked joint anchors above the terrain (B, K) for
        configurations q (B, n, k), positions (B, 3), R_world_platform (B, 3, 3)."""
        if not self.joint_names:
            return np.zeros(q.shape[:-2] + (0,))
        q = np.where(np.isfinite(q), q, self.vehicle.q_nominal)  # not admissible anyway
        anchor = posture_chain(self.vehicle)(q).joint_anchor
        world = _rotated(pos, R, anchor[..., self.joint_legs, self.joint_slots, :])
        return world[..., 2] - self.terrain.height(world)

    def steering_tilt_rows(self, q: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The steering-tilt rows (B, s) (``steer_rows``; (B, 0) where there are none) of
        configurations q (B, n, k) at postures P (B, m): the tree path's too, from its q."""
        if self.steer_rows is None:
            return np.zeros(q.shape[:-2] + (0,))
        return self.steer_rows.rows_of(self.vehicle, q, P, self.yaw)

    def configurations(self, P: np.ndarray):
        """Inverse model for a batch (B, m) -> q, position, R, ok (B,)."""
        if self.closed:
            ik = hylos_plane_ik(
                self.vehicle, P, self.normal, self.height, self.xy, self.yaw, self.contact_model
            )
            return ik.q, ik.position, ik.rotation, ik.cos_knee
        q, pos, R, res, _ = newton_inverse(
            self.vehicle, P, self.terrain, self.xy, self.yaw, self.contact_model, self._q_warm,
            max_iterations=NEWTON_ITERATIONS,
        )  # fmt: skip
        ok = res < 1e-9
        within = ok & np.all(
            (q >= self.vehicle.q_lower) & (q <= self.vehicle.q_upper), axis=(-1, -2)
        )
        if np.any(within):  # a start on the nominal branch only (a straight leg is outside)
            self._q_warm = q[int(np.argmax(within))]
        return q, pos, R, ok

    def limit_margins(self, q: np.ndarray, extra) -> np.ndarray:
        """Signed distances to the posture-joint limits (>= 0 inside) [rad, first order].

        For Hylos the knee margins are taken on cos(beta) (smooth beyond the two-link reach,
        where the clipped beta would be flat) and scaled by 1/|sin(limit)| to be radians to
        first order.
        """
        qf = q[..., self.free]
        lo_m = qf - self.q_lo_all
        hi_m = self.q_hi_all - qf
        if self.closed:
            c = extra  # cos of the knee angle, (..., 4)
            prm = self.vehicle.params
            knee_neg = self.vehicle.q_nominal[0, 1] < 0
            b_lo = prm.beta_min + self.joint_margin
            b_hi = prm.beta_max - self.joint_margin
            s_lo, s_hi = abs(math.sin(b_lo)) or 1.0, abs(math.sin(b_hi)) or 1.0
            d_lo = (c - math.cos(b_lo)) / s_lo
            d_hi = (math.cos(b_hi) - c) / s_hi
            lo_m[..., 1::2] = d_lo if knee_neg else -d_lo
            hi_m[..., 1::2] = d_hi if knee_neg else -d_hi
        return np.concatenate([lo_m[..., self.lo_mask], hi_m[..., self.hi_mask]], axis=-1)

    def terms(self, P: np.ndarray) -> dict:
        """Batched values at postures P (B, m): phi (true), phi_ext, constraints g (B, n_g)."""
        self.evaluations += 1
        q, pos, R, extra = self.configurations(P)
        ok = np.ones(P.shape[:-1], dtype=bool) if self.closed else extra
        ev = criteria_terms(
            self.vehicle, q, pos, R, self.terrain, self.contact_model, self.stability_method,
            self.lump_mass, self.k_s, self.k_rho,
        )  # fmt: skip
        f = ev.forces
        fn = f[..., 2]
        tang2 = f[..., 0] ** 2 + f[..., 1] ** 2
        phi_ext = self.k_s * np.sum(_floor_inverse_square(ev.theta, THETA_FLOOR), -1)
        phi_ext = phi_ext + self.k_rho * np.sum(
            tang2 * _floor_inverse_square(fn, self.load_floor), -1
        )
        hips = _rotated(pos, R, self.hips)
        ground = hips[..., 2] - self.terrain.height(hips)
        g = np.concatenate(
            [
                self.limit_margins(q, extra),
                ground - self.clearance,
                ev.theta - THETA_FLOOR,
                (fn - self.load_floor) / self.weight,
                self.joint_heights(q, pos, R) - self.joint_clearance,
                self.steering_tilt_rows(q, P),
            ],
            axis=-1,
        )
        bad = ~ok | ~np.isfinite(phi_ext)
        phi_ext = np.where(bad, 1e12, phi_ext)
        g = np.where(bad[..., None], -1.0, g)
        return {
            "phi": ev.phi, "phi_ext": phi_ext, "g": g, "q": q, "pos": pos, "ev": ev, "ok": ok,
            "ground": ground,
        }  # fmt: skip

    def posture_terms(
        self, p: np.ndarray, values: np.ndarray | None = None, record: dict | None = None
    ) -> dict:
        """Configuration and criteria at one posture p (m,): q (n, k), pos (3,) [m], theta
        (n_axes,) [rad], rho (n,), forces (n, 3) [N, contact frames]; the kernel's where it
        applies (equal to :meth:`terms`' to rounding, tested), else :meth:`terms`'. ``values``:
        the kernel's outputs at p if already known (``kernel_record(...)["values"]``);
        ``record``: p's evaluation (:meth:`with_gradient`), whose configuration is then
        kept (the Newton inverse solved again from another warm start may land on another
        branch of a leg: the answer's q, criteria and constraints would not agree)."""
        if self._kernel_prm is None and record is not None and "q" in record:
            q, pos = np.asarray(record["q"], dtype=float), np.asarray(record["pos"], dtype=float)
            R = platform_to_world(self.yaw, float(p[PITCH]), float(p[ROLL]))
            ev = criteria_terms(
                self.vehicle, q[None], pos[None], R[None], self.terrain, self.contact_model,
                self.stability_method, self.lump_mass, self.k_s, self.k_rho,
            )  # fmt: skip
            return {
                "q": q, "pos": np.array(pos), "theta": ev.theta[0], "rho": ev.rho[0],
                "forces": ev.forces[0],
            }  # fmt: skip
        if self._kernel_prm is None:
            t = self.terms(np.asarray(p, dtype=float)[None])
            ev = t["ev"]
            return {
                "q": t["q"][0], "pos": np.array(t["pos"][0]), "theta": ev.theta[0],
                "rho": ev.rho[0], "forces": ev.forces[0],
            }  # fmt: skip
        if values is None:
            out = np.empty((1, pk.N_OUT))
            pk.compiled_values_batch()(
                np.array(p, dtype=float).reshape(1, -1), self._kernel_prm, out,
                np.empty(pk.N_OUT, dtype=complex),
            )  # fmt: skip
            values = out[0]
        v = values
        q = np.array(self.vehicle.q_nominal, dtype=float)
        q[:, 2] = 0.0  # zero steering, as hylos_plane_ik
        q[:, 0] = v[pk.Q0 : pk.Q0 + 8 : 2]
        q[:, 1] = v[pk.Q0 + 1 : pk.Q0 + 8 : 2]
        return {
            "q": q, "pos": v[pk.POS0 : pk.POS0 + 3].copy(),
            "theta": v[pk.THETA0 : pk.THETA0 + 4].copy(), "rho": v[pk.RHO0 : pk.RHO0 + 4].copy(),
            "forces": v[pk.FORCE0 : pk.FORCE0 + 12].reshape(4, 3).copy(),
        }  # fmt: skip

    def values(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi (B,), g (B, n_g)) at postures P (B, m), without derivatives: the compiled
        kernel where it applies (the same rounding for any BLAS thread count), else
        :meth:`terms`."""
        if self._tree is not None:
            self.evaluations += 1
            return self._tree.values(P)
        if self._kernel_prm is None:
            t = self.terms(P)
            return t["phi"], t["g"]
        self.evaluations += 1
        P = np.array(P, dtype=float, order="C").reshape(-1, pk.N_P)
        out = np.empty((P.shape[0], pk.N_OUT))
        pk.compiled_values_batch()(P, self._kernel_prm, out, np.empty(pk.N_OUT, dtype=complex))
        phi = np.where(np.isnan(out[:, pk.PHI]), np.inf, out[:, pk.PHI])
        g = np.where(np.isnan(out[:, pk.G0 : pk.G0 + pk.N_G]), -1.0, out[:, pk.G0 : pk.G0 + pk.N_G])
        return phi, g

    def with_gradient(self, p: np.ndarray) -> dict:
        """Values at p and their Jacobians: exact (compiled, :mod:`hylos.posture.phi_kernel`)
        for Hylos on a plane, else finite differences from one batch of postures
        (:meth:`difference_postures`)."""
        if self._kernel_prm is not None:
            return self._exact_gradient(p)
        if self._tree is not None:
            self.evaluations += 1
            return self._tree.with_gradient(p)
        t = self.terms(self.difference_postures(p))
        phi = t["phi_ext"]
        grad, gjac = self.differences(phi, t["g"])
        return {
            "phi": float(t["phi"][0]),
            "phi_ext": float(phi[0]),
            "grad": grad,
            "log_phi": math.log(float(phi[0]) + LOG_OFFSET),
            "log_grad": grad / (float(phi[0]) + LOG_OFFSET),
            "g": t["g"][0],
            "gjac": gjac,
            "q": t["q"][0],
            "pos": t["pos"][0],
            "ev": t["ev"],
            "ground": t["ground"][0],
        }

    def difference_postures(self, p: np.ndarray) -> np.ndarray:
        """p and p + h e_k (forward differences, m + 1 postures) or p, p + h e_k, p - h e_k
        (central, 2 m + 1), h = FD_STEP (``forward_differences``)."""
        E = FD_STEP * np.eye(p.shape[-1])
        steps = [p + E] if self.forward_differences else [p + E, p - E]
        return np.concatenate([p[None], *steps], axis=0)

    def differences(self, phi_ext: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(grad Phi_ext (m,), d g / d p (n_g, m)) from the values at
        :meth:`difference_postures`."""
        m = (phi_ext.shape[0] - 1) // (1 if self.forward_differences else 2)
        if self.forward_differences:
            grad = (phi_ext[1:] - phi_ext[0]) / FD_STEP
            return grad, (g[1:] - g[0]).T / FD_STEP
        grad = (phi_ext[1 : m + 1] - phi_ext[m + 1 :]) / (2 * FD_STEP)
        return grad, (g[1 : m + 1] - g[m + 1 :]).T / (2 * FD_STEP)

    def _exact_gradient(self, p: np.ndarray) -> dict:
        """:meth:`with_gradient` by the compiled kernel (values equal to the NumPy path's to
        rounding; the Jacobians exact, the same for any BLAS thread count)."""
        self.evaluations += 1
        values = np.empty(pk.N_OUT)
        jac = np.empty((pk.N_OUT, pk.N_P))
        ok = pk.compiled_jacobian()(
            np.array(p, dtype=float), self._kernel_prm, values, jac,
            np.empty(pk.N_OUT, dtype=complex),
        )  # fmt: skip
        if not ok:  # singular statics: not admissible, as the NumPy path marks it
            values[pk.PHI], values[pk.PHI_EXT] = np.inf, 1e12
            values[pk.G0 : pk.G0 + pk.N_G] = -1.0
            jac[:] = 0.0
        return kernel_record(values, jac)


def kernel_record(values: np.ndarray, jac: np.ndarray) -> dict:
    """:meth:`PostureProblem.with_gradient`'s dict from the kernel's values (N_OUT,) and
    Jacobian (N_OUT, 7) (:mod:`hylos.posture.phi_kernel`'s layout); copies."""
    phi_ext = float(values[pk.PHI_EXT])
    grad = jac[pk.PHI_EXT].copy()
    return {
        "phi": float(values[pk.PHI]),
        "phi_ext": phi_ext,
        "grad": grad,
        "log_phi": math.log(phi_ext + LOG_OFFSET),
        "log_grad": grad / (phi_ext + LOG_OFFSET),
        "g": values[pk.G0 : pk.G0 + pk.N_G].copy(),
        "gjac": jac[pk.G0 : pk.G0 + pk.N_G].copy(),
        "values": values.copy(),
    }
