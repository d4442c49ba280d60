"""A progress line on stderr for long runs: redrawn in place on a terminal, sparse otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``update(done)`` as work advances; ``close()`` ends the line.

    On a terminal the bar is redrawn at most ``refresh_s`` apart; when stderr is a file or a
    pipe a plain line is written every 10 % so logs stay short. ``enabled=False`` is silent.
    """

    def __init__(self, total: float, label: str, unit: str = "", stream: TextIO | None = None,
                 enabled: bool = True, refresh_s: float = 0.2):
        self.total = max(float(total), 1e-12)
        self.label, self.unit = label, unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = self.stream.isatty() if enabled else False
        self.refresh_s = refresh_s
        self._started = time.monotonic()
        self._last_draw = 0.0
        self._last_decile = -1

    def update(self, done: float) -> None:
        if not self.enabled:
            return
        frac = min(max(done / self.total, 0.0), 1.0)
        now = time.monotonic()
        if self.tty:
            if now - self._last_draw < self.refresh_s and frac < 1.0:
                return
            self._last_draw = now
            width = 30
            filled = int(frac * width)
            bar = "#" * filled + "-" * (width - filled)
            self.stream.write(f"\r{self.label} [{bar}] {frac:6.1%} {done:,.0f}/{self.total:,.0f}{self.unit} "
                              f"{self._eta(frac, now)}")
            self.stream.flush()
        else:
            decile = int(frac * 10)
            if decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(f"{self.label}: {frac:.0%} {self._eta(frac, now)}\n")
                self.stream.flush()

    def _eta(self, frac: float, now: float) -> str:
        elapsed = now - self._started
        if frac <= 0 or frac >= 1:
            return f"{elapsed:.0f}s"
        return f"eta {elapsed * (1 - frac) / frac:.0f}s"

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
