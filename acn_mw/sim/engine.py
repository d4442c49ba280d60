"""The discrete-event engine: a heap of (time, priority, sequence, callback), as SimPy's core.

Ties in time are broken by priority, then by the order of scheduling, so a run is a
deterministic function of its inputs.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from typing import Any

# Priorities at equal times: deliveries, drive events, frames, timers, sampling.
DELIVERY, DRIVE, FRAME, TIMER, SAMPLE, BOOKKEEPING = range(6)


class EventLoop:
    def __init__(self) -> None:
        self.now = 0.0
        self._heap: list[tuple[float, int, int, Callable[..., Any], tuple[Any, ...]]] = []
        self._sequence = itertools.count()
        self.processed = 0

    def schedule(self, t: float, priority: int, callback: Callable[..., Any], *args: Any) -> None:
        if t < self.now:
            raise ValueError(f"cannot schedule at {t:.6f} s, before now ({self.now:.6f} s)")
        heapq.heappush(self._heap, (t, priority, next(self._sequence), callback, args))

    def schedule_after(self, delays: list[tuple[int, float]], priority: int, callback: Callable[..., Any],
                       *args: Any) -> None:
        """``schedule(now + delay, priority, callback, j, *args)`` for each ``(j, delay)``, in order
        (one call for a broadcast's receivers, issue 17); a delay must not be negative."""
        heap, now, sequence, push = self._heap, self.now, self._sequence, heapq.heappush
        for j, delay in delays:
            if delay < 0:
                raise ValueError(f"cannot schedule {delay:.6f} s before now ({now:.6f} s)")
            push(heap, (now + delay, priority, next(sequence), callback, (j, *args)))

    def run(self, until: float, on_progress: Callable[[float], None] | None = None, every: float = 1.0) -> None:
        """Process events with time ≤ ``until``; ``on_progress(now)`` every ``every`` seconds."""
        next_report = self.now + every if on_progress is not None else float("inf")
        heap, pop = self._heap, heapq.heappop
        processed = 0  # counted here and added once (issue 17: the loop runs a million times)
        try:
            while heap and heap[0][0] <= until:
                t, _, _, callback, args = pop(heap)
                self.now = t
                callback(*args)
                processed += 1
                if t >= next_report:
                    on_progress(t)
                    next_report = t + every
        finally:
            self.processed += processed
        self.now = until
