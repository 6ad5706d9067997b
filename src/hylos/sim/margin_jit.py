"""The MuJoCo engine's on-line safety margin, compiled with numba.

:meth:`hylos.sim.mujoco.engine.MujocoSimulation.true_margin` checks the tip-over criterion at
every control tick: m_s = min over the support axes of the force-angle (Eq. 10, with the
tip-over angles of Eq. 9 for the gravity force at the COM), from MuJoCo's own state: the true
disk contact points below the wheel centres (paper slip 7), the whole vehicle's COM and
gravity. Written in plain floats it is ~200 interpreted operations, and inside the run loop,
right after 50 physics steps have taken the caches, it costs several times its
micro-benchmark. This kernel is that arithmetic compiled (``njit(cache=True)``); interpreted,
the same function is the ``HYLOS_JIT=0`` path and the compiled one's reference (both tested
against the library criterion to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hylos._jit import NJIT_OPTIONS, numba_or_none


def margin_kernel(xpos, xmat, wheel_bodies, axis_local, normals, rw, com, gravity, cycle, nxt):
    """m_s [rad] of the state (MuJoCo arrays read in place; -inf if no support axis).

    xpos (nbody, 3), xmat (nbody, 9) : mjData's body frames; ``wheel_bodies`` (n,) ids.
    axis_local (n, 3) : wheel spin axes in their bodies; normals (n, 3) : terrain normals
    below the wheels (world); rw (n,) wheel radii [m]; com (3,) [m]; gravity (3,) [m/s^2];
    cycle, nxt (m,) : the support polygon's edges cycle[e] -> nxt[e].
    """
    n = wheel_bodies.shape[0]
    pts = np.empty((n, 3))
    for w in range(n):
        b = wheel_bodies[w]
        a0, a1, a2 = axis_local[w, 0], axis_local[w, 1], axis_local[w, 2]
        # spin axis in world: R a (the einsum of MujocoSimulation._wheel_axes_world)
        s0 = xmat[b, 0] * a0 + xmat[b, 1] * a1 + xmat[b, 2] * a2
        s1 = xmat[b, 3] * a0 + xmat[b, 4] * a1 + xmat[b, 5] * a2
        s2 = xmat[b, 6] * a0 + xmat[b, 7] * a1 + xmat[b, 8] * a2
        n0, n1, n2 = normals[w, 0], normals[w, 1], normals[w, 2]
        k = n0 * s0 + n1 * s1 + n2 * s2
        u0, u1, u2 = n0 - k * s0, n1 - k * s1, n2 - k * s2
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        if un < 1e-12:  # wheel lying flat on the ground: its centre's foot point
            u0, u1, u2, un = n0, n1, n2, 1.0
        r = rw[w]
        pts[w, 0] = xpos[b, 0] - r * u0 / un
        pts[w, 1] = xpos[b, 1] - r * u1 / un
        pts[w, 2] = xpos[b, 2] - r * u2 / un
    cx, cy, cz = com[0], com[1], com[2]
    fx, fy, fz = gravity[0], gravity[1], gravity[2]
    margin = math.inf
    for e in range(cycle.shape[0]):
        i, j = cycle[e], nxt[e]
        a0 = pts[j, 0] - pts[i, 0]
        a1 = pts[j, 1] - pts[i, 1]
        a2 = pts[j, 2] - pts[i, 2]
        an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if an < 1e-12:  # two contacts in one point: no axis between them
            continue
        a0, a1, a2 = a0 / an, a1 / an, a2 / an
        r0, r1, r2 = pts[i, 0] - cx, pts[i, 1] - cy, pts[i, 2] - cz
        k = r0 * a0 + r1 * a1 + r2 * a2
        l0, l1, l2 = r0 - k * a0, r1 - k * a1, r2 - k * a2  # COM -> axis, normal to it
        k = fx * a0 + fy * a1 + fz * a2
        g0, g1, g2 = fx - k * a0, fy - k * a1, fz - k * a2  # force normal to the axis
        c0, c1, c2 = l1 * g2 - l2 * g1, l2 * g0 - l0 * g2, l0 * g1 - l1 * g0
        ang = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), l0 * g0 + l1 * g1 + l2 * g2)
        if c0 * a0 + c1 * a1 + c2 * a2 <= 0:
            ang = -ang
        margin = min(margin, ang)
    return margin if math.isfinite(margin) else -math.inf  # no axis: no support


def _compile():
    numba = numba_or_none()
    return None if numba is None else numba.njit(**NJIT_OPTIONS)(margin_kernel)


_COMPILED: list = []


def compiled_margin():
    """The compiled :func:`margin_kernel` (compiled or loaded from the cache on first use), or
    None without numba or with ``HYLOS_JIT=0``."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]
