"""People in frames: Layer 0's person detectors (thesis §3.2 perceivers, §4.2.2 Sensors; DESIGN.md §12).

Frames in (BGR ndarrays, as :class:`~acn_mw.layer0_sensing.video.VideoReader` and the frame
sources of :mod:`~acn_mw.layer0_sensing.frames` deliver them), :class:`Detection` out: a box
around the person in the frame's pixels, the foot point (bottom centre of the box: where the
person stands, the point a ground-plane homography maps) and a score.

**The choice, measured** (``benchmarks/bench_perceiver.py``; OpenCV's ``vtest.avi``: people
60–150 px tall in 768×576, 10 fps). OpenCV 5 moved the HOG people detector and the cascade
classifiers out of the main module into contrib's ``xobjdetect``; the candidates were a
pinned OpenCV 4.x, background subtraction, and a person detector shipped inside a wheel.

- :class:`MotionDetector` — MOG2 background subtraction and blob analysis, for a **fixed
  camera** (a perceiver's overview). It sees every person who moves, however small (the
  background model is learnt at CIF even from 4CIF frames), keeps up with 4CIF on one core
  with a wide margin, and needs no model file. It misses people who stand still for longer
  than its ``background_s`` (they become background) and sees a group walking shoulder to
  shoulder as one blob until it can split it at a gap in the silhouette (its column
  profile), and it cannot run on a moving camera. It is the perceiver's default.
- :class:`HogDetector` — Dalal & Triggs's HOG people detector (CVPR 2005) with OpenCV's
  trained linear SVM, **frame by frame**: it works on a moving camera, so it is the
  detector for confirming a target in a camera's close-up (:meth:`HogDetector.confirm`).
  It needs a person ≥ 96 px tall (smaller ones only by upscaling, at a steep cost), took
  0.4 s per 4CIF frame on one core (the motion detector 11 ms), and found 14 of the 31
  people of five vtest frames at that scale (the motion detector boxed all 31). It comes from ``opencv-contrib-python-headless`` 5.1 — the same OpenCV version as
  the rest of the project, plus contrib — rather than a pinned OpenCV 4.x, so the beacon
  receiver, the saliency and the frame bus keep the OpenCV they were tested with.
- A CNN person detector (YOLO-class, via ``cv2.dnn`` or onnxruntime) would find standing
  people too, but no PyPI wheel found here ships such weights (the common ones download
  them at run time, which a deployment must not depend on), and a 640-px CNN costs tens to
  hundreds of ms per frame on one CPU core. A third-party perceiver can bring one: the
  contract is the TIM on ``acn/<net>/tr/<P>`` (README, "Perceivers").
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import cv2
import numpy as np

HOG_WINDOW = (64, 128)
"""Detection window of OpenCV's default people detector (w, h)."""
HOG_PERSON = (32, 96)
"""The person inside that window: the INRIA training set centres a ~96 px person in 64×128."""
LOOK_BINS = (8, 3, 3)
"""Hue, saturation, value bins of a person's colour histogram (:func:`colour_histogram`)."""


class DetectorError(Exception):
    """A detector that cannot be built (a missing or unreadable model file); the text names it."""


@dataclass(frozen=True, slots=True)
class Detection:
    """A person in one frame: box (x, y, w, h) in the frame's pixels and a score."""

    x: float
    y: float
    w: float
    h: float
    score: float
    look: tuple[float, ...] = ()
    """The person's colour histogram (:func:`colour_histogram`, sums to 1), () when not taken."""

    @property
    def foot(self) -> tuple[float, float]:
        """Bottom centre of the box: where the person stands."""
        return self.x + self.w / 2.0, self.y + self.h

    @property
    def box(self) -> tuple[float, float, float, float]:
        return self.x, self.y, self.w, self.h


def colour_histogram(hsv: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, ...]:
    """A person's appearance as numbers: the hue × saturation × value histogram
    (:data:`LOOK_BINS`, 72 bins, sums to 1) of the pixels of ``hsv`` (an OpenCV HSV image, hue
    0–179) where ``mask`` is set — the colour-histogram descriptor of person re-identification
    (Gray & Tao, ECCV 2008, use such HSV histograms as their baseline feature). Coarse value
    bins keep it stable under the shading of a walking body; () when the mask is empty."""
    h, s, v = LOOK_BINS
    hist = cv2.calcHist([hsv], [0, 1, 2], None if mask is None else mask.astype(np.uint8),
                        [h, s, v], [0, 180, 0, 256, 0, 256]).ravel()
    total = float(hist.sum())
    return () if total == 0 else tuple((hist / total).tolist())


