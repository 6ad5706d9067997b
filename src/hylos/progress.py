"""One progress bar for every hylos command, on tqdm.

:class:`Progress` draws on a stream (stderr by default):

* on a terminal, a tqdm bar redrawn in place at most every 0.1 s of wall time
  (``label: 42%|#####     | 8.4/20.0 s [00:03<00:04, ...] postfix``);
* elsewhere (a log file, CI, a pipe), one line per 10 % of progress (and one when the label
  changes), tqdm's text without carriage returns, so logs stay short: at most ~11 lines per
  bar whatever the number of updates.

Progress is given either as increments (:meth:`Progress.update`, e.g. one finished variant)
or as an absolute value (:meth:`Progress.set`, or calling the bar ``bar(value, total)``,
e.g. simulated time [s]). A bar never raises on odd values: a total <= 0 or a non-finite value
shows as 0 %, a value beyond the total as 100 %.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from tqdm import tqdm

#: [s] minimum wall time between two redraws on a terminal.
TERMINAL_INTERVAL = 0.1
#: steps of the line-per-step output off a terminal (10: a line per 10 %).
LOG_STEPS = 10


def _tqdm():
    """tqdm's class, imported on first use (a run without progress does not load it)."""
    from tqdm import tqdm

    # no tqdm monitor thread: our bars are fed by their callers, and a campaign forks its pool
    # workers from this process (a thread at fork time is unsafe)
    tqdm.monitor_interval = 0
    return tqdm


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


def _finite(x: float, default: float = 0.0) -> float:
    if isinstance(x, int) and not isinstance(x, bool):
        return x  # counts stay integers (shown 3/10, not 3.0/10.0)
    try:
        x = float(x)
    except (TypeError, ValueError):
        return default
    return x if math.isfinite(x) else default


class Progress:
    """A progress bar: ``total`` units (variants, seconds, steps), a ``label`` in front.

    Parameters
    ----------
    total : the value at 100 % (> 0; anything else shows 0 %).
    label : text in front of the bar (a scenario name, "sweep").
    unit : unit of the counts shown (``"s"``, ``"variant"``); empty for plain numbers.
    stream : where to draw (default ``sys.stderr``).
    enabled : False draws nothing (``--no-progress``).
    terminal : force terminal (True) or log (False) mode; default: ``stream.isatty()``.

    Use as a context manager, or call :meth:`close` at the end (a terminal bar then ends its
    line; a log gets no extra line).
    """

    def __init__(
        self,
        total: float,
        label: str = "",
        unit: str = "",
        stream: TextIO | None = None,
        enabled: bool = True,
        terminal: bool | None = None,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(enabled)
        self.terminal = _is_terminal(self.stream) if terminal is None else bool(terminal)
        self.total = max(_finite(total), 0)
        self.label = str(label)
        self.unit = str(unit)
        self.value = 0
        self.postfix = ""
        self._last_step = -1
        self._last_label: str | None = None
        self._closed = False
        self._bar: tqdm | None = None
        if self.enabled and self.terminal:
            self._bar = _tqdm()(
                total=self.total if self.total > 0 else None,
                desc=self.label or None,
                unit=self.unit or "it",
                file=self.stream,
                mininterval=TERMINAL_INTERVAL,
                miniters=0,
                dynamic_ncols=True,
                leave=True,
                bar_format=None,
            )
        self._clock = time.perf_counter
        self._start = self._clock()
        self._draw()  # the 0 % line / the empty bar

    # -- feeding it -------------------------------------------------------------------------
    def update(self, n: float = 1) -> None:
        """Advance by ``n`` units."""
        self.set(self.value + _finite(n))

    def set(self, value: float, total: float | None = None) -> None:
        """Set the absolute progress ``value`` (and the ``total`` if it changed)."""
        if total is not None:
            total = max(_finite(total), 0)
            if total != self.total:
                self.total = total
                if self._bar is not None:
                    self._bar.total = total if total > 0 else None
        self.value = max(_finite(value), 0)
        self._draw()

    def __call__(self, value: float, total: float | None = None) -> None:
        """``bar(value, total)``: the callback form of :meth:`set` (e.g. ``(t, duration)``)."""
        self.set(value, total)

    def set_label(self, label: str) -> None:
        """Change the text in front of the bar (off a terminal: a line is written)."""
        self.label = str(label)
        if self._bar is not None:
            self._bar.set_description_str(self.label or None, refresh=False)
        self._draw()

    def set_postfix(self, text: str) -> None:
        """Text after the bar (``ok 12, failed 1, running 2``); shown at the next draw."""
        self.postfix = str(text)
        if self._bar is not None:
            self._bar.set_postfix_str(self.postfix, refresh=False)
        self._draw()

    @property
    def fraction(self) -> float:
        """Progress in [0, 1] (0 when the total is not positive)."""
        if self.total <= 0:
            return 0.0
        return min(max(self.value / self.total, 0.0), 1.0)

    # -- drawing ----------------------------------------------------------------------------
    def _draw(self) -> None:
        if not self.enabled or self._closed:
            return
        if self._bar is not None:
            shown = min(self.value, self.total) if self.total > 0 else self.value
            delta = shown - self._bar.n
            if delta:
                self._bar.update(delta)  # tqdm rate-limits the redraws (mininterval)
            elif self.fraction >= 1.0:
                self._bar.refresh()
            return
        step = int(self.fraction * LOG_STEPS + 1e-9)
        if step > self._last_step or self.label != self._last_label:
            self._last_step = max(step, self._last_step)
            self._last_label = self.label
            self._write_line()

    def text(self) -> str:
        """The current line (tqdm's meter text)."""
        total = self.total if self.total > 0 else None
        shown = min(self.value, self.total) if total else self.value
        line = _tqdm().format_meter(
            shown,
            total,
            self._clock() - self._start,
            ncols=None,
            prefix=self.label,
            unit=self.unit or "it",
            postfix=self.postfix or None,
            ascii=True,
        )
        return line.rstrip()

    def _write_line(self) -> None:
        try:
            self.stream.write(self.text() + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: progress is not worth a crash
            self.enabled = False

    def close(self) -> None:
        """End the bar (a terminal bar ends its line)."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            try:
                self._bar.close()
            except (OSError, ValueError):
                pass

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
