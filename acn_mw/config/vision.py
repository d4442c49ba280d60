"""Configuration of a camera's vision: the observation step's images and detector, and the capture store (DESIGN.md §12).

``[vision]`` says where the node takes the image of a capture from, how it models its camera
(the pinhole model the prediction is projected through), and when a detection confirms the
target (:mod:`acn_mw.layer2_positioning.confirmation`); ``[captures]`` where confirmed
close-ups go (:mod:`acn_mw.capture_store`). A node whose drive is the simulated plant ignores
both: the world judges its captures by ground truth (DESIGN.md §8).
"""

from __future__ import annotations

import os
from typing import Literal

from pydantic import Field, field_validator, model_validator

from acn_mw.config.base import Strict


class VisionSection(Strict):
    """The observation step with vision: an image, a person detector, the prediction projected into it."""

    source: Literal["auto", "bus", "snapshot", "none"] = Field(
        "auto", description="where the capture's image comes from: bus (the camera's frames on "
                            "acn/<net>/cam/<id>/frame: an e-PTZ drive, or the node's own [frames] source), "
                            "snapshot (the camera's HTTP snapshot: Axis image.cgi, an ONVIF snapshot URI), none "
                            "(no images: every capture fails); auto: bus for the eptz driver and for a node with "
                            "[frames], snapshot for axis and onvif")
    snapshot_url: str | None = Field(
        None, description="snapshot: the camera, http(s)://HOST[:PORT] (Axis: /axis-cgi/jpg/image.cgi is asked "
                          "for; ONVIF: its media service's GetSnapshotUri)")
    snapshot_kind: Literal["axis", "onvif"] | None = Field(
        None, description="snapshot: the camera's API; None: that of [actuator] driver")
    user: str | None = Field(None, description="snapshot: a camera user allowed to view")
    password_file: str | None = Field(None, description="snapshot: the file holding that user's password")
    snapshot_resolution: str | None = Field(
        None, pattern=r"^\d{2,5}x\d{2,5}$", description="snapshot: Axis resolution= (e.g. 704x576); None: the camera's")
    timeout_s: float = Field(2.0, gt=0, le=60, description="how long to wait for an image (a frame or a snapshot)")
    hfov_deg: float = Field(48.0, gt=0, lt=180, description="horizontal field of view at magnification 1, ° (the "
                                                            "thesis's Axis PTZ 214: 48°)")
    zoom_table: list[tuple[float, float]] = Field(
        default_factory=lambda: [(100.0, 1.0), (99_999.0, 999.99)], min_length=1, max_length=64,
        description="zoom steps → magnification, [[steps, magnification], …], piecewise linear (default: "
                    "1/100 magnification per step, the e-PTZ's; Axis, roughly: [[1, 1.0], [9999, 18.0]])")
    aim: bool = Field(True, description="before the image, tilt (and with aim_fill, zoom) the head onto the "
                                        "predicted target (the planner pans only)")
    aim_fill: float | None = Field(0.45, gt=0, le=1, description="zoom so that the person fills this share of the "
                                                                 "image height; None: leave the zoom")
    aim_zoom: Literal["fill", "planned"] = Field(
        "fill", description="how the aim zooms: 'fill' to aim_fill of the image height; 'planned' to the pose "
                            "manager's planned zoom for the target's distance ([quality] zoom_max, zoom_hold; "
                            "1× for fixed optics)")
    settle_s: float = Field(0.3, ge=0, le=10, description="after aiming, wait this long when the drive gives no "
                                                          "time to the goal")
    person_height_m: float = Field(1.7, gt=0.3, le=3, description="height of the person expected at the target")
    person_width_m: float = Field(0.5, gt=0.05, le=3, description="width of that person, for the expected box")
    tolerance_m: float = Field(1.5, gt=0, le=50, description="a detection must stand this close to the "
                                                             "predicted position, on the ground")
    min_height_px: float = Field(64.0, gt=0, le=10000, description="and be at least this tall in the image")
    size_tolerance: float = Field(1.6, gt=1, le=10, description="and its height within this factor of a "
                                                                "person's at that spot")
    margin: float = Field(0.3, ge=0, le=2, description="the close-up saved: the detection's box widened by this "
                                                       "share of its height on every side")
    detector_model: str | None = Field(None, description="a HOG descriptor file (YAML/XML saved by "
                                                         "cv2.HOGDescriptor.save); None: OpenCV's people SVM")
    hit_threshold: float = Field(0.0, ge=-10, le=10, description="HOG: SVM score a window must exceed")

    @field_validator("password_file", "detector_model")
    @classmethod
    def _home(cls, value: str | None) -> str | None:
        return os.path.expanduser(value) if value and value.startswith("~") else value

    @field_validator("zoom_table")
    @classmethod
    def _table(cls, value: list[tuple[float, float]]) -> list[tuple[float, float]]:
        steps = [s for s, _ in value]
        if len(set(steps)) != len(steps):
            raise ValueError("zoom_table lists a zoom step twice")
        if any(m <= 0 for _, m in value):
            raise ValueError("zoom_table: every magnification must be positive")
        pairs = sorted(value)
        if any(b[1] < a[1] for a, b in zip(pairs, pairs[1:])):
            raise ValueError("zoom_table: magnification must not fall as the zoom steps grow")
        return value

    @model_validator(mode="after")
    def _snapshot_complete(self) -> "VisionSection":
        if self.source == "snapshot" and not (self.snapshot_url and self.user and self.password_file):
            raise ValueError("source = \"snapshot\" needs snapshot_url, user and password_file")
        return self