BOX_LOOK = (0.25, 0.75, 0.15, 0.9)
"""The part of a person's box whose colours :func:`box_look` takes, as shares of its width
(left, right) and height (top, bottom): the body below the head, without the box's sides.
On the vtest close-ups of one person seen twice (7 pairs, by eye) it kept their histograms
0.13–0.30 apart (Hellinger), against 0.19–0.43 for the torso alone (0.3–0.7 × 0.2–0.5),
whose few pixels a background sign or lawn sways (``benchmarks/bench_looks.py``)."""


def box_look(image: np.ndarray, box: tuple[float, float, float, float]) -> tuple[float, ...]:
    """The :func:`colour_histogram` of the body in ``box`` (x, y, w, h) of a BGR ``image``,
    where no foreground mask is known (a detector's box in a close-up): the pixels of
    :data:`BOX_LOOK`; () when that part is empty or outside the image."""
    x, y, w, h = box
    left, right, top, bottom = BOX_LOOK
    ih, iw = image.shape[:2]
    x0, x1 = max(0, int(round(x + left * w))), min(iw, int(round(x + right * w)))
    y0, y1 = max(0, int(round(y + top * h))), min(ih, int(round(y + bottom * h)))
    if x1 <= x0 or y1 <= y0:
        return ()
    return colour_histogram(cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]), cv2.COLOR_BGR2HSV))


BODY_WIDTH_PX = 32
""":func:`body_look` segments a person's box shrunk to this width (px): the colours it keeps
barely change above it, and GrabCut's cost grows with the pixels (CPU a person on the vtest
close-ups: 40–50 ms at 32 px, ~0.1 s at 48 px, ~0.4 s at full size; ``benchmarks/bench_looks.py
--look body``)."""
BODY_SURROUND = 0.3
"""The background strip around the box that :func:`body_look` learns from, as a share of the
box's height (``[vision] margin`` of the scene: the stored close-ups hold it)."""


def body_look(image: np.ndarray, box: tuple[float, float, float, float]) -> tuple[float, ...]:
    """The :func:`colour_histogram` of the person himself in ``box`` (x, y, w, h) of a BGR
    ``image`` where no background model exists (a moving camera's close-up): his pixels are
    told from the ground around him by GrabCut (Rother, Kolmogorov & Blake, SIGGRAPH 2004)
    — colour models of the person and of the ground, learnt from the strip around the box
    (:data:`BODY_SURROUND`, background for sure) and the box's middle (probably him),
    separated by a graph cut — on the box shrunk to :data:`BODY_WIDTH_PX`; the head is left
    out as in :func:`box_look`. Pavement, lawn or a neighbour's coat in the box's corners then
    no longer sway the histogram: one person's two vtest close-ups against different grounds
    came 0.26–0.39 apart instead of 0.20–0.44 with the box's colours. Where nothing around
    the box is in the image, or the cut keeps too little of it, :func:`box_look`."""
    x, y, w, h = box
    ih, iw = image.shape[:2]
    pad = BODY_SURROUND * h
    x0, y0 = max(0, math.floor(x - pad)), max(0, math.floor(y - pad))
    x1, y1 = min(iw, math.ceil(x + w + pad)), min(ih, math.ceil(y + h + pad))
    if w <= 0 or h <= 0 or x1 <= x0 or y1 <= y0:
        return ()
    scale = min(1.0, BODY_WIDTH_PX / w)
    crop = cv2.resize(np.ascontiguousarray(image[y0:y1, x0:x1]), None, fx=scale, fy=scale,
                      interpolation=cv2.INTER_AREA)
    ch, cw = crop.shape[:2]

    def rows_cols(left: float, right: float, top: float, bottom: float) -> tuple[slice, slice]:
        return (slice(max(0, round((y - y0 + top * h) * scale)), min(ch, round((y - y0 + bottom * h) * scale))),
                slice(max(0, round((x - x0 + left * w) * scale)), min(cw, round((x - x0 + right * w) * scale))))

    mask = np.full((ch, cw), cv2.GC_BGD, np.uint8)
    mask[rows_cols(0.0, 1.0, 0.0, 1.0)] = cv2.GC_PR_BGD
    mask[rows_cols(0.3, 0.7, 0.15, 0.85)] = cv2.GC_PR_FGD
    if not (mask == cv2.GC_BGD).any() or not (mask == cv2.GC_PR_FGD).any():
        return box_look(image, box)
    cv2.setRNGSeed(1)  # GrabCut seeds its colour models' k-means from OpenCV's (per-thread) generator
    cv2.grabCut(crop, mask, None, np.zeros((1, 65)), np.zeros((1, 65)), 3, cv2.GC_INIT_WITH_MASK)
    person = np.zeros((ch, cw), bool)
    body = rows_cols(0.0, 1.0, BOX_LOOK[2], 1.0)
    person[body] = (mask[body] == cv2.GC_FGD) | (mask[body] == cv2.GC_PR_FGD)
    if person.sum() < 0.1 * (w * scale) * (h * scale):
        return box_look(image, box)
    return colour_histogram(cv2.cvtColor(crop, cv2.COLOR_BGR2HSV), person)


