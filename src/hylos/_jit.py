"""How hylos compiles its kernels: the one switch, the options, and a note while compiling.

Every compiled kernel of hylos is built here (rules for a new kernel: build it with
:func:`njit`, inside a function that runs on first use, never at import; give it C-contiguous,
writable float64 / int64 arrays and Python floats / ints / bools, always the same types, so
that numba compiles and caches it once; add a tiny run of its path to
:data:`hylos.warmup.STEPS`):

- ``HYLOS_JIT=0`` runs every path interpreted (no numba import, same results, slower);
- :data:`NJIT_OPTIONS` ``cache=True``: compiled once, then loaded from the user's cache folder
  (:mod:`hylos._compile_cache`; ``cache`` is switched off when that folder is not writable);
- :func:`enable_compile_note` (the CLI calls it) writes one line on stderr, once per process,
  when compiling takes more than :data:`NOTE_AFTER_S` (a first run, or a changed source); a
  kernel loaded from the cache is no compile and prints nothing;
- :func:`interpret_while_compiling` (the CLI calls it): a first run of a one-off command
  (anywhere: at a terminal, in a script or CI) or of any command at a terminal, before
  ``hylos warmup`` ever ran for these sources, runs interpreted while a background
  ``hylos warmup`` compiles the kernels (``HYLOS_BACKGROUND_COMPILE``).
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
        numba = _import_numba()
    except ImportError:  # pragma: no cover - numba is a dependency; kept optional at run time
        return None
    _NOTE.install(numba)
    return numba


def _import_numba():
    """``import numba``, with cached kernels loaded without numba's full target set-up: before
    loading each cached kernel numba refreshes its whole target context (imports and installs
    every lowering registry, and on the way SciPy's linear algebra for its BLAS probe; a
    one-off kinematic run spent ~0.3 s of its ~1.7 s CPU there); a cached kernel needs only
    numba's runtime, so a load initialises just that (:func:`_light_cache_load`). numba's
    compiler still does the full set-up before any compilation."""
    import numba

    _light_cache_load()
    return numba


def _light_cache_load() -> None:
    """numba's ``Cache.load_overload`` without its full target-context refresh (it keeps
    numba's runtime initialisation; the full load if anything in it fails), timed
    (:func:`load_seconds`), and a cached library's LLVM bitcode parsed only when another
    kernel links it in (:func:`_lazy_linking_module`)."""
    try:
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:  # pragma: no cover - another numba layout: its own load
        return
    full = caching.Cache.load_overload
    if getattr(full, "_hylos_light", False):
        return

    def load_overload(self, sig, target_context):
        t0 = time.perf_counter()
        try:
            rtsys.initialize(target_context)
            return self._load_overload(sig, target_context)
        except Exception:  # noqa: BLE001 - e.g. a numba whose loads need more: the full one
            return full(self, sig, target_context)
        finally:
            _LOADS[0] += time.perf_counter() - t0

    load_overload._hylos_light = True
    caching.Cache.load_overload = load_overload
    _lazy_linking_module()
    _extensions_when_compiling()


#: the modules whose kernels are hylos' own (see :func:`_extensions_when_compiling`)
OWN_MODULES: tuple[str, ...] = ("hylos.",)


def _extensions_when_compiling() -> None:
    """Before a kernel's first call numba looks for its extensions (``init_all``: every
    installed package's entry points read, ~0.04 s CPU of a one-off run). For hylos' own
    kernels (a function of a ``hylos.`` module) that is left to numba's compiler, which does
    it before compiling anything (its target context's refresh), so a kernel loaded from the
    cache does not pay for it; hylos' kernels take arrays and numbers only (no extension
    type to recognise). Other numba functions keep numba's own order."""
    try:
        from numba.core.dispatcher import _DispatcherBase
    except ImportError:  # pragma: no cover - another numba layout: numba's own order
        return
    hook = _DispatcherBase.__dict__.get("_compilation_chain_init_hook")
    if hook is None or getattr(hook, "_hylos_deferred", False):  # pragma: no cover
        return

    def _compilation_chain_init_hook(self):
        if not getattr(self.py_func, "__module__", "").startswith(OWN_MODULES):
            hook(self)

    _compilation_chain_init_hook._hylos_deferred = True
    _DispatcherBase._compilation_chain_init_hook = _compilation_chain_init_hook


