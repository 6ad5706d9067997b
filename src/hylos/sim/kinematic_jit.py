"""The kinematic simulator's run loop for Hylos, compiled with numba (same equations).

:class:`hylos.sim.kinematic.KinematicSimulator` steps a batch of runs with NumPy calls on
(B, 4, 3) arrays; for one run those calls, not the arithmetic, set the cost (~0.5 ms per
100 Hz step). Here the same step is written per run: the leg chain (Eq. B-1, B-5), the disk
contacts on the true terrain (paper slip 7, two normal passes warm-started from the previous
step), the least-squares support correction of (z, pitch, roll) with the three-wheel
fallback, the rolling twist of Eq. (7) by least squares, the pose integration with the
Euler-rate map inverted (Eq. A-2) and the sensed loads of Eq. (13), following operation for
operation the NumPy methods ``_chain``, ``_contacts``, ``_support``, ``_twist``, ``_step`` and
``_sensed_loads``: one step agrees to ~3e-15, whole logs to ~1e-12 (rounding amplified by the
closed loop; the tests check 1e-9). :func:`run_full` runs the whole loop of ``run_batch``
with the controller's compiled tick inside; :func:`period_begin` / :func:`period_run` serve
ticks that the compiled controller declines; ``contacts_batch`` and ``support_batch`` also
serve the initial placement.

Terrains: planes, profiles (``two_slopes``) and heightfields (both interpolations, both
outside policies), by the compiled queries of :mod:`hylos.terrain.jit` (:func:`terrain_spec`);
the caller checks :func:`hylos.terrain.jit.raise_if_off` after each call (a step off a
heightfield whose policy is "raise" stops the period; the terrain's error is then raised).
Other terrains keep the NumPy path. ``HYLOS_JIT=0`` turns the compiled path off.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.model.kinematic_tree import tree_chain_run
from hylos.terrain.jit import (  # noqa: F401 - PLANE, PROFILE, terrain_spec: re-exported
    HEIGHTFIELD,
    PLANE,
    PROFILE,
    terrain_height,
    terrain_normal,
    terrain_spec,
)

#: the controller's compiled tick (hylos.control.jit.tick_kernel), bound by _compile.
_tick = None
#: the terrain queries (hylos.terrain.jit), rebound to their compiled versions by _compile.
_height = terrain_height
_normal = terrain_normal
#: any vehicle's chain (hylos.model.kinematic_tree), rebound to its compiled version by _compile.
_tree_chain_run = tree_chain_run


def _solve_sym3(A, b, out):
    """x with A x = b for a symmetric 3 x 3 A by the adjugate (``_solve_sym3``), LU where the
    determinant is not safely away from 0."""
    a00, a01, a02 = A[0, 0], A[0, 1], A[0, 2]
    a11, a12, a22 = A[1, 1], A[1, 2], A[2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = (a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) ** 1.5
    if not (math.isfinite(det) and math.isfinite(scale)):
        out[0] = out[1] = out[2] = np.nan  # a non-finite pose: the caller raises
        return
    if not abs(det) > 1e-10 * scale:
        x = np.linalg.solve(A, b)
        out[0], out[1], out[2] = x[0], x[1], x[2]
        return
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    inv = 1.0 / det
    out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv
    out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv


def _chain_run(q, bi, M, hinge, leg_mass, total, pts, center, sigma, axis, anchor, com):
    """The leg chain of run bi (``_HylosStepChain``: Eq. B-1, B-5; points linear in
    1, cos a, sin a, cos(a+b), sin(a+b))."""
    com[0] = com[1] = com[2] = 0.0
    for i in range(4):
        q0 = q[bi, i, 0]
        ab = q0 + q[bi, i, 1]
        basis = (1.0, math.cos(q0), math.sin(q0), math.cos(ab), math.sin(ab))
        pts[:] = 0.0
        for m in range(5):
            for c in range(15):
                pts[c] += basis[m] * M[i, m, c]
        cg, sg = math.cos(q[bi, i, 2]), math.sin(q[bi, i, 2])
        for c in range(3):
            center[i, c] = pts[6 + c]
            axis[i, 0, c] = hinge[i, c]
            axis[i, 1, c] = hinge[i, c]
            axis[i, 2, c] = pts[12 + c]
            anchor[i, 0, c] = pts[c]
            anchor[i, 1, c] = pts[3 + c]
            anchor[i, 2, c] = pts[6 + c]
            anchor[i, 3, c] = pts[6 + c]
            com[c] += leg_mass * pts[9 + c]
        sigma[i, 0] = -sg * pts[14]
        sigma[i, 1] = cg
        sigma[i, 2] = -sg * -pts[12]
        for c in range(3):
            axis[i, 3, c] = sigma[i, c]
    for c in range(3):
        com[c] /= total


def _contacts_run(
    pos,
    yaw,
    pitch,
    roll,
    bi,
    center,
    sigma,
    last_n,
    rw,
    paper_model,
    kind,
    tp,
    tk,
    tb,
    tdm,
    R,
    cw,
    sw,
    n,
    nn,
    point,
    gap,
    r,
):
    """Disk contacts of run bi on the terrain (``KinematicSimulator._contacts``, paper slip 7);
    R, point, n (world), gap and r (platform) out; last_n updated (exact model)."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    R[0, 0], R[0, 1], R[0, 2] = ct * cp, ct * sp * sr - st * cr, ct * sp * cr + st * sr
    R[1, 0], R[1, 1], R[1, 2] = st * cp, st * sp * sr + ct * cr, st * sp * cr - ct * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    for i in range(center.shape[0]):
        for a in range(3):
            cw[i, a] = pos[bi, a] + (
                center[i, 0] * R[a, 0] + center[i, 1] * R[a, 1] + center[i, 2] * R[a, 2]
            )
            sw[i, a] = sigma[i, 0] * R[a, 0] + sigma[i, 1] * R[a, 1] + sigma[i, 2] * R[a, 2]
        if paper_model:
            for a in range(3):
                point[i, a] = cw[i, a] - rw[i] * R[a, 2]
            _normal(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1], nn)
            n[i, 0], n[i, 1], n[i, 2] = nn[0], nn[1], nn[2]
        else:
            n[i, 0], n[i, 1], n[i, 2] = last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2]
            for p_ in range(2):
                d = n[i, 0] * sw[i, 0] + n[i, 1] * sw[i, 1] + n[i, 2] * sw[i, 2]
                u0 = n[i, 0] - d * sw[i, 0]
                u1 = n[i, 1] - d * sw[i, 1]
                u2 = n[i, 2] - d * sw[i, 2]
                un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
                point[i, 0] = cw[i, 0] - rw[i] * u0 / un
                point[i, 1] = cw[i, 1] - rw[i] * u1 / un
                point[i, 2] = cw[i, 2] - rw[i] * u2 / un
                if p_ == 0:
                    _normal(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1], nn)
                    n[i, 0], n[i, 1], n[i, 2] = nn[0], nn[1], nn[2]
            last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2] = n[i, 0], n[i, 1], n[i, 2]
        h = _height(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1])
        gap[i] = n[i, 2] * (point[i, 2] - h)
        d0, d1, d2 = (
            point[i, 0] - pos[bi, 0],
            point[i, 1] - pos[bi, 1],
            point[i, 2] - pos[bi, 2],
        )
        for c in range(3):
            r[i, c] = d0 * R[0, c] + d1 * R[1, c] + d2 * R[2, c]


