"""Visual saliency of moving targets, frame by frame (thesis §5.3.4, Eqs. 5.7–5.8, Alg. 10).

A sans-IO core: :meth:`SaliencyMeter.feed` takes one frame and the local-clock instant it was
captured (``now``) and returns a :class:`SaliencySample`. Per frame c_t it

1. tracks the feature points of c_{t−1} (``cv2.goodFeaturesToTrack``) into c_t with pyramidal
   Lucas–Kanade flow (``cv2.calcOpticalFlowPyrLK``) and takes each point's spatial offset
   ‖so_p^t‖ (Eq. 5.7);
2. beyond the thesis, subtracts the camera's own motion: the global motion of the frame pair
   is fitted to the tracks (``cv2.estimateAffinePartial2D`` — rotation, scale, shift — or a
   homography, with RANSAC; ``motion_compensation``) and each point's offset is taken from
   where that motion puts it, so a shaking or moving camera sees the scene's motion, not its
   own (the thesis's cameras stood still while they listened);
3. bins the offsets into the histogram h_t (``histogram_bins`` bins of ``bin_width_px``, the
   last one open-ended) and normalises it to P(h_t);
4. computes S(t) = KL(P(h_t), P(h_{t−1})) = Σ p·(log p − log q) (Eq. 5.8 as the thesis defines
   it, p from h_t, q from h_{t−1}). **Empty bins:** ``pseudo_count`` is added to every bin of
   both histograms before normalising (a symmetric Dirichlet prior), so a bin empty in h_{t−1}
   but not in h_t gives a large but finite term and a bin empty in both gives 0;
5. appends (now, S) to the FIFO :class:`SaliencyCurve`;
6. updates the camera's state (§5.3.4, Fig. 5.16): the loss of feature points — the share of
   c_{t−1}'s points that the flow could not follow into c_t — above ``loss_threshold`` (5 %)
   makes it *Moving*; beyond the thesis, so does a median flow of all points above
   ``global_motion_px`` (a slow pan moves every point but loses few; the raw flow, before the
   compensation of step 2: a node that slews does not listen); it is *Listening* again
   once neither held for ``listen_after_s`` (2 s). :meth:`mark_moving` lets the node report a
   movement it commanded (the thesis's accelerometer);
7. flags the frame as a salient *event* when S > δ_s while Listening (Alg. 10 l. 9); δ_s = 0
   means 1.5 × the 95th percentile of the FIFO (§5.3.4 leaves δ_s to the scenario).

A frame identical to its predecessor is skipped (Alg. 10 l. 7). The first two frames give
S = 0 (h_t and h_{t−1} need three frames).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from acn_mw.config.acfsync import SyncSection

log = logging.getLogger(__name__)

MIN_FEATURES = 8
"""Below this many feature points a frame says nothing about motion: S = 0, no state change."""


AUTO_FACTOR = 1.5


class MotionState(str, Enum):
    MOVING = "moving"
    LISTENING = "listening"


@dataclass(frozen=True)
class SaliencySample:
    """What one frame gave: its saliency value and the camera's state after it."""

    timestamp: float
    value: float
    features: int
    tracked: int
    loss: float
    global_motion_px: float
    state: MotionState
    event: bool
    duplicate: bool = False
    camera_motion_px: float = 0.0
    """How far the fitted global motion moved the image centre, px per frame at the processing
    width (0 without motion compensation)."""
    inliers: int = 0
    """Tracked points that follow the fitted global motion (RANSAC inliers)."""


