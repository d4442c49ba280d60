"""From the brightness signal σ(t) to time stamps: the Image Processor's and Channel Decoder's
work of thesis §5.3.3 (Fig. 5.10–5.12, Alg. 9).

* High and low reference levels are built at runtime: with the three latest samples
  x_t, x_{t−1}, x_{t−2} and the mean m of the N latest, x_{t−1} is a low value when
  x_t ≥ x_{t−1} ≤ x_{t−2} and x_t < m, and is weighted into σ_low with μ (the old estimate with
  1 − μ); local maxima above m feed σ_high the same way (N = 25, μ = 1/3).
* Runs: σ is normalised to y = (σ − σ_low)/(σ_high − σ_low) and split into high and low runs
  at mid-level (with a small dead band). Beyond the thesis, the split is then repeated with
  y = (σ − b(t))/g: g the LED's swing from the runs' interiors, b(t) the dark level followed
  sample by sample, because clutter at the edge of the mask shifts it for half a second at a
  time (see :func:`_baseline`). A run's length in cycles is the area under the curve
  from the start of its opening edge to the end of its closing edge — Σ y for a high run,
  Σ (1 − y) for a low one, n_s·x_low already subtracted by the normalisation — divided by
  the camera frames per beacon cycle and rounded (§5.3.3, "Channel Decoder").
* Saturation (beyond the thesis): when a frame does not decode as read, the lengths are read
  again with a bias β fitted to its runs — a saturated sensor shows a partly lit sample as
  lit, so every high run reads up to a cycle long and every low run as much short (see
  :meth:`SignalDecoder._biases`).
* Frames: a run of 9 cycles is the marker; the runs after it must add up to the 41 cycles up
  to the next frame's first toggle; NRZI-decoded they give ``1000`` (the marker's tail), the
  36 data channel bits and a 0. RLL, CRC and range checks (Alg. 9 line 2) decide validity.
  The last run always reaches into the next frame's first cycle (a 0), so once the frame's
  50th cycle has been seen its length is known: 41 − the others. The frame is decoded then,
  without waiting for the next frame's toggle.
* Timing (§6.3.2): the frames' stamps are first put back on the camera's regular capture
  grid, using that the camera link delays a frame but never delivers it early (see
  :func:`_capture_grid`). Every edge of a valid frame sits at a known cycle of it; its time is
  read to a fraction of a frame from the two samples around it (with exposure T: a sample lit
  for a fraction f of its exposure had its edge f·T from the exposure's end), and each edge
  gives one estimate of the frame's start t₀ = t_edge − cycle/25 s. The frame start is their
  mean after outliers are dropped, so the clock is set from some 20 edges and 60 stamps, not
  from the single first rising edge the thesis timed.

Sans-IO: samples come in with their local-clock times; nothing here reads a clock.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Iterator
from dataclasses import dataclass, replace
from itertools import islice

import numpy as np

from acn_mw.layer3_coordination.acfsync.beacon.code import (
    CYCLES_PER_FRAME,
    FRAME_SECONDS,
    MARKER_RUN,
    decode_channel_bits,
    format_hhmmss,
    runs_to_bits,
)
from acn_mw.config.acfsync import BeaconReceiverConfig

HISTORY = 320  # samples of σ(t) kept: more than one frame at up to 4 camera frames per cycle
AFTER_MARKER = CYCLES_PER_FRAME - 1 - MARKER_RUN + 1  # cycles 10 … 50: up to the next frame's toggle
BASELINE_SPAN = 5  # run-interior samples in the running median of the dark level
PERIOD_SPAN = 256  # latest stamps the frame period is measured on
GRID_QUANTILE = 0.25  # of the stamps' delays over a regular capture grid (see _capture_grid)
DAY = 86_400.0
BIAS_GRID = np.arange(-0.5, 0.5, 0.01)  # the saturation biases tried, cycles (see SignalDecoder._biases)


def wrap_offset(seconds: float) -> float:
    """An offset between times of day, in (−12 h, 12 h]."""
    wrapped = math.fmod(seconds, DAY)
    if wrapped <= -DAY / 2:
        wrapped += DAY
    elif wrapped > DAY / 2:
        wrapped -= DAY
    return wrapped


@dataclass(frozen=True)
class BeaconFix:
    """One decoded beacon frame: what the Local Clock component of Fig. 5.9 is set from.

    ``frame`` is the camera frame (counted from 0 over the frames fed) whose exposure starts
    nearest to the beacon frame's start; ``local_start`` the local-clock time of that start
    (reception delay removed); ``offset_s`` = beacon time − ``local_start``, to be added to the
    local clock. ``marker_frame`` is the first frame after the marker's opening edge (the frame
    the thesis timed), ``decoded_at`` the ``now`` of the frame that completed the decode.
    """

    frame: int
    timestamp: int
    local_start: float
    offset_s: float
    marker_frame: int
    decoded_at: float

    @property
    def seconds(self) -> int:
        return self.timestamp * FRAME_SECONDS

    @property
    def hhmmss(self) -> str:
        return format_hhmmss(self.seconds)


class ReferenceLevels:
    """σ_high and σ_low built at runtime from local extremes beyond the running mean (§5.3.3)."""

    def __init__(self, window: int, weight: float):
        self.weight = weight
        self._window: deque[float] = deque(maxlen=window)
        self._sum = 0.0
        self.low: float | None = None
        self.high: float | None = None
        self._x1: float | None = None
        self._x2: float | None = None

    @property
    def mean(self) -> float | None:
        return self._sum / len(self._window) if self._window else None

    def add(self, x: float) -> None:
        if math.isnan(x):
            self._x1 = self._x2 = None
            return
        if len(self._window) == self._window.maxlen:
            self._sum -= self._window[0]
        self._window.append(x)
        self._sum += x
        m = self._sum / len(self._window)
        x1, x2 = self._x1, self._x2
        if x2 is not None:
            if x >= x1 <= x2 and x < m:
                self.low = x1 if self.low is None else (1 - self.weight) * self.low + self.weight * x1
            if x <= x1 >= x2 and x > m:
                self.high = x1 if self.high is None else (1 - self.weight) * self.high + self.weight * x1
        self._x2, self._x1 = x1, x


@dataclass(frozen=True)
class _Run:
    start: int  # window index of the first sample past the opening edge
    end: int  # window index of the first sample past the closing edge
    level: int
    area: float  # in samples
    cycles: int


class SignalDecoder:
    """σ(t) samples in, :class:`BeaconFix` out; counts refused frames by reason in ``rejected``."""

    def __init__(self, config: BeaconReceiverConfig):
        self.config = config
        self.refs = ReferenceLevels(config.reference_window, config.reference_weight)
        self.values: deque[float] = deque(maxlen=max(HISTORY, config.replay_frames + 1))
        self.times: deque[float] = deque(maxlen=self.values.maxlen)
        self.count = 0  # absolute index of the next sample
        self.rejected: Counter[str] = Counter()
        self._tracked_spc: float | None = None
        self._block_until = -1  # markers starting at or before this sample are decoded already
        self._failed: set[int] = set()
        self._state: bool | None = None
        self._recheck = False
        self._due: int | None = None  # sample at which a pending frame's 50th cycle is complete
        self._period: float | None = None
        self._period_at = 0

    # --- input -------------------------------------------------------------------------

    def push(self, t: float, x: float | None) -> list[BeaconFix]:
        """One sample: local-clock time of the exposure start and σ (None: no mask yet)."""
        x = math.nan if x is None else float(x)
        self.values.append(x)
        self.times.append(t)
        self.count += 1
        self.refs.add(x)
        if math.isnan(x):
            self._state = None
            return []
        edge = self._streaming_edge(x)
        due = self._due is not None and self.count >= self._due
        if edge or self._recheck or due:
            self._recheck = edge
            return self._analyse(self._span())
        return []

    def remeasure(self, values: list[float | None]) -> list[BeaconFix]:
        """Replace σ of the latest ``len(values)`` samples (the mask changed) and decode again."""
        n = min(len(values), len(self.values))
        for k in range(n):
            v = values[len(values) - n + k]
            self.values[len(self.values) - n + k] = math.nan if v is None else float(v)
        self.refs = ReferenceLevels(self.config.reference_window, self.config.reference_weight)
        for v in self.values:
            self.refs.add(v)
        self._failed.clear()
        self._state = None
        return self._analyse(len(self.values))

    # --- runs ----------------------------------------------------------------------------

    def _streaming_edge(self, x: float) -> bool:
        low, high = self.refs.low, self.refs.high
        if low is None or high is None or high - low < self.config.min_contrast:
            return False
        y = (x - low) / (high - low)
        h = self.config.hysteresis
        if self._state is None:
            self._state = y >= 0.5
            return False
        if (self._state and y < 0.5 - h) or (not self._state and y > 0.5 + h):
            self._state = not self._state
            return True
        return False

    def frame_period(self) -> float | None:
        """The camera's frame period in local-clock seconds, from the latest stamps.

        The median of (t_{j+L} − t_j)/L over the latest 256 stamps, L half of them: a jittered
        or stalled stamp errs by its delay ÷ L, and the median drops the pairs with a stall at
        one end (late starts and late ends err either way). The plain median of successive
        differences would be a millisecond off: the frames piled up behind a stall arrive
        back to back. Recomputed every 25 samples.
        """
        if self._period is not None and self.count - self._period_at < 25:
            return self._period
        if len(self.times) < 2:
            return None
        tail = np.fromiter(islice(self.times, max(0, len(self.times) - PERIOD_SPAN), None), float)
        lag = max(1, tail.size // 2)
        ratios = (tail[lag:] - tail[:-lag]) / lag
        ratios = ratios[ratios > 0]
        if not ratios.size:
            return None
        self._period, self._period_at = float(np.median(ratios)), self.count
        return self._period

    def samples_per_cycle(self) -> float | None:
        if self._tracked_spc is not None:
            return self._tracked_spc
        if self.config.samples_per_cycle is not None:
            return self.config.samples_per_cycle
        period = self.frame_period()
        return None if period is None else 1.0 / (self.config.beacon_hz * period)

    def _span(self) -> int:
        spc = self.samples_per_cycle() or 1.0
        return int(math.ceil(spc * 64)) + 6

    def _split(self, y: np.ndarray, spc: float) -> tuple[np.ndarray, ...] | None:
        """Every run in the window as arrays start, end, level, area, cycles; the last is open.

        The state is high from the first sample above 0.5 + h until the next below 0.5 − h
        and low the other way round (y[0] alone is split at 0.5). A run's area covers the
        sample before its first and the one at its end: the edges' partly lit samples. The
        open run's area is the part seen so far.
        """
        h = self.config.hysteresis
        n = y.size
        definite = (y > 0.5 + h) | (y < 0.5 - h)
        definite[0] = True
        state = y[np.maximum.accumulate(np.where(definite, np.arange(n), 0))] >= 0.5
        starts = np.flatnonzero(state[1:] != state[:-1]) + 1
        if not starts.size:
            return None
        cum = np.concatenate(([0.0], np.cumsum(y)))
        ends = np.append(starts[1:], n)
        levels = state[starts]
        stop = np.minimum(ends + 1, n)
        lit = cum[stop] - cum[starts - 1]
        areas = np.where(levels, lit, stop - (starts - 1) - lit)
        cycles = np.rint(areas / spc).astype(int)
        cycles[:-1] = np.maximum(cycles[:-1], 1)
        return starts, ends, levels, areas, cycles

    def _runs(self, y: np.ndarray, spc: float) -> tuple[list[_Run], _Run | None]:
        """Closed runs, and the run still open at the window's end (its area so far)."""
        split = self._split(y, spc)
        if split is None:
            return [], None
        runs = [_Run(*run) for run in zip(*(a.tolist() for a in split))]
        return runs[:-1], runs[-1]

    # --- frames --------------------------------------------------------------------------

    def _analyse(self, span: int) -> list[BeaconFix]:
        low, high = self.refs.low, self.refs.high
        spc = self.samples_per_cycle()
        if low is None or high is None or high - low < self.config.min_contrast or spc is None:
            return []
        n = min(span, len(self.values))
        x = np.fromiter(islice(self.values, len(self.values) - n, None), float, n)
        t = np.fromiter(islice(self.times, len(self.times) - n, None), float, n)
        gaps = np.flatnonzero(np.isnan(x))
        if gaps.size:
            x, t = x[gaps[-1] + 1:], t[gaps[-1] + 1:]
        if x.size < 3:
            return []
        first = self.count - x.size  # absolute index of x[0]
        y = (x - low) / (high - low)
        if not self._frame_complete(first, y, spc):
            return []
        runs, open_run = self._runs(y, spc)
        baseline = _baseline(x, runs if open_run is None else runs + [open_run], self.config.min_contrast)
        if baseline is not None:
            y = (x - baseline[0]) / baseline[1]
            runs, open_run = self._runs(y, spc)
        fixes = []
        self._due = None
        for k, run in enumerate(runs):
            marker_at = first + run.start
            if abs(run.cycles - MARKER_RUN) > 1 or marker_at <= self._block_until or marker_at in self._failed:
                continue
            reason, decoded, pending, plain = "", None, False, run.cycles == MARKER_RUN
            for bias in self._biases(runs, k, spc, plain):
                outcome = self._frame_at(runs, k, open_run, spc, bias)
                if outcome is None:  # still being received: look again once its 50th cycle has been seen
                    due = marker_at + int(spc * (CYCLES_PER_FRAME - 1))
                    self._due = due if self._due is None else min(self._due, due)
                    pending = True
                    break
                why, ts, frame_runs, closed = outcome
                if ts is not None:
                    decoded = (ts, frame_runs, closed, bias)
                    break
                if bias == 0.0:
                    reason = why  # what refused the plain reading; the others are tries
            if decoded is None:
                if plain and not pending:  # a run not read as 9 may be, once more is known
                    self.rejected[reason] += 1
                    self._failed.add(marker_at)
                continue
            ts, frame_runs, closed, bias = decoded
            fixes.append(self._fix(ts, frame_runs, closed, y, t, first, spc, bias))
            self._block_until = marker_at + int(spc * (CYCLES_PER_FRAME - 5))
            if self.config.track_rate and closed:
                measured = sum(r.area for r in frame_runs) / CYCLES_PER_FRAME
                if abs(measured / spc - 1.0) < 0.1:
                    self._tracked_spc = 0.5 * (spc + measured)
        if len(self._failed) > 64:
            self._failed = {m for m in self._failed if m > self.count - 2 * HISTORY}
        return fixes

    def _frame_at(self, runs: list[_Run], k: int, open_run: _Run | None, spc: float,
                  bias: float) -> tuple[str, int | None, list[_Run], bool] | None:
        """Decode the frame whose marker is ``runs[k]``, the runs' lengths read with ``bias``:
        (reason, ts or None, its runs, closed), or None while it is still being received."""
        if bias:
            runs = [replace(r, cycles=_cycles(r.area, r.level, spc, bias)) for r in runs]
            if open_run is not None:  # what is seen of it so far: may be under a cycle
                open_run = replace(open_run, cycles=_cycles(open_run.area, open_run.level, spc, bias, least=0))
        if runs[k].cycles != MARKER_RUN:
            return "", None, [], True
        total, j = 0, k + 1
        while j < len(runs) and total < AFTER_MARKER:
            total += runs[j].cycles
            j += 1
        frame_runs = runs[k:j]
        closed = True
        if total < AFTER_MARKER:
            last = AFTER_MARKER - total
            if open_run is None or open_run.cycles < last - 1 or open_run.cycles > last:
                return None
            frame_runs.append(_Run(open_run.start, open_run.end, open_run.level, open_run.area, last))
            closed = False
        reason, ts = self._decode([r.cycles for r in frame_runs[1:]])
        return reason, ts, frame_runs, closed

    @staticmethod
    def _biases(runs: list[_Run], k: int, spc: float, plain: bool) -> Iterator[float]:
        """The run-length readings to try for the frame at marker ``runs[k]``, in cycles.

        Beyond the thesis: a saturated sensor (over-exposure, an LED brighter than the sensor's
        range) shows a partly lit sample as fully lit, so every high run reads longer by the
        same β and every low run shorter, and beyond β = ½ the rounding goes wrong. Unless the
        plain reading (β = 0) decoded, β is estimated from the runs of this frame — the value
        that brings their lengths closest to whole cycles, in [−½, ½) — tried unless it is
        about 0 (|β| < 0.1), then β + 1 (the same fit with one cycle more per high run:
        saturation lengthens high runs, by up to a whole cycle when the camera samples the
        beacon about once a cycle and both edge samples saturate); the RLL, CRC and range
        checks decide. A stream read right costs nothing more: its frames decode at β = 0, and
        the fit is only made when asked for the next reading.
        """
        if plain:
            yield 0.0
        area, level, total = [], [], 0
        for r in runs[k:]:
            if total >= CYCLES_PER_FRAME:
                break
            area.append(r.area / spc)
            level.append(1.0 if r.level else -1.0)
            total += r.cycles
        if len(area) < 4:
            return
        residual = np.asarray(area)[None, :] - np.outer(BIAS_GRID, level)
        cost = np.sum((residual - np.rint(residual)) ** 2, axis=1)
        beta = float(BIAS_GRID[int(np.argmin(cost))])
        yield from (b for b in (beta, beta + 1.0) if 0.1 <= abs(b) and b <= 1.2)

    def _frame_complete(self, first: int, y: np.ndarray, spc: float) -> bool:
        """Whether a frame not yet decoded may have been received whole: a cheap first look.

        With the runtime references, a run of 9 ± 2 cycles not decoded nor refused before
        is a marker candidate; its frame is complete 49 cycles after the marker's start (one
        run early is accepted, see :meth:`_analyse`). Until then nothing else is done and
        ``_due`` says when to look again; most edges end here.
        """
        split = self._split(y, spc)
        if split is None:
            self._due = None
            return False
        starts, cycles = split[0][:-1] + first, split[4][:-1]
        candidates = [m for m in starts[np.abs(cycles - MARKER_RUN) <= 2].tolist()
                      if m > self._block_until and m not in self._failed]
        if not candidates:
            self._due = None
            return False
        due = min(candidates) + int(spc * (CYCLES_PER_FRAME - 3))
        if self.count < due:
            self._due = due
            return False
        return True

    @staticmethod
    def _decode(cycles: list[int]) -> tuple[str, int | None]:
        if sum(cycles) != AFTER_MARKER:
            return "length", None
        bits = runs_to_bits(cycles)  # cycles 10 … 50 of the frame
        if not bits.startswith("1000") or bits[-1] != "0":
            return "marker", None
        result = decode_channel_bits(bits[4:-1])
        return result.reason, result.ts

    def _fix(self, ts: int, runs: list[_Run], closed: bool, y: np.ndarray, t: np.ndarray, first: int,
             spc: float, bias: float = 0.0) -> BeaconFix:
        period = self.frame_period() or 1.0 / (self.config.beacon_hz * spc)
        exposure = self.config.exposure_s or period
        grid = _capture_grid(t, period)
        cycle_s = 1.0 / self.config.beacon_hz  # beacon seconds are local seconds to the clock's drift
        edges, cycle = [], 1
        for run in runs:
            edges.append((run.start, run.level, cycle))
            cycle += run.cycles
        if closed:
            edges.append((runs[-1].end, 1 - runs[-1].level, cycle))
        starts = []
        for s, level, c in edges:
            lit = y if level else 1.0 - y
            # A run read β cycles long owes half of it to each edge: an opening edge of a high
            # run seems early, of a low run late.
            shift = 0.5 * bias * spc * (1.0 if level else -1.0)
            u = float(np.clip(lit[s - 1] + lit[s] - shift, 0.0, 2.0))
            starts.append(_edge_time(grid[s - 1], grid[s], u, period, exposure) - c * cycle_s)
        starts = np.asarray(starts)
        median = float(np.median(starts))
        close = starts[np.abs(starts - median) <= 0.5 * period]
        t0 = float(close.mean()) if close.size else median
        nearest = int(np.argmin(np.abs(grid - t0)))
        return BeaconFix(frame=first + nearest, timestamp=ts, local_start=t0,
                         offset_s=wrap_offset(ts * FRAME_SECONDS - t0), marker_frame=first + runs[0].start,
                         decoded_at=float(t[-1]) + self.config.reception_delay_s)