def _support_run(
    pos,
    yaw,
    pitch,
    bi,
    point,
    n,
    gap,
    com,
    R,
    tol,
    Jg,
    JtJ,
    Jtg,
    delta,
    pred,
    dk,
    pred_k,
    in_c,
    om,
    kept,
):
    """Support correction of run bi (``KinematicSimulator._support``); delta, pred, in_c out."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cy, sy = ct, st
    ap0, ap1, ap2 = -sy, cy, 0.0
    ar0, ar1, ar2 = cy * cp, sy * cp, -sp
    nw = point.shape[0]
    for i in range(nw):
        r0 = point[i, 0] - pos[bi, 0]
        r1 = point[i, 1] - pos[bi, 1]
        r2 = point[i, 2] - pos[bi, 2]
        x0 = r1 * n[i, 2] - r2 * n[i, 1]  # rho x n
        x1 = r2 * n[i, 0] - r0 * n[i, 2]
        x2 = r0 * n[i, 1] - r1 * n[i, 0]
        Jg[i, 0] = n[i, 2]
        Jg[i, 1] = x0 * ap0 + x1 * ap1 + x2 * ap2
        Jg[i, 2] = x0 * ar0 + x1 * ar1 + x2 * ar2
    for a in range(3):
        Jtg[a] = 0.0
        for b_ in range(3):
            JtJ[a, b_] = 0.0
        for i in range(nw):
            Jtg[a] += Jg[i, a] * gap[i]
            for b_ in range(3):
                JtJ[a, b_] += Jg[i, a] * Jg[i, b_]
    _solve_sym3(JtJ, Jtg, delta)
    worst = 0.0
    for a in range(3):
        delta[a] = -delta[a]
    for i in range(nw):
        pred[i] = gap[i] + (Jg[i, 0] * delta[0] + Jg[i, 1] * delta[1] + Jg[i, 2] * delta[2])
        in_c[i] = 1.0
        worst = max(worst, abs(pred[i]))
    if worst > tol and nw >= 4:
        # support k drops wheel k; four wheels: keep the valid tripod whose COM vertical is
        # most inside, more wheels: the valid support with the lowest centre of mass
        cx = pos[bi, 0] + (com[0] * R[0, 0] + com[1] * R[0, 1] + com[2] * R[0, 2])
        cyw = pos[bi, 1] + (com[0] * R[1, 0] + com[1] * R[1, 1] + com[2] * R[1, 2])
        c0, c1 = cx - pos[bi, 0], cyw - pos[bi, 1]
        jc1 = ap0 * c1 - ap1 * c0  # (a_pitch x c)_z, (a_roll x c)_z: the COM height's rates
        jc2 = ar0 * c1 - ar1 * c0
        best = -1
        best_score = -np.inf if nw == 4 else np.inf
        for k in range(nw):
            for a in range(3):
                Jtg[a] = 0.0
                for b_ in range(3):
                    JtJ[a, b_] = 0.0
                for i in range(nw):
                    if i != k:
                        Jtg[a] += Jg[i, a] * gap[i]
                        for b_ in range(3):
                            JtJ[a, b_] += Jg[i, a] * Jg[i, b_]
            _solve_sym3(JtJ, Jtg, om)
            for a in range(3):
                dk[k, a] = -om[a]
            for i in range(nw):
                pred_k[k, i] = gap[i] + (
                    Jg[i, 0] * dk[k, 0] + Jg[i, 1] * dk[k, 1] + Jg[i, 2] * dk[k, 2]
                )
            valid = pred_k[k, k] >= -1e-7
            if nw != 4:  # lowest COM: np.argmin, the first minimum
                score = dk[k, 0] + dk[k, 1] * jc1 + dk[k, 2] * jc2 if valid else np.inf
                if best < 0 or score < best_score:
                    best, best_score = k, score
                continue
            # barycentric coordinates of the COM in the tripod (kept wheels in order)
            m = 0
            for j in range(4):
                if j != k:
                    kept[m] = j
                    m += 1
            ax_, ay_ = point[kept[0], 0], point[kept[0], 1]
            bx_, by_ = point[kept[1], 0], point[kept[1], 1]
            cx_, cy_ = point[kept[2], 0], point[kept[2], 1]
            area = (bx_ - ax_) * (cy_ - ay_) - (by_ - ay_) * (cx_ - ax_)
            if not abs(area) > 1e-12:
                area = 1e-12
            la = ((bx_ - cx) * (cy_ - cyw) - (by_ - cyw) * (cx_ - cx)) / area
            lb = ((cx_ - cx) * (ay_ - cyw) - (cy_ - cyw) * (ax_ - cx)) / area
            lc = 1.0 - la - lb
            score = min(la, min(lb, lc)) if valid else -np.inf
            if best < 0 or score > best_score:  # np.argmax: the first maximum
                best, best_score = k, score
        any_valid = False
        for k in range(nw):
            any_valid = any_valid or pred_k[k, k] >= -1e-7
        if any_valid:
            for a in range(3):
                delta[a] = dk[best, a]
            for i in range(nw):
                pred[i] = pred_k[best, i]
                in_c[i] = 0.0 if i == best else 1.0


def _step_run(
    q,
    pos,
    yaw,
    pitch,
    roll,
    bi,
    qdot_cmd,
    steer_cmd,
    dt,
    r,
    axis,
    anchor,
    in_c,
    delta,
    R,
    steer_rate,
    steer_slot,
    slide,
    q_lower,
    q_upper,
    qdot,
    u,
    K,
    rhs,
    om,
):
    """Applied joint rates, rolling twist (Eq. 7) and pose integration (Eq. A-2 inverted) of run
    bi (``KinematicSimulator._step``); False if the pose became non-finite."""
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    n, nj = q.shape[1], q.shape[2]
    for i in range(n):
        for j in range(nj):
            qdot[i, j] = qdot_cmd[bi, i, j]
        js = steer_slot[i]
        if js >= 0:  # the steering moves towards its command at its speed limit
            cur = q[bi, i, js]
            lim = steer_rate[i] * dt
            qdot[i, js] = min(max(steer_cmd[bi, i] - cur, -lim), lim) / dt
    for i in range(n):
        for c in range(3):
            u[i, c] = 0.0
        for j in range(nj):
            a0, a1, a2 = axis[i, j, 0], axis[i, j, 1], axis[i, j, 2]
            if slide[i, j]:  # a slide moves the contact along its axis
                u[i, 0] += qdot[i, j] * a0
                u[i, 1] += qdot[i, j] * a1
                u[i, 2] += qdot[i, j] * a2
                continue
            l0 = r[i, 0] - anchor[i, j, 0]
            l1 = r[i, 1] - anchor[i, j, 1]
            l2 = r[i, 2] - anchor[i, j, 2]
            u[i, 0] += qdot[i, j] * (a1 * l2 - a2 * l1)
            u[i, 1] += qdot[i, j] * (a2 * l0 - a0 * l2)
            u[i, 2] += qdot[i, j] * (a0 * l1 - a1 * l0)
    W = 0.0
    s0 = s1 = s2 = 0.0
    b10 = b11 = b12 = 0.0
    b20 = b21 = b22 = 0.0
    for a in range(3):
        for b_ in range(3):
            K[a, b_] = 0.0
    for i in range(n):
        w = in_c[i]
        W += w
        w0, w1, w2 = w * r[i, 0], w * r[i, 1], w * r[i, 2]
        s0 += w0
        s1 += w1
        s2 += w2
        for a in range(3):
            wa = w * r[i, a]
            for b_ in range(3):
                K[a, b_] -= wa * r[i, b_]  # -rr
        b10 -= w * u[i, 0]
        b11 -= w * u[i, 1]
        b12 -= w * u[i, 2]
        b20 -= w1 * u[i, 2] - w2 * u[i, 1]
        b21 -= w2 * u[i, 0] - w0 * u[i, 2]
        b22 -= w0 * u[i, 1] - w1 * u[i, 0]
    iW = 1.0 / W
    r2 = -(K[0, 0] + K[1, 1] + K[2, 2])
    sv = (s0, s1, s2)
    for a in range(3):
        for b_ in range(3):
            K[a, b_] = sv[a] * sv[b_] * iW + K[a, b_]
    diag = r2 - (s0 * s0 + s1 * s1 + s2 * s2) * iW
    for a in range(3):
        K[a, a] += diag
    rhs[0] = b20 - (s1 * b12 - s2 * b11) * iW
    rhs[1] = b21 - (s2 * b10 - s0 * b12) * iW
    rhs[2] = b22 - (s0 * b11 - s1 * b10) * iW
    _solve_sym3(K, rhs, om)
    v0 = (b10 + (s1 * om[2] - s2 * om[1])) * iW
    v1 = (b11 + (s2 * om[0] - s0 * om[2])) * iW
    v2 = (b12 + (s0 * om[1] - s1 * om[0])) * iW
    wx, wy, wz = om[0], om[1], om[2]
    yaw_rate = (sr * wy + cr * wz) / cp
    roll_rate = wx + sp * yaw_rate
    pitch_rate = cr * wy - sr * wz
    for a in range(3):
        pos[bi, a] += (R[a, 0] * v0 + R[a, 1] * v1 + R[a, 2] * v2) * dt
    pos[bi, 2] += delta[0]
    for i in range(n):
        for j in range(nj):
            x = q[bi, i, j] + qdot[i, j] * dt
            q[bi, i, j] = min(max(x, q_lower[i, j]), q_upper[i, j])
    yaw[bi] = yaw[bi] + yaw_rate * dt
    pitch[bi] = pitch[bi] + delta[1] + pitch_rate * dt
    roll[bi] = roll[bi] + delta[2] + roll_rate * dt
    if not (math.isfinite(pos[bi, 0]) and math.isfinite(pos[bi, 1]) and math.isfinite(pos[bi, 2])):
        return False
    return True


def _compile():
    """{name: compiled function} of this module's entry points, or None (no numba, or
    HYLOS_JIT=0)."""
    from hylos.control.jit import NJIT_OPTIONS as opts
    from hylos.control.jit import numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    from hylos.terrain.jit import compiled_queries

    queries = compiled_queries()
    g = globals()
    g["_height"], g["_normal"] = queries["terrain_height"], queries["terrain_normal"]
    # every entry point embeds the terrain queries (another file: numba's cache only checks
    # this one), run_full also the controller's tick: drop the caches when those files changed
    fresh = _drop_stale_run_full_cache()
    opts = dict(opts, cache=fresh)
    g["_tree_chain_run"] = numba.njit(**opts)(tree_chain_run)
    for name in (
        "_solve_sym3",
        "_chain_run",
        "_contacts_run",
        "_support_run",
        "_step_run",
    ):
        g[name] = numba.njit(**opts)(g[name])
    names = ("chain_batch", "contacts_batch", "support_batch", "step_batch", "loads_batch")
    names += ("log_row", "period_begin", "period_run")
    for name in names:  # in order: the period functions call the batch ones
        g[name] = numba.njit(**opts)(g[name])
    out = {name: g[name] for name in names}
    from hylos.control.jit import compiled_tick

    tick = compiled_tick()
    if tick is not None:
        g["_tick"] = tick
        g["run_full"] = numba.njit(**opts)(g["run_full"])
        out["run_full"] = g["run_full"]
    return out


def _drop_stale_run_full_cache() -> bool:
    """Delete this module's numba cache files if a file its kernels embed changed since they
    were written (hylos/control/jit.py, hylos/terrain/jit.py, hylos/model/kinematic_tree.py;
    a stamp file holds their hash);
    True if caching is safe."""
    import hashlib
    from pathlib import Path

    import hylos.control.jit as jit_module
    import hylos.model.kinematic_tree as tree_module
    import hylos.terrain.jit as terrain_module
    from hylos._compile_cache import cache_folder_of

    digest = hashlib.sha256()
    for module in (jit_module, terrain_module, tree_module):
        digest.update(Path(module.__file__).read_bytes())
    digest = digest.hexdigest()
    cache_dir = cache_folder_of(__file__)
    if cache_dir is None:  # caching is off (no writable cache folder)
        return False
    stamp = cache_dir / "kinematic_jit.run_full.jit-sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return True
        cache_dir.mkdir(parents=True, exist_ok=True)
        for f in cache_dir.glob("kinematic_jit.*-*.nb*"):
            f.unlink()
        stamp.write_text(digest)
        return True
    except OSError:  # a read-only installation: compile it in each process instead
        return False


_COMPILED: list = []


def compiled_kernels() -> dict | None:
    """The compiled entry points (compiled or loaded from the cache on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]


