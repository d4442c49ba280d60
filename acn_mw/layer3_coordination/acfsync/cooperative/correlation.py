"""Correlation of saliency curves (thesis Eq. 5.9, §5.3.4), its certainty (§6.1) and the drift of Eq. 5.5.

Sign convention, everywhere in ACFSync mode 2: the **offset θ of B relative to A** is B's
clock minus A's clock at the same instant, so an event stamped t by A is stamped t + θ by B.
In frames (θ/T), it is positive when B lags: in two video files that start together the
event appears θ/T frames later in B. This is the thesis's Δt with AC_i = B, AC_j = A
("positive if AC_i lags behind").

- :func:`psi` is Eq. 5.9 on two regularly sampled curves: Ψ(k) = (1/n) Σ_i a[i]·b[i + k]
  (the 1/(2T) of the integral is the 1/n of the sum; samples outside b count as 0).
- :func:`correlate` aligns two timestamped curves on the frame grid, evaluates Ψ for the lags
  k = −d+1 … d−1 around a centre (0, or an estimate), and returns the argmax, the certainty
  cert = A_peak1/A_peak2 − 1 of §6.1, and — beyond the thesis — a sub-frame offset from the
  shape of the peak (the vertex of the parabola through Ψ at k*−1, k*, k*+1).
- :func:`fit_drift` fits Eq. 5.5, c'(t) = Δt + s·c(t), to a series of (time, offset) pairs
  by Theil–Sen (the median of pairwise slopes), which ignores up to 29 % of wrong offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def psi(a: np.ndarray, b: np.ndarray, lags: np.ndarray, b_origin: int = 0) -> np.ndarray:
    """Eq. 5.9: Ψ(k) = (1/n) Σ_i a[i]·b[b_origin + i + k] for each k of ``lags``; b is 0 outside."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n = len(a)
    out = np.zeros(len(lags))
    if n == 0:
        return out
    for idx, k in enumerate(np.asarray(lags, int)):
        start = b_origin + k
        lo, hi = max(0, -start), min(n, len(b) - start)
        if hi > lo:
            out[idx] = float(a[lo:hi] @ b[start + lo:start + hi]) / n
    return out


def peaks(values: np.ndarray) -> np.ndarray:
    """Indices of the peaks of ``values``: maxima with only smaller values beside them (§6.1).

    A run of equal values is one peak (its first index) when both neighbours of the run are
    smaller; an end of the array counts as a smaller neighbour. A constant array has none.
    """
    v = np.asarray(values, float)
    n = len(v)
    out = []
    i = 0
    while i < n:
        j = i
        while j + 1 < n and v[j + 1] == v[i]:
            j += 1
        left_lower = i == 0 or v[i - 1] < v[i]
        right_lower = j == n - 1 or v[j + 1] < v[i]
        if left_lower and right_lower and not (i == 0 and j == n - 1):
            out.append(i)
        i = j + 1
    return np.asarray(out, int)


def certainty(values: np.ndarray) -> float:
    """cert_offset = A_peak1/A_peak2 − 1 (§6.1): 0 for two equal peaks, 1 when the highest is
    twice the second; ``inf`` when there is one peak (or the second is ≤ 0), 0 with no peak."""
    v = np.asarray(values, float)
    idx = peaks(v)
    if len(idx) == 0 or v[idx].max() <= 0:
        return 0.0
    heights = np.sort(v[idx])[::-1]
    if len(heights) < 2 or heights[1] <= 0:
        return math.inf
    return float(heights[0] / heights[1] - 1.0)


def subframe_peak(values: np.ndarray, index: int) -> float:
    """The vertex of the parabola through values[index−1 … index+1], as an offset in −0.5 … 0.5."""
    if index <= 0 or index >= len(values) - 1:
        return 0.0
    left, mid, right = (float(values[index + d]) for d in (-1, 0, 1))
    curvature = left - 2.0 * mid + right
    if curvature >= 0:
        return 0.0
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