STRIPES_COLUMNS = (0.3, 0.7)
"""The middle of a person's box (shares of its width) whose colours :func:`stripes_look` takes:
the body, and little of the ground on either side."""
STRIPES = ((0.15, 0.5), (0.5, 1.0))
"""The upper and lower body (shares of the box's height, below the head) that :func:`stripes_look`
describes apart."""


def stripes_look(image: np.ndarray, box: tuple[float, float, float, float]) -> tuple[float, ...]:
    """A person's look as two :func:`colour_histogram` s side by side, each weighing ½: of the
    upper body and of the lower body (:data:`STRIPES`) in the middle of ``box``
    (:data:`STRIPES_COLUMNS`; x, y, w, h in the BGR ``image``), shrunk as :func:`body_look`'s
    box to :data:`BODY_WIDTH_PX` (INTER_AREA), the scale of the labelled set's crops.
    Re-identification's classic horizontal split (Gray & Tao, ECCV 2008, compare stripes of the
    body; Farenzena et al., CVPR 2010, split the torso from the legs): a man in a red-and-navy
    jacket over navy trousers is red and navy above and navy below, not a mix, and the blonde
    woman's black coat over jeans is no longer the man's black coat over black trousers. The
    Hellinger distance of two such looks is that of the stripes' Bhattacharyya coefficients
    averaged. On the labelled vtest close-ups (``benchmarks/data/looks``, 85 close-ups of 10
    persons, ``benchmarks/bench_looks.py``) one person's pairs and different persons' pairs are
    told apart with ROC AUC 0.92, against 0.89 for :func:`body_look`; at 5 % of different
    persons' pairs within the limit, 0.74 of one person's pairs are within it, against 0.59;
    0.3 ms of CPU a look instead of 37–55 (and on the stores' full-resolution originals,
    ``--originals``, as the node computes it: AUC 0.92, 0.76).

    A stripe less than half of whose rows lie in the image (a person cut by the image's edge)
    is not described: the other weighs 1 in its own half and the missing half is 0, so such a
    look lies at least 0.54 from any whole one (beyond every limit: a half-seen person is taken
    only for another close-up of the same half); () when neither stripe, or no column of the
    box's middle, is in the image."""
    x, y, w, h = box
    ih, iw = image.shape[:2]
    if w <= 0 or h <= 0:
        return ()
    left, right = STRIPES_COLUMNS
    x0, x1 = max(0, math.floor(x + left * w)), min(iw, math.ceil(x + right * w))
    rows = [(y + top * h, y + bottom * h) for top, bottom in STRIPES]
    y0, y1 = max(0, math.floor(rows[0][0])), min(ih, math.ceil(rows[-1][1]))
    if x1 <= x0 or y1 <= y0:
        return ()
    scale = min(1.0, BODY_WIDTH_PX / w)
    size = (max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale)))
    hsv = cv2.cvtColor(cv2.resize(np.ascontiguousarray(image[y0:y1, x0:x1]), size, interpolation=cv2.INTER_AREA),
                       cv2.COLOR_BGR2HSV)
    per_row = size[1] / (y1 - y0)
    hists = []
    for top, bottom in rows:
        a, b = max(0, round((top - y0) * per_row)), min(size[1], round((bottom - y0) * per_row))
        hists.append(colour_histogram(hsv[a:b]) if 2 * (b - a) >= (bottom - top) * per_row else None)
    seen = [hist for hist in hists if hist is not None]
    if not seen:
        return ()
    bins = len(seen[0])
    return tuple(v / len(seen) for hist in hists for v in (hist if hist is not None else (0.0,) * bins))


