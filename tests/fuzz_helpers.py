"""Shared pieces of the fuzz suite (tests/test_fuzz_*.py): profiles, strategies, oracles.

Profiles (select with ``HYPOTHESIS_PROFILE``):

- ``default`` (what ``make test`` runs): few examples per test, derandomised (the same
  examples on every run, so a failure in ``make test`` is reproducible), whole suite ~1 min;
- ``long``: 20x the examples, random seeds, for a fuzzing session
  (``HYPOTHESIS_PROFILE=long python -m pytest tests/test_fuzz_*.py``).

The oracle of every test is the reliability contract of the library and the CLI: either a
valid, finite result, or a :class:`hylos.errors.HylosError` subclass (the CLI: exit status 2
with exactly one ``hylos: error: ...`` line and no traceback); never a bare NumPy/SciPy/
KeyError/TypeError, never a NaN in a result documented finite.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, event, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from hylos.errors import HylosError

# --- profiles ---------------------------------------------------------------------------------
_COMMON = dict(
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    deadline=None,  # the first example of a test may compile numba kernels; see SLOW_CALL_S
    print_blob=True,
)
settings.register_profile("default", max_examples=12, derandomize=True, **_COMMON)
settings.register_profile("long", max_examples=240, derandomize=False, **_COMMON)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "default")
settings.load_profile(PROFILE)


def examples(n: int) -> int:
    """``n`` examples in the default profile, 20 n in the long one."""
    return n * 20 if PROFILE == "long" else n


#: [s] longest any one fuzzed call may take once its kernels are compiled ("never a hang")
SLOW_CALL_S = 20.0

# --- strategies -------------------------------------------------------------------------------
#: text that argparse or float() may mis-handle
NASTY_NUMBER_TEXT = (
    "nan", "NaN", "-nan", "inf", "-inf", "+inf", "Infinity", "1e308", "1e309", "-1e308",
    "1e-320", "-0", "0", "0.0", "1e-12", "-1e-12", "1_000", "0x10", "1,5", "", " ", "abc",
    "\u0661", "\uff11", "True", "None", "[1]", "1e", "--", "-",
)  # fmt: skip

finite_floats = st.floats(allow_nan=False, allow_infinity=False)
any_floats = st.floats(allow_nan=True, allow_infinity=True)
extreme_floats = st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0.0, -0.0, 1e9, -1e9, 5e-324]
)
#: numbers a user may throw at a float parameter: ordinary, extreme, non-finite
numbers = st.one_of(finite_floats, extreme_floats, st.integers(-(10**12), 10**12))
#: argv-safe text (no NUL: a real argv cannot hold one)
argv_text = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12
)


def number_text(lo: float | None = None, hi: float | None = None) -> st.SearchStrategy[str]:
    """A command-line value for a numeric flag: a number written in some way, or junk; with
    ``lo``, ``hi`` half of the values are plausible ones in [lo, hi] (so the command runs)."""
    junk = st.one_of(
        st.sampled_from(NASTY_NUMBER_TEXT),
        numbers.map(repr),
        st.floats(-1e6, 1e6).map(lambda x: f"{x:g}"),
        argv_text,
    )
    if lo is None:
        return junk
    plausible = st.floats(lo, hi).map(lambda x: f"{x:.6g}")
    return st.one_of(plausible, plausible, plausible, junk)


def flag_values(flags: dict[str, st.SearchStrategy[str]]) -> st.SearchStrategy[list[str]]:
    """argv fragments: a random subset of ``flags``, each with a generated value."""
    names = sorted(flags)

    @st.composite
    def build(draw) -> list[str]:
        chosen = draw(st.lists(st.sampled_from(names), unique=True, max_size=len(names)))
        argv: list[str] = []
        for name in chosen:
            strategy = flags[name]
            if strategy is None:  # a switch
                argv.append(name)
            else:
                argv += [name, draw(strategy)]
        return argv

    return build()


toml_scalars = st.one_of(
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    any_floats,
    extreme_floats,
    st.text(max_size=8),
    st.sampled_from(["hylos", "quadruped", "csv", "parquet", "kinematic", "mujoco", "none"]),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)

# --- a small TOML writer (tomllib reads only) ---------------------------------------------------


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def toml_value(value) -> str:
    """TOML text of a value (bool, int, float incl. nan/inf, str, list, dict as inline table)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")