@dataclass(frozen=True)
class Correlation:
    """Ψ over the lags searched and what follows from it."""

    lags: np.ndarray
    """Offsets searched, frames (B relative to A)."""
    psi: np.ndarray
    best: int
    """Index into ``lags`` of the argmax."""
    certainty: float
    subframe: float
    """Sub-frame correction of the argmax, −0.5 … 0.5 frames."""
    frame_period_s: float
    grid_offset_s: float
    """θ at lag 0 from the two curves' time stamps (their frame phase); θ(k) = grid_offset + k·T."""

    @property
    def offset_frames(self) -> int:
        """Δt_max = argmax Ψ (Eq. 5.9), frames."""
        return int(self.lags[self.best])

    @property
    def offset_subframe(self) -> float:
        return self.offset_frames + self.subframe + self.grid_offset_s / self.frame_period_s

    @property
    def offset_s(self) -> float:
        """θ: B's clock minus A's clock, seconds, sub-frame."""
        return self.offset_subframe * self.frame_period_s

    @property
    def peak(self) -> float:
        return float(self.psi[self.best])


def to_grid(timestamps: np.ndarray, values: np.ndarray, frame_period_s: float) -> tuple[float, np.ndarray]:
    """A timestamped curve on a regular frame grid: (time of grid index 0, values; gaps are 0)."""
    ts = np.asarray(timestamps, float)
    vs = np.asarray(values, float)
    if ts.size == 0:
        return 0.0, np.empty(0)
    t0 = float(ts[0])
    index = np.round((ts - t0) / frame_period_s).astype(int)
    if np.any(np.diff(index) <= 0):
        raise ValueError("saliency time stamps must increase by about a frame period")
    if index[-1] + 1 > 4 * len(index) + 16:
        raise ValueError(f"{len(index)} saliency values spread over {index[-1] + 1} frames: too many gaps")
    grid = np.zeros(int(index[-1]) + 1)
    grid[index] = vs
    # The frame phase: the mean residual of the time stamps from the grid.
    t0 += float(np.mean(ts - t0 - index * frame_period_s))
    return t0, grid


def correlate_grids(a: np.ndarray, b: np.ndarray, max_lag: int, b_origin: int = 0,
                    frame_period_s: float = 1.0, centre: int = 0, grid_offset_s: float = 0.0) -> Correlation:
    """Ψ for the offsets k = centre − max_lag … centre + max_lag: at offset k, a[i] faces
    b[b_origin + i + k − centre] (so ``b_origin`` is where a[0] lands at the centre)."""
    lags = np.arange(centre - max_lag, centre + max_lag + 1)
    values = psi(a, b, lags - centre, b_origin)
    best = int(np.argmax(values))
    return Correlation(lags, values, best, certainty(values), subframe_peak(values, best), frame_period_s,
                       grid_offset_s)


def correlate(ts_a: np.ndarray, s_a: np.ndarray, ts_b: np.ndarray, s_b: np.ndarray, frame_period_s: float,
              max_lag: int, centre_s: float = 0.0, zero_mean: bool = True) -> Correlation:
    """Correlate A's curve against B's over θ = centre ± max_lag frames (both timestamped in
    their own clocks). B's curve should cover A's shifted by every lag searched.

    ``zero_mean`` (beyond the thesis) subtracts each curve's mean first: S ≥ 0, so Eq. 5.9 as
    written carries a large constant part that flattens the peak; ``acn sweep sync-noise``
    measures both.
    """
    if len(ts_a) == 0 or len(ts_b) == 0:
        raise ValueError("cannot correlate an empty saliency curve")
    if zero_mean:
        s_a = np.asarray(s_a, float) - float(np.mean(s_a))
        s_b = np.asarray(s_b, float) - float(np.mean(s_b))
    t_a, grid_a = to_grid(ts_a, s_a, frame_period_s)
    t_b, grid_b = to_grid(ts_b, s_b, frame_period_s)
    # a[i] (time t_a + iT) faces b[i + j] (time t_b + (i + j)T): θ(j) = t_b − t_a + jT.
    base = t_b - t_a
    j_centre = round((centre_s - base) / frame_period_s)
    k_centre = round(centre_s / frame_period_s)
    # Lag k (frames) uses j = k − k_centre + j_centre; θ(k) = base + j·T = k·T + residual.
    residual = base + (j_centre - k_centre) * frame_period_s
    return correlate_grids(grid_a, grid_b, max_lag, b_origin=j_centre, frame_period_s=frame_period_s,
                           centre=k_centre, grid_offset_s=residual)