class CapturesSection(Strict):
    """The capture store: every confirmed close-up as ``<dir>/<camera>/<target>-<ms>.jpg`` and a
    JSON sidecar, written atomically, announced on ``acn/<net>/capture/<camera>``."""

    dir: str | None = Field(None, description="the store's folder; None: close-ups are not kept")
    jpeg_quality: int = Field(90, ge=10, le=100, description="JPEG quality of the close-ups")
    announce_image: bool = Field(False, description="also put the close-up's JPEG in the capture announcement")
    max_image_bytes: int = Field(200_000, ge=1000, le=900_000,
                                 description="an announced JPEG larger than this is left out of the message")

    @field_validator("dir")
    @classmethod
    def _home(cls, value: str | None) -> str | None:
        return os.path.expanduser(value) if value and value.startswith("~") else value


LOOK_LIMITS = {"stripes": 0.45, "body": 0.35, "box": 0.35}
"""``[seen_before] look`` by ``appearance`` when not given: on the 85 labelled live vtest
close-ups (``benchmarks/bench_looks.py``) the stripes at 0.45 keep half of one person's pairs
within it with 29 of 2,963 different persons' pairs, as the body look did at 0.35 with 94; body
0.35 is stop 25's limit, box the same as before GrabCut."""


class SeenBeforeSection(Strict):
    """The camera-side "seen before" gate (issue 13): a confirmed close-up of a person whom a
    camera of the network (this one or a neighbour, heard on ``acn/<net>/capture/*``) captured
    under another target id a moment ago is not stored again
    (:mod:`acn_mw.layer2_positioning.seen_before`)."""

    enabled: bool = Field(True, description="compare each confirmed close-up with the network's recent captures")
    window_s: float = Field(60.0, gt=0, le=3600, description="an earlier person counts this long (s) after he was "
                                                             "last requested or captured (live on vtest people came "
                                                             "back 40-50 s later)")
    overlap_s: float = Field(1.5, ge=0, le=60, description="two ids requested at the same time for longer than "
                                                           "this (s) are two people")
    turn_m_s: float = Field(1.0, ge=0, le=10, description="a walker may stray this far per second (m/s) from "
                                                          "his last request's velocity (turning, stopping)")
    walk_m_s: float = Field(2.0, ge=0, le=10, description="or anywhere within this far per second (m/s) of where "
                                                          "he was last known: the farthest he may have walked, "
                                                          "whichever way")
    error_m: float = Field(1.5, ge=0, le=50, description="and this far besides: the two positions' localisation "
                                                         "errors together (m)")
    edge_m: float = Field(1.5, ge=0, le=50, description="a track whose first request lies within this far (m) of the "
                                                       "border of the ground the perceiver sees (learnt from its "
                                                       "requests), heading in, came into the view: it is not a "
                                                       "person whose track was lost inside the view; 0: no such rule")
    appearance: Literal["stripes", "body", "box"] = Field(
        "stripes", description="a close-up's look: the colours of the upper and of the lower body apart "
                               "(stripes), of the person's pixels told from the ground by GrabCut (body), or of "
                               "the box's middle (box); a look's length is its only kind on the wire: the stripes' "
                               "144 bins never meet a body or box look (72 each), but those two are compared with "
                               "each other, at the receiver's limit — give a network's nodes one appearance")
    look: float | None = Field(None, gt=0, le=1, description="the two close-ups' looks within this Hellinger "
                                                            "distance (0 the same, 1 nothing in common); None: "
                                                            "the appearance's own, tuned on labelled live "
                                                            "close-ups (LOOK_LIMITS: stripes 0.45, body and box "
                                                            "0.35)")
    keep: bool = Field(True, description="keep such close-ups apart, in [captures] dir's seen_before/ (a store "
                                         "of its own, its sidecars naming the earlier person), to check the "
                                         "gate by eye")

    @property
    def limit(self) -> float:
        """The Hellinger distance the gate allows: ``look`` when given, else the appearance's own
        (:data:`LOOK_LIMITS`); ``look`` itself stays None, so a written config says only what was set."""
        return self.look if self.look is not None else LOOK_LIMITS[self.appearance]
