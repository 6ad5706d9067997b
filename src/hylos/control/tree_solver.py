"""The controller's front-end to the compiled kernels of tree vehicles (``control/jit_tree``).

:class:`TreeInverseVelocity` holds a vehicle's kinematic tree (:mod:`hylos.model.kinematic_tree`)
and role masks, and returns what the reference functions return: the measurement (chain,
normals, contacts) and :class:`~hylos.control.inverse_velocity.InverseVelocity`, or None where
the kernels decline (the controller then runs the reference).
"""

from __future__ import annotations

import numpy as np

from hylos.control.jit_tree import OK, compiled_tree_kernels


class TreeInverseVelocity:
    """:func:`~hylos.control.inverse_velocity.posture_inverse_velocity` for one vehicle on the
    compiled kernel; :meth:`solve` returns None where the reference must decide.

    Build it with :meth:`for_vehicle` (None when the vehicle is not a tree of hinges and
    slides, :func:`~hylos.model.kinematic_tree.kinematic_tree`, or nothing is compiled). The
    inputs are trusted (the controller checks them).
    """

    def __init__(self, vehicle, tree: tuple, kernels) -> None:
        from hylos.model.vehicle import POSTURE, STEERING, WHEEL

        self.vehicle = vehicle
        self.tree = tuple(np.ascontiguousarray(a) for a in tree)
        self.kernel, self.measure_kernel = kernels
        posture = vehicle.role_mask(POSTURE)
        steer = vehicle.role_mask(STEERING)
        self.posture = np.ascontiguousarray(posture, dtype=np.bool_)
        self.active = np.ascontiguousarray(posture | vehicle.role_mask(WHEEL), dtype=np.bool_)
        self.steer_slot = np.ascontiguousarray(np.argmax(steer, axis=-1), dtype=np.int64)
        self.has_steer = np.ascontiguousarray(steer.any(axis=-1), dtype=np.bool_)
        nominal = vehicle.chain(vehicle.q_nominal)
        self.slide = np.ascontiguousarray(nominal.joint_is_slide, dtype=np.bool_)
        self.subtree_mass, self.mass = nominal.subtree_mass, nominal.mass
        self.rw = np.ascontiguousarray(vehicle.wheel_radius, dtype=float)

    @classmethod
    def for_vehicle(cls, vehicle) -> TreeInverseVelocity | None:
        from hylos.model.kinematic_tree import kinematic_tree

        tree = kinematic_tree(vehicle)
        if tree is None:
            return None
        kernels = compiled_tree_kernels()
        return None if kernels is None else cls(vehicle, tree, kernels)

    def solve(
        self, q, pdot, v_t, pitch, roll, normals, *, normal_rate=None, lateral_rate=None,
        zg_model="exact",
        singular="damped", contact_drift=True, cond_max, damping=1e-3, iterations=4, tol,
    ):  # fmt: skip
        """The reference's :class:`InverseVelocity` (same shapes: q (..., n, k) with at most
        one batch axis; ``lateral_rate`` (..., n) as the reference's), or None (module
        docstring)."""
        from hylos.control.inverse_velocity import InverseVelocity
        from hylos.kinetostatics.contact import ContactGeometry

        v = self.vehicle
        n, k = v.n_legs, v.n_joints
        q = np.asarray(q, dtype=float)
        if q.ndim not in (2, 3):
            return None
        batch = q.shape[:-2]
        B = 1 if not batch else batch[0]

        def rows(x, per_run):
            a = np.asarray(x, dtype=float)
            return np.ascontiguousarray(np.broadcast_to(a, batch + per_run).reshape((B,) + per_run))

        try:
            args = (
                rows(q, (n, k)), rows(pdot, (3 + n,)), rows(v_t, (3,)), rows(pitch, ()),
                rows(roll, ()), rows(normals, (n, 3)),
                rows(np.zeros(n) if normal_rate is None else normal_rate, (n,)),
                rows(np.zeros(n) if lateral_rate is None else lateral_rate, (n,)),
                lateral_rate is not None,
            )  # fmt: skip
        except ValueError:
            return None  # shapes the reference judges
        out = (
            np.empty((B, n, k)), np.empty((B, n, k)), np.empty((B, 6)), np.empty((B, n)),
            np.empty((B, n, 3)), np.empty((B, n, 3, 3)), np.empty(B * n).reshape(B, n),
            np.empty((B, n), dtype=np.bool_), np.empty((B, n)), np.empty((B, n, 3, k)),
            np.empty((B, n, 3, 7)), np.empty((B, n, k, 7)), np.empty((B, n, k)),
        )  # fmt: skip
        status = self.kernel(
            *args, *self.tree, self.active, self.posture, self.steer_slot, self.has_steer,
            self.slide, self.rw, zg_model != "paper", bool(contact_drift), singular == "raise",
            int(iterations), float(tol), float(cond_max), float(damping), *out,
        )  # fmt: skip
        if status != OK:
            return None
        qdot, qn, v_p, xdot, r, frame, cond, damped, resid, J, L, M, N = (
            o.reshape(batch + o.shape[1:]) for o in out
        )
        legs = np.arange(n)
        contact = ContactGeometry(
            point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(r.shape[:-1])
        )
        return InverseVelocity(
            qdot=qdot,
            steering=qn[..., legs, self.steer_slot],
            q=qn,
            v_p=v_p,
            xdot=xdot,
            contact=contact,
            condition=cond,
            damped=damped,
            eq19_residual=resid,
            J_star=J,
            L_star=L,
            M=M,
            normal_rate=np.zeros(batch + (n,))
            if normal_rate is None
            else np.broadcast_to(np.asarray(normal_rate, dtype=float), batch + (n,)).copy(),
            N=N,
        )

    def measure(self, q, known=None):
        """(ChainGeometry at q, unit normals (..., n, 3), ContactGeometry) as the controller's
        reference (``vehicle.chain``, :func:`~hylos.control.ground_plane.average_plane_normal`
        or the normalised ``known`` normals, ``platform_contacts``), or None (module
        docstring). q (..., n, k) with at most one batch axis, trusted."""
        from hylos.kinetostatics.contact import ContactGeometry
        from hylos.model.vehicle import ChainGeometry

        v = self.vehicle
        n, k = v.n_legs, v.n_joints
        q = np.asarray(q, dtype=float)
        if q.ndim not in (2, 3):
            return None
        batch = q.shape[:-2]
        B = 1 if not batch else batch[0]
        qb = np.ascontiguousarray(q.reshape(B, n, k))
        if known is None:
            kb = np.zeros((B, n, 3))
        else:
            kb = np.asarray(known, dtype=float)
            if kb.shape != batch + (n, 3):
                return None
            kb = np.ascontiguousarray(kb.reshape(B, n, 3))
        out = (
            np.empty((B, n, 3)), np.empty((B, n, 3)), np.empty((B, n, 3, 3)),
            np.empty((B, n, k, 3)), np.empty((B, n, k, 3)), np.empty((B, n, k, 3)),
            np.empty((B, 3)), np.empty((B, n, 3)), np.empty((B, n, 3)), np.empty((B, n, 3, 3)),
        )  # fmt: skip
        status = self.measure_kernel(qb, kb, known is not None, *self.tree, self.rw, *out)
        if status != OK:
            return None
        center, sigma, rot, axis, anchor, sub_com, com, normals, r, frame = (
            o.reshape(batch + o.shape[1:]) for o in out
        )
        chain = ChainGeometry(
            wheel_center=center,
            wheel_axis=sigma,
            wheel_rotation=rot,
            joint_axis=axis,
            joint_anchor=anchor,
            joint_is_slide=self.slide,
            subtree_com=sub_com,
            subtree_mass=self.subtree_mass,
            com=com,
            mass=self.mass,
        )
        contact = ContactGeometry(
            point_world=r, frame_world=frame, r=r, frame=frame, gap=np.zeros(r.shape[:-1])
        )
        return chain, normals, contact
