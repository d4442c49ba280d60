"""Resynchronisation for the Reconfiguration Manager (thesis §3.1.3, §4.2.5), and ACFSync's config.

A clock drifting by at most ρ deviates by δ after δ/ρ: with ρ = 10 ppm and δ = 40 ms (one
frame at 25 fps) the clock must be resynchronised every 4,000 s, "scheduled by the camera
hourly as recovery task" (§3.1.3). :class:`ResyncScheduler` is that task, sans-IO: at its
deadline it chooses **mode 1** (the optical beacon, §5.3.3) when a beacon is in view, else
**mode 2** (cooperative, §5.3.4) with a neighbour sharing the view; a Moving camera does not
listen for events, so mode 2 waits for Listening. DRofACN is not its business: the
Reconfiguration Manager runs it throughout, whatever the scheduler does.

Beyond the thesis, the scheduler keeps the last offsets it applied and, once they span
enough time, fits Eq. 5.5's rate s by :func:`~acn_mw.layer3_coordination.acfsync.correlation.fit_drift`
and asks for a rate correction (``LocalClock.set_rate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from acn_mw.config.base import Strict
from acn_mw.layer3_coordination.acfsync.correlation import fit_drift


class SyncSection(Strict):
    """ACFSync mode 2 and the resynchronisation schedule (§3.1.3, §5.3.4, §6.4)."""

    enabled: bool = Field(True, description="run ACFSync (resynchronise the local clock)")
    fps: float = Field(25.0, gt=0, le=1000, description="frame rate the saliency curve is sampled at (§3.1.3)")
    horizon_frames: int = Field(
        50, ge=5, le=1000, description="d: saliency values correlated, 2 s × 25 fps (§5.3.4)"
    )
    saliency_threshold: float = Field(
        0.0, ge=0, le=100,
        description="δ_s: a saliency value above it is a salient event that starts a sync; 0 = auto, 1.5 × "
                    "the 95th percentile of the values in the FIFO (S's scale depends on the scene, §5.3.4)",
    )
    loss_threshold: float = Field(
        0.05, gt=0, lt=1, description="loss of feature points above which the camera is Moving (§5.3.4: 5 %)"
    )
    listen_after_s: float = Field(
        2.0, ge=0, le=600, description="Moving → Listening once the loss stayed below the threshold this long"
    )
    global_motion_px: float = Field(
        1.5, gt=0, le=100,
        description="median flow of all feature points above which the camera is Moving (beyond the thesis: "
                    "a slow pan loses few points but moves them all), px per frame at the processing width",
    )
    process_width: int = Field(
        352, ge=0, le=8192, description="frames are scaled to this width before the optical flow (0: as they come)"
    )
    blur_sigma_px: float = Field(1.0, ge=0, le=10, description="Gaussian blur before feature detection and flow")
    max_features: int = Field(500, ge=10, le=10000, description="feature points per frame (goodFeaturesToTrack)")
    feature_quality: float = Field(0.005, gt=0, lt=1, description="qualityLevel of goodFeaturesToTrack")
    feature_distance_px: float = Field(4.0, gt=0, le=100, description="minDistance between feature points, px")
    lk_window_px: int = Field(15, ge=5, le=101, description="Lucas–Kanade window side, px")
    lk_levels: int = Field(2, ge=0, le=8, description="pyramid levels above the base (calcOpticalFlowPyrLK maxLevel)")
    histogram_bins: int = Field(24, ge=2, le=1024, description="bins of the flow-magnitude histogram h_t (Eq. 5.8)")
    bin_width_px: float = Field(
        0.25, gt=0, le=100, description="width of a histogram bin, px per frame; the last bin is open-ended"
    )
    pseudo_count: float = Field(
        0.5, gt=0, le=100, description="added to every bin before normalising, so an empty bin of P(h_{t−1}) "
                                      "gives a large but finite KL term"
    )
    zero_mean: bool = Field(
        True, description="subtract each curve's mean before Eq. 5.9 (beyond the thesis: S ≥ 0 gives Ψ a "
                          "constant part that flattens its peak); false: Eq. 5.9 as written"
    )
    send_delay_frames: int = Field(
        25, ge=0, le=1000, description="frames after a salient event before the request is sent (the event "
                                       "then sits in the middle of the d values sent)"
    )
    reply_timeout_s: float = Field(5.0, gt=0, le=600, description="a request unanswered this long has failed")
    min_certainty: float = Field(
        0.05, ge=0, le=1000, description="a measured offset with a lower certainty (§6.1) is not applied"
    )
    coarse_from_message_time: bool = Field(
        True, description="centre the lag search on the offset the message's send time suggests (reaches "
                          "offsets beyond ±(d−1) frames; the message delay only moves the centre)"
    )
    correction: Literal["split", "responder"] = Field(
        "split", description="split: both nodes step half of the offset; responder: only the responder steps "
                             "(a node whose clock is a reference, e.g. set by a beacon, never steps)"
    )
    max_deviation_s: float = Field(
        0.040, gt=0, le=3600, description="δ: largest clock deviation tolerated, one frame at 25 fps (§3.1.3)"
    )
    max_drift_ppm: float = Field(10.0, gt=0, le=1000, description="ρ_max: bound of the clock drift (§3.1.3)")
    retry_s: float = Field(60.0, gt=0, le=86400, description="after a failed resynchronisation, try again this soon")
    beacon_timeout_s: float = Field(
        10.0, gt=0, le=3600, description="mode 1 gives up (falls back to mode 2) if no beacon frame decodes this long"
    )
    drift_window: int = Field(
        8, ge=2, le=1000, description="offsets kept for the robust drift fit (beyond the thesis: Eq. 5.5's s)"
    )

    @property
    def frame_period_s(self) -> float:
        return 1.0 / self.fps

    @property
    def resync_period_s(self) -> float:
        """δ/ρ: 40 ms / 10 ppm = 4,000 s (§3.1.3)."""
        return self.max_deviation_s / (self.max_drift_ppm * 1e-6)

    @property
    def history_frames(self) -> int:
        """Saliency values kept: 3d − 2, so a reply covers every lag of ±(d−1) with the d values sent."""
        return 3 * self.horizon_frames - 2

    @model_validator(mode="after")
    def _delay_inside_horizon(self) -> "SyncSection":
        if self.send_delay_frames >= self.horizon_frames:
            raise ValueError(
                f"send_delay_frames ({self.send_delay_frames}) must be less than horizon_frames "
                f"({self.horizon_frames}), or the event is not in the values sent"
            )
        return self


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
