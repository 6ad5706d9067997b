"""A fast one-off process and a note while compiling (hylos._jit, the lazy CLI, warmup)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import hylos
import hylos._jit as jit

SRC = str(Path(hylos.__file__).parent.parent)
HEAVY = ("scipy", "matplotlib", "mujoco", "numba", "pandas")


def _python(code: str, **env) -> subprocess.CompletedProcess:
    full = {**os.environ, "PYTHONPATH": SRC, **env}
    return subprocess.run(
        [sys.executable, "-c", code], env=full, capture_output=True, text=True, timeout=300
    )


def test_import_hylos_loads_no_heavy_library():
    code = f"import sys, hylos; print([m for m in {HEAVY!r} if m in sys.modules])"
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_a_kinematic_run_without_figures_loads_neither_mujoco_nor_matplotlib(tmp_path):
    code = (
        "import sys\nfrom hylos.cli.main import main\n"
        "argv = ['simulate', 'paper-exp-slopes', '--engine', 'kinematic', '--duration', '0.3',"
        f" '--no-figure', '--no-progress', '--out', {str(tmp_path / 'o')!r}]\n"
        "assert main(argv) == 0\n"
        "print([m for m in ('mujoco', 'matplotlib', 'pandas') if m in sys.modules])"
    )
    r = _python(code, HYLOS_JIT="0")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert 0 < summary["wall_time_s"] < summary["process_time_s"]
    assert summary["process_real_time_factor"] == pytest.approx(
        summary["simulated_time_s"] / summary["process_time_s"]
    )
    assert summary["compile_time_s"] == 0.0  # HYLOS_JIT=0: nothing compiled


def test_the_runs_time_leaves_out_the_kernels_loaded_during_it(monkeypatch, tmp_path):
    """summary.json's wall_time_s / real_time_factor are the simulation's own: the kernels
    loaded (or compiled) during the run are kernel_time_s, said on the printed line."""
    import time

    from hylos.cli import simulate as cli_simulate
    from hylos.cli.main import main

    real = cli_simulate.ENGINES["kinematic"]
    out = tmp_path / "o"
    argv = ["simulate", "paper-exp-slopes", "--engine", "kinematic", "--duration", "0.3"]
    # its kernels compiled or loaded in this process first (an empty cache would compile them
    # inside the run below and add that time)
    assert main([*argv, "--no-figure", "--no-progress", "--out", str(tmp_path / "w")]) == 0
    took = []

    def engine_loading_kernels(sc):
        t0 = time.perf_counter()
        time.sleep(0.2)
        jit._LOADS[0] += 0.2  # as if loading kernels took that long
        log = real(sc)
        took.append(time.perf_counter() - t0)
        return log

    monkeypatch.setitem(cli_simulate.ENGINES, "kinematic", engine_loading_kernels)
    assert main([*argv, "--no-figure", "--no-progress", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kernel_time_s"] == pytest.approx(0.2, abs=0.05)
    # without the kernels' 0.2 s, the run's own time is left
    assert 0 < summary["wall_time_s"] <= took[0] - 0.15
    assert summary["real_time_factor"] == pytest.approx(0.3 / summary["wall_time_s"])


def test_the_lazy_parser_has_the_commands_own_help_lines():
    from hylos.cli.main import COMMANDS, build_parser

    full = build_parser()
    sub = next(a for a in full._actions if a.dest == "command")
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert list(helps) == list(COMMANDS)
    assert helps == {name: help_line for name, (_, _, help_line) in COMMANDS.items()}
    lazy = build_parser(only="robots")
    sub = next(a for a in lazy._actions if a.dest == "command")
    assert {a.dest: a.help for a in sub._choices_actions} == helps


def test_process_age_is_positive_and_bounded():
    age = jit.process_age_s()
    assert age is not None and 0 < age < 1e6


def _fresh_note(monkeypatch, after: float) -> io.StringIO:
    note = jit._CompileNote()
    monkeypatch.setattr(jit, "_NOTE", note)
    monkeypatch.setattr(jit, "NOTE_AFTER_S", after)
    stream = io.StringIO()
    jit.enable_compile_note(stream)
    return stream


def test_compile_note_written_once_when_compiling_is_long(monkeypatch):
    stream = _fresh_note(monkeypatch, after=0.0)
    for _ in range(3):  # three compilations (nested ones count once)
        jit._NOTE.start()
        jit._NOTE.start()
        jit._NOTE.end()
        jit._NOTE.end()
    assert stream.getvalue() == jit.COMPILE_NOTE + "\n"
    assert jit.compile_seconds() > 0


def test_no_compile_note_for_short_compiles_or_when_disabled(monkeypatch):
    stream = _fresh_note(monkeypatch, after=60.0)
    jit._NOTE.start()
    jit._NOTE.end()
    assert stream.getvalue() == ""
    stream = _fresh_note(monkeypatch, after=0.0)
    jit.disable_compile_note()
    jit._NOTE.start()
    jit._NOTE.end()
    assert stream.getvalue() == ""


def test_compile_note_comes_from_numba_compile_events(monkeypatch):
    numba = jit.numba_or_none()
    if numba is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    stream = _fresh_note(monkeypatch, after=0.0)
    jit._NOTE.install(numba)

    def twice(x):
        return 2.0 * x

    kernel = jit.njit(twice, cache=False)
    assert kernel(1.5) == 3.0
    assert stream.getvalue() == jit.COMPILE_NOTE + "\n"
    assert kernel(2.5) == 5.0  # compiled already: no second note
    assert stream.getvalue().count(jit.COMPILE_NOTE) == 1


def test_warmup_command_without_numba_says_so(capsys):
    from hylos.cli.main import main

    os.environ["HYLOS_JIT"], old = "0", os.environ.get("HYLOS_JIT")
    try:
        assert main(["warmup"]) == 0
    finally:
        if old is None:
            del os.environ["HYLOS_JIT"]
        else:
            os.environ["HYLOS_JIT"] = old
    assert "nothing to compile" in capsys.readouterr().err


@pytest.mark.slow
def test_warmup_caches_the_kernels_of_a_kinematic_run(tmp_path):
    """After ``hylos warmup`` a kinematic run compiles nothing (all loaded from the cache), for
    Hylos and for a zoo vehicle (a kinematic tree: before the warm-up's tree step, the first
    such run compiled for 88 s wall, 32 s CPU)."""
    env = {**os.environ, "PYTHONPATH": SRC, "HYLOS_CACHE_DIR": str(tmp_path / "c")}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("HYLOS_JIT", None)
    cli = [sys.executable, "-m", "hylos"]
    done = subprocess.run([*cli, "warmup"], env=env, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "o"
    argv = ["simulate", "paper-exp-slopes", "--engine", "kinematic", "--no-figure"]
    run = subprocess.run(
        [*cli, *argv, "--out", str(out)], env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr
    assert jit.COMPILE_NOTE not in run.stderr
    assert json.loads((out / "summary.json").read_text())["compile_time_s"] == 0.0
    zoo = Path(__file__).resolve().parents[1] / "examples" / "vehicles" / "quad_steer.toml"
    argv = ["simulate", str(zoo), "--engine", "kinematic", "--duration", "1", "--no-figure"]
    run = subprocess.run(
        [*cli, *argv, "--out", str(out)], env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr
    assert jit.COMPILE_NOTE not in run.stderr
    assert json.loads((out / "summary.json").read_text())["compile_time_s"] == 0.0


class _FakeChild:
    pid = 4242


def _first_run(monkeypatch, tmp_path, background: str, stamped: bool):
    """interpret_while_compiling with a stamp in tmp_path and no real child process."""
    stamp = tmp_path / "warmup-x.done"
    if stamped:
        stamp.write_text("done")
    monkeypatch.setattr(jit, "warmup_stamp", lambda: stamp)
    monkeypatch.setenv(jit.BACKGROUND_ENV, background)
    monkeypatch.setenv("HYLOS_JIT", "1")
    started = []

    def popen(cmd, **kwargs):
        started.append((cmd, kwargs["env"]))
        return _FakeChild()

    monkeypatch.setattr(subprocess, "Popen", popen)
    stream = io.StringIO()
    return jit.interpret_while_compiling(stream), started, stream.getvalue()


def test_first_run_interprets_while_warmup_compiles_in_the_background(monkeypatch, tmp_path):
    did, started, said = _first_run(monkeypatch, tmp_path, "1", stamped=False)
    assert did and os.environ["HYLOS_JIT"] == "0"  # this process: interpreted path
    assert jit.numba_or_none() is None
    [(cmd, env)] = started
    assert cmd[-2:] == ["hylos", "warmup"] and "HYLOS_JIT" not in env
    assert env[jit.BACKGROUND_ENV] == "0"
    assert (tmp_path / "warmup.pid").read_text() == "4242"
    assert "interpreted" in said and "pid 4242" in said and len(said.splitlines()) == 1


def test_no_background_compile_once_warm_or_when_not_wanted(monkeypatch, tmp_path):
    for background, stamped in (("1", True), ("0", False)):
        did, started, said = _first_run(monkeypatch, tmp_path, background, stamped)
        assert not did and not started and said == ""
        assert os.environ["HYLOS_JIT"] == "1"


def test_unset_a_one_off_command_goes_background_off_a_terminal_too(monkeypatch):
    """HYLOS_BACKGROUND_COMPILE unset: a one-off command (one with warm-up steps of its own)
    runs interpreted while compiling in the background wherever it runs (a script, CI); a
    long command (sweep, reproduce) does so only at a terminal; set, the variable decides."""

    class _Stderr:
        def __init__(self, tty):
            self.tty = tty

        def isatty(self):
            return self.tty

    monkeypatch.delenv(jit.BACKGROUND_ENV, raising=False)
    for tty in (False, True):
        monkeypatch.setattr(sys, "stderr", _Stderr(tty))
        assert jit._background_wanted(one_off=True)
        assert jit._background_wanted(one_off=False) is tty
        for value in ("0", "1"):
            monkeypatch.setenv(jit.BACKGROUND_ENV, value)
            assert jit._background_wanted(one_off=True) is (value == "1")
            assert jit._background_wanted(one_off=False) is (value == "1")
        monkeypatch.delenv(jit.BACKGROUND_ENV)


def test_sources_digest_changes_with_a_source_file(tmp_path, monkeypatch):
    before = jit.sources_digest()
    assert jit.sources_digest() == before  # stable
    target = Path(jit.__file__)
    st = target.stat()
    try:
        os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
        assert jit.sources_digest() != before
    finally:
        os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns))


def test_warmup_steps_call_functions_and_report_each(monkeypatch):
    from hylos import warmup

    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    called = []
    monkeypatch.setattr(jit, "compile_seconds", lambda: called.append(1) or 0.0)
    seen = []
    done = warmup.warm_kernels(
        steps=[("a function", ("hylos._jit:compile_seconds",))],
        report=lambda label, s: seen.append(label),
    )
    assert called == [1] and seen == ["a function"]
    assert [label for label, _ in done] == ["a function"] and done[0][1] >= 0
    labels = [label for label, _ in warmup.STEPS]
    assert labels.index("posture objective kernel") < labels.index("optimal posture")


def test_numba_starts_without_scipy_linalg_and_loads_cached_kernels_lightly(tmp_path):
    """A kernel loaded from the cache does not refresh numba's whole target context (its
    lowering registries, e.g. numba.typed.typeddict, and SciPy's linear algebra for numba's
    BLAS probe) while the first process, which compiles it, does; both give the kernel's
    result, and SciPy's linear algebra still imports afterwards."""
    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    (tmp_path / "tiny_kernel.py").write_text("def triple(x):\n    return 3.0 * x\n")
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r})\n"
        "from hylos._jit import njit, numba_or_none\n"
        "numba_or_none()\n"
        "import tiny_kernel\n"
        "y = njit(tiny_kernel.triple)(2.0)\n"
        "print(y, 'scipy.linalg' in sys.modules, 'numba.typed.typeddict' in sys.modules)\n"
        "import scipy.linalg.cython_lapack\n"
    )
    env = {"HYLOS_CACHE_DIR": str(tmp_path / "cache"), "HYLOS_JIT": "1"}
    first, second = _python(code, **env), _python(code, **env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stdout.split() == ["6.0", "True", "True"]  # compiled: full refresh
    assert second.stdout.split() == ["6.0", "False", "False"]  # loaded: runtime only


def test_a_cached_kernel_loads_without_its_bitcode_and_still_links_into_a_new_one(tmp_path):
    """hylos._jit loads a cached kernel's machine code without parsing its LLVM bitcode (the
    names it defines from the ELF symbol table); a kernel compiled later in the same process
    that calls it still links it in (the bitcode parsed then), with the right results."""
    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    (tmp_path / "tiny_calls.py").write_text(
        "def triple(x):\n    return 3.0 * x\n\n\n"
        "def call_twice(x):\n    return _triple(x) + _triple(1.0)\n"
    )
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r})\n"
        "from hylos._jit import njit, numba_or_none, load_seconds\n"
        "numba_or_none()\n"
        "import llvmlite.binding as ll\n"
        "parsed = []\n"
        "parse = ll.parse_bitcode\n"
        "ll.parse_bitcode = lambda b: parsed.append(1) or parse(b)\n"
        "import tiny_calls\n"
        "tiny_calls._triple = njit(tiny_calls.triple)\n"
        "a = tiny_calls._triple(2.0)\n"
        "n_load = len(parsed)\n"
        "b = njit(tiny_calls.call_twice, cache=False)(2.0)\n"  # compiled here: links triple
        "print(a, b, n_load, len(parsed) > n_load, load_seconds() > 0)\n"
    )
    env = {"HYLOS_CACHE_DIR": str(tmp_path / "cache"), "HYLOS_JIT": "1"}
    first, second = _python(code, **env), _python(code, **env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert second.stdout.split() == ["6.0", "9.0", "0", "True", "True"]  # loaded, then linked
    assert first.stdout.split()[:2] == ["6.0", "9.0"]


def test_a_cached_hylos_kernel_loads_without_numbas_extension_scan(tmp_path):
    """numba reads every installed package's entry points (its extensions) before a kernel's
    first call; for a hylos kernel loaded from the cache it does not (a kernel compiled does:
    numba's compiler scans them first), and the kernel's result is the same."""
    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    (tmp_path / "tiny_scan.py").write_text("def triple(x):\n    return 3.0 * x\n")
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r})\n"
        "from hylos._jit import njit, numba_or_none\n"
        "numba_or_none()\n"
        "from numba.core import entrypoints\n"
        "import tiny_scan\n"
        "import hylos._jit\n"
        "hylos._jit.OWN_MODULES += ('tiny_scan',)  # as a kernel of hylos\n"
        "print(njit(tiny_scan.triple)(2.0), entrypoints._already_initialized)\n"
    )
    env = {"HYLOS_CACHE_DIR": str(tmp_path / "cache"), "HYLOS_JIT": "1"}
    first, second = _python(code, **env), _python(code, **env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stdout.split() == ["6.0", "True"]  # compiled: extensions looked for
    assert second.stdout.split() == ["6.0", "False"]  # loaded from the cache: no scan


def test_elf_defined_symbols_are_the_names_numba_reads_from_the_bitcode():
    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    import llvmlite.binding as ll
    import numba

    @numba.njit(cache=False)
    def kernel(x):
        return x * x + 1.0

    kernel(2.0)
    library = kernel.overloads[kernel.signatures[0]].library
    _, kind, (object_code, bitcode) = library.serialize_using_object_code()
    assert kind == "object"
    module = ll.parse_bitcode(bitcode)
    defined = {
        g.name for gs in (module.functions, module.global_variables) for g in gs
        if not g.is_declaration
    }  # fmt: skip
    names = jit._elf_defined_symbols(object_code)
    assert defined <= names and len(names - defined) <= 1  # and the file symbol
    assert jit._elf_defined_symbols(b"not an object") is None


def test_one_background_warmup_at_a_time_and_steps_by_name(monkeypatch, tmp_path):
    """hylos.warmup.compile_in_background (the one background-compile mechanism) starts
    ``hylos warmup --step ...`` for the steps asked, writes its pid, and starts nothing while
    that process lives; an unknown step label is refused with the labels known."""
    from hylos import warmup
    from hylos.errors import InvalidParameterError

    monkeypatch.setattr(jit, "warmup_stamp", lambda: tmp_path / "warmup-x.done")
    started = []

    class _Alive:
        pid = os.getpid()  # a live process

    def popen(cmd, **kwargs):
        started.append(cmd)
        return _Alive()

    monkeypatch.setattr(subprocess, "Popen", popen)
    assert warmup.compile_in_background(("hylos.posture.sqp:compiled_solver",)) == os.getpid()
    assert started[0][-4:] == ["hylos", "warmup", "--step", "hylos.posture.sqp:compiled_solver"]
    assert (tmp_path / "warmup.pid").read_text() == str(os.getpid())
    assert warmup.compile_in_background() == os.getpid() and len(started) == 1
    assert warmup.select_steps(["posture analysis"]) == [
        ("posture analysis", dict(warmup.STEPS)["posture analysis"])
    ]
    with pytest.raises(InvalidParameterError, match="posture analysis"):
        warmup.select_steps(["no such step"])


def test_warmup_refuses_an_unknown_step_in_one_line(monkeypatch, capsys):
    from hylos.cli.main import main

    monkeypatch.setenv("HYLOS_JIT", "1")
    assert main(["warmup", "--step", "no such step"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hylos: error: unknown warm-up step 'no such step'")
    assert len(err.splitlines()) == 1


def test_every_commands_warmup_steps_are_steps():
    from hylos import warmup

    labels = dict(warmup.STEPS)
    for command, steps in warmup.COMMAND_STEPS.items():
        assert steps and all(step in labels for step in steps), command
    assert warmup.command_steps("simulate", "mujoco") == (
        "MuJoCo simulation, Hylos, sub-optimal posture control",
    )
    assert all("kinematic" in s for s in warmup.command_steps("simulate", "kinematic"))
    assert warmup.command_steps("reproduce") == ()  # compiled only once every step is
    ordered = warmup.ordered_steps(["optimal posture"])
    assert ordered[0][0] == "optimal posture" and sorted(ordered) == sorted(warmup.STEPS)


def test_a_first_run_has_its_commands_kernels_compiled_first(monkeypatch, tmp_path):
    """The background warm-up of a first run compiles the command's own steps first (then the
    rest); once those are stamped, the command runs compiled before the whole warm-up ends."""
    own = ("posture analysis",)
    monkeypatch.setattr(jit, "warmup_stamp", lambda: tmp_path / "warmup-x.done")
    monkeypatch.setenv(jit.BACKGROUND_ENV, "1")
    monkeypatch.setenv("HYLOS_JIT", "1")
    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda cmd, **kw: started.append(cmd) or _FakeChild())
    assert jit.interpret_while_compiling(io.StringIO(), own_steps=own)
    assert started[0][-4:] == ["hylos", "warmup", "--first", "posture analysis"]
    monkeypatch.setenv("HYLOS_JIT", "1")  # the run above switched this process off
    (tmp_path / "warmup.pid").unlink()
    jit.step_stamp("posture analysis").write_text("cached")
    assert not jit.interpret_while_compiling(io.StringIO(), own_steps=own)  # compiled now
    # another command: its own steps not stamped, so interpreted, its steps first
    assert jit.interpret_while_compiling(io.StringIO(), own_steps=("optimal posture",))
    assert started[1][-2:] == ["--first", "optimal posture"]


def test_warm_kernels_stamps_each_step_done(monkeypatch, tmp_path):
    from hylos import warmup

    if jit.numba_or_none() is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    monkeypatch.setattr(jit, "warmup_stamp", lambda: tmp_path / "warmup-x.done")
    assert not jit.step_stamp("a tiny step").exists()
    warmup.warm_kernels((("a tiny step", ("os:getpid",)),))
    assert jit.step_stamp("a tiny step").exists()
    assert jit.step_stamp("a tiny step") != jit.step_stamp("another step")


def test_the_background_warmup_runs_at_a_lower_priority(monkeypatch, tmp_path):
    """The warm-up a first run starts is niced (BACKGROUND_NICE) once started, so the
    interpreted run that waits for nothing keeps its share of the CPU (and does not wait for
    a deprioritised child to start)."""
    from hylos import warmup

    seen, lowered = [], []
    monkeypatch.setattr(jit, "warmup_stamp", lambda: tmp_path / "warmup-x.done")
    monkeypatch.setattr(subprocess, "Popen", lambda cmd, **kw: seen.append(kw) or _FakeChild())
    monkeypatch.setattr(warmup, "lower_priority", lowered.append)
    warmup.compile_in_background()
    assert "preexec_fn" not in seen[0] and seen[0]["start_new_session"]
    assert lowered == [_FakeChild.pid]
    monkeypatch.undo()  # the real Popen again
    code = "import sys; sys.stdin.readline(); print(open('/proc/self/autogroup').read())"
    child = subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    try:
        base = os.getpriority(os.PRIO_PROCESS, child.pid)
        warmup.lower_priority(child.pid)
        assert os.getpriority(os.PRIO_PROCESS, child.pid) == min(base + warmup.BACKGROUND_NICE, 19)
        group, _ = child.communicate("go\n", timeout=60)
    finally:
        child.kill()
    # with autogroups the CPU is shared between sessions before nice values count: the
    # warm-up's own session is lowered too
    if Path("/proc/self/autogroup").exists():
        assert group.split()[-2:] == ["nice", str(warmup.BACKGROUND_NICE)]
        mine = Path("/proc/self/autogroup").read_text()
        same = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        try:  # a child in this session: its (our) autogroup is left alone
            warmup.lower_priority(same.pid)
            assert Path("/proc/self/autogroup").read_text() == mine
        finally:
            same.kill()