#: [s] wall time spent loading cached kernels in this process
_LOADS = [0.0]


def load_seconds() -> float:
    """[s] wall time this process spent loading kernels from the cache so far."""
    return _LOADS[0]


def _lazy_linking_module() -> None:
    """A cached kernel is its machine code plus its LLVM bitcode, which numba parses at every
    load (to link the kernel into another one being compiled, and for the names it defines):
    ~0.1 s of a one-off run. Here the names come from the machine code's ELF symbol table
    (:func:`_elf_defined_symbols`, the same set) and the bitcode is parsed only when a kernel
    being compiled links this one in; numba's own load where the object is not ELF."""
    try:
        import llvmlite.binding as ll
        from numba.core.codegen import CPUCodeLibrary
    except ImportError:  # pragma: no cover - another numba layout: its own load
        return
    own = CPUCodeLibrary.__dict__.get("_unserialize")
    linking = CPUCodeLibrary._get_module_for_linking
    if own is None or getattr(linking, "_hylos_lazy", False):  # pragma: no cover
        return
    numba_unserialize = own.__func__

    def _unserialize(cls, codegen, state):
        name, kind, data = state
        names = _elf_defined_symbols(data[0]) if kind == "object" else None
        if names is None:
            return numba_unserialize(cls, codegen, state)
        object_code, shared_bitcode = data
        self = codegen.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._hylos_bitcode = shared_bitcode
        self._finalize_final_module()
        codegen._engine._defined_symbols |= names
        return self

    def _get_module_for_linking(self):
        bitcode = self.__dict__.pop("_hylos_bitcode", None)
        if bitcode is not None and self._shared_module is None:
            self._shared_module = ll.parse_bitcode(bitcode)
        return linking(self)

    _get_module_for_linking._hylos_lazy = True
    CPUCodeLibrary._unserialize = classmethod(_unserialize)
    CPUCodeLibrary._get_module_for_linking = _get_module_for_linking


def _elf_defined_symbols(obj) -> set[str] | None:
    """The names of the symbols an ELF-64 little-endian object defines (its symbol table's
    entries with a section), or None for another format or anything malformed."""
    import struct

    try:
        obj = bytes(obj)
        if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
            return None
        (shoff,) = struct.unpack_from("<Q", obj, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
        names = set()
        for k in range(shnum):
            base = shoff + k * shentsize
            if struct.unpack_from("<I", obj, base + 4)[0] != 2:  # SHT_SYMTAB
                continue
            offset, size, link = struct.unpack_from("<QQI", obj, base + 24)
            (strings,) = struct.unpack_from("<Q", obj, shoff + link * shentsize + 24)
            for name, _, _, section, _, _ in struct.iter_unpack(
                "<IBBHQQ", obj[offset : offset + size]
            ):
                if section and name:
                    start = strings + name
                    names.add(obj[start : obj.index(b"\0", start)].decode())
        return names or None
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):
        return None


def njit(fn, **options):
    """``fn`` compiled lazily by numba with :data:`NJIT_OPTIONS` (``options`` override them);
    call only after :func:`numba_or_none` returned numba."""
    import numba

    return numba.njit(**{**NJIT_OPTIONS, **options})(fn)


def bind_compiled(namespace: dict, **callees) -> None:
    """Bind each of ``callees`` compiled (:func:`njit`) into ``namespace`` (a module's
    ``globals()``) under its keyword: the kernels compiled after it call compiled code."""
    for name, fn in callees.items():
        namespace[name] = njit(fn)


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
        self.locked = False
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
    if not _NOTE.locked:
        _NOTE.enabled = True
        _NOTE.stream = stream


def disable_compile_note(for_good: bool = False) -> None:
    """No compile note (the default for library use); ``for_good``: not even if enabled
    later in this process (``hylos warmup``, whose steps are CLI commands)."""
    _NOTE.enabled = False
    _NOTE.locked = _NOTE.locked or for_good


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