# --- batch entry points for the simulator's event steps (the same per-run functions) ---------
def chain_batch(q, chain, center, sigma, axis, anchor, com):
    """The chain of B runs into center, sigma (B, n, 3), axis, anchor (B, n, k, 3), com (B, 3).

    ``chain`` = (kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel): kind 0 is
    Hylos' closed form (``_HylosStepChain``: M, hinge, leg_mass, total), kind 1 the kinematic
    tree of any vehicle (:mod:`hylos.model.kinematic_tree`: t_i, t_f, j_i, j_f, wheel)."""
    kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    if kind == 0:
        pts = np.empty(15)
        for bi in range(q.shape[0]):
            _chain_run(
                q, bi, M, hinge, leg_mass, total, pts, center[bi], sigma[bi], axis[bi],
                anchor[bi], com[bi],
            )  # fmt: skip
        return
    nb = t_i.shape[0]
    X = np.empty((nb, 3))
    Rw = np.empty((nb, 3, 3))
    acc = np.empty((nb, 3))
    for bi in range(q.shape[0]):
        _tree_chain_run(
            q[bi], t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center[bi], sigma[bi], axis[bi],
            anchor[bi], com[bi],
        )  # fmt: skip


def contacts_batch(
    pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    R, point, n, gap, r, n_p,
):  # fmt: skip
    """Contacts of B runs: R (B, 3, 3); point, n (world), r, n_p (platform) (B, n, 3); gap."""
    cw = np.empty((center.shape[1], 3))
    sw = np.empty((center.shape[1], 3))
    nn = np.empty(3)
    for bi in range(pos.shape[0]):
        _contacts_run(
            pos, yaw, pitch, roll, bi, center[bi], sigma[bi], last_n, rw, paper_model,
            kind, tp, tk, tb, tdm, R[bi], cw, sw, n[bi], nn, point[bi], gap[bi], r[bi],
        )  # fmt: skip
        for i in range(center.shape[1]):
            for c in range(3):
                n_p[bi, i, c] = (
                    n[bi, i, 0] * R[bi, 0, c]
                    + n[bi, i, 1] * R[bi, 1, c]
                    + (n[bi, i, 2] * R[bi, 2, c])
                )


