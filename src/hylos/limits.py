"""Resource bounds: sizes a user can type are checked before anything is allocated.

Every grid, log and step count derived from user input (slope-map resolutions, heightfield
sizes, simulated durations over time steps and log rates) is estimated first and refused with
:class:`~hylos.errors.ResourceLimitError` when it exceeds a documented limit; the message gives
the estimate, the limit and what would be acceptable.

Limits (module constants; the memory budget can be changed per process):

- :func:`memory_budget`: 2 GiB for one request's arrays, overridable with the environment
  variable ``HYLOS_MAX_MEMORY_GB`` (a number of GiB > 0);
- :data:`MAX_SIM_STEPS`: 1e8 physics steps per run (settling included);
- :data:`LOG_ROW_BYTES`: the memory estimate per logged sample (both engines' arrays and the
  derived channels, with margin);
- :data:`MAX_OPTIMISATIONS`: posture optimisations of one slope map;
- plausibility bounds for scenario numbers: :data:`MAX_COORDINATE` [m], :data:`MAX_SPEED` [m/s],
  :data:`MAX_HEADING_DEG`, :data:`MAX_SETTLE_TIME` [s].
"""

from __future__ import annotations

import math
import os

from hylos.errors import ResourceLimitError

#: environment variable: the memory budget in GiB.
MEMORY_ENV = "HYLOS_MAX_MEMORY_GB"
#: default memory budget of one request [bytes].
DEFAULT_MEMORY_BUDGET = 2 * 1024**3
#: physics steps of one run (duration / dt, plus the settling steps).
MAX_SIM_STEPS = 100_000_000
#: [bytes] estimated memory per logged sample (measured: ~0.9 KiB preallocated by the kinematic
#: engine, a few KiB with MuJoCo's state and sensor rows and the derived criteria).
LOG_ROW_BYTES = 4096
#: [bytes] estimated peak memory per (heading, slope) cell and leg of a batched slope map
#: (measured with tracemalloc: 1.4 KiB per leg for Hylos, 3 KiB per leg for the quadruped).
SLOPE_MAP_CELL_BYTES_PER_LEG = 4096
#: posture optimisations (SLSQP runs) of one slope map with the optimal posture.
MAX_OPTIMISATIONS = 50_000
#: [m] largest |coordinate| accepted for start positions, offsets and terrain placements.
MAX_COORDINATE = 1.0e5
#: [m/s] largest |speed| of a motion command.
MAX_SPEED = 100.0
#: [deg] largest |heading| (ten turns, as hylos.analysis: beyond it a heading is a mistake).
MAX_HEADING_DEG = 3600.0
#: [s] longest braked settling before a MuJoCo run.
MAX_SETTLE_TIME = 60.0


def memory_budget() -> int:
    """The memory budget [bytes]: ``HYLOS_MAX_MEMORY_GB`` GiB if set (> 0), else 2 GiB."""
    text = os.environ.get(MEMORY_ENV, "").strip()
    if not text:
        return DEFAULT_MEMORY_BUDGET
    try:
        gib = float(text)
    except ValueError:
        gib = math.nan
    if not (math.isfinite(gib) and gib > 0):
        raise ResourceLimitError(f"{MEMORY_ENV} = {text!r}: need a number of GiB > 0 (default 2)")
    return int(gib * 1024**3)


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable size (B, KiB, MiB, GiB, TiB, PiB, EiB)."""
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"


def check_memory(what: str, n_bytes: float, hint: str) -> None:
    """Refuse ``what`` when its estimated memory ``n_bytes`` exceeds :func:`memory_budget`."""
    budget = memory_budget()
    if not (n_bytes <= budget):  # also NaN
        raise ResourceLimitError(
            f"{what} would need about {format_bytes(n_bytes)} of memory, more than the "
            f"{format_bytes(budget)} budget ({MEMORY_ENV} raises it); {hint}"
        )


def check_count(what: str, count: float, limit: float, hint: str) -> None:
    """Refuse ``what`` when ``count`` exceeds ``limit``."""
    if not (count <= limit):
        raise ResourceLimitError(f"{what}: more than the limit of {limit:.4g}; {hint}")


def check_run_size(
    duration: float,
    dt: float,
    log_rate: float,
    *,
    settle_time: float = 0.0,
    runs: int = 1,
) -> None:
    """Refuse a simulation whose steps (``(settle_time + duration) / dt``) or log
    (``runs * duration * log_rate`` samples of :data:`LOG_ROW_BYTES`) are beyond the limits.

    duration, settle_time [s]; dt [s] the physics step; log_rate [Hz].
    """
    for label, value in (("duration", duration), ("dt", dt), ("log rate", log_rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ResourceLimitError(f"{label} = {value!r}: need a finite number > 0")
    steps = (settle_time + duration) / dt
    longest = MAX_SIM_STEPS * dt - settle_time
    check_count(
        f"a run of {duration:g} s at a {dt:g} s step is {steps:.4g} physics steps",
        steps,
        MAX_SIM_STEPS,
        f"simulate at most {longest:.4g} s at this step",
    )
    rows = runs * (duration * min(log_rate, 1.0 / dt) + 1)
    budget_rows = memory_budget() / LOG_ROW_BYTES / max(runs, 1)
    check_memory(
        f"a log of {rows:.4g} samples ({duration:g} s at {log_rate:g} Hz"
        + (f", {runs} runs" if runs > 1 else "")
        + ")",
        rows * LOG_ROW_BYTES,
        f"shorten the run to at most {budget_rows / min(log_rate, 1.0 / dt):.4g} s or lower the "
        "log rate",
    )
