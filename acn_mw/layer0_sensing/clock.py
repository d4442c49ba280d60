"""The node's local clock: the host's monotonic clock plus an offset plus a drift (DESIGN.md §6).

Local-clock seconds are counted from a midnight (UTC), so ``timestamp_ms`` of the wire is
simply ``now·1000 mod 86,400,000``. Two processes on one host built with offset 0 and drift 0
agree to within the host's clock reading precision: each anchors its monotonic clock to the
host's wall clock once, at construction, and never reads the wall clock again (so an NTP step
of the host does not make the local clock jump). ACFSync corrects the offset — and, beyond the
thesis, the rate — through :meth:`LocalClock.adjust` and :meth:`LocalClock.set_rate`.
"""

from __future__ import annotations

import time
from collections.abc import Callable

SECONDS_PER_DAY = 86_400.0


class LocalClock:
    """``now()``: local-clock seconds since a midnight, for the cores' ``now`` arguments.

    The daemon's clock reads the host (``time.monotonic``, ``time.time``); the simulator gives
    each camera one whose ``monotonic`` is the simulated time and whose ``wall`` is midnight.
    """

    def __init__(self, offset_s: float = 0.0, drift_ppm: float = 0.0,
                 monotonic: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time):
        self._monotonic = monotonic
        self._m0 = monotonic()
        self._base = wall() % SECONDS_PER_DAY
        self.offset_s = offset_s
        self.rate = 1.0 + drift_ppm * 1e-6

    def now(self) -> float:
        return self._base + (self._monotonic() - self._m0) * self.rate + self.offset_s

    def monotonic_at(self, local_s: float) -> float:
        """The reading of the underlying monotonic clock at which this clock shows ``local_s``."""
        return (local_s - self._base - self.offset_s) / self.rate + self._m0

    def adjust(self, delta_s: float) -> None:
        """Step the clock by ``delta_s`` (a measured offset correction)."""
        self.offset_s += delta_s

    def set_rate(self, rate: float) -> None:
        """Change the rate from now on without a step (a measured drift correction)."""
        if not 0.5 < rate < 2.0:
            raise ValueError(f"clock rate {rate} is not near 1")
        current = self.now()
        self.rate = rate
        self.offset_s += current - self.now()
