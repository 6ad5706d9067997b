"""The Newton inverse posture model on planes, compiled with numba (same algorithm, per element).

The readable reference is :func:`hylos.posture.newton._newton_solve` (damped least squares on
the inverse posture equations of Eq. 15, two stages, see
:func:`hylos.posture.newton.newton_inverse`);
:func:`hylos.posture.newton._newton_on_planes` calls it with every batch element on a plane
through the origin and the platform frame as world (R = I). This module runs that case for a
vehicle whose legs are a kinematic tree (:mod:`hylos.model.kinematic_tree`) one element at a
time in loops that numba compiles:

- the chain by :func:`~hylos.model.kinematic_tree.tree_chain_run` (the compiled chain of the
  kinematic engine), the disk contacts ``P = C - r_w u`` on the element's plane (paper slip 7;
  or the paper's point straight below the centre), the residual F (wheelbases x_i of the legs
  that choose theirs, gaps, mean contact height z_g) and the stage-1 tasks (nominal lateral
  wheel positions, joints near the nominal where redundant);
- the Jacobian from the joint screws (hinge ``a x (C - o)``, slide ``a``; the wheel axis
  ``a x sigma`` and the disk point's ``du``), the damped step ``-(J^t J + lambda I)^-1 J^t F``
  by Cholesky, the MAX_STEP trust region, the acceptance and lambda updates and every stopping
  rule of the reference.

Each element stops on its own (the reference's loop runs until all are done, with the done
ones standing still: the same iterates). One difference: where a trial step turns a wheel axis
along its normal the reference rejects that step for the whole batch, this kernel for that
element only. :func:`compiled_newton_on_planes` is the front-end (None where it does not apply:
no numba, ``HYLOS_JIT=0``, a vehicle without a kinematic tree); tested equal to the reference to
1e-9 (tests/test_newton_jit.py).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.model.kinematic_tree import tree_chain_run

#: any vehicle's chain, rebound to its compiled version by _compile.
_chain = tree_chain_run

#: element status: the posture equations hold to ``tolerance`` or the stages stopped.
OK = 0
#: element status: a wheel axis along its normal at a stage's start (the reference raises).
START_UNDEFINED = 1


def _contacts_on_plane(center, sigma, pos, nrm, rw, paper, point, u, wn) -> bool:
    """Disk contacts (paper slip 7) of every wheel on the plane through the origin of unit
    normal ``nrm`` (platform = world frame): ``point`` (n, 3) [m], the unit u (n, 3) and |w|
    (n,) of ``w = n - (n . sigma) sigma``; False where a wheel axis is along the normal (the
    reference raises SingularConfigurationError). The contact frame's t = sigma x n must exist
    too (|sigma x n| = |w| for a unit sigma)."""
    n0, n1, n2 = nrm[0], nrm[1], nrm[2]
    for i in range(center.shape[0]):
        s0, s1, s2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
        c0, c1, c2 = pos[0] + center[i, 0], pos[1] + center[i, 1], pos[2] + center[i, 2]
        d = n0 * s0 + n1 * s1 + n2 * s2
        w0, w1, w2 = n0 - d * s0, n1 - d * s1, n2 - d * s2
        norm = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
        if math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) < 1e-9:
            return False
        if paper:  # Appendix B-1: straight below the centre (platform z = world z here)
            point[i, 0], point[i, 1], point[i, 2] = c0, c1, c2 - rw[i]
        else:
            if norm < 1e-9:
                return False
            point[i, 0] = c0 - rw[i] * w0 / norm
            point[i, 1] = c1 - rw[i] * w1 / norm
            point[i, 2] = c2 - rw[i] * w2 / norm
        wn[i] = norm
        if norm > 0:
            u[i, 0], u[i, 1], u[i, 2] = w0 / norm, w1 / norm, w2 / norm
    return True


def _residual_run(
    q, pos, p, nrm, rw, paper, tracked, lateral, y_ref, redundant, free_leg, free_slot, q_ref,
    with_tasks, tree, X, Rw, acc, center, sigma, axis, anchor, com, point, u, wn, F,
) -> bool:  # fmt: skip
    """The chain at q, the contacts and F = (posture equations, tasks) into F; False where the
    contacts are undefined (reference: SingularConfigurationError)."""
    t_i, t_f, j_i, j_f, wheel = tree
    _chain(q, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com)
    if not _contacts_on_plane(center, sigma, pos, nrm, rw, paper, point, u, wn):
        return False
    n = center.shape[0]
    zsum = 0.0
    for i in range(n):
        r0, r2 = point[i, 0] - pos[0], point[i, 2] - pos[2]
        F[i] = r0 - p[3 + i] if tracked[i] else 0.0
        h = -(nrm[0] * point[i, 0] + nrm[1] * point[i, 1]) / nrm[2]
        F[n + i] = nrm[2] * (point[i, 2] - h)
        zsum += r2
    F[2 * n] = zsum / n - p[2]
    row = 2 * n + 1
    if with_tasks:
        for i in range(n):
            if lateral[i]:
                F[row] = 1.0 * (center[i, 1] - y_ref[i])  # LATERAL_WEIGHT
                row += 1
        if redundant:
            for c in range(free_leg.shape[0]):
                F[row] = 1e-3 * (q[free_leg[c], free_slot[c]] - q_ref[c])  # JOINT_WEIGHT
                row += 1
    return True


def _jacobian_run(
    nrm, rw, paper, tracked, lateral, redundant, free_leg, free_slot, slide, with_tasks,
    center, sigma, axis, anchor, u, wn, Jac,
):  # fmt: skip
    """d(F)/d(posture joints, G_z) from the joint screws into Jac (rows of F, n_free + 1)."""
    n = center.shape[0]
    nf = free_leg.shape[0]
    Jac[:, :] = 0.0
    n0, n1, n2 = nrm[0], nrm[1], nrm[2]
    lat_row = np.zeros(n, dtype=np.int64)
    row = 2 * n + 1
    for i in range(n):
        lat_row[i] = -1
        if with_tasks and lateral[i]:
            lat_row[i] = row
            row += 1
    for c in range(nf):
        i, j = free_leg[c], free_slot[c]
        a0, a1, a2 = axis[i, j, 0], axis[i, j, 1], axis[i, j, 2]
        if slide[i, j]:
            dc0, dc1, dc2 = a0, a1, a2
            ds0 = ds1 = ds2 = 0.0
        else:
            l0 = center[i, 0] - anchor[i, j, 0]
            l1 = center[i, 1] - anchor[i, j, 1]
            l2 = center[i, 2] - anchor[i, j, 2]
            dc0, dc1, dc2 = a1 * l2 - a2 * l1, a2 * l0 - a0 * l2, a0 * l1 - a1 * l0
            s0, s1, s2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
            ds0, ds1, ds2 = a1 * s2 - a2 * s1, a2 * s0 - a0 * s2, a0 * s1 - a1 * s0
        if paper:
            dp0, dp1, dp2 = dc0, dc1, dc2
        else:
            s0, s1, s2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
            ns = n0 * s0 + n1 * s1 + n2 * s2
            nds = n0 * ds0 + n1 * ds1 + n2 * ds2
            dw0 = -(nds * s0 + ns * ds0)
            dw1 = -(nds * s1 + ns * ds1)
            dw2 = -(nds * s2 + ns * ds2)
            k = dw0 * u[i, 0] + dw1 * u[i, 1] + dw2 * u[i, 2]
            du0 = (dw0 - k * u[i, 0]) / wn[i]
            du1 = (dw1 - k * u[i, 1]) / wn[i]
            du2 = (dw2 - k * u[i, 2]) / wn[i]
            dp0, dp1, dp2 = dc0 - rw[i] * du0, dc1 - rw[i] * du1, dc2 - rw[i] * du2
        if tracked[i]:
            Jac[i, c] = dp0
        Jac[n + i, c] = n0 * dp0 + n1 * dp1 + n2 * dp2
        Jac[2 * n, c] = dp2 / n
        if lat_row[i] >= 0:
            Jac[lat_row[i], c] = 1.0 * dc1  # LATERAL_WEIGHT
        if with_tasks and redundant:
            Jac[row + c, c] = 1e-3  # JOINT_WEIGHT
    for i in range(n):
        Jac[n + i, nf] = n2  # d gap / d G_z: the normal's world z (R = I)


def _damped_step(Jac, Fa, lam, A, g, step) -> bool:
    """step = -(J^t J + lam I)^-1 J^t F by Cholesky; False if not positive definite."""
    m = Jac.shape[1]
    rows = Jac.shape[0]
    for a in range(m):
        s = 0.0
        for r in range(rows):
            s += Jac[r, a] * Fa[r]
        g[a] = s
        for b in range(a + 1):
            s = 0.0
            for r in range(rows):
                s += Jac[r, a] * Jac[r, b]
            A[a, b] = s
        A[a, a] += lam
    for j in range(m):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not (d > 0.0 and math.isfinite(d)):
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(m):
        s = -g[i]
        for k in range(i):
            s -= A[i, k] * step[k]
        step[i] = s / A[i, i]
    for i in range(m - 1, -1, -1):
        s = step[i]
        for k in range(i + 1, m):
            s -= A[k, i] * step[k]
        step[i] = s / A[i, i]
    return True


def newton_planes_batch(
    p, normals, q, pos, rw, paper, tree, slide, steer, tracked, lateral, y_ref, redundant,
    tasks, free_leg, free_slot, q_ref, tolerance, max_iterations, F_out, iterations, status,
):  # fmt: skip
    """The two stages of the reference for B elements on their planes (module docstring):
    q (B, n, k) and pos (B, 3) are the starts, updated in place; F_out (B, 2n + 1) the posture
    equations at the answer; iterations (B,) each element's count; status (B,) :data:`OK`, or
    :data:`START_UNDEFINED` where the contacts at a stage's start are undefined (the reference
    raises there: the caller runs it)."""
    n, k = q.shape[1], q.shape[2]
    nb = tree[0].shape[0]
    nf = free_leg.shape[0]
    n_rows = 2 * n + 1
    n_task = n_rows
    for i in range(n):
        if lateral[i]:
            n_task += 1
    if redundant:
        n_task += nf
    X, Rw, acc = np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3))
    center, sigma, com = np.empty((n, 3)), np.empty((n, 3)), np.empty(3)
    axis, anchor = np.empty((n, k, 3)), np.empty((n, k, 3))
    point, u, wn = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    Fa, Fn = np.empty(n_task), np.empty(n_task)
    Jac = np.empty((n_task, nf + 1))
    A, g, step = np.empty((nf + 1, nf + 1)), np.empty(nf + 1), np.empty(nf + 1)
    qn, pn = np.empty((n, k)), np.empty(3)
    for b in range(q.shape[0]):
        qb, pb = q[b], pos[b]
        for i in range(n):
            for j in range(k):
                if steer[i, j]:
                    qb[i, j] = 0.0
        count = 0
        status[b] = OK
        for stage in range(2):
            with_tasks = stage == 0
            if with_tasks and not tasks:
                continue
            rows = n_task if with_tasks else n_rows
            Fs, Fns, Js = Fa[:rows], Fn[:rows], Jac[:rows]
            ok = _residual_run(
                qb, pb, p[b], normals[b], rw, paper, tracked, lateral, y_ref, redundant,
                free_leg, free_slot, q_ref, with_tasks, tree, X, Rw, acc, center, sigma, axis,
                anchor, com, point, u, wn, Fs,
            )  # fmt: skip
            if not ok:
                status[b] = START_UNDEFINED
                break
            cost = 0.0
            for r in range(rows):
                cost += Fs[r] * Fs[r]
            lam = 1e-6
            budget = min(max_iterations, 15) if with_tasks else max_iterations
            for _ in range(budget):
                worst = 0.0
                for r in range(rows):
                    worst = max(worst, abs(Fs[r]))
                if worst < tolerance:
                    break
                count += 1
                _jacobian_run(
                    normals[b], rw, paper, tracked, lateral, redundant, free_leg, free_slot,
                    slide, with_tasks, center, sigma, axis, anchor, u, wn, Js,
                )  # fmt: skip
                if not _damped_step(Js, Fs, lam, A, g, step):
                    break  # the reference's solve would give NaN: the element stands still
                big = 0.0
                for c in range(nf + 1):
                    big = max(big, abs(step[c]))
                scale = min(1.0, 0.3 / max(big, 1e-300))  # MAX_STEP
                if with_tasks and big * scale < 1e-12:  # STAGE1_STEP
                    break
                for i in range(n):
                    for j in range(k):
                        qn[i, j] = qb[i, j]
                for c in range(nf):
                    qn[free_leg[c], free_slot[c]] = qb[free_leg[c], free_slot[c]] + step[c] * scale
                pn[0], pn[1], pn[2] = pb[0], pb[1], pb[2] + step[nf] * scale
                ok = _residual_run(
                    qn, pn, p[b], normals[b], rw, paper, tracked, lateral, y_ref, redundant,
                    free_leg, free_slot, q_ref, with_tasks, tree, X, Rw, acc, center, sigma,
                    axis, anchor, com, point, u, wn, Fns,
                )  # fmt: skip
                if not ok:  # a trial step turned a wheel axis vertical
                    lam = lam * 10.0
                    _residual_run(
                        qb, pb, p[b], normals[b], rw, paper, tracked, lateral, y_ref, redundant,
                        free_leg, free_slot, q_ref, with_tasks, tree, X, Rw, acc, center,
                        sigma, axis, anchor, com, point, u, wn, Fs,
                    )  # fmt: skip
                    continue
                cost_new = 0.0
                for r in range(rows):
                    cost_new += Fns[r] * Fns[r]
                better = cost_new < cost
                done = False
                if better and cost - cost_new <= 1e-10 * cost:  # STAGE1_RELATIVE_GAIN
                    done = True
                if not better and lam > 1e8:
                    done = True
                lam = max(lam * 0.1, 1e-14) if better else lam * 10.0
                if better:
                    for i in range(n):
                        for j in range(k):
                            qb[i, j] = qn[i, j]
                    pb[0], pb[1], pb[2] = pn[0], pn[1], pn[2]
                    for r in range(rows):
                        Fs[r] = Fns[r]
                    cost = cost_new
                else:  # the chain and contacts of the kept iterate, for the next Jacobian
                    _residual_run(
                        qb, pb, p[b], normals[b], rw, paper, tracked, lateral, y_ref, redundant,
                        free_leg, free_slot, q_ref, with_tasks, tree, X, Rw, acc, center,
                        sigma, axis, anchor, com, point, u, wn, Fs,
                    )  # fmt: skip
                if done:
                    break
        if status[b] != OK:
            continue
        # the posture equations alone at the answer
        _residual_run(
            qb, pb, p[b], normals[b], rw, paper, tracked, lateral, y_ref, redundant, free_leg,
            free_slot, q_ref, False, tree, X, Rw, acc, center, sigma, axis, anchor, com, point,
            u, wn, Fa[:n_rows],
        )  # fmt: skip
        for r in range(n_rows):
            F_out[b, r] = Fa[r]
        iterations[b] = count


def _compile():
    """The compiled :func:`newton_planes_batch`, or None (no numba, or HYLOS_JIT=0)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    g = globals()
    g["_chain"] = numba.njit(**NJIT_OPTIONS)(tree_chain_run)
    for name in ("_contacts_on_plane", "_residual_run", "_jacobian_run", "_damped_step"):
        g[name] = numba.njit(**NJIT_OPTIONS)(g[name])
    return numba.njit(**NJIT_OPTIONS)(newton_planes_batch)


