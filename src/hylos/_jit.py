"""How hylos compiles its kernels: the one switch, the options, and a note while compiling.

Every compiled kernel of hylos is built here (rules for a new kernel: build it with
:func:`njit`, inside a function that runs on first use, never at import; give it C-contiguous,
writable float64 / int64 arrays and Python floats / ints / bools, always the same types, so
that numba compiles and caches it once; see docs/performance.md):

- ``HYLOS_JIT=0`` runs every path interpreted (no numba import, same results, slower);
- :data:`NJIT_OPTIONS` ``cache=True``: compiled once, then loaded from the user's cache folder
  (:mod:`hylos._compile_cache`; ``cache`` is switched off when that folder is not writable);
- :func:`enable_compile_note` (the CLI calls it) writes one line on stderr, once per process,
  when compiling takes more than :data:`NOTE_AFTER_S` (a first run, or a changed source); a
  kernel loaded from the cache is no compile and prints nothing.
"""

from __future__ import annotations

import os
import sys
import threading
import time

#: how every compiled kernel of hylos is built ("cache" is switched off when the cache
#: folder is not writable, see :func:`numba_or_none`)
NJIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}

#: the note written on stderr when compiling takes longer than NOTE_AFTER_S [s]
COMPILE_NOTE = "hylos: compiling kernels (first run, cached for later) ..."
NOTE_AFTER_S = 1.0


def jit_enabled() -> bool:
    """False with ``HYLOS_JIT=0`` (every compiled path off)."""
    return os.environ.get("HYLOS_JIT", "1").strip() != "0"


def numba_or_none():
    """The numba module, or None with ``HYLOS_JIT=0`` or without numba: the one switch of all
    compiled paths. Points numba's cache at the user's folder first (before numba reads it)."""
    if not jit_enabled():
        return None
    from hylos._compile_cache import configure_numba_cache

    NJIT_OPTIONS["cache"] = configure_numba_cache()  # before numba reads NUMBA_CACHE_DIR
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency; kept optional at run time
        return None
    _NOTE.install(numba)
    return numba


def njit(fn, **options):
    """``fn`` compiled lazily by numba with :data:`NJIT_OPTIONS` (``options`` override them);
    call only after :func:`numba_or_none` returned numba."""
    import numba

    return numba.njit(**{**NJIT_OPTIONS, **options})(fn)


class _CompileNote:
    """Times numba's compilations (its ``numba:compile`` events, outermost only) and writes
    :data:`COMPILE_NOTE` once when their total passes :data:`NOTE_AFTER_S` (a timer thread,
    so the note comes while the compile runs)."""

    def __init__(self) -> None:
        self.enabled = False
        self.stream = None
        self.installed = False
        self.depth = 0
        self.spent = 0.0  # [s] wall time of finished outermost compilations
        self.started = 0.0
        self.timer: threading.Timer | None = None
        self.written = False
        self.lock = threading.Lock()

    def install(self, numba) -> None:
        if self.installed:
            return
        self.installed = True
        try:
            from numba.core import event
        except ImportError:  # pragma: no cover - a numba without the event API: no note
            return
        note = self

        class _Listener(event.Listener):
            def on_start(self, ev):
                note.start()

            def on_end(self, ev):
                note.end()

        event.register("numba:compile", _Listener())

    def start(self) -> None:
        with self.lock:
            self.depth += 1
            if self.depth != 1:
                return
            self.started = time.perf_counter()
            if self.enabled and not self.written:
                self.timer = threading.Timer(max(0.0, NOTE_AFTER_S - self.spent), self.write)
                self.timer.daemon = True
                self.timer.start()

    def end(self) -> None:
        with self.lock:
            self.depth = max(0, self.depth - 1)
            if self.depth:
                return
            self.spent += time.perf_counter() - self.started
            if self.timer is not None:
                self.timer.cancel()
                self.timer = None
        if self.spent > NOTE_AFTER_S:
            self.write()

    def write(self) -> None:
        with self.lock:
            if self.written or not self.enabled:
                return
            self.written = True
        stream = self.stream if self.stream is not None else sys.stderr
        try:
            print(COMPILE_NOTE, file=stream, flush=True)
        except (OSError, ValueError):  # stderr closed: nothing to tell
            pass


_NOTE = _CompileNote()


def enable_compile_note(stream=None) -> None:
    """Write :data:`COMPILE_NOTE` on ``stream`` (default: stderr at that moment), once per
    process, when compiling kernels takes more than :data:`NOTE_AFTER_S`."""
    _NOTE.enabled = True
    _NOTE.stream = stream


def disable_compile_note() -> None:
    """No compile note (the default for library use)."""
    _NOTE.enabled = False


def compile_seconds() -> float:
    """[s] wall time this process spent compiling kernels so far (0.0 when all came from the
    cache or numba was never used)."""
    extra = time.perf_counter() - _NOTE.started if _NOTE.depth else 0.0
    return _NOTE.spent + extra


def process_age_s() -> float | None:
    """[s] wall time since this process started (Linux: /proc/self/stat), or None where
    unknown."""
    try:
        with open("/proc/self/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        start_ticks = int(fields[19])  # field 22 of proc(5): start time after boot [ticks]
        ticks = os.sysconf("SC_CLK_TCK")
        return time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / ticks
    except (OSError, ValueError, IndexError, AttributeError):
        return None