@dataclass(frozen=True)
class DriftFit:
    """Eq. 5.5 fitted to offsets θ_i measured at A-times t_i: θ(t) = offset_at_ref + (s − 1)(t − t_ref)."""

    t_ref: float
    offset_at_ref: float
    rate: float
    """s of Eq. 5.5: B's clock runs at ``rate`` times A's."""
    inliers: np.ndarray

    @property
    def drift_ppm(self) -> float:
        return (self.rate - 1.0) * 1e6

    def offset_at(self, t: float) -> float:
        return self.offset_at_ref + (self.rate - 1.0) * (t - self.t_ref)


def fit_drift(times: np.ndarray, offsets: np.ndarray, inlier_floor: float = 0.0) -> DriftFit:
    """Theil–Sen fit of θ(t) = Δt + (s − 1)·t (Eq. 5.5 written for θ = c' − c).

    Inliers are the points within 3 robust standard deviations (1.4826·MAD) of the line, and
    never closer than ``inlier_floor`` (e.g. half a frame, the offsets' resolution).
    """
    t = np.asarray(times, float)
    y = np.asarray(offsets, float)
    if len(t) < 2:
        raise ValueError("a drift fit needs at least two offsets")
    t_ref = float(np.median(t))
    i, j = np.triu_indices(len(t), 1)
    dt = t[j] - t[i]
    usable = np.abs(dt) > 0
    if not usable.any():
        raise ValueError("a drift fit needs offsets measured at different times")
    slope = float(np.median((y[j] - y[i])[usable] / dt[usable]))
    intercept = float(np.median(y - slope * (t - t_ref)))
    residual = y - intercept - slope * (t - t_ref)
    spread = 1.4826 * float(np.median(np.abs(residual - np.median(residual))))
    inliers = np.abs(residual) <= max(3.0 * spread, inlier_floor)
    return DriftFit(t_ref, intercept, 1.0 + slope, inliers)


# --- offsets of two whole curves (video files, the sweeps) -------------------------------


def auto_threshold(values: np.ndarray, quantile: float = 0.9) -> float:
    """δ_s for a curve of unknown scale: its 90th percentile (the saliency's scale depends on
    the scene and the feature count; §5.3.4 leaves δ_s to the scenario)."""
    return float(np.quantile(np.asarray(values, float), quantile))


def event_range(frames: int, horizon: int, send_delay: int) -> tuple[int, int]:
    """First and last frame of a curve of ``frames`` values that can hold an event: its window
    of ``horizon`` values, ending ``send_delay`` frames after it, inside the curve."""
    return horizon - 1 - send_delay, frames - 1 - send_delay


def no_offset_reason(s_a: np.ndarray, s_b: np.ndarray, horizon: int, send_delay: int, threshold: float,
                     listening_a: np.ndarray | None = None, tracked_a: np.ndarray | None = None) -> str:
    """Why :func:`offset_of_curves` found no event, in one line (for ``acn sync offset``)."""
    s_a = np.asarray(s_a, float)
    if len(s_a) < horizon or len(s_b) < horizon:
        short, n = ("A", len(s_a)) if len(s_a) < horizon else ("B", len(s_b))
        return f"{short} has {n} frames, fewer than the horizon d = {horizon}: try a smaller --horizon"
    first, last = event_range(len(s_a), horizon, send_delay)
    if last < first:
        return (f"A's {len(s_a)} frames leave no room for an event: one needs {first} frames before it and "
                f"{send_delay} after (--horizon {horizon})")
    if tracked_a is not None and np.all(np.asarray(tracked_a)[first:last + 1] == 0):
        return "A shows no feature points to track (a blank or uniform video?)"
    span = slice(first, last + 1)
    if listening_a is not None and not np.any(np.asarray(listening_a, bool)[span]):
        return (f"camera A was moving throughout (frames {first}–{last}: feature loss or global motion above "
                "the slew limit), so no frame could hold an event: try a larger --slew-px")
    values = s_a[span] if listening_a is None else s_a[span][np.asarray(listening_a, bool)[span]]
    peak = float(values.max()) if values.size else 0.0
    if peak <= threshold:
        return (f"no frame pair of A above δ_s = {threshold:.4g} (frames {first}–{last}, highest saliency "
                f"{peak:.4g}): a scene without motion, or try a lower --threshold")
    return "every event's window of B was cut off by B's ends"


