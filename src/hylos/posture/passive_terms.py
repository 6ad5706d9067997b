"""The criteria of a vehicle with passive joints for the optimiser and the guard: evaluate()'s.

:func:`hylos.posture.optimal_problem.criteria_terms` is :func:`hylos.analysis.evaluate` without
the Jacobians and torques: Eq. (13) and the contacts' m_s. A vehicle with passive joints needs
the constrained statics (Eq. 9 with tau_passive = 0, which need the leg Jacobians) and m_s on
its effective support polygon (:mod:`hylos.criteria.passive_stability`, Eq. 10), so its terms
are evaluate()'s own.

The per-axis angles theta (..., K) have one slot per candidate effective contact (the axis that
starts there, :class:`~hylos.criteria.passive_stability.EffectiveMargin`); a slot that is no
vertex of the polygon holds :data:`PAD_ANGLE` instead of +inf, so that the optimiser's
constraints theta_i > 0 and its finite differences stay finite (its 1/theta^2 is ~1e-12). Where
no contact forces hold the passive joints at rest (the mechanism would move), the forces are
NaN, rho +inf, theta and m_s -pi and Phi +inf, the convention of a configuration whose contacts
cannot balance the weight.
"""

from __future__ import annotations

import numpy as np

from hylos.criteria.passive_stability import candidate_supports
from hylos.errors import SingularConfigurationError
from hylos.model.vehicle import Vehicle

#: [rad] the angle of a slot that is no vertex of the effective polygon (large, finite)
PAD_ANGLE = 1.0e6


def passive_rows(vehicle: Vehicle) -> int:
    """Number of zero-torque rows of the statics: one per independent passive motion."""
    T = vehicle.passive_basis[0]
    return int(T.shape[1]) if T is not None else len(vehicle.passive_groups)


def effective_axis_names(vehicle: Vehicle) -> tuple[str, ...]:
    """Names of theta's slots: the wheels of each candidate effective contact ("FL+FR")."""
    legs = vehicle.leg_names
    supports = candidate_supports(vehicle.n_legs, passive_rows(vehicle))
    return tuple("+".join(legs[i] for i in s) for s in supports)


def passive_criteria_terms(
    vehicle: Vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R_world_platform: np.ndarray,
    terrain,
    contact_model: str,
    stability_method: str,
    lump_mass: bool,
    k_s: float,
    k_rho: float,
):
    """:class:`~hylos.posture.optimal_problem.CriteriaTerms` of a batch (module docstring)."""
    from hylos.analysis import evaluate  # lazy: hylos.analysis imports hylos.posture
    from hylos.posture.optimal_problem import CriteriaTerms

    options = dict(
        contact_model=contact_model, stability_method=stability_method, lump_mass=lump_mass,
        k_s=k_s, k_rho=k_rho, allow_off_ground=True, allow_outside_limits=True,
    )  # fmt: skip
    q = np.asarray(q, dtype=float)
    batch = q.shape[:-2]
    K = len(effective_axis_names(vehicle))

    def terms(ev):
        theta = np.where(np.isinf(ev.effective.theta), PAD_ANGLE, ev.effective.theta)
        return ev.forces, ev.rho, theta, ev.margin, ev.phi

    try:
        forces, rho, theta, margin, phi = terms(
            evaluate(vehicle, q, position, R_world_platform, terrain, **options)
        )
    except SingularConfigurationError:  # some element has no equilibrium: each on its own
        n = vehicle.n_legs
        flat_q = q.reshape((-1,) + q.shape[-2:])
        flat_p = np.broadcast_to(position, batch + (3,)).reshape(-1, 3)
        flat_R = np.broadcast_to(R_world_platform, batch + (3, 3)).reshape(-1, 3, 3)
        B = flat_q.shape[0]
        forces, rho = np.full((B, n, 3), np.nan), np.full((B, n), np.inf)
        theta, margin, phi = np.full((B, K), -np.pi), np.full(B, -np.pi), np.full(B, np.inf)
        for b in range(B):
            try:
                ev = evaluate(vehicle, flat_q[b], flat_p[b], flat_R[b], terrain, **options)
            except SingularConfigurationError:
                continue
            forces[b], rho[b], theta[b], margin[b], phi[b] = terms(ev)
        forces, rho = forces.reshape(batch + (n, 3)), rho.reshape(batch + (n,))
        theta, margin, phi = theta.reshape(batch + (K,)), margin.reshape(batch), phi.reshape(batch)
    return CriteriaTerms(forces=forces, rho=rho, theta=theta, margin=margin, phi=phi)
