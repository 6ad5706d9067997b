"""Output files you can trust: atomic writes, one run per output folder, a run manifest.

Conventions (documented in README.md, "Output files"):

* **Atomic files.** Every file is written under a temporary name in its target folder,
  ``.NAME.partial-PID-N.EXT`` (hidden, same extension so writers pick the right format), and
  renamed to ``NAME.EXT`` with :func:`os.replace` only when it is complete. An exception or
  Ctrl-C mid-save removes the temporary file; a file under its final name is always whole.
* **One run per folder.** :class:`RunFolder` holds an exclusive ``fcntl.flock`` on
  ``OUT/.hylos.lock`` (which records the holder's pid) for the whole run; a second run into the
  same folder is refused with the folder and the pid. The kernel drops the lock of a process
  that died, so a stale lock file is simply taken over.
* **A manifest.** ``OUT/run.json`` says ``"status"``: ``running``, ``complete``, ``failed`` or
  ``interrupted``, with the command, start and end times (UTC, ISO 8601), the pid, the hylos
  version and the files written; while the run is not complete an ``OUT/INCOMPLETE`` marker
  file says so in words. Before a run starts, the files a previous run left there (those listed
  in its manifest, every name this run may write, its manifest) are moved aside into
  ``OUT/.hylos-previous-PID/``, so nothing in the folder can pass for this run's output. A run
  that fails or is interrupted before writing any output puts them back and leaves the folder
  as it was (folders it created are removed); one that wrote some deletes them and leaves its
  own outputs marked incomplete; a complete run deletes them.

Nothing here knows about simulations: callers say which file names they may write.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import itertools
import json
import math
import os
import shutil
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from hylos.errors import OutputError

LOCK_NAME = ".hylos.lock"
MANIFEST_NAME = "run.json"
MARKER_NAME = "INCOMPLETE"
BACKUP_PREFIX = ".hylos-previous-"
PARTIAL_TAG = ".partial-"
#: Kernel pseudo-filesystems: never a place for outputs.
PSEUDO_ROOTS = ("/proc", "/sys", "/dev")

_counter = itertools.count()


# --- paths ---------------------------------------------------------------------------------
def _show(path: str | os.PathLike) -> str:
    return repr(os.fspath(path))


def _pseudo_root(path: Path) -> str | None:
    resolved = str(path.resolve())
    for root in PSEUDO_ROOTS:
        if resolved == root or resolved.startswith(root + "/"):
            return root
    return None


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """Refuse an output folder that cannot be one, before anything is created.

    Refused: an empty name, an existing non-folder, a path below a file, a kernel
    pseudo-filesystem (/proc, /sys, /dev), a folder (or the nearest existing parent of a new
    one) the user may not write. Raises :class:`~hylos.errors.OutputError` naming the path.
    """
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise OutputError(f"{what} is empty: give an output folder, e.g. {what} out/run1")
    if "\0" in text:
        raise OutputError(f"{what} {text!r} contains a NUL character")
    p = Path(text)
    root = _pseudo_root(p)
    if root is not None:
        raise OutputError(
            f"{what} {_show(p)} is inside {root}, a kernel pseudo-filesystem; give a folder on "
            "a disk, e.g. out/run1"
        )
    if p.exists() and not p.is_dir():
        raise OutputError(f"{what} {_show(p)} exists and is not a folder; give a folder name")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise OutputError(
            f"{what} {_show(p)}: {_show(base)} is a file, so no folder can be made below it"
        )
    if not os.access(base, os.W_OK | os.X_OK):
        where = "folder" if base == p.absolute() else "parent folder"
        raise OutputError(f"{what} {_show(p)}: the {where} {_show(base)} is not writable")
    return p


def check_output_file(path: str | os.PathLike, force: bool = False, what: str = "output") -> Path:
    """Refuse an output file that cannot be written or would overwrite one without ``force``."""
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise OutputError(f"{what} file name is empty: give a path, e.g. out/model.xml")
    p = Path(text)
    root = _pseudo_root(p)
    if root is not None:
        raise OutputError(f"cannot write {_show(p)}: {root} is a kernel pseudo-filesystem")
    if p.is_dir() or text.endswith(os.sep):
        raise OutputError(
            f"cannot write {_show(p)}: it is a folder; give a file name, e.g. "
            f"{_show(p / 'model.xml')}"
        )
    if p.exists() or p.is_symlink():
        if not force:
            raise OutputError(f"{_show(p)} already exists; add --force to overwrite it")
        if not p.is_file():
            raise OutputError(f"cannot write {_show(p)}: it exists and is not a regular file")
    parent = p.absolute().parent
    if not parent.exists():
        raise OutputError(f"cannot write {_show(p)}: folder {_show(p.parent)} does not exist")
    if not parent.is_dir():
        raise OutputError(f"cannot write {_show(p)}: {_show(p.parent)} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {_show(p)}: folder {_show(p.parent)} is not writable")
    return p


# --- atomic files --------------------------------------------------------------------------
def partial_name(path: str | os.PathLike) -> Path:
    """The temporary name ``.NAME.partial-PID-N.EXT`` of ``path`` in the same folder."""
    p = Path(path)
    return p.with_name(f".{p.stem}{PARTIAL_TAG}{os.getpid()}-{next(_counter)}{p.suffix}")


def is_partial(path: str | os.PathLike) -> bool:
    name = Path(path).name
    return name.startswith(".") and PARTIAL_TAG in name


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` when the block succeeds.

    If the block raises (including KeyboardInterrupt), the temporary file is removed and
    ``path`` is left as it was. The folder must exist.
    """
    final = Path(path)
    tmp = partial_name(final)
    try:
        yield tmp
        if not tmp.exists():
            raise OutputError(f"writing {_show(final)} produced no file")
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[Any]:
    """``open(path, mode)`` on a temporary name, renamed to ``path`` when the block succeeds."""
    if not mode.startswith("w"):
        raise ValueError(f"atomic_open writes files; mode {mode!r} must start with 'w'")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    with atomic_open(path, "w") as fh:
        fh.write(text)
    return Path(path)


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON null), tuples as lists.

    JSON has no NaN or infinity (Python would write the invalid tokens ``NaN``/``Infinity``);
    null means "not defined" in every hylos JSON output.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def _json_default(x: Any) -> Any:
    try:
        import numpy as np

        if isinstance(x, np.ndarray):
            return json_safe(x.tolist())
        if isinstance(x, np.generic):
            return json_safe(x.item())
    except ImportError:  # pragma: no cover
        pass
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return str(x)


