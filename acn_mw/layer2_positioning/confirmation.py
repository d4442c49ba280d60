"""Is the target in the close-up? The observation step's decision (thesis Alg. 6 l. 3–5, "image processing"; DESIGN.md §12).

The thesis's observation captures imagery and processes it; whether the capture succeeded is
what image processing finds. Here a camera's capture succeeds only when a person detector
finds a person **where the target is predicted in that image, and large enough**:

1. the target's predicted ground position at the frame's exposure (its latest request
   extrapolated, Alg. 3 l. 12) and a person of ``person_height_m`` standing there are projected
   into the camera's image through its pinhole model — the drive's pose (position, heading,
   tilt, zoom) and the camera's optics (:func:`view_camera`) — giving the expected box, and the
   window the detector must search: the box widened by ``tolerance_m`` on the ground each way
   (:func:`expect_person`);
2. each detection's foot point is cast back onto the ground through the same model; a
   detection confirms the target when it stands within ``tolerance_m`` of the prediction, is at
   least ``min_height_px`` tall in the image, and its height is within a factor
   ``size_tolerance`` of a person's at that spot (a child, a suitcase, a fragment of a person or
   two people in one box are not the target); of several, the nearest to the prediction
   (:func:`judge`).

Matching on the ground rather than in pixels makes the tolerance mean the same at every zoom:
the prediction's error is metres on the ground (the perceiver's localisation, the requests'
age), however many pixels a metre is in the close-up.

:func:`framing` is the aim of a PTZ head at a target: the tilt that centres the person's
middle and the magnification that makes the person ``fill`` of the image height.

Sans-IO: the image, the detector and the drive stay with the driver; this module gets their
numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acn_mw.config.vision import VisionSection
from acn_mw.layer0_sensing.people import Detection
from acn_mw.layer0_sensing.pinhole import PinholeCamera
from acn_mw.layer2_positioning.prediction import extrapolate
from acn_mw.layer2_positioning.quality import magnification, planned_zoom


@dataclass(frozen=True, slots=True)
class Prediction:
    """Where the camera's target cache puts the target: at (x, y) m at local time ``t``, moving
    at (vx, vy) m/s."""

    x: float
    y: float
    vx: float
    vy: float
    t: float

    def at(self, t: float) -> tuple[float, float]:
        return extrapolate(self.x, self.y, self.vx, self.vy, self.t, t)


@dataclass(frozen=True, slots=True)
class Expectation:
    """The target as the camera should see it: foot point and box (x, y, w, h) in pixels, and
    the region (x0, y0, x1, y1) to search; ``visible`` is false when the predicted person is
    not in the image at all (behind the camera, or outside its edges)."""

    x: float
    y: float
    foot: tuple[float, float]
    box: tuple[float, float, float, float]
    region: tuple[int, int, int, int]
    visible: bool


@dataclass(frozen=True, slots=True)
class Verdict:
    """What image processing found: ``success`` and why (``reason``), the detection that
    confirmed the target, how far from the prediction it stands (m) and where (``ground``,
    x, y m)."""

    success: bool
    reason: str
    expected: Expectation
    detection: Detection | None = None
    distance_m: float | None = None
    candidates: int = 0
    ground: tuple[float, float] | None = None


REASONS = ("confirmed", "not_in_view", "no_detection", "too_far", "too_small", "wrong_size")
"""Every ``Verdict.reason``: confirmed, or why not (from the most to the least telling)."""


def view_camera(cfg: VisionSection, width: int, height: int, position: tuple[float, float, float],
                heading_deg: float, tilt_deg: float, zoom: float) -> PinholeCamera:
    """The pinhole model of a ``width`` × ``height`` image taken at this pose and zoom: the
    optics' ``hfov_deg`` at magnification 1, narrowed by the zoom."""
    base = PinholeCamera.from_fov(width, height, cfg.hfov_deg, position, heading_deg, tilt_deg)
    return base.zoomed(magnification(cfg.zoom_table, zoom))