def dumps_toml(data: dict) -> str:
    """TOML document of a dict whose top-level dict values are written as [sections]."""
    top = [f"{_toml_key(k)} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    lines = list(top)
    for name, table in data.items():
        if not isinstance(table, dict):
            continue
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        lines.append(f"\n[{_toml_key(name)}]")
        lines += [f"{_toml_key(k)} = {toml_value(v)}" for k, v in plain.items()]
        for sub, subtable in table.items():
            if isinstance(subtable, dict):
                lines.append(f"\n[{_toml_key(name)}.{_toml_key(sub)}]")
                lines += [f"{_toml_key(k)} = {toml_value(v)}" for k, v in subtable.items()]
    return "\n".join(lines) + "\n"


@st.composite
def mutated_table(draw, base: dict, extra_keys: Sequence[str] = ()) -> dict:
    """``base`` (a parsed TOML document) with 1-3 keys changed, added or removed."""
    import copy

    data = copy.deepcopy(base)
    paths: list[tuple[str, ...]] = []

    def walk(d: dict, prefix: tuple[str, ...]) -> None:
        for k, v in d.items():
            paths.append(prefix + (k,))
            if isinstance(v, dict):
                walk(v, prefix + (k,))

    walk(data, ())
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        parent = data
        for k in path[:-1]:
            parent = parent.get(k) if isinstance(parent, dict) else None
        if not isinstance(parent, dict):
            continue
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if action == "delete":
            parent.pop(path[-1], None)
        elif action == "add":
            key = draw(st.one_of(st.sampled_from(list(extra_keys) or ["x"]), st.text(max_size=6)))
            parent[key] = draw(toml_values)
        else:
            old = parent.get(path[-1])
            if isinstance(old, (int, float)) and not isinstance(old, bool):
                parent[path[-1]] = draw(st.one_of(numbers, toml_values))
            else:
                parent[path[-1]] = draw(toml_values)
    return data


# --- oracles ----------------------------------------------------------------------------------


def check_run_folder(run: CliRun, out) -> None:
    """``hylos simulate``'s outputs: exit 0 has a strict-JSON summary and a log; exit 3 (a run
    the safety monitor calls not valid) a summary with ``valid = false``; exit 2 leaves no
    summary or log under its final name."""
    from pathlib import Path

    out = Path(out)
    if run.code in (0, 3):
        summary = strict_json((out / "summary.json").read_text())
        assert summary.get("valid", True) is (run.code == 0), (run.argv, summary.get("valid"))
        assert (out / "log.csv").is_file() or (out / "log.parquet").is_file(), run.argv
    else:
        left = sorted(p.name for p in out.glob("*")) if out.exists() else []
        assert "summary.json" not in left and "log.csv" not in left, (run.argv, left)


@dataclass
class CliRun:
    argv: list[str]
    code: int
    out: str
    err: str


def run_cli(argv: Sequence[str]) -> CliRun:
    """``hylos.cli.main.main(argv)`` with stdout/stderr captured; any exception but SystemExit
    propagates (it would be a traceback for the user)."""
    from hylos.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse (usage errors, --help, --version)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    return CliRun(list(argv), int(code), out.getvalue(), err.getvalue())


def _reject_constant(name: str):
    raise AssertionError(f"non-finite number {name} in the JSON output")


def strict_json(text: str):
    """json.loads refusing NaN/Infinity (a NaN must never reach an output)."""
    return json.loads(text, parse_constant=_reject_constant)


_NAN_WORD = re.compile(r"(?<![A-Za-z])nan(?![A-Za-z])", re.IGNORECASE)


def check_cli_run(run: CliRun, ok_codes: Sequence[int] = (0, 2, 3), json_out: bool = False):
    """The CLI contract: a known exit status, one error line and no traceback on failure,
    no NaN in the output on success."""
    where = f"argv={run.argv!r}\nstderr={run.err[-2000:]!r}"
    if currently_in_test_context():  # statistics of a hypothesis run (--hypothesis-show-...)
        event(f"exit status {run.code}")
    assert run.code in ok_codes, f"exit status {run.code}\n{where}"
    assert "Traceback" not in run.err, where
    if run.code != 0:  # 2: refused; 3: ran, but the result is not admissible / not valid
        error_lines = [line for line in run.err.splitlines() if "error:" in line]
        assert len(error_lines) == 1, f"want exactly one error line\n{where}"
        assert error_lines[0].startswith("hylos: error:") or _argparse_error(error_lines[0]), where
        assert not _NAN_WORD.search(run.out), f"NaN on stdout of a failed run\n{where}"
        if run.code == 2:
            return
    if json_out and run.code == 0:
        strict_json(run.out)
    assert not _NAN_WORD.search(run.out), f"NaN in the output\n{where}\nstdout={run.out[-2000:]!r}"


#: failure classes found by the fuzz suite whose fix is pending in another branch: the generators
#: keep off these inputs and tests/test_fuzz_regressions.py holds a strict-xfail reproducer of
#: each. Remove an entry when its fix lands (its reproducer then XPASSes, which strict fails).
PENDING: dict[str, str] = {}


def pending(key: str):
    """``xfail(strict=True)`` while the fix of class ``key`` is pending in another branch."""
    import pytest

    if key not in PENDING:
        return lambda f: f
    return pytest.mark.xfail(strict=True, reason=PENDING[key])


#: argparse's own usage errors print ``usage: ...`` then ``hylos CMD: error: ...``; accepted
#: while that format is the CLI's documented one for bad flags (see test_fuzz_cli)
ACCEPT_ARGPARSE_FORMAT = "argparse-format" in PENDING


def _argparse_error(line: str) -> bool:
    return ACCEPT_ARGPARSE_FORMAT and re.match(r"hylos( [a-z-]+)*: error: ", line) is not None


def outcome(fn: Callable, *args, **kwargs):
    """Call ``fn``; return its result, or None when it raised a HylosError subclass. Any other
    exception is re-raised with the call in its message (a bare traceback for a user)."""
    try:
        return fn(*args, **kwargs)
    except HylosError:
        return None
    except Exception as exc:  # noqa: BLE001 - the point of the fuzz suite
        raise AssertionError(
            f"{getattr(fn, '__name__', fn)} raised {type(exc).__name__}: {exc}\n"
            f"args={args!r} kwargs={kwargs!r}"
        ) from exc


def assert_finite(what: str, *arrays) -> None:
    """Every array (or float) is finite."""
    for k, a in enumerate(arrays):
        arr = np.asarray(a, dtype=float)
        assert np.all(np.isfinite(arr)), f"{what}[{k}] is not finite: {arr!r}"