def salient_events(values: np.ndarray, threshold: float, separation: int, first: int = 0,
                   last: int | None = None, allowed: np.ndarray | None = None) -> list[int]:
    """Frames whose saliency exceeds δ_s and is the highest within ±``separation`` frames
    (taken greedily, highest first), between ``first`` and ``last`` inclusive; ``allowed``
    masks frames where the camera was Listening."""
    v = np.asarray(values, float)
    last = len(v) - 1 if last is None else last
    candidates = [i for i in range(first, last + 1) if v[i] > threshold and (allowed is None or allowed[i])]
    chosen: list[int] = []
    for i in sorted(candidates, key=lambda i: -v[i]):
        if all(abs(i - j) > separation for j in chosen):
            chosen.append(i)
    return sorted(chosen)


@dataclass(frozen=True)
class EventOffset:
    frame: int
    """Frame of A where the salient event was seen."""
    correlation: Correlation


@dataclass(frozen=True)
class CurveOffset:
    """Offset of B relative to A from whole curves: per event and for all events together
    (Ψ summed over the events), and Eq. 5.5's drift when the events allow a fit."""

    events: tuple[EventOffset, ...]
    combined: Correlation | None
    drift: DriftFit | None
    threshold: float


def offset_of_curves(s_a: np.ndarray, s_b: np.ndarray, frame_period_s: float, horizon: int = 50,
                     send_delay: int = 25, threshold: float | None = None, zero_mean: bool = True,
                     listening_a: np.ndarray | None = None, max_lag: int | None = None) -> CurveOffset:
    """The frame offset of two curves sampled from frame 0 on (two video files).

    Each salient event f of A (above ``threshold``, δ_s; :func:`auto_threshold` when ``None``)
    gives A's window of d = ``horizon`` values ending ``send_delay`` frames after it — the
    values a node sends (Alg. 10) — correlated with B over ±``max_lag`` (d − 1) frames.
    The automatic δ_s is taken over the frames that can hold an event (a whole window around
    them, the camera Listening), so a clip of a few seconds still gives one.
    """
    s_a = np.asarray(s_a, float)
    s_b = np.asarray(s_b, float)
    max_lag = horizon - 1 if max_lag is None else max_lag
    first, last = event_range(len(s_a), horizon, send_delay)
    if threshold is None:
        usable = s_a[first:last + 1]
        if listening_a is not None:
            usable = usable[np.asarray(listening_a, bool)[first:last + 1]]
        threshold = auto_threshold(usable) if usable.size else math.inf
    frames = salient_events(s_a, threshold, horizon // 2, first=first, last=last, allowed=listening_a)
    before = horizon - 1 - send_delay
    t_b = np.arange(len(s_b)) * frame_period_s
    events = []
    for f in frames:
        lo, hi = f - before, f + send_delay + 1
        b_lo, b_hi = max(0, lo - max_lag), min(len(s_b), hi + max_lag)
        if b_hi - b_lo < horizon:
            continue
        corr = correlate(np.arange(lo, hi) * frame_period_s, s_a[lo:hi], t_b[b_lo:b_hi], s_b[b_lo:b_hi],
                         frame_period_s, max_lag, zero_mean=zero_mean)
        events.append(EventOffset(f, corr))
    combined = None
    if events:
        total = np.sum([e.correlation.psi for e in events], axis=0)
        best = int(np.argmax(total))
        first = events[0].correlation
        combined = Correlation(first.lags, total, best, certainty(total), subframe_peak(total, best),
                               frame_period_s, 0.0)
    drift = None
    if len(events) >= 3:
        times = np.array([e.frame * frame_period_s for e in events])
        offsets = np.array([e.correlation.offset_s for e in events])
        if np.ptp(times) > 0:
            drift = fit_drift(times, offsets, inlier_floor=frame_period_s)
    return CurveOffset(tuple(events), combined, drift, threshold)