def support_batch(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c):
    """Support of B runs: delta (B, 3) for (z, pitch, roll), pred (B, n), in_c (B, n) 0/1."""
    nw = point.shape[1]
    Jg = np.empty((nw, 3))
    JtJ = np.empty((3, 3))
    Jtg = np.empty(3)
    dk = np.empty((nw, 3))
    pred_k = np.empty((nw, nw))
    om = np.empty(3)
    kept = np.empty(3, dtype=np.int64)
    for bi in range(pos.shape[0]):
        _support_run(
            pos, yaw, pitch, bi, point[bi], n[bi], gap[bi], com[bi], R[bi], tol,
            Jg, JtJ, Jtg, delta[bi], pred[bi], dk, pred_k, in_c[bi], om, kept,
        )  # fmt: skip


def step_batch(
    q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
    steer_rate, steer_slot, slide, q_lower, q_upper, qdot,
) -> bool:  # fmt: skip
    """One step of B runs from given contacts and support, in place on q, pos, yaw, pitch,
    roll; the applied joint rates into qdot (B, n, k). False if a pose became non-finite."""
    u = np.empty((q.shape[1], 3))
    K = np.empty((3, 3))
    rhs = np.empty(3)
    om = np.empty(3)
    ok = True
    for bi in range(q.shape[0]):
        ok = (
            _step_run(
                q,
                pos,
                yaw,
                pitch,
                roll,
                bi,
                qdot_cmd,
                steer_cmd,
                dt,
                r[bi],
                axis[bi],
                anchor[bi],
                in_c[bi],
                delta[bi],
                R[bi],
                steer_rate,
                steer_slot,
                slide,
                q_lower,
                q_upper,
                qdot[bi],
                u,
                K,
                rhs,
                om,
            )  # fmt: skip
            and ok
        )
    return ok