def _person(camera: PinholeCamera, x: float, y: float, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    foot, head = camera.project([[x, y, 0.0], [x, y, height_m]])
    return foot, head


def expect_person(camera: PinholeCamera, x: float, y: float, cfg: VisionSection) -> Expectation:
    """Step 1: the person of ``cfg.person_height_m`` predicted at ground (x, y), in ``camera``."""
    foot, head = _person(camera, x, y, cfg.person_height_m)
    if not (np.isfinite(foot).all() and np.isfinite(head).all()):
        return Expectation(x, y, (math.nan, math.nan), (0.0, 0.0, 0.0, 0.0), (0, 0, 0, 0), False)
    h = max(foot[1] - head[1], 1.0)
    w = h * cfg.person_width_m / cfg.person_height_m
    box = (float(foot[0] - w / 2), float(head[1]), float(w), float(h))
    tol = cfg.tolerance_m
    ring = np.array([[x + tol * math.cos(a), y + tol * math.sin(a), z] for a in np.linspace(0, 2 * math.pi, 9)[:-1]
                     for z in (0.0, cfg.person_height_m)])
    spread = camera.project(ring)
    spread = spread[np.isfinite(spread).all(axis=1)]
    xs = np.r_[box[0], box[0] + w, spread[:, 0]]
    ys = np.r_[box[1], box[1] + h, spread[:, 1]]
    region = (int(max(0, math.floor(xs.min()))), int(max(0, math.floor(ys.min()))),
              int(min(camera.width, math.ceil(xs.max()) + 1)), int(min(camera.height, math.ceil(ys.max()) + 1)))
    visible = region[2] > region[0] and region[3] > region[1] and \
        box[0] < camera.width and box[0] + w > 0 and box[1] < camera.height and box[1] + h > 0
    return Expectation(x, y, (float(foot[0]), float(foot[1])), box, region, bool(visible))


def judge(camera: PinholeCamera, expected: Expectation, detections: Sequence[Detection],
          cfg: VisionSection) -> Verdict:
    """Step 2: the detections of ``camera``'s image against the expectation."""
    if not expected.visible:
        return Verdict(False, "not_in_view", expected)
    if not detections:
        return Verdict(False, "no_detection", expected)
    feet = np.array([d.foot for d in detections])
    ground = camera.to_ground(feet)
    worst = "too_far"
    best: tuple[float, Detection, tuple[float, float]] | None = None
    rank = {reason: k for k, reason in enumerate(REASONS)}
    for d, (gx, gy) in zip(detections, ground):
        if not (math.isfinite(gx) and math.isfinite(gy)):
            continue
        distance = math.hypot(gx - expected.x, gy - expected.y)
        foot, head = _person(camera, gx, gy, cfg.person_height_m)
        there = foot[1] - head[1] if np.isfinite(foot).all() and np.isfinite(head).all() else math.nan
        if distance > cfg.tolerance_m:
            why = "too_far"
        elif d.h < cfg.min_height_px:
            why = "too_small"
        elif not (there > 0 and 1 / cfg.size_tolerance <= d.h / there <= cfg.size_tolerance):
            why = "wrong_size"
        else:
            if best is None or distance < best[0]:
                best = (distance, d, (float(gx), float(gy)))
            continue
        worst = why if rank[why] > rank[worst] else worst
    if best is None:
        return Verdict(False, worst, expected, candidates=len(detections))
    return Verdict(True, "confirmed", expected, best[1], best[0], len(detections), best[2])


def framing(position: tuple[float, float, float], x: float, y: float, unit: PinholeCamera, cfg: VisionSection,
            m_min: float, m_max: float, plan: tuple[float, float] | None = None) -> tuple[float, float, float]:
    """The aim at a person at ground (x, y) from a head at ``position``: (heading °, tilt °,
    magnification). ``unit`` is the head's camera at magnification 1 (any pose): the tilt
    centres the person's middle; the magnification makes the person ``cfg.aim_fill`` of the
    image height or, with ``cfg.aim_zoom = "planned"``, is the pose manager's planned zoom for
    that distance (:func:`~acn_mw.layer2_positioning.quality.planned_zoom` of ``plan`` =
    (hold_m, zoom_max), Eq. 4.1's reach × zoom); within [m_min, m_max]."""
    dx, dy = x - position[0], y - position[1]
    distance = math.hypot(dx, dy)
    heading = math.degrees(math.atan2(dy, dx))
    tilt = math.degrees(math.atan2(cfg.person_height_m / 2 - position[2], max(distance, 1e-6)))
    tilt = min(max(tilt, -89.0), 89.0)
    aimed = unit.turned(heading, tilt)
    foot, head = _person(aimed, x, y, cfg.person_height_m)
    height = foot[1] - head[1]
    if cfg.aim_zoom == "planned":
        m = float(planned_zoom(distance, plan))
    elif cfg.aim_fill is None:
        m = m_min
    else:
        m = cfg.aim_fill * unit.height / height if height > 0 else m_max
    return heading, tilt, min(max(m, m_min), m_max)