LOOKS = {"stripes": stripes_look, "body": body_look, "box": box_look}
"""The close-up looks by name (``[seen_before] appearance``)."""


def _scale_for(width: int, work_width: int) -> float:
    return min(1.0, work_width / width)


class MotionDetector:
    """People as moving blobs: MOG2 background subtraction, morphology, connected components.

    One instance per camera: it learns that camera's background from the frames it is given,
    starting from the first. ``background_s``: what stands still this long at ``fps`` becomes
    background — a person who stops for longer is lost, and the "ghost" left where someone
    stood in the first frame fades as fast. The learning rate is fixed from the second frame
    on (MOG2's own rate starts at 1 and falls as 1/frames, which for the first hundreds of
    frames absorbs anyone walking slowly across the image, or towards the camera).
    A blob whose outline is an edge of the background model rather than of the frame is such
    a ghost (or a parked thing that left) and is dropped: ``ghost_edge_share`` is the least
    share of the gradient along a blob's outline that the current frame must hold against the
    background image (people score 0.55 … 0.95 in vtest, the ghosts of its first frame 0.1 … 0.2).
    ``work_width_px``: frames wider than this are shrunk to it first. Heights are in the
    source frame's pixels. The score is the share of the box that is foreground; the
    detection's ``look`` is the :func:`colour_histogram` of its foreground pixels (the person,
    not the ground around him), for the perceiver's re-identification.
    """

    def __init__(self, *, fps: float = 25.0, background_s: float = 10.0, work_width_px: int = 352,
                 var_threshold: float = 25.0, detect_shadows: bool = True, min_height_px: float = 20.0,
                 max_height_px: float = 10000.0, min_fill: float = 0.25, ghost_edge_share: float = 0.35):
        if fps <= 0 or background_s <= 0:
            raise ValueError(f"fps {fps} and background_s {background_s} must be positive")
        self.work_width = work_width_px
        self.min_height, self.max_height, self.min_fill = min_height_px, max_height_px, min_fill
        self.ghost_edge_share = ghost_edge_share
        self.ghosts = 0
        frames = background_s * fps
        # MOG2 counts a mode as background once it holds backgroundRatio (0.9) of the weight: an
        # old mode decays as (1 − rate)^k, so a new colour takes k = −ln 0.9 / rate frames.
        self.learning_rate = min(1.0, -math.log(0.9) / frames)
        self._subtractor = cv2.createBackgroundSubtractorMOG2(history=max(1, round(frames)),
                                                              varThreshold=var_threshold,
                                                              detectShadows=detect_shadows)
        self._frames = 0
        self._open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        self._close: np.ndarray | None = None
        self._shape: tuple[int, int] | None = None
        self.mask: np.ndarray | None = None
        """The latest foreground mask (work resolution, 0/255), for display and tests."""

    def detect(self, image: np.ndarray) -> list[Detection]:
        h, w = image.shape[:2]
        if self._shape is None:
            self._shape = (h, w)
        elif self._shape != (h, w):
            raise ValueError(f"frame of {w}×{h} after frames of {self._shape[1]}×{self._shape[0]}")
        scale = _scale_for(w, self.work_width)
        small = image if scale == 1.0 else cv2.resize(image, (round(w * scale), round(h * scale)),
                                                       interpolation=cv2.INTER_AREA)
        raw = self._subtractor.apply(small, learningRate=self.learning_rate if self._frames else 1.0)
        self._frames += 1
        _, mask = cv2.threshold(raw, 200, 255, cv2.THRESH_BINARY)  # shadows are 127
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._open)
        if self._close is None:
            # Join a silhouette's parts vertically (head, torso, legs), not neighbours side by side.
            tall = max(3, int(self.min_height * scale / 3) | 1)
            self._close = cv2.getStructuringElement(cv2.MORPH_RECT, (3, tall))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._close)
        self.mask = mask
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        out: list[Detection] = []
        edges = None
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV) if count > 1 and small.ndim == 3 else None
        for k in range(1, count):
            x, y, bw, bh, _ = stats[k]
            if bh / scale < self.min_height or bh / scale > self.max_height:
                continue
            component = labels[y:y + bh, x:x + bw] == k
            if self.ghost_edge_share > 0:
                if edges is None:
                    edges = self._edges(small, mask)
                if _edge_share(component, edges, x, y) < self.ghost_edge_share:
                    self.ghosts += 1
                    continue
            for x0, x1 in _split_columns(component):
                part = component[:, x0:x1]
                rows = np.flatnonzero(part.any(axis=1))
                top, bottom = int(rows[0]), int(rows[-1]) + 1
                ph, pw = bottom - top, x1 - x0
                if ph / scale < self.min_height:
                    continue
                fill = float(part[top:bottom].sum()) / (ph * pw)
                if fill < self.min_fill:
                    continue
                look = () if hsv is None else colour_histogram(hsv[y + top:y + bottom, x + x0:x + x1],
                                                               part[top:bottom])
                # pixel edges → OpenCV's pixel-centre coordinates of the source frame
                out.append(Detection((x + x0) / scale - 0.5, (y + top) / scale - 0.5, pw / scale, ph / scale, fill,
                                     look))
        return out


    def _edges(self, small: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient magnitude of the frame and of the background image, and the mask's outline."""
        background = self._subtractor.getBackgroundImage()
        outline = cv2.subtract(mask, cv2.erode(mask, self._open)) > 0
        return _gradient(small), _gradient(background), outline


def _gradient(image: np.ndarray) -> np.ndarray:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    gx = cv2.convertScaleAbs(cv2.Sobel(gray, cv2.CV_16S, 1, 0))
    gy = cv2.convertScaleAbs(cv2.Sobel(gray, cv2.CV_16S, 0, 1))
    return cv2.add(gx, gy, dtype=cv2.CV_32F)


def _edge_share(component: np.ndarray, edges: tuple[np.ndarray, np.ndarray, np.ndarray], x: int, y: int) -> float:
    """Share of the gradient along the component's outline that is the frame's, not the background's."""
    now, background, outline = edges
    h, w = component.shape
    on = outline[y:y + h, x:x + w] & component
    frame_edges = float(now[y:y + h, x:x + w][on].sum())
    background_edges = float(background[y:y + h, x:x + w][on].sum())
    total = frame_edges + background_edges
    return 1.0 if total == 0 else frame_edges / total


def _split_columns(component: np.ndarray, person_aspect: float = 0.6, valley: float = 0.35) -> list[tuple[int, int]]:
    """Column ranges of the people in a blob: a blob wider than ``person_aspect``·height
    (a group side by side) is cut where its column profile drops below ``valley`` of its
    peak, each part at least a quarter of the height wide."""
    h, w = component.shape
    if w <= person_aspect * h:
        return [(0, w)]
    profile = component.sum(axis=0).astype(float)
    window = max(1, h // 10)
    smooth = np.convolve(profile, np.ones(window) / window, mode="same")
    low = smooth < valley * smooth.max()
    min_part = max(2, h // 4)
    cuts, start, k = [], 0, 0
    while k < w:
        if low[k]:
            end = k
            while end < w and low[end]:
                end += 1
            middle = (k + end) // 2
            if middle - start >= min_part and w - middle >= min_part:
                cuts.append(middle)
                start = middle
            k = end
        else:
            k += 1
    edges = [0, *cuts, w]
    return list(zip(edges[:-1], edges[1:]))


class HogDetector:
    """People frame by frame: OpenCV's HOG descriptor with its people SVM, or one from ``model``.

    ``min_height_px``: the smallest person to find, px of the frame; the frame is scaled so
    that such a person fills the detector's window (enlarging costs the square). Boxes are the
    person inside the detection window; the score is the SVM's output.
    """

    def __init__(self, *, model: str | None = None, min_height_px: float = 96.0, max_scale: float = 2.0,
                 hit_threshold: float = 0.0, win_stride: int = 8, scale_step: float = 1.05):
        if not hasattr(cv2, "HOGDescriptor"):
            raise DetectorError("this OpenCV has no HOGDescriptor (OpenCV 5 keeps it in contrib: install "
                                "opencv-contrib-python-headless)")
        if model is None:
            self._hog = cv2.HOGDescriptor()
            self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        else:
            if not os.path.isfile(model):
                raise DetectorError(f"HOG model file {model!r} does not exist")
            self._hog = cv2.HOGDescriptor()
            try:
                loaded = self._hog.load(model) and self._hog.getDescriptorSize() > 0
            except cv2.error:
                loaded = False
            if not loaded:
                raise DetectorError(f"HOG model file {model!r} is not a HOG descriptor OpenCV can load")
        self.window = tuple(self._hog.winSize)
        self.person_height = HOG_PERSON[1] * self.window[1] / HOG_WINDOW[1]
        self.min_height, self.max_scale = min_height_px, max_scale
        self.hit_threshold, self.win_stride, self.scale_step = hit_threshold, win_stride, scale_step

    def _run(self, image: np.ndarray, factor: float) -> list[Detection]:
        h, w = image.shape[:2]
        work = image if factor == 1.0 else cv2.resize(image, (max(1, round(w * factor)), max(1, round(h * factor))),
                                                      interpolation=cv2.INTER_LINEAR if factor > 1 else cv2.INTER_AREA)
        if work.shape[0] < self.window[1] or work.shape[1] < self.window[0]:
            return []
        rects, weights = self._hog.detectMultiScale(work, hitThreshold=self.hit_threshold,
                                                    winStride=(self.win_stride, self.win_stride), padding=(8, 8),
                                                    scale=self.scale_step)
        mx = (1 - HOG_PERSON[0] / HOG_WINDOW[0]) / 2
        my = (1 - HOG_PERSON[1] / HOG_WINDOW[1]) / 2
        out = []
        for (x, y, rw, rh), score in zip(np.reshape(rects, (-1, 4)), np.ravel(weights)):
            out.append(Detection((x + mx * rw) / factor, (y + my * rh) / factor, rw * (1 - 2 * mx) / factor,
                                 rh * (1 - 2 * my) / factor, float(score)))
        return out

    def detect(self, image: np.ndarray) -> list[Detection]:
        return self._run(image, min(self.max_scale, self.person_height / self.min_height))

    def detect_region(self, image: np.ndarray, region: tuple[int, int, int, int],
                      person_height_px: float) -> list[Detection]:
        """People in ``region`` (x0, y0, x1, y1) of ``image`` expected about ``person_height_px``
        tall: the crop is scaled so that such a person fills the detector's window (a far one is
        enlarged, a close-up shrunk, so the cost follows the region, not the zoom). Boxes are in
        ``image``'s pixels."""
        if person_height_px <= 0:
            raise ValueError(f"expected person height {person_height_px} px: must be positive")
        ih, iw = image.shape[:2]
        x0, y0 = max(0, int(region[0])), max(0, int(region[1]))
        x1, y1 = min(iw, int(region[2])), min(ih, int(region[3]))
        if x1 <= x0 or y1 <= y0:
            return []
        found = self._run(image[y0:y1, x0:x1], self.person_height / person_height_px)
        return [Detection(d.x + x0, d.y + y0, d.w, d.h, d.score) for d in found]

    def confirm(self, image: np.ndarray, box: tuple[float, float, float, float], margin: float = 0.5,
                size_tolerance: float = 1.6) -> Detection | None:
        """A person where one is expected: ``box`` (x, y, w, h) is the predicted person in
        ``image``. The crop around it (``margin`` of its height on every side) is searched
        (:meth:`detect_region`); the best detection whose foot point lies within half a height
        of the expected one and whose height is within a factor ``size_tolerance`` of it is
        returned, or None. (The network's observation step matches on the ground instead:
        :func:`acn_mw.layer2_positioning.confirmation.judge`.)"""
        x, y, w, h = box
        if h <= 0 or w <= 0:
            raise ValueError(f"expected box {box}: width and height must be positive")
        pad = margin * h
        found = self.detect_region(image, (int(x - pad), int(y - pad), int(x + w + pad + 1), int(y + h + pad + 1)), h)
        fx, fy = x + w / 2, y + h
        best = None
        for d in found:
            u, v = d.foot
            if (u - fx) ** 2 + (v - fy) ** 2 > (h / 2) ** 2 or not 1 / size_tolerance <= d.h / h <= size_tolerance:
                continue
            if best is None or d.score > best.score:
                best = d
        return best


def open_detector(kind: str, **settings) -> MotionDetector | HogDetector:
    """A detector from the perceiver config's ``[detector]`` fields (``DetectorSection``)."""
    if kind == "motion":
        keys = ("fps", "background_s", "work_width_px", "var_threshold", "detect_shadows", "min_height_px",
                "max_height_px", "min_fill", "ghost_edge_share")
        return MotionDetector(**{k: settings[k] for k in keys if k in settings})
    if kind == "hog":
        keys = ("model", "min_height_px", "hit_threshold")
        return HogDetector(**{k: settings[k] for k in keys if k in settings})
    raise DetectorError(f"detector kind {kind!r} is not motion or hog")
