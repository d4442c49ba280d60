"""Configuration of one perceiver from video, ``acn perceiver --id P --config FILE`` (thesis §3.2; DESIGN.md §12).

Units are the human ones (m, s, pixels of the source's frames). The ``[homography]`` maps
those pixels onto the network's ground frame (m): either the 3×3 ``matrix`` that
``acn perceiver calibrate`` writes, or the image ↔ ground ``points`` it is fitted from at
start. Shapes are checked here; whether the points admit a homography is checked when the
perceiver starts (``acn_mw.layer2_positioning.homography``), which names the problem.
"""

from __future__ import annotations

import math
import os
from typing import Literal

from pydantic import Field, field_validator, model_validator

from acn_mw.config.base import Strict
from acn_mw.config.metrics import MetricsSection
from acn_mw.config.node import NAME_PATTERN, ClockSection, ZenohSection
from acn_mw.config.tls import check_certificate_name

PERCEIVER_ID_BITS = 12
"""A perceiver's id fills the top 12 bits of its target ids; a track's number the low 20."""
TRACK_ID_BITS = 32 - PERCEIVER_ID_BITS
MAX_PERCEIVER_ID = (1 << PERCEIVER_ID_BITS) - 1


class SourceSection(Strict):
    """Where the frames come from (read by layer 0's one video reader)."""

    kind: Literal["file", "url", "device"] = Field("file", description="video file, RTSP/HTTP(S) URL, or capture device")
    uri: str = Field(min_length=1, description="file path, URL or device index")
    fps: float | None = Field(None, gt=0, le=1000,
                              description="frame rate; None: the container's (a file plays at this rate)")
    as_live: bool = Field(True, description="file: play as live, frame i exposed at start + i/fps (false: as fast "
                                            "as it is processed, exposure times still i/fps apart)")
    start_at: float | None = Field(None, ge=0, lt=86400,
                                   description="file as live: host-clock seconds since midnight UTC of frame 0 "
                                               "(None: when the perceiver opens it)")
    loop: bool = Field(False, description="file: start again at its end (false: the perceiver stops there)")
    reconnect_max_s: float = Field(30.0, ge=0, le=3600,
                                   description="url/device: reopen a stream that stops, backing off up to this "
                                               "many seconds; 0: stop at the first failure")

    @field_validator("uri")
    @classmethod
    def _home(cls, value: str) -> str:
        return os.path.expanduser(value) if value.startswith("~") else value

    @model_validator(mode="after")
    def _uri_matches(self) -> "SourceSection":
        if self.kind == "url" and "://" not in self.uri:
            raise ValueError(f"uri {self.uri!r} is not a URL (rtsp://…, http://…)")
        if self.kind == "device" and not self.uri.isdigit():
            raise ValueError(f"uri {self.uri!r} is not a device index")
        return self


