"""The ``hylos`` script's exit (hylos.cli.main.run / exit_now): exit handlers run, output
flushed, the status kept, the interpreter's teardown skipped (a one-off process's last ~0.13 s)."""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import hylos
from hylos.cli import main as cli_main

SRC = str(Path(hylos.__file__).parent.parent)


class _Exited(Exception):
    pass


def _fake_exit(monkeypatch):
    calls = []

    def fake_exit(code):
        calls.append(("_exit", code))
        raise _Exited

    monkeypatch.setattr(atexit, "_run_exitfuncs", lambda: calls.append(("handlers",)))
    monkeypatch.setattr(os, "_exit", fake_exit)
    return calls


def test_exit_now_runs_the_handlers_then_ends_with_the_status(monkeypatch):
    calls = _fake_exit(monkeypatch)
    with pytest.raises(_Exited):
        cli_main.exit_now(2)
    assert calls == [("handlers",), ("_exit", 2)]


def test_exit_now_leaves_the_usual_exit_while_another_thread_runs(monkeypatch):
    calls = _fake_exit(monkeypatch)
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)  # not a daemon: Python would wait for it
    worker.start()
    try:
        with pytest.raises(SystemExit) as exc:
            cli_main.exit_now(130)
        assert exc.value.code == 130 and calls == []
    finally:
        stop.set()
        worker.join()


def _script(body: str) -> subprocess.CompletedProcess:
    """``body`` then hylos' console-script entry (run) in a new interpreter."""
    code = (
        "import atexit, os, sys\n"
        "class Teardown:\n"
        "    def __del__(self, write=os.write):\n"
        "        write(1, b'interpreter teardown')\n"
        "kept = Teardown()  # freed only by the interpreter's teardown\n"
        "atexit.register(lambda: print('exit handler ran', flush=True))\n"
        f"{body}\n"
        "from hylos.cli.main import run\n"
        "run()\n"
    )
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )


def test_the_script_flushes_its_output_runs_exit_handlers_and_keeps_the_status():
    done = _script("sys.argv = ['hylos', 'robots', '--json']")
    assert done.returncode == 0, done.stderr
    head, _, _ = done.stdout.rpartition("exit handler ran")
    assert json.loads(head)  # the whole JSON: nothing lost in a buffer
    assert "interpreter teardown" not in done.stdout  # the teardown was skipped
    # (the same process ended by Python's own exit, as the old script did, prints it)
    usual = _script(
        "sys.argv = ['hylos', 'robots']\n"
        "import hylos.cli.main as m\n"
        "m.run = lambda: sys.exit(m.main())"
    )
    assert usual.returncode == 0 and "interpreter teardown" in usual.stdout
    bad = _script("sys.argv = ['hylos', 'analyze', '--slope', 'steep']")
    assert bad.returncode == 2
    assert "hylos: error:" in bad.stderr and "exit handler ran" in bad.stdout


def test_python_dash_m_hylos_is_the_script():
    env = {**os.environ, "PYTHONPATH": SRC}
    done = subprocess.run(
        [sys.executable, "-m", "hylos", "--version"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0 and hylos.__version__ in done.stdout