def loads_batch(sigma, normal, r, R, com, mass, gravity, in_c, pred, k_tyre, out):
    """Sensed normal wheel loads (B, n) [N] (``KinematicSimulator._sensed_loads``): Eq. (13) on
    the supporting wheels, ``f = W L (L^t W L)^-1 w_t`` with the rows of L_i = [-F_i, F_i x r_i]
    (Eq. 4; F_i rows t, l, n of the contact frame, platform coordinates) weighted 1 in contact and
    0 lifted, w_t the weight at the COM (Eq. 8), then the tyre term ``- k_tyre * residual gap``
    on the wheels in contact, clipped at 0."""
    nw = r.shape[1]
    WL = np.empty((3 * nw, 6))
    LtWL = np.empty((6, 6))
    w = np.empty(6)
    for bi in range(r.shape[0]):
        for i in range(nw):
            s0, s1, s2 = sigma[bi, i, 0], sigma[bi, i, 1], sigma[bi, i, 2]
            n0, n1, n2 = normal[bi, i, 0], normal[bi, i, 1], normal[bi, i, 2]
            t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
            tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
            l0, l1, l2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
            rx, ry, rz = r[bi, i, 0], r[bi, i, 1], r[bi, i, 2]
            for a in range(3):
                if a == 0:
                    f0, f1, f2 = t0, t1, t2
                elif a == 1:
                    f0, f1, f2 = l0, l1, l2
                else:
                    f0, f1, f2 = n0, n1, n2
                row = 3 * i + a
                wgt = in_c[bi, i]
                WL[row, 0], WL[row, 1], WL[row, 2] = -f0 * wgt, -f1 * wgt, -f2 * wgt
                WL[row, 3] = (f1 * rz - f2 * ry) * wgt  # F skew(r) = F x r
                WL[row, 4] = (f2 * rx - f0 * rz) * wgt
                WL[row, 5] = (f0 * ry - f1 * rx) * wgt
        g0, g1, g2 = R[bi, 2, 0] * -gravity, R[bi, 2, 1] * -gravity, R[bi, 2, 2] * -gravity
        fx, fy, fz = mass * g0, mass * g1, mass * g2
        cx, cy, cz = com[bi, 0], com[bi, 1], com[bi, 2]
        w[0], w[1], w[2] = fx, fy, fz
        w[3], w[4], w[5] = cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx
        for a in range(6):
            for b_ in range(6):
                acc = 0.0
                for row in range(3 * nw):
                    acc += WL[row, a] * WL[row, b_]
                LtWL[a, b_] = acc
        x = np.linalg.solve(LtWL, w)
        for i in range(nw):
            row = 3 * i + 2
            fn = 0.0
            for c in range(6):
                fn += WL[row, c] * x[c]
            if in_c[bi, i] > 0.5:
                fn = fn - k_tyre * pred[bi, i]
                out[bi, i] = max(fn, 0.0)
            else:
                out[bi, i] = 0.0


