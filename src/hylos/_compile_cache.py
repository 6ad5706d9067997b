"""Where numba keeps hylos' compiled kernels: the user's cache folder, never the package tree.

The folder is, in this order of precedence:

1. ``$NUMBA_CACHE_DIR`` (numba's own variable), if set;
2. ``$HYLOS_CACHE_DIR/numba``, if ``HYLOS_CACHE_DIR`` is set;
3. ``$XDG_CACHE_HOME/hylos/numba``, else ``~/.cache/hylos/numba``.

If that folder cannot be created or written, caching is off: the kernels are compiled in each
process (slower start, same results). numba would otherwise fall back to a ``__pycache__``
next to the sources, i.e. into the installed package, so hylos then asks for no cache at all.

:func:`configure_numba_cache` must run before ``import numba`` (numba reads
``NUMBA_CACHE_DIR`` when it is imported); :func:`hylos.control.jit.numba_or_none` calls it. If
numba was imported earlier, its configuration is updated in place too.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

#: environment variable of hylos' cache root (kernels in its ``numba`` subfolder).
CACHE_ENV = "HYLOS_CACHE_DIR"

_STATE: dict[str, Path | None] = {}


def numba_cache_dir() -> Path:
    """The folder chosen for numba's cache files (see the module docstring); not created."""
    explicit = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if explicit:
        return Path(explicit).expanduser()
    root = os.environ.get(CACHE_ENV, "").strip()
    if root:
        return Path(root).expanduser() / "numba"
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "hylos" / "numba"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def configure_numba_cache() -> bool:
    """Point numba's cache at :func:`numba_cache_dir`; True if kernels may be cached there.

    Idempotent within a process (decided once). Returns False (cache off) when the folder is
    not writable.
    """
    if "dir" not in _STATE:
        path = numba_cache_dir()
        _STATE["dir"] = path if _writable(path) else None
    path = _STATE["dir"]
    if path is None:
        return False
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba already imported: its setting was read then
        config.CACHE_DIR = str(path)
    return True


def cache_folder_of(source_file: str | Path) -> Path | None:
    """The folder where numba caches the kernels of ``source_file`` (numba's layout: the
    cache root, then ``<parent folder name>_<sha1 of the source folder>``), or None when
    caching is off."""
    if "dir" not in _STATE:
        configure_numba_cache()
    path = _STATE["dir"]
    if path is None:
        return None
    try:  # numba's own rule, when this numba has it
        from numba.core.caching import _CacheLocator

        return path / _CacheLocator.get_suitable_cache_subpath(str(source_file))
    except (ImportError, AttributeError):  # pragma: no cover - other numba versions
        import hashlib

        folder = os.path.dirname(os.path.abspath(source_file))
        digest = hashlib.sha1(folder.encode()).hexdigest()
        return path / f"{os.path.basename(folder)}_{digest}"


def drop_stale_cache(kernel_file: str | Path, pattern: str, stamp: str, sources: list) -> bool:
    """Delete the numba cache files ``pattern`` (a glob in the cache folder of ``kernel_file``)
    when a source file their kernels embed changed since they were written (numba's cache only
    checks the kernel's own file): the files ``sources`` are hashed into the stamp file
    ``stamp`` there. True if caching is safe, False when caching is off or the folder is
    read-only (then compile in each process)."""
    import hashlib

    digest = hashlib.sha256()
    for source in sources:
        digest.update(Path(source).read_bytes())
    digest = digest.hexdigest()
    cache_dir = cache_folder_of(kernel_file)
    if cache_dir is None:  # caching is off (no writable cache folder)
        return False
    stamp_file = cache_dir / stamp
    try:
        if stamp_file.is_file() and stamp_file.read_text() == digest:
            return True
        cache_dir.mkdir(parents=True, exist_ok=True)
        for f in cache_dir.glob(pattern):
            f.unlink()
        stamp_file.write_text(digest)
        return True
    except OSError:  # a read-only installation: compile it in each process instead
        return False
