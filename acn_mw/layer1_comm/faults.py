"""Link faults of a fault schedule, as a receiver's Layer 1 applies them (DESIGN.md §12, faults).

:class:`LinkFaults` answers, for one camera-to-camera message from ``sender`` to ``receiver``
at scenario time ``t``, whether it is lost or how long it is held back, by the ``delay``,
``loss`` and ``partition`` faults of a schedule (:mod:`acn_mw.config.faults`), drawing from
the generator it is given. The daemon's Zenoh link (:mod:`.zenoh_io.link`) and the
simulator's virtual network ask the same object, so a schedule does the same to both.

The daemon knows scenario time from :class:`ScenarioClock` messages that the simulated plant
publishes once a second on ``acn/<net>/world/time`` once the scenario has started.

Sans-IO: no clock, no sockets; randomness only from the generator passed in.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from acn_mw.codec import Check, Float, MsgpackMessage
from acn_mw.config.faults import LINK_KINDS, Fault

LOST = None


class LinkFaults:
    """The link faults of a schedule; ``schedule`` is the whole list (a fault's index in it names
    it in the counters), the others are ignored; ``rng`` may be None when none is a link fault."""

    def __init__(self, schedule: Sequence[Fault], rng: np.random.Generator | None):
        self.faults = [(i, f) for i, f in enumerate(schedule) if f.kind in LINK_KINDS]
        self.rng = rng
        self.dropped: Counter[int] = Counter()
        """Messages lost, by the fault's index in the schedule."""
        self.delayed: Counter[int] = Counter()
        self.start_s = min((f.at_s for _, f in self.faults), default=float("inf"))
        self.end_s = max((f.at_s + f.duration_s for _, f in self.faults), default=float("-inf"))

    def __bool__(self) -> bool:
        return bool(self.faults)

    def effect(self, t: float, sender: int, receiver: int) -> float | None:
        """``None`` when the message is lost, else the seconds it is held back (0.0: untouched)."""
        if not self.start_s <= t < self.end_s:
            return 0.0
        delay = 0.0
        for i, f in self.faults:
            if not f.active(t) or not f.hits(sender, receiver):
                continue
            if f.kind == "partition" or (f.kind == "loss" and self.rng.random() < f.p):
                self.dropped[i] += 1
                return LOST
            if f.kind == "delay":
                jitter = self.rng.uniform(-f.jitter_ms, f.jitter_ms) if f.jitter_ms else 0.0
                delay += max(0.0, f.delay_ms + jitter) / 1000.0
                self.delayed[i] += 1
        return delay

    def counts(self) -> dict[str, dict[str, int]]:
        """``{"dropped": {index: n}, "delayed": {index: n}}`` with string keys (JSON)."""
        return {"dropped": {str(i): n for i, n in sorted(self.dropped.items())},
                "delayed": {str(i): n for i, n in sorted(self.delayed.items())}}


@dataclass(frozen=True)
class ScenarioClock(MsgpackMessage):
    """The simulated plant's scenario time when it sent this, s (``acn/<net>/world/time``)."""

    t_s: float

    SCHEMA: ClassVar[dict[str, Check]] = {"t_s": Float(0.0, 1e7)}