# --- the first run on a machine whose kernels were never compiled ------------------------------
#: environment variable: "1" a first run with no compiled kernels runs interpreted while
#: ``hylos warmup`` compiles them in the background, "0" it compiles them itself (numba's
#: usual way), unset: "1" for a one-off command (analyze, optimize, slope-map, simulate: its
#: interpreted run takes seconds, compiling its kernels in the process one to ten minutes, so
#: a script or CI job waits less too), and for the long ones (sweep, reproduce: many runs, which
#: gain from compiled kernels) "1" only when stderr is a terminal (a person waiting)
BACKGROUND_ENV = "HYLOS_BACKGROUND_COMPILE"


def sources_digest() -> str:
    """A digest of what the cached kernels depend on: hylos' sources (path, size, mtime), the
    Python and numba versions (numba checks the same, per source file)."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).parent
    h = hashlib.sha256(sys.version.encode())
    try:
        from importlib.metadata import version

        h.update(version("numba").encode())
    except Exception:  # noqa: BLE001 - no metadata: the sources alone decide
        pass
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:20]


def warmup_stamp():
    """The file :func:`hylos.warmup.warm_kernels` leaves in the cache folder once every kernel
    of these sources is cached (None when caching is off)."""
    from hylos._compile_cache import configure_numba_cache, numba_cache_dir

    if not configure_numba_cache():
        return None
    return numba_cache_dir() / f"warmup-{sources_digest()}.done"


def step_stamp(label: str, stamp=None):
    """The file :func:`hylos.warmup.warm_kernels` leaves in the cache folder once the kernels of
    one warm-up step (a label of :data:`hylos.warmup.STEPS`) are cached for these sources (None
    when caching is off); ``stamp``: :func:`warmup_stamp`'s answer, if known already."""
    import hashlib

    stamp = warmup_stamp() if stamp is None else stamp
    if stamp is None:
        return None
    return stamp.with_name(f"{stamp.stem}-{hashlib.sha1(label.encode()).hexdigest()[:10]}.step")


def _background_wanted(one_off: bool = False) -> bool:
    """:data:`BACKGROUND_ENV` if set, else True for a one-off command (``one_off``) or when
    stderr is a terminal."""
    value = os.environ.get(BACKGROUND_ENV, "").strip()
    if value in ("0", "1"):
        return value == "1"
    if one_off:
        return True
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def interpret_while_compiling(stream=None, own_steps: tuple[str, ...] = ()) -> bool:
    """On a first run (no warm-up stamp for these sources, see :func:`warmup_stamp`, and not
    every one of ``own_steps``, the command's warm-up steps, stamped, see :func:`step_stamp`)
    when wanted (:data:`BACKGROUND_ENV`; a command with ``own_steps`` is a one-off one): start
    ``hylos warmup`` in a background process (one at a time: a lock file holds its pid) that
    compiles ``own_steps`` first, then the rest;
    switch this process to the interpreted path (``HYLOS_JIT=0``: same results, slower) and
    say so on ``stream``; True if it did. The command's next run is compiled as soon as its
    own steps are. Call it before any kernel is used."""
    if not jit_enabled() or not _background_wanted(one_off=bool(own_steps)):
        return False
    stamp = warmup_stamp()
    if stamp is None or stamp.exists():
        return False
    if own_steps and all(step_stamp(label, stamp).exists() for label in own_steps):
        return False
    from hylos.warmup import compile_in_background

    pid = compile_in_background(first=own_steps)
    os.environ["HYLOS_JIT"] = "0"
    stream = stream if stream is not None else sys.stderr
    print(
        "hylos: kernels not compiled yet: this run is interpreted (same results, slower) while "
        f"`hylos warmup` compiles them in the background (pid {pid}, log {stamp.parent}/"
        f"warmup.log; {BACKGROUND_ENV}=0 compiles in this process instead)",
        file=stream,
        flush=True,
    )
    return True


def _live_pid(lock) -> int | None:
    """The pid in ``lock`` if that process still runs, else None."""
    try:
        pid = int(lock.read_text().strip())
        os.kill(pid, 0)
    except (OSError, ValueError):
        return None
    return pid