def log_row(
    j, t, pos, yaw, pitch, roll, q, qdot, in_c, gap, pred, r, point,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb,
):  # fmt: skip
    """Write log row j (``KinematicSimulator._record``): pose, joints, applied rates, contacts
    (a lifted wheel's gap is the larger of its own and the support's prediction) and the held
    command ``c_*`` of every run."""
    for bi in range(pos.shape[0]):
        L_time[j, bi] = t
        L_pos[j, bi] = pos[bi]
        L_yaw[j, bi], L_pitch[j, bi], L_roll[j, bi] = yaw[bi], pitch[bi], roll[bi]
        L_q[j, bi] = q[bi]
        L_qdot[j, bi] = qdot[bi]
        for i in range(in_c.shape[1]):
            inside = in_c[bi, i] > 0.5
            L_inc[j, bi, i] = inside
            L_gap[j, bi, i] = gap[bi, i] if inside else max(gap[bi, i], pred[bi, i])
        L_r[j, bi] = r[bi]
        L_point[j, bi] = point[bi]
        L_steer[j, bi] = c_steer[bi]
        L_pt[j, bi] = c_pt[bi]
        L_scale[j, bi] = c_scale[bi]
        L_sat[j, bi] = c_sat[bi]
        L_jlim[j, bi] = c_jlim[bi]
        L_slim[j, bi] = c_slim[bi]
        L_tw[j, bi] = c_tw[bi]
        L_imb[j, bi] = c_imb[bi]


