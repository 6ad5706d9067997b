"""The forward kinematics the posture solvers need, compiled where the vehicle allows it.

The inverse posture model (:func:`hylos.posture.inverse.newton_inverse`) and the optimiser's
criteria (:func:`hylos.posture.optimal.criteria_terms`) evaluate the legs' chain hundreds of
times per solve. :meth:`MujocoVehicle.chain` asks MuJoCo once per configuration from Python
(about 0.1 ms each, plus the copies); for a vehicle whose legs are a tree of hinges and slides
(:func:`hylos.model.kinematic_tree.kinematic_tree`) the compiled tree recursion of the kinematic
engine gives the same numbers (to rounding, tested 1e-12) for a whole batch in one call.

:func:`posture_chain` returns a function q (..., n_legs, n_joints) -> chain with the fields
those solvers read: ``wheel_center``, ``wheel_axis``, ``joint_axis``, ``joint_anchor``,
``joint_is_slide``, ``com``, ``mass`` (platform frame, [m], [kg]). It is the vehicle's own
:meth:`~hylos.model.vehicle.Vehicle.chain` for any other vehicle (Hylos' closed form is already
NumPy), or when numba is missing or ``HYLOS_JIT=0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hylos.model.vehicle import Vehicle


@dataclass(frozen=True)
class PostureChain:
    """The part of :class:`~hylos.model.vehicle.ChainGeometry` the posture solvers use
    (same shapes and frames; no wheel rotations or subtree centres of mass)."""

    wheel_center: np.ndarray
    wheel_axis: np.ndarray
    joint_axis: np.ndarray
    joint_anchor: np.ndarray
    joint_is_slide: np.ndarray
    com: np.ndarray
    mass: float


def _compiled_tree_chain(vehicle: Vehicle) -> Callable | None:
    """The batched compiled chain of ``vehicle`` (module docstring), or None."""
    from hylos.model.kinematic_tree import kinematic_tree

    tree = kinematic_tree(vehicle)
    if tree is None:
        return None
    from hylos.sim.kinematic_jit import compiled_kernels

    kernels = compiled_kernels()
    if kernels is None:
        return None
    chain_batch = kernels["chain_batch"]
    n, k = vehicle.n_legs, vehicle.n_joints
    spec = (1, np.zeros((n, 5, 15)), np.zeros((n, 3)), 0.0, 0.0, *tree)
    slide = np.array(vehicle.chain(vehicle.q_nominal).joint_is_slide, dtype=bool)
    mass = float(tree[1][0, 16])

    def chain(q: np.ndarray) -> PostureChain:
        q = vehicle.check_q(q)
        batch = q.shape[:-2]
        flat = np.ascontiguousarray(q.reshape((-1, n, k)))
        b = flat.shape[0]
        center, sigma = np.empty((b, n, 3)), np.empty((b, n, 3))
        axis, anchor = np.empty((b, n, k, 3)), np.empty((b, n, k, 3))
        com = np.empty((b, 3))
        chain_batch(flat, spec, center, sigma, axis, anchor, com)
        return PostureChain(
            wheel_center=center.reshape(batch + (n, 3)),
            wheel_axis=sigma.reshape(batch + (n, 3)),
            joint_axis=axis.reshape(batch + (n, k, 3)),
            joint_anchor=anchor.reshape(batch + (n, k, 3)),
            joint_is_slide=slide,
            com=com.reshape(batch + (3,)),
            mass=mass,
        )

    return chain


def compiled_chain_spec(vehicle: Vehicle) -> tuple | None:
    """(chain_batch, chain, mass) for the compiled chain of ``vehicle``: the batch function
    ``chain_batch(q, chain, center, sigma, axis, anchor, com)`` of
    :mod:`hylos.sim.kinematic_jit`, its ``chain`` tuple (kind 0: Hylos' closed form, Eq. B-1,
    B-5; kind 1: the kinematic tree of :mod:`hylos.model.kinematic_tree`) and the total mass
    [kg]; None without numba (``HYLOS_JIT=0``) or for another vehicle. Built once per vehicle."""
    cached = vehicle.__dict__.get("_compiled_chain_spec")
    if cached is None:
        cached = (_chain_spec(vehicle),)
        vehicle.__dict__["_compiled_chain_spec"] = cached
    return cached[0]


def _chain_spec(vehicle: Vehicle) -> tuple | None:
    from hylos.model.hylos_closed_form import HylosClosedForm

    n = vehicle.n_legs
    if type(vehicle) is HylosClosedForm:
        from hylos.sim.kinematic_step import _HylosStepChain

        ch = _HylosStepChain(vehicle)
        no_int, no_float = np.zeros((0, 3), dtype=np.int64), np.zeros((0, 7))
        chain = (0, np.ascontiguousarray(ch.M), np.ascontiguousarray(ch.hinge, dtype=float))
        chain += (float(ch.leg_mass), float(ch.total), no_int, np.zeros((0, 17)), no_int)
        chain += (no_float, np.zeros((0, 2), dtype=np.int64))
        mass = float(ch.total)
    else:
        from hylos.model.kinematic_tree import kinematic_tree

        tree = kinematic_tree(vehicle)
        if tree is None:
            return None
        chain = (1, np.zeros((n, 5, 15)), np.zeros((n, 3)), 0.0, 0.0, *tree)
        mass = float(tree[1][0, 16])
    from hylos.sim.kinematic_jit import compiled_kernels

    kernels = compiled_kernels()
    if kernels is None:
        return None
    return kernels["chain_batch"], chain, mass


def posture_chain(vehicle: Vehicle) -> Callable:
    """q -> chain for the posture solvers (module docstring); built once per vehicle."""
    cached = vehicle.__dict__.get("_posture_chain")
    if cached is None:
        cached = _compiled_tree_chain(vehicle) or vehicle.chain
        vehicle.__dict__["_posture_chain"] = cached
    return cached


def nominal_chain(vehicle: Vehicle):
    """The vehicle's chain at its nominal configuration (computed once per vehicle)."""
    cached = vehicle.__dict__.get("_nominal_chain")
    if cached is None or cached[0] is not vehicle.q_nominal:  # recomputed if q_nominal was reset
        cached = (vehicle.q_nominal, vehicle.chain(vehicle.q_nominal))
        vehicle.__dict__["_nominal_chain"] = cached
    return cached[1]