def _cycles(area: float, level: int, spc: float, bias: float, least: int = 1) -> int:
    """A run's length in whole cycles (at least ``least``), a high run read ``bias`` cycles long."""
    return max(least, int(round(area / spc - (bias if level else -bias))))


def _capture_grid(t: np.ndarray, period: float) -> np.ndarray:
    """The stamps of consecutive frames put back on the camera's regular capture grid.

    A stamp is the capture instant plus the link's delay, and a delay only ever makes a frame
    late: jitter, and stalls that hold up the frames behind them (§6.3.2: "offsets above
    50 ms stem from TCP/IP network latencies"). Over a regular grid t_j = α + j·P the stamps'
    excess t_j − j·P is α plus each frame's delay; its lower quartile is α plus a constant part
    of the delay (the calibrated reception delay takes that up) that stalls on fewer than a
    quarter of the frames do not move. The decoder counts samples, so a window it decoded has
    no frame missing and j is the sample index.
    """
    j = np.arange(t.size)
    return float(np.quantile(t - period * j, GRID_QUANTILE)) + period * j


def _baseline(x: np.ndarray, runs: list[_Run], min_contrast: float) -> tuple[np.ndarray, float] | None:
    """The dark level under the mask at every sample, and the LED's swing above it.

    σ = b(t) + g·φ(t): whatever shows under the mask besides the LED — the background on the
    pixels the LED covers only in part — adds b(t), which is not constant: clutter passing the
    LED's edge shifts it by 5 … 15 % of the swing for half a second. Window-wide levels would
    turn such a shift into a whole-cycle error of a long run (a 9-cycle marker read as 10, an
    8 as 7). So the swing g is the difference of the medians of the samples inside the high
    and the low runs (away from any edge, unbiased unlike the runtime extremes), every such
    sample gives b = x − level·g, and b is their running median over 5 samples, interpolated
    across the edges.
    """
    level = np.full(x.size, -1, np.int8)
    for run in runs:
        if run.end - run.start >= 3:
            level[run.start + 1:run.end - 1] = run.level
    high, low = x[level == 1], x[level == 0]
    if high.size < 3 or low.size < 3:
        return None
    swing = float(np.median(high) - np.median(low))
    if swing < min_contrast:
        return None
    known = np.flatnonzero(level >= 0)
    dark = x[known] - level[known] * swing
    if dark.size >= BASELINE_SPAN:
        half = BASELINE_SPAN // 2
        windows = np.lib.stride_tricks.sliding_window_view(np.pad(dark, half, mode="edge"), BASELINE_SPAN)
        dark = np.partition(windows, half, axis=1)[:, half]
    return np.interp(np.arange(x.size), known, dark), swing


def _edge_time(t_before: float, t_after: float, u: float, period: float, exposure: float) -> float:
    """The time of an edge between the samples exposed from ``t_before`` and ``t_after``.

    ``u`` is how much of the two exposures saw the new level (0 … 2). With an exposure of the
    whole frame period the edge is u-linear over both samples (read from both stamps, halving
    their jitter); with a shorter exposure an edge between two exposures is put mid-gap.
    """
    if exposure >= 0.95 * period:
        return 0.5 * (t_before + period * (2.0 - u) + t_after + period * (1.0 - u))
    if u > 1.1:
        return t_before + exposure * (2.0 - u)
    if u < 0.9:
        return t_after + exposure * (1.0 - u)
    return t_after - 0.5 * (period - exposure)
