"""A run as a Rerun recording (``.rrd``), from its :class:`~hylos.sim.log.SimLog` (any engine).

Open it with the Rerun viewer (``rerun FILE.rrd``; ``pip install 'hylos[rerun]'`` installs the
SDK and the viewer). Timeline ``time`` [s] (simulated). Entities (world frame, metres):

* ``world/terrain`` — the ground the run drove on (when the terrain is given): a mesh of its
  height over the run's footprint plus :data:`TERRAIN_MARGIN` m, vertex normals from the
  terrain, coloured by height;
* ``world/platform`` — the platform frame: translation = ``position``, rotation from yaw, pitch,
  roll (Z-Y-X, REP-103); ``world/platform/body`` a box spanning the wheel contacts' mean
  footprint (a marker, not the vehicle's geometry);
* ``world/wheels/contacts`` — the wheel contact points (``contact_point``), green on the ground,
  red in the air;
* ``world/wheels/forces`` — the ground's force on each wheel (``force_world``, MuJoCo) drawn
  from its contact point at :data:`FORCE_SCALE` m/N; a log without world-frame forces (the
  kinematic engine) gets ``world/wheels/normal_loads`` instead: the normal force f_n drawn
  vertically (a quasi-static load, not a direction);
* time series: ``attitude/{pitch,roll,pitch_target,roll_target,ground_pitch,ground_roll}``
  [deg], ``loads/f_n/<leg>`` [N], ``margin/m_s`` [rad] (Eq. 10), ``margin/static_m`` [m] and
  ``margin/energy_J`` [J] (when the log has them), ``commands/qdot/<joint>``
  [rad/s or m/s], ``commands/steering/<leg>`` [rad], ``commands/speed_scale`` [1].

Samples that are not finite are left out of their series (a gap, never a NaN).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hylos.errors import HylosError
from hylos.sim.log import SimLog

#: [m/N] length of a force arrow per newton
FORCE_SCALE = 0.005
APPLICATION_ID = "hylos"
#: [m] ground drawn beyond the run's footprint on each side
TERRAIN_MARGIN = 1.0
#: vertices per side of the terrain mesh, at most
TERRAIN_MAX_VERTICES = 201


def require_rerun():
    """The ``rerun`` module, or a HylosError naming the install command."""
    try:
        import rerun as rr
    except ImportError:
        raise HylosError(
            "--rerun needs the Rerun SDK: pip install 'hylos[rerun]' (or rerun-sdk)"
        ) from None
    return rr


def _quaternion_xyzw(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(k, 4) unit quaternions (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def _scalar(rec, rr, path: str, t: np.ndarray, values: np.ndarray) -> None:
    values = np.asarray(values, dtype=float)
    ok = np.isfinite(values)
    if not ok.any():
        return
    rec.send_columns(
        path,
        indexes=[rr.TimeColumn("time", duration=t[ok])],
        columns=rr.Scalars.columns(scalars=values[ok]),
    )


def _names(log: SimLog, meta_key: str, n: int, prefix: str) -> list[str]:
    names = list(log.meta.get(meta_key) or [])
    return names if len(names) == n else [f"{prefix}{i}" for i in range(n)]


def terrain_mesh(terrain, lo: np.ndarray, hi: np.ndarray) -> dict[str, np.ndarray]:
    """A triangle mesh of ``terrain`` over the box ``lo``-``hi`` (x, y) [m], world frame:
    ``vertices`` (V, 3), ``triangles`` (T, 3) counter-clockwise seen from above, ``normals``
    (V, 3) the terrain's unit normals, ``colors`` (V, 3) uint8 by height (low blue-green, high
    sand). Cells are 5 cm or coarser, so at most :data:`TERRAIN_MAX_VERTICES` per side."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    n = np.clip(np.ceil((hi - lo) / 0.05).astype(int) + 1, 2, TERRAIN_MAX_VERTICES)
    xs, ys = np.linspace(lo[0], hi[0], n[0]), np.linspace(lo[1], hi[1], n[1])
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    xy = np.stack([X.ravel(), Y.ravel()], axis=-1)
    z = np.asarray(terrain.height(xy), dtype=float)
    normals = np.asarray(terrain.normal(xy), dtype=float)
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(normals))):
        raise HylosError("the terrain has non-finite heights over the run's footprint")
    i, j = np.meshgrid(np.arange(n[0] - 1), np.arange(n[1] - 1), indexing="ij")
    a = (i * n[1] + j).ravel()  # vertex (i, j); (i+1, j) is a + n[1], (i, j+1) is a + 1
    tri = np.concatenate(
        [np.stack([a, a + n[1], a + n[1] + 1], -1), np.stack([a, a + n[1] + 1, a + 1], -1)]
    )
    span = float(np.ptp(z))
    u = (z - z.min()) / span if span > 1e-9 else np.full_like(z, 0.5)
    low, high = np.array([70, 140, 120]), np.array([215, 195, 140])
    colors = (low + u[:, None] * (high - low)).astype(np.uint8)
    return {
        "vertices": np.column_stack([xy, z]),
        "triangles": tri.astype(np.uint32),
        "normals": normals,
        "colors": colors,
    }