# --- a whole control period in one call (the run loop of KinematicSimulator.run_batch) -------
def period_begin(
    q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
    kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
):  # fmt: skip
    """The chain, contacts, support (and the sensed loads if ``sense``) at the current state:
    what ``run_batch`` computes at a control tick (``pre``)."""
    chain_batch(q, chain, center, sigma, axis, anchor, com)
    contacts_batch(
        pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
        R, point, n, gap, r, n_p,
    )  # fmt: skip
    support_batch(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c)
    if sense:
        loads_batch(sigma, n_p, r, R, com, mass, gravity, in_c, pred, k_tyre, loads)


def period_run(
    k0, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
    kind, tp, tk, tb, tdm,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j0,
):  # fmt: skip
    """Steps k0 .. k_end - 1 of ``run_batch`` (k0 a control tick whose ``pre`` arrays are given),
    with the logged samples written at row j of the ``L_*`` arrays (the held command of the
    tick: ``c_*``). Returns (next log row, last step done + 1); the second is < k_end when a
    pose became non-finite or a query went off a heightfield ("raise" policy)."""
    B, nw, nj = q.shape[0], q.shape[1], q.shape[2]
    qdot = np.empty((B, nw, nj))
    q_old = np.empty((B, nw, nj))
    pos_l = np.empty((B, 3))
    yaw_l = np.empty(B)
    pitch_l = np.empty(B)
    roll_l = np.empty(B)
    Rl = np.empty((B, 3, 3))
    point_l = np.empty((B, nw, 3))
    n_l = np.empty((B, nw, 3))
    gap_l = np.empty((B, nw))
    r_l = np.empty((B, nw, 3))
    np_l = np.empty((B, nw, 3))
    j = j0
    for k in range(k0, k_end):
        if k > k0:
            chain_batch(q, chain, center, sigma, axis, anchor, com)
            contacts_batch(
                pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model,
                kind, tp, tk, tb, tdm, R, point, n, gap, r, n_p,
            )  # fmt: skip
            support_batch(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c)
        log = k % log_every == 0
        if log:  # the supported pose (gaps closed) of this step's start, logged after it
            for bi in range(B):
                q_old[bi] = q[bi]
                pos_l[bi, 0], pos_l[bi, 1] = pos[bi, 0], pos[bi, 1]
                pos_l[bi, 2] = pos[bi, 2] + delta[bi, 0]
                yaw_l[bi] = yaw[bi]
                pitch_l[bi] = pitch[bi] + delta[bi, 1]
                roll_l[bi] = roll[bi] + delta[bi, 2]
        ok = step_batch(
            q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
            steer_rate, steer_slot, slide, q_lower, q_upper, qdot,
        )  # fmt: skip
        if log:
            contacts_batch(
                pos_l, yaw_l, pitch_l, roll_l, center, sigma, last_n, rw, paper_model,
                kind, tp, tk, tb, tdm, Rl, point_l, n_l, gap_l, r_l, np_l,
            )  # fmt: skip
            log_row(
                j, k * dt, pos_l, yaw_l, pitch_l, roll_l, q_old, qdot, in_c, gap_l, pred, r_l,
                point_l, c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
                L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
                L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb,
            )  # fmt: skip
            j += 1
        if not ok or (kind == HEIGHTFIELD and tp[8] != 0.0):  # diverged, or off the map
            return j, k
    return j, k_end


