"""Resynchronisation for the Reconfiguration Manager (thesis §3.1.3, §4.2.5).

A clock drifting by at most ρ deviates by δ after δ/ρ: with ρ = 10 ppm and δ = 40 ms (one
frame at 25 fps) the clock must be resynchronised every 4,000 s, "scheduled by the camera
hourly as recovery task" (§3.1.3). :class:`ResyncScheduler` is that task, sans-IO: at its
deadline it chooses **mode 1** (the optical beacon, §5.3.3) when a beacon is in view, else
**mode 2** (cooperative, §5.3.4) with a neighbour sharing the view; a Moving camera does not
listen for events, so mode 2 waits for Listening. DRofACN is not its business: the
Reconfiguration Manager runs it throughout, whatever the scheduler does.

Beyond the thesis, the scheduler keeps the last offsets it applied and, once they span
enough time, fits Eq. 5.5's rate s by :func:`~acn_mw.layer3_coordination.acfsync.cooperative.correlation.fit_drift`
and asks for a rate correction (``LocalClock.set_rate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
import numpy as np
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.correlation import fit_drift


# --- the scheduler --------------------------------------------------------------------------


class Mode(str, Enum):
    BEACON = "beacon"
    COOPERATIVE = "cooperative"


@dataclass(frozen=True)
class StartBeaconSync:
    """Mode 1: decode the beacon in view and set the clock from it."""


@dataclass(frozen=True)
class StartCooperativeSync:
    """Mode 2: arm the cooperative core with ``peer`` (a neighbour sharing the view)."""

    peer: int


@dataclass(frozen=True)
class StopSync:
    """Give up the attempt in progress (disarm the cooperative core / stop decoding)."""

    mode: Mode


@dataclass(frozen=True)
class SetRate:
    """Correct the clock's rate by ``factor`` (LocalClock.set_rate(rate · factor))."""

    factor: float
    drift_ppm: float


ResyncAction = StartBeaconSync | StartCooperativeSync | StopSync | SetRate


@dataclass
class ResyncScheduler:
    """When to resynchronise and how (§3.1.3, §4.2.5): feed it what the node knows, call
    :meth:`handle_timer` at :meth:`get_timer`, execute the actions it returns."""

    config: SyncSection
    now: float
    beacon_in_view: bool = False
    view_neighbours: list[int] = field(default_factory=list)
    moving: bool = True
    mode: Mode | None = None
    """The attempt in progress, if any."""
    last_sync: float | None = None
    last_mode: Mode | None = None
    _deadline: float = 0.0
    _attempt_ends: float | None = None
    _next_peer: int = 0
    _history: list[tuple[float, float]] = field(default_factory=list)
    _rate_factor: float = 1.0

    def __post_init__(self) -> None:
        self._deadline = self.now  # a fresh node synchronises as soon as it can

    @property
    def period_s(self) -> float:
        return self.config.resync_period_s

    # --- what the node knows ----------------------------------------------------------------

    def set_beacon_in_view(self, now: float, in_view: bool) -> list[ResyncAction]:
        """Layer 2 tells whether a beacon lies in the field of view."""
        self.beacon_in_view = in_view
        return self.handle_timer(now)

    def set_view_neighbours(self, now: float, ids: list[int]) -> list[ResyncAction]:
        self.view_neighbours = list(ids)
        return self.handle_timer(now)

    def set_moving(self, now: float, moving: bool) -> list[ResyncAction]:
        """The saliency core's state (or the drive's): a Moving camera does not listen."""
        self.moving = moving
        if moving and self.mode is Mode.COOPERATIVE:
            # The cooperative core ignores events while Moving; the attempt stays open.
            return []
        return self.handle_timer(now)

    def on_synchronised(self, now: float, mode: Mode, offset_s: float) -> list[ResyncAction]:
        """An attempt succeeded; ``offset_s`` is the step applied to the local clock."""
        self.mode, self._attempt_ends = None, None
        self.last_sync, self.last_mode = now, mode
        self._deadline = now + self.period_s
        self._history.append((now, offset_s))
        self._history = self._history[-self.config.drift_window:]
        return self._rate_correction()

    def on_failed(self, now: float, mode: Mode) -> list[ResyncAction]:
        """The attempt failed (no beacon decoded, declined, no reply, low certainty): recover soon."""
        if self.mode is not mode:
            return []
        self.mode, self._attempt_ends = None, None
        self._deadline = now + self.config.retry_s
        if mode is Mode.COOPERATIVE:
            self._next_peer += 1
        return []

    def on_clock_step(self, delta_s: float) -> None:
        """The local clock was stepped by ``delta_s``: every time held moves with it."""
        self._deadline += delta_s
        if self._attempt_ends is not None:
            self._attempt_ends += delta_s
        if self.last_sync is not None:
            self.last_sync += delta_s
        self._history = [(t + delta_s, step) for t, step in self._history]

    def cancel(self) -> None:
        """The attempt in progress gives way (a beacon came into view during a mode-2 one): the
        resynchronisation is still due; the next input or timer tries it by what is known then."""
        self.mode, self._attempt_ends = None, None

    def clock_is_reference(self, now: float) -> bool:
        """Set by a beacon (mode 1) less than δ/ρ ago: within δ of the beacon's time, so in mode 2
        the neighbours adopt this clock (``CooperativeSync.reference``)."""
        return self.last_mode is Mode.BEACON and self.last_sync is not None and now - self.last_sync < self.period_s

    # --- timer ------------------------------------------------------------------------------

    def get_timer(self) -> float:
        return self._attempt_ends if self._attempt_ends is not None else self._deadline

    def handle_timer(self, now: float) -> list[ResyncAction]:
        if self.mode is not None:
            if self._attempt_ends is not None and now >= self._attempt_ends:
                mode = self.mode
                self.on_failed(now, mode)
                return [StopSync(mode)]
            return []
        if now < self._deadline or not self.config.enabled:
            return []
        if self.beacon_in_view:
            self.mode = Mode.BEACON
            self._attempt_ends = now + self.config.beacon_timeout_s
            return [StartBeaconSync()]
        if self.view_neighbours and not self.moving:
            peer = self.view_neighbours[self._next_peer % len(self.view_neighbours)]
            self.mode = Mode.COOPERATIVE
            # Long enough for an event to happen: the retry period, at least the reply's wait.
            self._attempt_ends = now + max(self.config.retry_s, self.config.reply_timeout_s
                                           + 3 * self.config.horizon_frames * self.config.frame_period_s)
            return [StartCooperativeSync(peer)]
        return []  # nothing to sync with yet: set_* calls try again

    def _rate_correction(self) -> list[ResyncAction]:
        """Eq. 5.5's rate from the steps applied: each step is the drift accumulated since the last."""
        if len(self._history) < 3:
            return []
        times = np.array([t for t, _ in self._history])
        if times[-1] - times[0] < self.period_s / 2:
            return []
        # Cumulative steps at each sync form θ(t) of a clock left free; its slope is the drift.
        cumulative = np.cumsum([step for _, step in self._history])
        fit = fit_drift(times, cumulative, inlier_floor=self.config.frame_period_s / 2)
        slope = fit.rate - 1.0  # steps add up to −drift·t
        if not math.isfinite(slope) or abs(slope) < 1e-7:
            return []
        factor = 1.0 + slope
        self._history = []
        self._rate_factor *= factor
        return [SetRate(factor, -slope * 1e6)]