_COMPILED: list = []


def compiled_newton_kernel():
    """The compiled kernel (compiled or loaded from the cache on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]


def _vehicle_constants(vehicle) -> tuple | None:
    """The vehicle's constant inputs of the kernel (tree, masks, references), or None."""
    cached = vehicle.__dict__.get("_newton_jit_constants")
    if cached is None:
        cached = (_build_constants(vehicle),)
        vehicle.__dict__["_newton_jit_constants"] = cached
    return cached[0]


def _build_constants(vehicle) -> tuple | None:
    from hylos.model.kinematic_tree import kinematic_tree
    from hylos.model.vehicle import POSTURE, STEERING
    from hylos.posture.fast_chain import nominal_chain
    from hylos.posture.newton import _lateral_freedom, fore_aft_freedom

    tree = kinematic_tree(vehicle)
    if tree is None:
        return None
    free = vehicle.role_mask(POSTURE)
    n = vehicle.n_legs
    lateral = _lateral_freedom(vehicle, free)
    fore_aft = fore_aft_freedom(vehicle)
    n_unknowns = int(free.sum()) + 1
    redundant = n_unknowns > n + 1 + int(fore_aft.sum()) + int(lateral.sum())
    tasks = bool(lateral.any() or redundant)
    legs, slots = np.nonzero(free)
    slide = np.ascontiguousarray(nominal_chain(vehicle).joint_is_slide, dtype=np.bool_)
    return (
        tree,
        slide,
        np.ascontiguousarray(vehicle.role_mask(STEERING), dtype=np.bool_),
        np.ascontiguousarray(fore_aft, dtype=np.bool_),
        np.ascontiguousarray(lateral, dtype=np.bool_),
        np.ascontiguousarray(nominal_chain(vehicle).wheel_center[:, 1], dtype=float),
        bool(redundant),
        tasks,
        legs.astype(np.int64),
        slots.astype(np.int64),
        np.ascontiguousarray(vehicle.q_nominal[free], dtype=float),
        np.ascontiguousarray(np.broadcast_to(vehicle.wheel_radius, (n,)), dtype=float),
    )