def run_full(
    k0, n_steps, control_every, log_every, dt, q, pos, yaw, pitch, roll, last_n,
    qdot_cmd, steer_cmd, heading, v_t, heading_gain, noise,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
    kind, tp, tk, tb, tdm, sense, mass, gravity, k_tyre,
    p_star, K, posture_mode, use_known, use_forces, geom, sign_x, sign_y, inv_qmax,
    qdot_max, lo_s, hi_s, period, zg_exact, iterations, stol, cond_max, twist_gain, twist_ti,
    twist_limit, acc,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j0,
):  # fmt: skip
    """The loop of ``run_batch`` from control tick k0 to the end, the controller's compiled
    tick (:func:`hylos.control.jit.tick_kernel`) included. Returns (status, k, j): status 0
    done (k = n_steps), 1 the tick at k needs the general controller path (the state, the
    ``pre`` arrays of step k and the warm start are then as the Python loop has them before
    its ``controller.step``), 2 a pose became non-finite at step k; j the next log row."""
    B = q.shape[0]
    pm = np.empty(B)
    rm = np.empty(B)
    v_cmd = np.empty((B, 3))
    nw, nj = q.shape[1], q.shape[2]
    o_qdot = np.empty((B, nw, nj))
    o_steer = np.empty((B, nw))
    o_p = np.empty((B, 3 + nw))
    o_n = np.empty((B, nw, 3))
    o_pdot = np.empty((B, 3 + nw))
    o_scale = np.empty(B)
    o_tw = np.empty((B, nw))
    o_imb = np.empty(B)
    o_slim = np.empty((B, nw), dtype=np.bool_)
    o_jlim = np.empty((B, nw, nj), dtype=np.bool_)
    o_acc = np.empty((B, nw))
    j = j0
    k = k0
    while True:
        tick = k % control_every == 0
        period_begin(
            q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
            kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
            center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
        )  # fmt: skip
        if tick:
            it = k // control_every
            for bi in range(B):
                pm[bi] = pitch[bi] + noise[it, 0, bi]
                rm[bi] = roll[bi] + noise[it, 1, bi]
                for c in range(3):
                    v_cmd[bi, c] = v_t[bi, c]
                if heading_gain > 0:
                    err = (heading[bi] - yaw[bi] + np.pi) % (2 * np.pi) - np.pi
                    v_cmd[bi, 2] += heading_gain * err
            status = _tick(
                q, pm, rm, v_cmd, n_p, use_known, loads, use_forces, p_star, K, posture_mode,
                geom, rw, sign_x, sign_y, q_lower, q_upper, inv_qmax, qdot_max, lo_s, hi_s,
                period, zg_exact, iterations, stol, cond_max, twist_gain, twist_ti,
                twist_limit, acc, o_qdot, o_steer, o_p, o_n, o_pdot, o_scale, o_tw, o_imb,
                o_slim, o_jlim, o_acc,
            )  # fmt: skip
            if status != 0:  # pre computed (warm start updated), as the Python loop has it
                return 1, k, j
            if use_forces and twist_ti > 0:
                acc[:] = o_acc
            qdot_cmd[:] = o_qdot
            steer_cmd[:] = o_steer
            c_steer[:] = o_steer
            for bi in range(B):
                c_pt[bi] = p_star[bi]
            c_scale[:] = o_scale
            for bi in range(B):
                c_sat[bi] = o_scale[bi] < 1.0
            c_jlim[:] = o_jlim
            c_slim[:] = o_slim
            c_tw[:] = o_tw
            if use_forces:
                c_imb[:] = o_imb
            else:
                c_imb[:] = 0.0
        if k == n_steps:
            if k % log_every == 0:  # the final sample: this state and its own contacts
                log_row(
                    j, k * dt, pos, yaw, pitch, roll, q, qdot_cmd, in_c, gap, pred, r, point,
                    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
                    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r,
                    L_point, L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb,
                )  # fmt: skip
                j += 1
            return 0, k, j
        k_end = min(n_steps, (k // control_every + 1) * control_every)
        j, k_done = period_run(
            k, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
            center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
            chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
            kind, tp, tk, tb, tdm,
            c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
            L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
            L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j,
        )  # fmt: skip
        if k_done < k_end:
            return 2, k_done, j
        k = k_end