def dumps_json(data: Any) -> str:
    """Strict JSON text (indent 2, newline at the end; non-finite numbers as null)."""
    text = json.dumps(json_safe(data), indent=2, default=_json_default, allow_nan=False)
    return text + "\n"


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as strict JSON (:func:`dumps_json`) to ``path`` atomically."""
    return write_text(path, dumps_json(data))


def save_figure(fig: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format from the extension of ``path``)."""
    path = Path(path)
    fmt = savefig_kwargs.pop("format", None) or (path.suffix[1:] or None)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, **savefig_kwargs)
    return path


# --- one run per folder --------------------------------------------------------------------
def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _read_pid(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 64).decode("ascii", "replace").strip()
    except OSError:
        return "unknown"
    return text.split()[0] if text else "unknown"


class FolderInUseError(OutputError):
    """Another run holds the output folder's lock."""


class RunFolder:
    """The output folder of one run: checked, locked, cleaned, marked (module docstring).

    Parameters
    ----------
    path : the folder (created with its parents if missing).
    command : the command line recorded in the manifest.
    outputs : relative names of every file this run may write (``"log.csv"``,
        ``"figures/fig8.png"``); files of these names from an earlier run are removed first.
    what : how the folder is named in messages (``"--out"``).

    Use as a context manager; call :meth:`complete` with the files written when the run is
    done. Leaving the block without :meth:`complete` (an exception, Ctrl-C) marks the run
    failed or interrupted, or leaves nothing when no output was written.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        command: Sequence[str] = (),
        outputs: Iterable[str] = (),
        what: str = "--out",
    ) -> None:
        self.path = check_output_dir(path, what)
        self.what = what
        self.command = [str(c) for c in command]
        self.outputs = tuple(dict.fromkeys(str(o) for o in outputs))
        for name in self.outputs:
            rel = Path(name)
            if rel.is_absolute() or ".." in rel.parts or name in (LOCK_NAME, MANIFEST_NAME):
                raise ValueError(f"output name {name!r} must be a plain relative path")
        self.started = ""
        self.completed = False
        self._fd: int | None = None
        self._created: list[Path] = []  # folders this run created, parents first
        self._existing_subdirs: set[Path] = set()
        self._set_aside: list[tuple[Path, Path]] = []  # (final name, where it waits)
        self._backup = self.path / f"{BACKUP_PREFIX}{os.getpid()}"

    # -- setup ------------------------------------------------------------------------------
    def __enter__(self) -> RunFolder:
        self._make_dirs(self.path)
        self._existing_subdirs = {d for d in self._output_subdirs() if d.is_dir()}
        try:
            self._lock()
            self._set_previous_aside()
            self.started = _now()
            self._write_manifest("running")
            write_text(self.path / MARKER_NAME, self._marker_text("running"))
        except BaseException:
            self._restore_previous()
            self._release(remove_lock=self._fd is not None)
            self._remove_created_dirs()
            raise
        return self

    def _make_dirs(self, folder: Path) -> None:
        missing = []
        p = folder.absolute()
        while not p.exists():
            missing.append(p)
            p = p.parent
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputError(
                    f"{self.what} {_show(self.path)}: cannot create folder {_show(d)}: "
                    f"{exc.strerror or exc}"
                ) from None
            self._created.append(d)

    def _lock(self) -> None:
        import fcntl  # POSIX

        lock_path = self.path / LOCK_NAME
        for _ in range(10):
            try:
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputError(
                    f"{self.what} {_show(self.path)}: cannot create the lock file "
                    f"{_show(lock_path)}: {exc.strerror or exc}"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read_pid(fd)
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise FolderInUseError(
                        f"{self.what} {_show(self.path)} is in use by another hylos run "
                        f"(pid {holder}); wait for it to end or choose another folder"
                    ) from None
                raise OutputError(
                    f"{self.what} {_show(self.path)}: cannot lock {_show(lock_path)}: "
                    f"{exc.strerror or exc}"
                ) from None
            # the holder we waited for may have removed the file: lock the file on disk
            try:
                same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd = fd
                return
            os.close(fd)
        raise FolderInUseError(f"{self.what} {_show(self.path)}: could not take its lock")

    def _previous_outputs(self) -> list[str]:
        try:
            data = json.loads((self.path / MANIFEST_NAME).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return []
        names = data.get("outputs", []) if isinstance(data, dict) else []
        return [n for n in names if isinstance(n, str)]

    def _set_previous_aside(self) -> None:
        """Move the files a previous run left (its manifest's outputs, every name this run may
        write, its run.json and marker) into a hidden folder: restored if this run writes
        nothing, deleted otherwise. Also drop what killed runs left (temporaries, backups)."""
        for stale in self.path.glob(f"{BACKUP_PREFIX}*"):  # we hold the lock: nobody's
            shutil.rmtree(stale, ignore_errors=True)
        names = list(self.outputs) + self._previous_outputs() + [MANIFEST_NAME, MARKER_NAME]
        folders = {self.path}
        for name in dict.fromkeys(names):
            rel = Path(name)
            if rel.is_absolute() or ".." in rel.parts or not rel.parts:
                continue  # a manifest we did not write: never touch outside the folder
            target = self.path / rel
            folders.add(target.parent)
            if target.is_file() or target.is_symlink():
                waiting = self._backup / rel
                waiting.parent.mkdir(parents=True, exist_ok=True)
                os.replace(target, waiting)
                self._set_aside.append((target, waiting))
        for folder in folders:  # temporary files of runs that were killed
            if folder.is_dir():
                for stale in folder.glob(f".*{PARTIAL_TAG}*"):
                    with contextlib.suppress(OSError):
                        stale.unlink()

    def _restore_previous(self) -> None:
        """Put the previous run's files back (this run wrote nothing)."""
        for target, waiting in reversed(self._set_aside):
            with contextlib.suppress(OSError):
                os.replace(waiting, target)
        self._set_aside = []
        shutil.rmtree(self._backup, ignore_errors=True)

    def _drop_previous(self) -> None:
        self._set_aside = []
        shutil.rmtree(self._backup, ignore_errors=True)

    # -- manifest ---------------------------------------------------------------------------
    def written(self) -> list[str]:
        """Names among :attr:`outputs` that exist now (written by this run: cleared first)."""
        return [n for n in self.outputs if (self.path / n).is_file()]

    def _write_manifest(self, status: str, error: str | None = None) -> None:
        import hylos

        data: dict[str, Any] = {
            "status": status,
            "command": self.command,
            "started_utc": self.started,
            "finished_utc": None if status == "running" else _now(),
            "pid": os.getpid(),
            "hylos_version": hylos.__version__,
            "outputs": self.written(),
        }
        if error:
            data["error"] = error
        write_json(self.path / MANIFEST_NAME, data)

    def _marker_text(self, status: str) -> str:
        cmd = " ".join(self.command) or "a hylos run"
        cmd = cmd.encode("utf-8", "backslashreplace").decode("utf-8")  # non-UTF-8 arguments
        return (
            f"The outputs in this folder are INCOMPLETE (status: {status}).\n"
            f"Command: {cmd}\nStarted (UTC): {self.started}; pid {os.getpid()}.\n"
            f"See {MANIFEST_NAME}. This file is removed when a run completes.\n"
        )

    def complete(self, status: str = "complete", reason: str | None = None) -> None:
        """Mark the run finished: manifest status ``complete`` (or ``invalid``: it ran to its
        end but its result is not valid, ``reason`` says why), the INCOMPLETE marker removed."""
        if status not in ("complete", "invalid"):
            raise ValueError(f"status {status!r}: complete or invalid")
        self._write_manifest(status, reason)
        with contextlib.suppress(FileNotFoundError):
            (self.path / MARKER_NAME).unlink()
        self.completed = True
        self._drop_previous()

    # -- teardown ---------------------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if not self.completed:
                self._fail(exc_type, exc)
        finally:
            self._release(remove_lock=True)
            if not self.completed and not self.written():
                self._remove_created_dirs()

    def _fail(self, exc_type, exc) -> None:
        interrupted = exc_type is not None and issubclass(exc_type, KeyboardInterrupt)
        status = "interrupted" if interrupted else "failed"
        if not self.written():  # nothing to mark: leave the folder as it was
            for name in (MANIFEST_NAME, MARKER_NAME):
                with contextlib.suppress(OSError):
                    (self.path / name).unlink()
            self._restore_previous()
            return
        self._drop_previous()
        error = None if exc is None else f"{type(exc).__name__}: {exc}"
        with contextlib.suppress(OSError):
            self._write_manifest(status, error)
            write_text(self.path / MARKER_NAME, self._marker_text(status))

    def _release(self, remove_lock: bool) -> None:
        if self._fd is None:
            return
        if remove_lock:  # unlink while locked; a waiter re-checks the inode (see _lock)
            with contextlib.suppress(OSError):
                (self.path / LOCK_NAME).unlink()
        os.close(self._fd)
        self._fd = None

    def _output_subdirs(self) -> list[Path]:
        """Folders between :attr:`path` and each output, deepest first."""
        dirs: set[Path] = set()
        for name in self.outputs:
            parent = (self.path / name).parent
            while parent != self.path:
                dirs.add(parent)
                parent = parent.parent
        return sorted(dirs, key=lambda p: len(p.parts), reverse=True)

    def _remove_created_dirs(self) -> None:
        for d in self._output_subdirs():
            if d not in self._existing_subdirs:
                with contextlib.suppress(OSError):
                    d.rmdir()  # only if empty
        for d in reversed(self._created):
            with contextlib.suppress(OSError):
                d.rmdir()


