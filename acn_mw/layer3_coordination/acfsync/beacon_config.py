"""``[acfsync.beacon]``: the parameters of the optical-beacon receiver (thesis §5.3.3, §6.3)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from acn_mw.config.base import Strict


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
