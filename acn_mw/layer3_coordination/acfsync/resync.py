"""Resynchronisation for the Reconfiguration Manager (thesis §3.1.3, §4.2.5), and ACFSync's config.

PLACEHOLDER: the scheduler follows below the config.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from acn_mw.config.base import Strict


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