class HomographySection(Strict):
    """Image pixels → ground metres: a ``matrix`` or calibration ``points`` [u, v, x, y]."""

    matrix: list[list[float]] | None = Field(None, description="3×3 homography H: (x, y, 1) ~ H (u, v, 1)")
    points: list[list[float]] | None = Field(
        None, max_length=10000, description="image ↔ ground pairs [u px, v px, x m, y m], at least 4")

    @field_validator("matrix")
    @classmethod
    def _three_by_three(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None and (len(value) != 3 or any(len(row) != 3 for row in value)):
            raise ValueError("matrix must be 3 rows of 3 numbers")
        if value is not None and not all(math.isfinite(v) for row in value for v in row):
            raise ValueError("matrix has an entry that is not a finite number")
        return value

    @field_validator("points")
    @classmethod
    def _pairs(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None:
            for k, row in enumerate(value):
                if len(row) != 4:
                    raise ValueError(f"point {k + 1} has {len(row)} numbers, expected [u, v, x, y]")
        return value

    @model_validator(mode="after")
    def _one_of(self) -> "HomographySection":
        if (self.matrix is None) == (self.points is None):
            raise ValueError("give exactly one of matrix (3×3) or points ([u, v, x, y], ≥ 4)")
        return self


class DetectorSection(Strict):
    """The people detector of ``acn_mw.layer0_sensing.people``.

    ``motion``: background subtraction (MOG2) and blob analysis, for a fixed camera — the
    default, ~10× cheaper than ``hog`` and finding more of the small people of an overview;
    ``hog``: OpenCV's HOG people detector frame by frame (a moving camera; ``model`` may name
    a trained HOG descriptor file saved by ``cv2.HOGDescriptor.save``).
    """

    kind: Literal["motion", "hog"] = Field("motion", description="motion (MOG2 blobs) or hog (per-frame HOG)")
    work_width_px: int = Field(352, ge=64, le=4096,
                               description="frames wider than this are shrunk to it for detection (CIF: 352)")
    background_s: float = Field(10.0, gt=0, le=36000,
                                description="motion: what stands still this long becomes background (and a "
                                            "ghost left where someone stood in the first frame fades as fast)")
    var_threshold: float = Field(25.0, gt=0, le=1000, description="motion: MOG2 squared Mahalanobis threshold")
    detect_shadows: bool = Field(True, description="motion: mark and drop shadows")
    min_height_px: float = Field(20.0, gt=0, le=10000, description="smallest person, px of the source frame")
    max_height_px: float = Field(10000.0, gt=0, le=100000, description="largest person, px of the source frame")
    min_fill: float = Field(0.25, ge=0, le=1, description="motion: least share of a box that must be foreground")
    ghost_edge_share: float = Field(0.35, ge=0, le=1,
                                    description="motion: a blob whose outline holds less than this share of the "
                                                "frame's edges against the background's is a ghost (0: keep all)")
    model: str | None = Field(None, description="hog: a HOG descriptor file (YAML/XML); None: OpenCV's people SVM")
    hit_threshold: float = Field(0.0, ge=-10, le=10, description="hog: SVM score a window must exceed")

    @model_validator(mode="after")
    def _heights(self) -> "DetectorSection":
        if self.max_height_px <= self.min_height_px:
            raise ValueError(f"max_height_px ({self.max_height_px}) must exceed min_height_px ({self.min_height_px})")
        return self


class TrackerSection(Strict):
    """The multi-target tracker on the ground plane (``acn_mw.layer2_positioning.tracker``)."""

    process_noise: float = Field(0.3, ge=0, le=100, description="acceleration spectral density q, m²/s³ (walking)")
    speed_std_m_s: float = Field(1.5, gt=0, le=100, description="a new track's velocity uncertainty per axis, m/s")
    gate: float = Field(13.8, gt=0, le=1000, description="largest squared Mahalanobis distance of a detection to "
                                                         "its track (χ²₂ 0.999: 13.8)")
    confirm_hits: int = Field(3, ge=1, le=100, description="a track is confirmed after this many hits …")
    confirm_window: int = Field(5, ge=1, le=100, description="… within its first this many frames")
    max_coast_s: float = Field(1.5, gt=0, le=60, description="a track not detected for this long ends (a person "
                                                             "hidden behind another or a post keeps the id)")
    associate_look: float = Field(0.8, gt=0, le=1,
                                  description="a detection whose colours are farther than this from a track's "
                                              "(Hellinger distance of their colour histograms) is not that track's, "
                                              "once the track has 5 hits: two people crossing keep their ids "
                                              "(1: positions only)")
    reassociate_s: float = Field(10.0, ge=0, le=60,
                                 description="a new track that becomes salient where a requested track was lost "
                                             "at most this long ago takes over its target id (0: never)")
    reassociate_m: float = Field(6.0, gt=0, le=50,
                                 description="… if it stands within this distance of where the lost track's "
                                             "motion would have taken it, and within the gate of that "
                                             "prediction's uncertainty (it grows with the time lost)")
    reassociate_look: float = Field(0.5, gt=0, le=1,
                                    description="… and its colours are this close to the lost track's (Hellinger "
                                                "distance of their colour histograms, 0 same … 1 disjoint; 1: "
                                                "position and time only)")
    one_person_m: float = Field(0.0, ge=0, le=10,
                                description="a box wider than this on the ground (m) may be two people: a track "
                                            "last seen so neither hands its target id over nor takes one (0: "
                                            "off; vtest's people are 0.51–0.77 m wide, 10th–75th percentile)")
    merge_m: float = Field(1.0, ge=0, le=10,
                           description="two confirmed tracks whose positions stay this close (m) … (0: never merge)")
    merge_speed_m_s: float = Field(2.0, gt=0, le=10, description="… whose velocities differ by less than this …")
    merge_s: float = Field(0.5, gt=0, le=10,
                           description="… for this long, never seen as two people side by side, are one person: "
                                       "the younger track is absorbed into the older's target id")
    foot_std_frac: tuple[float, float] = Field(
        (0.15, 0.1), description="foot point standard deviation across, along the box, as shares of its width "
                                 "and height (px), carried onto the ground through the homography")
    min_foot_std_px: float = Field(1.0, gt=0, le=100, description="floor of the foot point's standard deviation, px")

    @model_validator(mode="after")
    def _window(self) -> "TrackerSection":
        if self.confirm_hits > self.confirm_window:
            raise ValueError(f"confirm_hits ({self.confirm_hits}) exceeds confirm_window ({self.confirm_window})")
        if min(self.foot_std_frac) <= 0:
            raise ValueError("foot_std_frac must be positive")
        return self


class SalienceSection(Strict):
    """Which confirmed tracks are salient, i.e. requested from the cameras (thesis §3.2, §6.2.1)."""

    min_age_s: float = Field(1.0, ge=0, le=3600,
                             description="a track must be this old (fragments of a person or a ghost rarely are: "
                                         "on vtest 1 s cuts the ids requested from 55 to 45)")
    min_speed_m_s: float = Field(0.0, ge=0, le=100, description="and move at least this fast (0: standing too)")
    max_coast_s: float = Field(0.5, ge=0, le=60, description="and have been detected within this long")
    max_position_std_m: float = Field(2.0, gt=0, le=1000,
                                      description="and be located better than this (largest std of its position)")
    region: list[tuple[float, float]] = Field(
        default_factory=list, max_length=1000,
        description="ground polygon [[x, y], …] (m) a track must stand in; empty: anywhere")

    @field_validator("region")
    @classmethod
    def _polygon(cls, value: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if value and len(value) < 3:
            raise ValueError(f"region has {len(value)} corners: a polygon needs at least 3")
        return value


class PerceiverConfig(Strict):
    """Everything one ``acn perceiver`` needs."""

    id: int = Field(ge=0, le=MAX_PERCEIVER_ID,
                    description=f"perceiver id, 0 … {MAX_PERCEIVER_ID}: the top {PERCEIVER_ID_BITS} bits of "
                                "its target ids, so ids are unique across perceivers")
    network: str = Field("acn", pattern=NAME_PATTERN, description="network name, the <net> of the keys")
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = Field("INFO", description="stdout log level")
    f_p_hz: float = Field(1.0, gt=0, le=100, description="request rate f_p: salient tracks are sent once per 1/f_p")
    zenoh: ZenohSection = Field(default_factory=ZenohSection)
    clock: ClockSection = Field(default_factory=ClockSection)
    source: SourceSection
    homography: HomographySection
    detector: DetectorSection = Field(default_factory=DetectorSection)
    tracker: TrackerSection = Field(default_factory=TrackerSection)
    salience: SalienceSection = Field(default_factory=SalienceSection)
    metrics: MetricsSection = Field(default_factory=MetricsSection, description="[metrics]: Prometheus endpoint (off)")

    @model_validator(mode="after")
    def _certificate_is_this_perceivers(self) -> "PerceiverConfig":
        """The ACL lets ``perceiver-<id>`` put on ``tr/<id>`` only (DESIGN.md §12)."""
        check_certificate_name(self.zenoh.tls, f"perceiver-{self.id}", f"perceiver {self.id}")
        return self
