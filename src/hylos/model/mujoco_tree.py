"""Helpers on a compiled MuJoCo model's tree for the generic backend.

Names to ids with messages listing what exists, ancestry in the kinematic tree, the wheel geom
that gives the radius, the mass-outside-the-platform check and the support cycle (convex hull
of the wheel centres seen from above). No file access; :class:`ModelFileError` on bad input.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from hylos.errors import ModelFileError


def _names(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    out = []
    for i in range(count):
        name = mujoco.mj_id2name(model, objtype, i)
        if name:
            out.append(name)
    return out


def _list(names: list[str], limit: int = 40) -> str:
    if not names:
        return "(none)"
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def body_id(model: mujoco.MjModel, name: str, what: str = "body") -> int:
    """Id of the body ``name`` or :class:`ModelFileError` listing the bodies that exist."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid < 0:
        bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        raise ModelFileError(f"{what} {name!r} not found; bodies are: {_list(bodies)}")
    return int(bid)


def joint_id(model: mujoco.MjModel, name: str, leg: str | None = None) -> int:
    """Id of the joint ``name`` or :class:`ModelFileError` listing the joints that exist."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        where = f" (leg {leg})" if leg else ""
        raise ModelFileError(f"joint {name!r}{where} not found; joints are: {_list(joints)}")
    return int(jid)


def is_ancestor(model: mujoco.MjModel, ancestor: int, body: int) -> bool:
    """True if ``ancestor`` is ``body`` or one of its ancestors in the kinematic tree."""
    b = body
    while True:
        if b == ancestor:
            return True
        if b == 0:
            return False
        b = int(model.body_parentid[b])


def root_body(model: mujoco.MjModel, body: int) -> int:
    """The top-level body (child of the world) whose subtree contains ``body``."""
    b = body
    while b != 0 and int(model.body_parentid[b]) != 0:
        b = int(model.body_parentid[b])
    return b


def wheel_geom(model: mujoco.MjModel, body: int, axis: np.ndarray | None = None) -> int | None:
    """The geom giving the wheel radius: largest cylinder or sphere of ``body``, or ``None``.

    Colliding geoms (``contype`` or ``conaffinity`` non-zero) are preferred. If ``axis`` (unit
    vector in the body frame) is given, a cylinder whose axis is not along it raises
    :class:`ModelFileError`.
    """
    kinds = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_SPHERE))
    candidates = [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) == body and int(model.geom_type[g]) in kinds
    ]
    if not candidates:
        return None
    colliding = [g for g in candidates if model.geom_contype[g] or model.geom_conaffinity[g]]
    pool = colliding or candidates
    g = max(pool, key=lambda k: float(model.geom_size[k, 0]))
    if axis is not None and int(model.geom_type[g]) == kinds[0]:
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        geom_axis = rot.reshape(3, 3)[:, 2]
        if abs(float(np.dot(geom_axis, axis))) < 0.999:
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
            bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            raise ModelFileError(
                f"wheel body {bname!r}: cylinder geom {gname!r} has its axis along "
                f"{np.round(geom_axis, 3).tolist()} in the body frame, not along the wheel joint "
                f"axis {np.round(axis, 3).tolist()}; rotate the geom (e.g. zaxis) or give "
                "wheel_radius explicitly"
            )
    return g


def mesh_wheel_radius(model: mujoco.MjModel, body: int, joint: int) -> tuple[float, int] | None:
    """(radius [m], geom) of a wheel whose only round shape is a mesh, or ``None``.

    The radius is the largest distance of the mesh's vertices from the wheel joint's axis (a
    URDF's wheel is often a collision mesh). Colliding mesh geoms of ``body`` are preferred,
    the largest radius wins. :class:`ModelFileError` if that mesh is not centred on the axis
    (its rim's points farther than 5 % of the radius off a circle about the axis).
    """
    mesh = int(mujoco.mjtGeom.mjGEOM_MESH)
    geoms = [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) == body and int(model.geom_type[g]) == mesh
    ]
    if not geoms:
        return None
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    axis = np.asarray(model.jnt_axis[joint], dtype=float)
    axis = axis / np.linalg.norm(axis)
    origin = np.asarray(model.jnt_pos[joint], dtype=float)
    best: tuple[float, int, np.ndarray] | None = None
    for g in colliding or geoms:
        m = int(model.geom_dataid[g])
        start, count = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        verts = model.mesh_vert[start : start + count] @ rot.reshape(3, 3).T + model.geom_pos[g]
        rel = verts - origin
        radial = rel - np.outer(rel @ axis, axis)
        dist = np.linalg.norm(radial, axis=1)
        if count and (best is None or float(dist.max()) > best[0]):
            best = (float(dist.max()), g, radial)
    if best is None:
        return None
    radius, g, radial = best
    rim = radial[np.linalg.norm(radial, axis=1) > 0.5 * radius]
    off = float(np.linalg.norm(rim.mean(axis=0))) if len(rim) else radius
    if not radius > 0 or off > 0.05 * radius:
        gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
        bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        raise ModelFileError(
            f"wheel body {bname!r}: mesh geom {gname!r} is not a wheel centred on the wheel "
            f"joint's axis (its rim's centre is {off:.4g} m off the axis, radius {radius:.4g} "
            "m); give wheel_radius in the sidecar"
        )
    return radius, g


def check_mass_outside_platform(model: mujoco.MjModel, platform: int) -> None:
    """Refuse mass on bodies of the vehicle's tree outside the platform's subtree (the
    analysis uses the platform's subtree mass and COM, so that mass would be left out)."""
    root = root_body(model, platform)
    outside = [
        b
        for b in range(1, model.nbody)
        if root_body(model, b) == root
        and not is_ancestor(model, platform, b)
        and float(model.body_mass[b]) > 1e-9
    ]
    if outside:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}" for b in outside]
        mass = sum(float(model.body_mass[b]) for b in outside)
        pname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, platform)
        raise ModelFileError(
            f"bodies {', '.join(names)} ({mass:.4g} kg) are outside the platform body "
            f"{pname!r}'s subtree, so the analysis would leave their mass out; make the "
            "platform their ancestor (REP-105: base_footprint must be massless) or name another "
            "platform"
        )


def support_cycle_from_points(xy: npt.ArrayLike, tol: float = 1e-9) -> tuple[int, ...]:
    """Counter-clockwise support cycle (indices) of points seen from above.

    The convex hull of the points ``xy`` (n, 2) [m], with points lying on a hull edge (within
    ``tol``) inserted in order along that edge; points strictly inside are left out. The cycle
    starts at the smallest index on it.

    Raises
    ------
    ModelFileError
        Fewer than 3 points, or all points collinear (no support polygon).
    """
    pts = np.asarray(xy, dtype=float)
    n = len(pts)
    if n < 3:
        raise ModelFileError(f"a support polygon needs at least 3 wheels; the vehicle has {n}")
    order = sorted(range(n), key=lambda i: (pts[i, 0], pts[i, 1]))

    def cross(o: int, a: int, b: int) -> float:
        return float(
            (pts[a, 0] - pts[o, 0]) * (pts[b, 1] - pts[o, 1])
            - (pts[a, 1] - pts[o, 1]) * (pts[b, 0] - pts[o, 0])
        )

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= tol:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= tol:
            upper.pop()
        upper.append(i)
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:
        raise ModelFileError(
            "the wheel centres at the nominal posture are collinear seen from above, so there "
            "is no support polygon; give support_cycle explicitly or change the nominal posture"
        )
    cycle: list[int] = []
    for k, a in enumerate(hull):
        b = hull[(k + 1) % len(hull)]
        cycle.append(a)
        edge = pts[b] - pts[a]
        length2 = float(edge @ edge)
        on_edge = []
        for i in range(n):
            if i in hull:
                continue
            rel = pts[i] - pts[a]
            t = float(rel @ edge) / length2
            dist = abs(float(edge[0] * rel[1] - edge[1] * rel[0])) / np.sqrt(length2)
            if 0.0 < t < 1.0 and dist <= max(tol, 1e-9):
                on_edge.append((t, i))
        cycle.extend(i for _, i in sorted(on_edge))
    start = cycle.index(min(cycle))
    return tuple(cycle[start:] + cycle[:start])