@contextlib.contextmanager
def add_to_run(path: str | os.PathLike, names: Sequence[str], what: str = "RUN") -> Iterator[Path]:
    """Write more files into a finished run's folder (``hylos figures``): the folder locked as
    a run holds it (a run in progress there is refused), its manifest must say the run ended
    (``complete`` or ``invalid``); yields the folder; then the ``names`` written (each file
    atomically, by the caller) are added to the manifest's ``outputs``, with ``updated_utc``.
    Nothing else of the folder is touched; a failure leaves the manifest as it was."""
    folder = RunFolder(path, outputs=names, what=what)
    if not folder.path.is_dir():
        raise OutputError(f"{what} {_show(folder.path)} does not exist")
    folder._lock()
    try:
        manifest = folder.path / MANIFEST_NAME
        try:
            data = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = None
        status = data.get("status") if isinstance(data, dict) else None
        if status not in ("complete", "invalid"):
            raise OutputError(
                f"{what} {_show(folder.path)}: its {MANIFEST_NAME} does not say a finished run "
                f"(status {status!r}): only a finished run's folder can be added to"
            )
        yield folder.path
        outputs = [n for n in data.get("outputs", []) if isinstance(n, str)]
        data["outputs"] = list(dict.fromkeys(outputs + folder.written()))
        data["updated_utc"] = _now()
        write_json(manifest, data)
    finally:
        folder._release(remove_lock=True)
