"""Where the beacon is in the image: the dynamic mask of Fig. 5.13, or a fixed one (§6.3.3).

The dynamic mask is built from a series of frame differences: a running mean of |c_t − c_{t−1}|
per pixel (the *activity*) is high where the LED toggles and low on a static scene. Every few
frames the activity is thresholded half-way between its noise floor (the median) and its peak;
the connected region with the largest summed activity is the mask. The brightness signal σ(t)
is the mean grey level under the mask (the mask multiplied with the frame and aggregated).
"""

from __future__ import annotations

import cv2
import numpy as np

from acn_mw.layer3_coordination.acfsync.beacon_config import BeaconReceiverConfig


class Region:
    """A set of pixels, stored as its bounding box and a boolean mask inside it."""

    def __init__(self, y0: int, x0: int, inside: np.ndarray):
        self.y0, self.x0 = y0, x0
        self.inside = inside
        self.y1, self.x1 = y0 + inside.shape[0], x0 + inside.shape[1]
        self.area = int(inside.sum())

    @classmethod
    def from_mask(cls, mask: np.ndarray) -> Region:
        ys, xs = np.nonzero(mask)
        if ys.size == 0:
            raise ValueError("the mask selects no pixel")
        y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
        return cls(int(y0), int(x0), mask[y0:y1, x0:x1].astype(bool))

    def sigma(self, gray: np.ndarray) -> float:
        """σ(t): the mean grey level of the region's pixels (Eq. 5.6's sampled value)."""
        patch = gray[self.y0:self.y1, self.x0:self.x1]
        return float(patch[self.inside].mean())

    def iou(self, other: Region) -> float:
        y0, x0 = max(self.y0, other.y0), max(self.x0, other.x0)
        y1, x1 = min(self.y1, other.y1), min(self.x1, other.x1)
        if y1 <= y0 or x1 <= x0:
            return 0.0
        a = self.inside[y0 - self.y0:y1 - self.y0, x0 - self.x0:x1 - self.x0]
        b = other.inside[y0 - other.y0:y1 - other.y0, x0 - other.x0:x1 - other.x0]
        common = int((a & b).sum())
        return common / (self.area + other.area - common)


class DynamicMask:
    """Fig. 5.13: the mask from a running mean of frame differences, rebuilt periodically."""

    def __init__(self, config: BeaconReceiverConfig):
        self.config = config
        self.region: Region | None = None
        self.activity: np.ndarray | None = None
        self._prev: np.ndarray | None = None
        self._diffs = 0

    def observe(self, gray: np.ndarray) -> bool:
        """Add a frame; True when the mask changed (σ(t) of past frames must be re-measured)."""
        if self._prev is None:
            self._prev = gray.copy()
            self.activity = np.zeros(gray.shape, np.float32)
            return False
        diff = cv2.absdiff(gray, self._prev)
        np.copyto(self._prev, gray)
        self._diffs += 1
        # A cumulative mean until the horizon is reached, a running mean after.
        alpha = max(1.0 / self.config.activity_frames, 1.0 / self._diffs)
        cv2.accumulateWeighted(diff, self.activity, alpha)
        due = self._diffs % self.config.mask_interval_frames == 0
        if due or (self.region is None and self._diffs >= 2):
            return self._rebuild()
        return False

    def _rebuild(self) -> bool:
        act = self.activity
        _, peak, _, _ = cv2.minMaxLoc(act)
        floor = float(np.median(act[::4, ::4]))
        cfg = self.config
        if peak - floor < cfg.min_activity or peak < cfg.activity_snr * floor:
            changed, self.region = self.region is not None, None
            return changed
        binary = (act > floor + cfg.mask_threshold * (peak - floor)).astype(np.uint8)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
        sums = np.bincount(labels.ravel(), weights=act.ravel(), minlength=count)
        sums[0] = 0.0
        best = int(np.argmax(sums))
        x, y, w, h = (int(v) for v in stats[best, :4])
        candidate = Region(y, x, labels[y:y + h, x:x + w] == best)
        if self.region is not None and candidate.iou(self.region) >= cfg.mask_keep_iou:
            return False
        self.region = candidate
        return True

    def sigma(self, gray: np.ndarray) -> float | None:
        return None if self.region is None else self.region.sigma(gray)


class FixedMask:
    """§6.3.3's second mode: the algorithm is pointed to the beacon region by hand."""

    def __init__(self, region: Region):
        self.region = region

    def observe(self, gray: np.ndarray) -> bool:
        return False

    def sigma(self, gray: np.ndarray) -> float | None:
        return self.region.sigma(gray)
