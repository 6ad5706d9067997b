"""The ground-contact safety monitor of the dynamic engine: is the vehicle still on its wheels?

Two conditions, each held for ``hold`` [s] of control ticks while the vehicle has not already
tipped over, end a run:

* **lost support** (the run is *invalid*): the contact forces on the wheels carry less than
  :data:`MIN_SUPPORT` of the weight, ``|sum_i F_i| < MIN_SUPPORT m g`` (world frame; at rest the
  sum equals the weight on any slope). The vehicle is in the air (thrown by unstable contacts,
  dropped) or rests on its body or legs: its numbers are not those of a vehicle on wheels.
* **line or point support** (a *tip-over*): fewer than ``min_wheels`` wheels touch the ground,
  a wheel touching when it carries more than ``load_fraction`` of its share of the weight
  (``|F_i| > load_fraction m g / n``) or its contact point is within ``gap_fraction`` of its
  radius from the terrain. A vehicle on two wheels balances on a tip-over axis.

Pure logic on arrays (no MuJoCo): the engine feeds it the contact sensors and, when needed,
the wheel gaps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

#: the smallest share of the weight the wheels must carry (|sum F_i| / m g)
MIN_SUPPORT = 0.5
#: a wheel touches when its load exceeds this fraction of the weight's share per wheel ...
GROUND_CONTACT_FRACTION = 0.01
#: ... or when its contact point is closer to the terrain than this fraction of its radius
GROUND_CONTACT_GAP = 0.1

INVALID = "invalid"
TIPPED = "tipped"


@dataclass
class GroundContactMonitor:
    """Feed :meth:`update` at every control tick; it returns ``(kind, reason)`` once a condition
    has held for ``hold`` [s] (kind :data:`INVALID` or :data:`TIPPED`), else None.

    weight : m g [N]; n_wheels; min_wheels : capped at n_wheels; hold [s];
    wheel_radius : (n,) [m].
    """

    weight: float
    n_wheels: int
    min_wheels: int
    hold: float
    wheel_radius: np.ndarray
    _unsupported_since: float | None = field(default=None, init=False)
    _few_since: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.min_wheels = min(self.min_wheels, self.n_wheels)
        self.load_floor = GROUND_CONTACT_FRACTION * self.weight / self.n_wheels

    def reset(self) -> None:
        self._unsupported_since = None
        self._few_since = None

    def update(
        self, t: float, forces: np.ndarray, gaps: Callable[[], np.ndarray]
    ) -> tuple[str, str] | None:
        """``forces`` (n, 3) [N] on the wheels, world frame; ``gaps()`` (n,) [m] wheel-terrain
        distances (called only when fewer than ``min_wheels`` wheels are loaded)."""
        f = np.asarray(forces, dtype=float).reshape(self.n_wheels, 3)
        support = float(np.linalg.norm(f.sum(axis=0))) / self.weight
        if not math.isfinite(support) or support < MIN_SUPPORT:
            if self._unsupported_since is None:
                self._unsupported_since = t
            if t - self._unsupported_since >= self.hold - 1e-9:
                return INVALID, (
                    f"stopped at t = {t:.2f} s, the run is not valid: the wheels carried "
                    f"{100 * support:.0f} % of the weight (< {100 * MIN_SUPPORT:.0f} %) since "
                    f"t = {self._unsupported_since:.2f} s: the vehicle is in the air (thrown by "
                    "the contacts, or dropped) or rests on its body; check the tyre and contact "
                    "settings and the start placement"
                )
        else:
            self._unsupported_since = None
        loaded = np.linalg.norm(f, axis=-1) > self.load_floor
        touching = int(np.count_nonzero(loaded))
        if touching < self.min_wheels:
            near = np.asarray(gaps(), dtype=float) < GROUND_CONTACT_GAP * self.wheel_radius
            touching = int(np.count_nonzero(loaded | near))
        if touching < self.min_wheels:
            self._few_since = t if self._few_since is None else self._few_since
            if t - self._few_since >= self.hold - 1e-9:
                return TIPPED, (
                    f"tipped over at t = {self._few_since:.2f} s: only {touching} of "
                    f"{self.n_wheels} wheels on the ground for {self.hold:g} s (a line or point "
                    "of support)"
                )
        else:
            self._few_since = None
        return None
