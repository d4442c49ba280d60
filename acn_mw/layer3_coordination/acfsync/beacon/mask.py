"""Where the beacon is in the image: the dynamic mask of Fig. 5.13, or a fixed one (§6.3.3).

The dynamic mask is built from a series of frame differences: a running mean of |c_t − c_{t−1}|
per pixel (the *activity*) is high where the LED toggles and low on a static scene. Every few
frames the activity's peaks are grown into regions (half-way between the noise floor, the
median, and the peak) and the strongest region whose brightness blinks is the mask. The brightness signal σ(t)
is the mean grey level under the mask (the mask multiplied with the frame and aggregated).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import cv2
import numpy as np

from acn_mw.config.acfsync import BeaconReceiverConfig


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

    def contains(self, y: int, x: int) -> bool:
        return self.y0 <= y < self.y1 and self.x0 <= x < self.x1 and bool(self.inside[y - self.y0, x - self.x0])

    def iou(self, other: Region) -> float:
        y0, x0 = max(self.y0, other.y0), max(self.x0, other.x0)
        y1, x1 = min(self.y1, other.y1), min(self.x1, other.x1)
        if y1 <= y0 or x1 <= x0:
            return 0.0
        a = self.inside[y0 - self.y0:y1 - self.y0, x0 - self.x0:x1 - self.x0]
        b = other.inside[y0 - other.y0:y1 - other.y0, x0 - other.x0:x1 - other.x0]
        common = int((a & b).sum())
        return common / (self.area + other.area - common)


class FrameRing:
    """The latest ``size`` grey frames in one preallocated array, oldest overwritten first."""

    def __init__(self, size: int):
        self.size = size
        self.count = 0
        self._frames: np.ndarray | None = None

    def __len__(self) -> int:
        return min(self.count, self.size)

    def append(self, gray: np.ndarray) -> None:
        if not self.size:
            return
        if self._frames is None:
            self._frames = np.empty((self.size, *gray.shape), np.uint8)
        self._frames[self.count % self.size] = gray
        self.count += 1

    def sigmas(self, region: Region, last: int | None = None) -> np.ndarray:
        """σ under ``region`` of the latest ``last`` frames (default: all kept), oldest first."""
        n = len(self) if last is None else min(last, len(self))
        if not n:
            return np.empty(0)
        order = (self.count - n + np.arange(n)) % self.size
        patches = self._frames[:, region.y0:region.y1, region.x0:region.x1][order]
        return patches[:, region.inside].mean(axis=1)


class DynamicMask:
    """Fig. 5.13: the mask from a running mean of frame differences, rebuilt periodically.

    The differences are summed over 3×3 pixels before their magnitude is taken, so that the
    LED's coherent change stands out of uncorrelated sensor noise (the 3×3 sums of each frame
    are kept, and their difference is the sum of the differences). Each rebuild takes the few
    strongest local peaks of the activity as candidates (a moving object leaves a trail of
    activity too) and grows each into the connected pixels above half its height. A candidate
    must blink: its σ over the recent frames must be two-level (most of its variance between
    two clusters) and cross between them repeatedly. The strongest such candidate is the mask.

    Two-level is judged with hysteresis. With an exposure of the whole frame period, a camera
    sampling half-way between the beacon's cycles sees every edge as a half-lit sample, and
    the split explains only 0.77 … 0.84 of the LED's variance (≥ 0.95 in phase); sensor noise
    alone reaches 0.77 in 1 % of 40-frame series. A candidate is adopted from 0.75 on and the
    mask kept while it stays above 0.7: the drifting phase of a camera 100 ppm off the
    beacon's rate no longer drops the mask (and the frame being received) every few seconds.
    """

    CANDIDATES = 6
    REACH = 24  # pixels around a peak searched for its region
    JUDGED = 40  # latest frames a candidate's blinking is judged on
    SMOOTH = 9  # the activity is the magnitude of the sum of 3×3 differences: 9 × their mean
    ADOPT_SPLIT, KEEP_SPLIT = 0.75, 0.7  # two-level share of σ's variance to adopt / to keep a mask
    PEAK = cv2.getStructuringElement(cv2.MORPH_RECT, (9, 9))  # a peak is the maximum of its 9×9 pixels
    FILL = 8 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (1 << 8)  # 8-connected, mask set to 1

    def __init__(self, config: BeaconReceiverConfig):
        self.config = config
        self.region: Region | None = None
        self.activity: np.ndarray | None = None
        self._sums: tuple[np.ndarray, np.ndarray] | None = None
        self._diff: np.ndarray | None = None
        self._diffs = 0
        self._height = 0.0

    def observe(self, gray: np.ndarray, recent: FrameRing | None = None) -> bool:
        """Add a frame; True when the mask changed (σ(t) of past frames must be re-measured).

        ``recent`` holds the latest frames (this one included) to judge candidates by.
        """
        if self._sums is None:
            self._sums = (np.empty(gray.shape, np.uint16), np.empty(gray.shape, np.uint16))
            self._diff = np.empty(gray.shape, np.uint16)
            cv2.boxFilter(gray, cv2.CV_16U, (3, 3), dst=self._sums[0], normalize=False)
            self.activity = np.zeros(gray.shape, np.float32)
            return False
        previous, current = self._sums[self._diffs % 2], self._sums[1 - self._diffs % 2]
        cv2.boxFilter(gray, cv2.CV_16U, (3, 3), dst=current, normalize=False)
        cv2.absdiff(current, previous, dst=self._diff)
        self._diffs += 1
        # A cumulative mean until the horizon is reached, a running mean after.
        alpha = max(1.0 / self.config.activity_frames, 1.0 / self._diffs)
        cv2.accumulateWeighted(self._diff, self.activity, alpha)
        # Until a mask is found, look again every few frames.
        interval = self.config.mask_interval_frames if self.region is not None else 3
        if self._diffs % min(interval, self.config.mask_interval_frames) == 0 or self._diffs == 2:
            return self._rebuild(recent)
        return False

    def _candidates(self) -> Iterator[tuple[float, Region]]:
        """Up to CANDIDATES regions, strongest first: each peak of the activity grown into the
        pixels connected to it above ``mask_threshold`` of its height over the floor (the
        activity's median). A peak inside a region already grown is the same candidate."""
        act = self.activity
        cfg = self.config
        floor = float(np.median(act[::8, ::8]))
        peaks = (act >= cv2.dilate(act, self.PEAK)) & (act > floor + self.SMOOTH * cfg.min_activity)
        peaks &= act > cfg.activity_snr * floor
        ys, xs = np.nonzero(peaks)
        grown: list[Region] = []
        for k in np.argsort(act[ys, xs])[::-1]:
            y, x = int(ys[k]), int(xs[k])
            if any(r.contains(y, x) for r in grown):
                continue
            y0, x0 = max(0, y - self.REACH), max(0, x - self.REACH)
            window = np.ascontiguousarray(act[y0:y + self.REACH + 1, x0:x + self.REACH + 1])
            height = float(act[y, x]) - floor
            fill = np.zeros((window.shape[0] + 2, window.shape[1] + 2), np.uint8)
            _, _, _, (bx, by, bw, bh) = cv2.floodFill(
                window, fill, (x - x0, y - y0), 0, height * (1 - cfg.mask_threshold), 1e30, self.FILL)
            region = Region(y0 + by, x0 + bx, fill[by + 1:by + bh + 1, bx + 1:bx + bw + 1].astype(bool))
            grown.append(region)
            yield height, region
            if len(grown) == self.CANDIDATES:
                return

    def _rebuild(self, recent: FrameRing | None) -> bool:
        judge = recent is not None and len(recent) > 0
        best = next(((height, region) for height, region in self._candidates()
                     if not judge or blinks(recent.sigmas(region, self.JUDGED), self.ADOPT_SPLIT)), None)
        current = self.region
        if current is not None and (not judge or blinks(recent.sigmas(current, self.JUDGED), self.KEEP_SPLIT)):
            # A mask that still blinks is kept unless a clearly stronger beacon shows elsewhere
            # (or, while the mask is young, the same one has grown).
            if best is None or best[0] < 2.0 * self._height or best[1].iou(current) >= self.config.mask_keep_iou:
                return False
        if best is None:
            self.region = None
            return current is not None
        self.region, self._height = best[1], best[0]
        return True

    def sigma(self, gray: np.ndarray) -> float | None:
        return None if self.region is None else self.region.sigma(gray)


def blinks(series: Sequence[float], min_split: float) -> bool:
    """Whether σ over recent frames looks like a blinking LED: two-level and toggling.

    Two-level: the best split of the sorted values explains at least ``min_split`` of the
    variance (noise explains about 2/π; a passing object also fails the toggling test). Toggling: the series crosses
    between the two levels (with a dead band) at least once per 8 frames, up to 6 times.
    """
    x = np.asarray(series, float)
    n = x.size
    if n < 4 or x.std() == 0:
        return False
    v = np.sort(x)
    k = np.arange(1, n)
    c = np.cumsum(v)[:-1]
    between = (c - k * v.mean()) ** 2 / (k * (n - k) / n)
    split = int(np.argmax(between))
    if between[split] / (n * v.var()) < min_split:
        return False
    lo, hi = v[:split + 1].mean(), v[split + 1:].mean()
    mid, band = 0.5 * (lo + hi), 0.25 * (hi - lo)
    # the state after each sample: the side of the band last left, x[0]'s side of mid at first
    definite = (x < mid - band) | (x > mid + band)
    definite[0] = True
    state = x[np.maximum.accumulate(np.where(definite, np.arange(n), 0))] > mid
    crossings = int(np.count_nonzero(state[1:] != state[:-1]))
    return crossings >= max(2, min(6, n // 8))


class FixedMask:
    """§6.3.3's second mode: the algorithm is pointed to the beacon region by hand."""

    def __init__(self, region: Region):
        self.region = region

    def observe(self, gray: np.ndarray, recent: FrameRing | None = None) -> bool:
        return False

    def sigma(self, gray: np.ndarray) -> float | None:
        return self.region.sigma(gray)
