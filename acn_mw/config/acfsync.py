"""``[acfsync]``: frame synchronisation of the local clock (thesis §5.3) and its schedule (§3.1.3).

Three models: :class:`SyncSection` (ACFSync mode 2 and the resynchronisation schedule),
:class:`BeaconReceiverConfig` (the optical-beacon receiver of mode 1, ``[acfsync.beacon]``)
and :class:`AcfsyncSection`, the node's whole ``[acfsync]`` table.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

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
    motion_compensation: Literal["none", "similarity", "homography"] = Field(
        "similarity",
        description="subtract the camera's own motion from the flow before the histogram (beyond the thesis): "
                    "a global similarity (cv2.estimateAffinePartial2D) or homography fitted with RANSAC; none: "
                    "the raw flow of Eq. 5.7",
    )
    ransac_threshold_px: float = Field(
        1.0, gt=0, le=20, description="RANSAC reprojection threshold of the global-motion fit, px at the processing width"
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


class BeaconReceiverConfig(Strict):
    """How a camera finds and decodes the beacon (ACFSync mode 1).

    ``reference_window`` and ``reference_weight`` are the thesis's N = 25 and μ = 1/3;
    ``reception_delay_s`` is the calibrated delay between the light reaching the sensor (start
    of the exposure) and the frame's local-clock stamp (§6.3.2 measured 140 ms over its link).
    Over a jittery link the receiver times frames by the lower quartile of the stamps' delays
    (see ``beacon_signal._capture_grid``), so calibrate it with the receiver itself: run it
    with 0 on a beacon whose time is known and take the median offset error
    (``acn sweep beacon-accuracy`` does this).
    """

    mask: Literal["dynamic", "fixed"] = Field(
        "dynamic", description="find the beacon from frame differences (Fig. 5.13) or use a fixed region")
    roi: tuple[int, int, int, int] | None = Field(
        None, description="fixed mask: x, y, width, height of the beacon region in pixels")
    reference_window: int = Field(25, ge=3, le=1000, description="N: samples in the running mean m (§5.3.3)")
    reference_weight: float = Field(1 / 3, gt=0.0, le=1.0,
                                    description="μ: weight of a new extreme in the high/low reference (§5.3.3)")
    reception_delay_s: float = Field(0.0, ge=0.0, le=10.0,
                                     description="delay from exposure start to the frame's local-clock stamp")
    beacon_hz: float = Field(25.0, gt=0.0, le=1000.0, description="the beacon's cycle rate (DESIGN.md §9)")
    exposure_s: float | None = Field(
        None, gt=0.0, le=1.0, description="camera exposure time; None: the whole frame period")
    samples_per_cycle: float | None = Field(
        None, gt=0.2, le=20.0, description="camera frames per beacon cycle; None: from the frames' stamps")
    track_rate: bool = Field(True, description="refine frames per cycle from every decoded frame's length")
    min_contrast: float = Field(2.0, gt=0.0, le=255.0,
                                description="smallest high − low reference difference (grey levels) to decode")
    hysteresis: float = Field(0.15, ge=0.0, lt=0.5,
                              description="half-width of the dead band around mid-level when finding edges")
    activity_frames: int = Field(25, ge=2, le=1000,
                                 description="dynamic mask: horizon of the running mean of frame differences")
    mask_interval_frames: int = Field(10, ge=1, le=1000, description="dynamic mask: frames between mask updates")
    mask_threshold: float = Field(0.5, gt=0.0, lt=1.0,
                                  description="dynamic mask: fraction of the way from noise floor to peak activity")
    min_activity: float = Field(1.0, gt=0.0, le=255.0,
                                description="dynamic mask: peak activity above the floor needed for a mask (grey levels)")
    activity_snr: float = Field(1.5, ge=1.0, le=1000.0,
                                description="dynamic mask: peak activity must exceed the noise floor this many times")
    mask_keep_iou: float = Field(0.7, ge=0.0, le=1.0,
                                 description="dynamic mask: a new mask this similar to the current one is not adopted")
    replay_frames: int = Field(75, ge=0, le=1000,
                               description="dynamic mask: frames kept to re-measure σ(t) when the mask changes")

    @model_validator(mode="after")
    def _fixed_needs_roi(self) -> BeaconReceiverConfig:
        if self.roi is not None and (self.roi[2] <= 0 or self.roi[3] <= 0 or min(self.roi[:2]) < 0):
            raise ValueError(f"roi {self.roi} must have x, y ≥ 0 and positive width and height")
        return self


class AcfsyncSection(SyncSection):
    """``[acfsync]``: frame synchronisation of the local clock (§5.3) and its schedule (§3.1.3).

    Every key of ACFSync mode 2 and of the resynchronisation schedule
    (:class:`SyncSection`), the beacon receiver of
    mode 1 as ``[acfsync.beacon]``, and which cameras share this one's view. A node whose
    ``[frames] source`` is ``none`` never synchronises, whatever ``enabled`` says.
    """

    view_neighbours: list[int] = Field(
        default_factory=list, max_length=256,
        description="ids of the cameras sharing this camera's field of view (Alg. 11 isNeighbor); "
                    "empty: every camera heard within transmission range",
    )
    beacon_in_view: Literal["auto"] | bool = Field(
        "auto", description="is an optical beacon in this camera's field of view? true: resynchronise by "
                            "mode 1, falling back to mode 2 once when it fails; false: never look for one; "
                            "auto: look for one in every frame while Listening and use mode 1 while one was "
                            "decoded in the last beacon_lost_s"
    )
    beacon_lost_s: float = Field(
        10.0, ge=2.0, le=86400.0,
        description="auto: a beacon counts as in view for this long after its last decoded frame, s "
                    "(the beacon sends a frame every 2 s)")
    beacon: BeaconReceiverConfig = Field(default_factory=BeaconReceiverConfig)

    @field_validator("view_neighbours")
    @classmethod
    def _ids(cls, value: list[int]) -> list[int]:
        for node_id in value:
            if not 0 <= node_id <= 0xFFFFFFFE:
                raise ValueError(f"view neighbour {node_id} is not a camera id (0 … 4294967294)")
        return value