def compiled_newton_on_planes(
    vehicle, p, normals, position, contact_model, q0, tolerance, max_iterations
) -> tuple | None:
    """The reference ``_newton_solve(vehicle, p, I, planes(normals), position, contact_model,
    q0, tolerance, max_iterations)`` for B elements (p (B, m), unit normals (B, 3) of planes
    through the origin in the platform frame, position (B, 3), q0 (B, n, k)), compiled:
    (q, position, F (B, 2n + 1), iterations), or None where it does not apply."""
    if contact_model not in ("exact", "paper"):
        return None
    consts = _vehicle_constants(vehicle)
    if consts is None:
        return None
    kernel = compiled_newton_kernel()
    if kernel is None:
        return None
    tree, slide, steer, tracked, lateral, y_ref, redundant, tasks, fl, fs, q_ref, rw = consts
    B = p.shape[0]
    q = np.array(q0, dtype=float, order="C")
    pos = np.array(position, dtype=float, order="C")
    F = np.empty((B, 2 * vehicle.n_legs + 1))
    its = np.zeros(B, dtype=np.int64)
    status = np.zeros(B, dtype=np.int64)
    kernel(
        np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(normals, dtype=float), q, pos,
        rw, contact_model == "paper", tree, slide, steer, tracked, lateral, y_ref, redundant,
        tasks, fl, fs, q_ref, float(tolerance), int(max_iterations), F, its, status,
    )  # fmt: skip
    if np.any(status != OK):
        return None  # the reference raises the named error there
    return q, pos, F, int(its.max(initial=0))