def write_recording(log: SimLog, path: str | Path, terrain=None) -> Path:
    """Write ``log`` as a Rerun recording to ``path`` (.rrd); returns the path.

    ``terrain``: the run's :class:`~hylos.terrain.base.Terrain`, drawn as ``world/terrain``
    (omitted when None)."""
    rr = require_rerun()
    path = Path(path)
    t = np.asarray(log.time, dtype=float)
    if not len(t):
        raise HylosError("the log is empty: no recording to write")
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path))
    time = [rr.TimeColumn("time", duration=t)]
    legs = _names(log, "leg_names", np.asarray(log["force"]).shape[1], "wheel")

    # the platform frame
    pos = np.nan_to_num(np.asarray(log["position"], dtype=float))
    quat = _quaternion_xyzw(
        *(np.nan_to_num(np.asarray(log[k], dtype=float)) for k in ("yaw", "pitch", "roll"))
    )
    rec.send_columns(
        "world/platform",
        indexes=time,
        columns=rr.Transform3D.columns(translation=pos, quaternion=quat),
    )
    has_points = "contact_point" in log
    if has_points:
        pts = np.asarray(log["contact_point"], dtype=float)  # (k, n, 3)
        local = np.einsum("kji,knj->kni", _rotations(log), pts - pos[:, None, :])
        half = np.nanmean(np.abs(local), axis=(0, 1))
        half = np.nan_to_num(half, nan=0.1)
        size = [max(0.6 * half[0], 0.05), max(0.6 * half[1], 0.05), 0.03]
    else:
        size = [0.2, 0.1, 0.03]
    rec.log(
        "world/platform/body", rr.Boxes3D(half_sizes=[size], colors=[[230, 190, 40]]), static=True
    )
    if terrain is not None:
        xy = pos[:, :2]
        if has_points:
            xy = np.concatenate([xy, np.nan_to_num(pts[..., :2]).reshape(-1, 2)])
        mesh = terrain_mesh(
            terrain, xy.min(axis=0) - TERRAIN_MARGIN, xy.max(axis=0) + TERRAIN_MARGIN
        )
        rec.log(
            "world/terrain",
            rr.Mesh3D(
                vertex_positions=mesh["vertices"],
                triangle_indices=mesh["triangles"],
                vertex_normals=mesh["normals"],
                vertex_colors=mesh["colors"],
            ),
            static=True,
        )

    # wheels: contact points and forces
    fn = np.asarray(log["force"], dtype=float)[..., 2]
    k, n = fn.shape
    if has_points:
        in_contact = np.asarray(log["in_contact"], dtype=bool)
        ok = np.all(np.isfinite(pts), axis=-1)
        colors = np.where(in_contact[..., None], [[40, 180, 60]], [[220, 50, 40]])
        rec.send_columns(
            "world/wheels/contacts",
            indexes=time,
            columns=rr.Points3D.columns(
                positions=np.where(ok[..., None], pts, pos[:, None, :]).reshape(-1, 3),
                colors=colors.reshape(-1, 3).astype(np.uint8),
                radii=np.full(k * n, 0.015, dtype=np.float32),
            ).partition([n] * k),
        )
        if "force_world" in log:
            vec, entity = np.asarray(log["force_world"], dtype=float), "world/wheels/forces"
        else:
            vec = np.zeros((k, n, 3))
            vec[..., 2] = fn
            entity = "world/wheels/normal_loads"
        vec = np.nan_to_num(vec) * FORCE_SCALE
        rec.send_columns(
            entity,
            indexes=time,
            columns=rr.Arrows3D.columns(
                origins=np.where(ok[..., None], pts, pos[:, None, :]).reshape(-1, 3),
                vectors=vec.reshape(-1, 3),
            ).partition([n] * k),
        )

    # time series
    target = np.asarray(log["p_target"], dtype=float)
    deg = np.degrees
    for name, values in (
        ("pitch", deg(log["pitch"])),
        ("roll", deg(log["roll"])),
        ("pitch_target", deg(target[:, 1])),
        ("roll_target", deg(target[:, 0])),
        ("ground_pitch", deg(log["ground_pitch"])),
        ("ground_roll", deg(log["ground_roll"])),
    ):
        _scalar(rec, rr, f"attitude/{name}", t, values)
    for i, leg in enumerate(legs):
        _scalar(rec, rr, f"loads/f_n/{leg}", t, fn[:, i])
    _scalar(rec, rr, "margin/m_s", t, np.asarray(log["margin"], dtype=float))
    for channel, entity in (("static_margin", "static_m"), ("energy_margin", "energy_J")):
        if channel in log:
            _scalar(rec, rr, f"margin/{entity}", t, np.asarray(log[channel], dtype=float))
    if "qdot" in log:
        qdot = np.asarray(log["qdot"], dtype=float).reshape(k, -1)
        joints = _names(log, "joint_names", qdot.shape[1], "joint")
        for j, name in enumerate(joints):
            if np.any(qdot[:, j] != 0):
                _scalar(rec, rr, f"commands/qdot/{name}", t, qdot[:, j])
    if "steering_cmd" in log:
        steer = np.asarray(log["steering_cmd"], dtype=float)
        for i, leg in enumerate(legs[: steer.shape[1]]):
            _scalar(rec, rr, f"commands/steering/{leg}", t, steer[:, i])
    if "speed_scale" in log:
        _scalar(rec, rr, "commands/speed_scale", t, np.asarray(log["speed_scale"], dtype=float))
    rec.flush()
    rec.disconnect()
    return path


def _rotations(log: SimLog) -> np.ndarray:
    from hylos.geometry.rotations import platform_to_world

    return platform_to_world(
        *(np.nan_to_num(np.asarray(log[k], dtype=float)) for k in ("yaw", "pitch", "roll"))
    )
