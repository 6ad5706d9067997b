"""hylos simulate --rerun FILE.rrd: the recording holds the run (read back with the SDK)."""

from __future__ import annotations

import numpy as np
import pytest

from hylos.cli.main import main

rr = pytest.importorskip("rerun")


def _entities(path) -> dict[str, int]:
    """entity path -> rows, from the .rrd read back by the Rerun SDK."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
    return rows


def _column(path, entity: str, component: str = "Scalars:scalars") -> np.ndarray:
    from rerun.chunk import RrdReader

    values = []
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        name = next(n for n in batch.schema.names if n.endswith(component))
        values += [np.asarray(v).ravel() for v in batch.column(name).to_pylist()]
    return np.concatenate(values)


@pytest.mark.parametrize("engine", ["kinematic", "mujoco"])
def test_simulate_writes_a_recording_of_the_run(tmp_path, engine, capsys):
    rrd = tmp_path / "run.rrd"
    out = tmp_path / "out"
    argv = ["simulate", "paper-exp-slopes", "--engine", engine, "--duration", "0.5"]
    argv += ["--out", str(out), "--no-figure", "--no-progress", "--rerun", str(rrd)]
    assert main(argv) == 0
    rows = _entities(rrd)
    import csv

    with open(out / "log.csv", newline="") as f:
        log_rows = list(csv.DictReader(f))
    k = len(log_rows)
    for entity in ("world/platform", "world/wheels/contacts", "attitude/pitch", "margin/m_s"):
        assert rows.get(f"/{entity}") == k, (entity, rows)
    forces = "/world/wheels/forces" if engine == "mujoco" else "/world/wheels/normal_loads"
    assert rows.get(forces) == k
    assert {f"/loads/f_n/{leg}" for leg in ("FL", "FR", "RL", "RR")} <= set(rows)
    assert any(e.startswith("/commands/") for e in rows)
    assert rows.get("/world/terrain") == 1  # the ground, once (static)
    assert rows.get("/margin/static_m") == k and rows.get("/margin/energy_J") == k
    # the values are the log's: pitch in degrees, m_s in rad
    pitch = np.array([float(r["pitch"]) for r in log_rows])
    np.testing.assert_allclose(_column(rrd, "/attitude/pitch"), np.degrees(pitch), atol=1e-9)
    margin = np.array([float(r["margin"]) for r in log_rows])
    np.testing.assert_allclose(_column(rrd, "/margin/m_s"), margin, atol=1e-12)
    summary = (out / "summary.json").read_text()
    assert "run.rrd" in summary


def test_rerun_path_is_checked_before_the_run(tmp_path, capsys):
    for bad, what in (
        ("x.txt", "ends in .rrd"),
        (str(tmp_path / "no" / "x.rrd"), "does not exist"),
    ):
        argv = ["simulate", "paper-exp-slopes", "--out", str(tmp_path / "o"), "--rerun", bad]
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert what in err[-1]
    assert not (tmp_path / "o").exists()


def test_quaternion_matches_the_platform_rotation():
    from hylos.geometry.rotations import platform_to_world
    from hylos.rerun_export import _quaternion_xyzw

    rng = np.random.default_rng(0)
    yaw, pitch, roll = rng.uniform(-1.5, 1.5, (3, 20))
    x, y, z, w = _quaternion_xyzw(yaw, pitch, roll).T
    R = np.stack(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    ).transpose(2, 0, 1)
    np.testing.assert_allclose(R, platform_to_world(yaw, pitch, roll), atol=1e-12)


def test_terrain_mesh_lies_on_the_terrain_and_faces_up():
    from hylos.rerun_export import TERRAIN_MAX_VERTICES, terrain_mesh
    from hylos.terrain.plane import PlaneTerrain

    terrain = PlaneTerrain(np.radians(20.0), np.radians(30.0))
    mesh = terrain_mesh(terrain, np.array([-1.0, -0.5]), np.array([2.0, 0.7]))
    v, tri = mesh["vertices"], mesh["triangles"]
    np.testing.assert_allclose(v[:, 2], terrain.height(v[:, :2]), atol=1e-12)
    assert v[:, 0].min() == -1.0 and v[:, 1].max() == 0.7
    e1, e2 = v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]
    up = np.cross(e1, e2)
    assert np.all(up[:, 2] > 0)  # counter-clockwise from above: the shading side is up
    face_n = up / np.linalg.norm(up, axis=-1, keepdims=True)
    np.testing.assert_allclose(
        face_n, np.broadcast_to(terrain.normal([0.0, 0.0]), face_n.shape), atol=1e-9
    )
    assert tri.max() == len(v) - 1 and len(v) <= TERRAIN_MAX_VERTICES**2
    assert mesh["colors"].dtype == np.uint8