def warm_up() -> None:
    """Compile (or load from the cache) the kernels of the generic vehicles' posture solvers:
    this Newton inverse, :mod:`hylos.kinetostatics.evaluation_jit` and the optimiser's
    pipeline of :mod:`hylos.posture.tree_problem`, by one tiny call each on the built-in
    quadruped (``hylos warmup``)."""
    from hylos.kinetostatics.evaluation_jit import compiled_criteria
    from hylos.model.registry import get_vehicle
    from hylos.posture.seeds import nominal_posture_vector
    from hylos.terrain.plane import PlaneTerrain

    v = get_vehicle("quadruped")
    q = np.array(v.q_nominal)[None]
    p = nominal_posture_vector(v)[None]
    position = np.array([[0.0, 0.0, -p[0, 2]]])
    compiled_newton_on_planes(v, p, np.array([[0.0, 0.0, 1.0]]), position, "exact", q, 1e-12, 2)
    compiled_criteria(v, q, position, np.eye(3)[None], PlaneTerrain(0.1), strict=False)
    from hylos.posture.optimal_problem import PostureProblem, default_clearance

    problem = PostureProblem(
        v, PlaneTerrain(0.1), np.zeros(2), 0.0, 1.0, 1.0, "exact", "force-angle", False,
        default_clearance(v),
    )  # fmt: skip
    if problem._tree is not None:
        problem._tree.values(p)
