"""The numba compile cache lives in the user's cache folder, never in the package tree."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import hylos

PACKAGE = Path(hylos.__file__).parent

# compiles the small MuJoCo safety-margin kernel once and prints numba's cache folder
_SCRIPT = """
import numpy as np
from hylos.control.jit import NJIT_OPTIONS
from hylos.sim.margin_jit import compiled_margin

kernel = compiled_margin()
xmat = np.tile(np.eye(3).ravel(), (5, 1))
xpos = np.array([[0, 0, 0.3], [0.3, 0.2, 0.05], [0.3, -0.2, 0.05], [-0.3, 0.2, 0.05],
                 [-0.3, -0.2, 0.05]], dtype=float)
bodies = np.arange(1, 5)
axis = np.tile([0.0, 1.0, 0.0], (4, 1))
normals = np.tile([0.0, 0.0, 1.0], (4, 1))
cycle = np.array([0, 2, 3, 1])
nxt = np.array([2, 3, 1, 0])
m = kernel(xpos, xmat, bodies, axis, normals, np.full(4, 0.05), np.array([0, 0, 0.3]),
           np.array([0, 0, -9.81]), cycle, nxt)
assert np.isfinite(m), m
print(NJIT_OPTIONS["cache"])
"""


def _cache_files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.suffix in (".nbi", ".nbc")}


def _run(env_update: dict, tmp_path: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "HYLOS_CACHE_DIR")}
    env.update(env_update, HYLOS_JIT="1", PYTHONPATH=str(PACKAGE.parent))
    r = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_kernels_are_cached_under_the_user_cache_folder(tmp_path):
    before = _cache_files(PACKAGE)
    assert _run({"XDG_CACHE_HOME": str(tmp_path / "xdg")}, tmp_path) == "True"
    cached = _cache_files(tmp_path / "xdg" / "hylos" / "numba")
    assert any(p.name.startswith("margin_jit.margin_kernel") for p in cached), cached
    assert _cache_files(PACKAGE) == before  # nothing new inside the package


def test_hylos_cache_dir_overrides_the_location(tmp_path):
    _run(
        {"HYLOS_CACHE_DIR": str(tmp_path / "mine"), "XDG_CACHE_HOME": str(tmp_path / "x")}, tmp_path
    )
    assert _cache_files(tmp_path / "mine" / "numba")
    assert not (tmp_path / "x").exists()


def test_unwritable_cache_folder_turns_caching_off_and_still_works(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder would go")
    before = _cache_files(PACKAGE)
    assert _run({"XDG_CACHE_HOME": str(blocker)}, tmp_path) == "False"
    assert _cache_files(PACKAGE) == before


@pytest.mark.parametrize(
    "env,expected",
    [
        ({"NUMBA_CACHE_DIR": "/a", "HYLOS_CACHE_DIR": "/b", "XDG_CACHE_HOME": "/c"}, "/a"),
        ({"HYLOS_CACHE_DIR": "/b", "XDG_CACHE_HOME": "/c"}, "/b/numba"),
        ({"XDG_CACHE_HOME": "/c"}, "/c/hylos/numba"),
    ],
)
def test_cache_folder_precedence(monkeypatch, env, expected):
    from hylos._compile_cache import numba_cache_dir

    for key in ("NUMBA_CACHE_DIR", "HYLOS_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(key, raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    assert numba_cache_dir() == Path(expected)


def test_default_is_under_home_cache(monkeypatch, tmp_path):
    from hylos._compile_cache import numba_cache_dir

    for key in ("NUMBA_CACHE_DIR", "HYLOS_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert numba_cache_dir() == tmp_path / ".cache" / "hylos" / "numba"


def test_stale_run_full_cache_is_dropped_in_the_new_location(monkeypatch, tmp_path):
    """run_full embeds jit.py's kernel: its cache files go when jit.py's hash changes."""
    import hylos._compile_cache as cc
    import hylos.sim.kinematic_jit as kj

    monkeypatch.setitem(cc._STATE, "dir", tmp_path)
    folder = cc.cache_folder_of(kj.__file__)
    assert folder.parent == tmp_path
    folder.mkdir(parents=True)
    stale = folder / "kinematic_jit.run_full-1.py311.nbi"
    stale.write_text("old")
    (folder / "kinematic_jit.run_full.jit-sha256").write_text("another jit.py")
    assert kj._drop_stale_run_full_cache() is True
    assert not stale.exists()
    stale.write_text("fresh")
    assert kj._drop_stale_run_full_cache() is True  # the stamp now matches: kept
    assert stale.exists()
    monkeypatch.setitem(cc._STATE, "dir", None)  # caching off: never cache run_full
    assert kj._drop_stale_run_full_cache() is False


def test_stale_tree_kernel_caches_go_when_an_embedded_file_changes(monkeypatch, tmp_path):
    """jit_tree's kernels and small_svd's SVD embed small_linalg's Jacobi rotations (and the
    chain, plane fit, contact): their cache files go when the stamped hash differs."""
    import hylos._compile_cache as cc
    import hylos.control.jit_tree as jt

    monkeypatch.setitem(cc._STATE, "dir", tmp_path)
    folder = cc.cache_folder_of(jt.__file__)
    folder.mkdir(parents=True)
    stale = [folder / "jit_tree.tree_inverse_run-1.py311.nbi"]
    stale.append(folder / "small_svd.svd_rows_into-1.py311.nbi")
    other = folder / "guard_jit.place_on_plane-1.py311.nbi"  # not embedding them: kept
    for f in (*stale, other):
        f.write_text("old")
    (folder / "jit_tree.embedded-sha256").write_text("another small_linalg.py")
    (folder / "small_svd.small_linalg-sha256").write_text("another small_linalg.py")
    assert jt._drop_stale_tree_cache() is True
    assert not any(f.exists() for f in stale) and other.exists()
    for f in stale:
        f.write_text("fresh")
    assert jt._drop_stale_tree_cache() is True  # the stamps now match: kept
    assert all(f.exists() for f in stale)
    monkeypatch.setitem(cc._STATE, "dir", None)  # caching off: never cache them
    assert jt._drop_stale_tree_cache() is False