class SaliencyCurve:
    """The FIFO of the last ``capacity`` saliency values and their local-clock timestamps."""

    def __init__(self, capacity: int):
        self.capacity = capacity
        self._items: deque[tuple[float, float]] = deque(maxlen=capacity)

    def append(self, timestamp: float, value: float) -> None:
        self._items.append((timestamp, value))

    def __len__(self) -> int:
        return len(self._items)

    def last(self, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps, values) of the newest ``n`` entries (all when ``None``), oldest first."""
        items = list(self._items)[-n:] if n else list(self._items)
        if not items:
            return np.empty(0), np.empty(0)
        ts, vs = zip(*items)
        return np.asarray(ts, float), np.asarray(vs, float)

    def shift(self, delta_s: float) -> None:
        """Move every timestamp by ``delta_s``: the local clock was stepped."""
        self._items = deque(((t + delta_s, v) for t, v in self._items), maxlen=self.capacity)


def flow_histogram(magnitudes: np.ndarray, bins: int, bin_width: float) -> np.ndarray:
    """Counts of ‖so_p^t‖ per bin; the last bin holds everything beyond (bins−1)·width."""
    index = np.minimum((magnitudes / bin_width).astype(np.int64), bins - 1)
    return np.bincount(index, minlength=bins).astype(float)


def camera_motion(points: np.ndarray, moved: np.ndarray, model: str, centre: tuple[float, float],
                  threshold_px: float) -> tuple[np.ndarray, float, int]:
    """The offsets of ``points`` → ``moved`` (N, 2) less the camera's own motion.

    The global motion of the frame pair is fitted with RANSAC (reprojection threshold
    ``threshold_px``): ``"similarity"`` is ``cv2.estimateAffinePartial2D`` (rotation, uniform
    scale, shift: a camera that pans, tilts, zooms or shakes, seen from afar), ``"homography"``
    ``cv2.findHomography`` (a plane seen by a camera that also moves sideways). Returns the
    residual offsets, how far the fit moved ``centre`` (px) and its inlier count; with
    ``"none"``, or when no fit can be made, the raw offsets, 0 and 0.
    """
    raw = moved - points
    if model == "none" or len(points) < (4 if model == "homography" else 3):
        return raw, 0.0, 0
    src, dst = points.astype(np.float32), moved.astype(np.float32)
    centre_xy = np.array(centre, float)
    if model == "homography":
        fit, mask = cv2.findHomography(src, dst, cv2.RANSAC, threshold_px, maxIters=200, confidence=0.99)
        if fit is None:
            return raw, 0.0, 0
        mapped = cv2.perspectiveTransform(src[None], fit)[0]
        moved_centre = cv2.perspectiveTransform(centre_xy[None, None].astype(np.float32), fit)[0, 0]
        return dst - mapped, float(np.hypot(*(moved_centre - centre_xy))), int(mask.sum())
    fit, mask = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC, ransacReprojThreshold=threshold_px,
                                            maxIters=200, confidence=0.99, refineIters=0)
    if fit is None:
        return raw, 0.0, 0
    inlier = mask.ravel() == 1
    # Least squares over the inliers, z' = a·z + b in complex numbers (OpenCV's refinement, a
    # Levenberg–Marquardt run, costs 30 times as much).
    z, w = src[inlier, 0] + 1j * src[inlier, 1], dst[inlier, 0] + 1j * dst[inlier, 1]
    zm, wm = z.mean(), w.mean()
    spread = float(np.sum(np.abs(z - zm) ** 2))
    a = complex(np.sum((w - wm) * np.conj(z - zm)) / spread) if spread > 0 else complex(fit[0, 0], fit[1, 0])
    b = wm - a * zm
    mapped = a * (src[:, 0] + 1j * src[:, 1]) + b
    c = complex(centre_xy[0], centre_xy[1])
    residual = np.stack([dst[:, 0] - mapped.real, dst[:, 1] - mapped.imag], axis=1)
    return residual, float(abs(a * c + b - c)), int(inlier.sum())


def kl_divergence(counts_t: np.ndarray, counts_prev: np.ndarray, pseudo_count: float) -> float:
    """Eq. 5.8: Σ p·(log p − log q), p and q the smoothed relative frequencies of h_t and h_{t−1}."""
    p = counts_t + pseudo_count
    q = counts_prev + pseudo_count
    p /= p.sum()
    q /= q.sum()
    return float(np.sum(p * (np.log(p) - np.log(q))))


class SaliencyMeter:
    """The saliency core of one camera (Alg. 10 l. 1–14): feed it every captured frame."""

    def __init__(self, config: SyncSection, now: float, listening: bool = False,
                 log: logging.Logger | logging.LoggerAdapter = log):
        """``listening``: start Listening (a camera known to stand still, e.g. a video file's);
        otherwise the camera starts Moving and listens after ``listen_after_s`` of calm. ``log``:
        the camera's log (its records name the camera); offline tools keep the module's."""
        self.log = log
        self.config = config
        self.curve = SaliencyCurve(config.history_frames)
        self.state = MotionState.LISTENING if listening else MotionState.MOVING
        self._calm_since = now
        self._prev_gray: np.ndarray | None = None
        self._prev_points: np.ndarray | None = None
        self._prev_hist: np.ndarray | None = None
        self.duplicates = 0

    def mark_moving(self, now: float) -> None:
        """The node knows it moves (it commanded the drive): Moving, calm from ``now`` at the earliest."""
        self.state = MotionState.MOVING
        self._calm_since = max(self._calm_since, now)

    def on_clock_step(self, delta_s: float) -> None:
        """The local clock was stepped by ``delta_s``: keep the curve in the new time base."""
        self.curve.shift(delta_s)
        self._calm_since += delta_s

    def _prepare(self, frame: np.ndarray) -> np.ndarray:
        gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        width = self.config.process_width
        if width and gray.shape[1] != width:
            height = max(1, round(gray.shape[0] * width / gray.shape[1]))
            gray = cv2.resize(gray, (width, height), interpolation=cv2.INTER_AREA)
        if self.config.blur_sigma_px > 0:
            gray = cv2.GaussianBlur(gray, (0, 0), self.config.blur_sigma_px)
        return gray

    def _detect(self, gray: np.ndarray) -> np.ndarray | None:
        c = self.config
        return cv2.goodFeaturesToTrack(gray, c.max_features, c.feature_quality, c.feature_distance_px, blockSize=5)

    def feed(self, frame: np.ndarray, now: float) -> SaliencySample:
        """Process frame c_t captured at local-clock ``now``."""
        c = self.config
        gray = self._prepare(frame)
        if self._prev_gray is not None and gray.shape == self._prev_gray.shape and np.array_equal(gray, self._prev_gray):
            self.duplicates += 1
            return SaliencySample(now, 0.0, 0, 0, 0.0, 0.0, self.state, False, duplicate=True)
        value, features, tracked, loss, motion, camera, inliers = 0.0, 0, 0, 0.0, 0.0, 0.0, 0
        points = self._prev_points
        if self._prev_gray is not None and points is not None and len(points) >= MIN_FEATURES \
                and gray.shape == self._prev_gray.shape:
            moved, status, _ = cv2.calcOpticalFlowPyrLK(
                self._prev_gray, gray, points, None, winSize=(c.lk_window_px, c.lk_window_px), maxLevel=c.lk_levels,
                criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.03))
            h, w = gray.shape
            ok = status.ravel() == 1
            inside = (moved[:, 0, 0] >= 0) & (moved[:, 0, 0] < w) & (moved[:, 0, 1] >= 0) & (moved[:, 0, 1] < h)
            ok &= inside
            features, tracked = len(points), int(ok.sum())
            loss = 1.0 - tracked / features
            raw = moved[ok, 0, :] - points[ok, 0, :]
            motion = float(np.median(np.hypot(raw[:, 0], raw[:, 1]))) if tracked else 0.0
            offsets, camera, inliers = camera_motion(points[ok, 0, :], moved[ok, 0, :], c.motion_compensation,
                                                     (w / 2.0, h / 2.0), c.ransac_threshold_px)
            magnitudes = np.hypot(offsets[:, 0], offsets[:, 1])  # Eq. 5.7, of the scene's own motion
            hist = flow_histogram(magnitudes, c.histogram_bins, c.bin_width_px)
            if self._prev_hist is not None:
                value = kl_divergence(hist, self._prev_hist, c.pseudo_count)
            self._prev_hist = hist
            self._update_state(now, loss > c.loss_threshold or motion > c.global_motion_px)
        else:
            self._prev_hist = None
        self._prev_gray = gray
        self._prev_points = self._detect(gray)
        if not math.isfinite(value):
            value = 0.0
        threshold = self.threshold()  # over the values before this one: a spike does not raise its own bar
        self.curve.append(now, value)
        event = self.state is MotionState.LISTENING and value > threshold
        return SaliencySample(now, value, features, tracked, loss, motion, self.state, event,
                              camera_motion_px=camera, inliers=inliers)

    def threshold(self) -> float:
        """δ_s: the configured one, or (0 = auto) 1.5 × the 95th percentile of the FIFO once it holds
        d values — "increases noticeably" (§5.3.4) over what the scene usually gives."""
        if self.config.saliency_threshold > 0:
            return self.config.saliency_threshold
        if len(self.curve) < self.config.horizon_frames:
            return math.inf
        return AUTO_FACTOR * float(np.quantile(self.curve.last()[1], 0.95))

    def _update_state(self, now: float, moving: bool) -> None:
        if moving:
            if self.state is MotionState.LISTENING:
                self.log.debug("saliency: Moving at %.3f", now)
            self.state = MotionState.MOVING
            self._calm_since = now
        elif self.state is MotionState.MOVING and now - self._calm_since >= self.config.listen_after_s:
            self.log.debug("saliency: Listening at %.3f", now)
            self.state = MotionState.LISTENING
