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
PENDING = object()  # a reading that needs more samples
LATTICE_STEPS = 97  # cycle lengths tried, over the frame's length ± 1.2 samples ÷ 50 (see SignalDecoder._lattice)
LATTICE_PHASES = 50  # lattice phases tried per cycle length
LATTICE_MARGIN = 0.03  # samples: allowance on an edge's interval (see _edge_interval)
LATTICE_TRIES = 3  # distinct lattice readings tried per frame end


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
        self._edges_seen = 0  # edges of the decoded frames, and of those the partly lit ones
        self._edges_partial = 0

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

    def exposure_share(self) -> float:
        """The camera's exposure as a share of its frame period, estimated from the edges of
        every frame decoded so far (:func:`_exposure_share`); the configured one if set.

        The lattice reading uses the estimate; the timing of a fix does not (it takes the
        configured exposure, or the whole period): over-exposure and the first frames' few
        edges mislead it by up to a frame, where a whole-period guess errs by at most half the
        gap between exposures — so set ``exposure_s`` for a camera with a short exposure."""
        if self.config.exposure_s is not None:
            period = self.frame_period()
            return min(1.0, self.config.exposure_s / period) if period else 1.0
        return _exposure_share([], self._edges_seen, self._edges_partial)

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
            if abs(run.cycles - MARKER_RUN) > 2 or marker_at <= self._block_until or marker_at in self._failed:
                continue
            reason, decoded, pending, plain = "", None, False, run.cycles == MARKER_RUN
            for reading in self._readings(runs, k, open_run, y, spc, plain):
                if reading is None:
                    continue
                if reading is PENDING:  # the lattice waits for the next frame's opening edge
                    due = marker_at + int(spc * (CYCLES_PER_FRAME + 1))
                    self._due = due if self._due is None else min(self._due, due)
                    pending = True
                    break
                frame_runs_in, open_in, bias, slope = reading
                outcome = self._frame_at(frame_runs_in, k, open_in, spc, bias)
                if outcome is None:  # still being received: look again once its 50th cycle has been seen
                    due = marker_at + int(spc * (CYCLES_PER_FRAME - 1))
                    self._due = due if self._due is None else min(self._due, due)
                    pending = True
                    break
                why, ts, frame_runs, closed = outcome
                if ts is not None:
                    decoded = (ts, frame_runs, closed, bias, slope)
                    break
                if bias == 0.0 and slope is None:
                    reason = why  # what refused the plain reading; the others are tries
            if decoded is None:
                if plain and not pending:  # a run not read as 9 may be, once more is known
                    self.rejected[reason] += 1
                    self._failed.add(marker_at)
                continue
            ts, frame_runs, closed, bias, slope = decoded
            fixes.append(self._fix(ts, frame_runs, closed, y, t, first, spc, bias))
            self._block_until = marker_at + int(spc * (CYCLES_PER_FRAME - 5))
            if self.config.track_rate:
                measured = slope if slope is not None else (
                    sum(r.area for r in frame_runs) / CYCLES_PER_FRAME if closed else None)
                if measured is not None and abs(measured / spc - 1.0) < 0.1:
                    self._tracked_spc = 0.5 * (spc + measured)
        if len(self._failed) > 64:
            self._failed = {m for m in self._failed if m > self.count - 2 * HISTORY}
        return fixes

    def _readings(self, runs: list[_Run], k: int, open_run: _Run | None, y: np.ndarray, spc: float,
                  plain: bool) -> Iterator[tuple[list[_Run], _Run | None, float, float | None] | None]:
        """The readings of the frame at marker ``runs[k]`` to try, in order: (runs, open run,
        saturation bias, fitted samples per cycle or None).

        The plain reading (each run's area ÷ samples per cycle) when the marker reads 9; then
        the saturation biases of :meth:`_biases` for a marker read 8 … 10 (both can decode at
        the frame's 50th cycle); then the lattice reading (:meth:`_lattice`), which does not
        add up per-run rounding errors but waits for the next frame's marker.
        """
        if plain:
            yield runs, open_run, 0.0, None
        if abs(runs[k].cycles - MARKER_RUN) <= 1:
            for bias in self._biases(runs, k, spc, False):
                yield runs, open_run, bias, None
        yield from self._lattice(runs, k, open_run, y, spc)

    def _lattice(self, runs: list[_Run], k: int, open_run: _Run | None, y: np.ndarray,
                 spc: float) -> Iterator[tuple[list[_Run], _Run | None, float, float] | object]:
        """Beyond the thesis: the frame read on the beacon's cycle lattice in the camera's frame clock.

        The plain reading rounds each run's area to whole cycles. That fails when the camera's
        rate is not the beacon's and its exposure is short: a run of L cycles then covers
        L·spc ± 1 samples, and at 1.03 … 1.05 samples per cycle a run of 8 or 9 cycles reads
        a cycle long. Here the frame is read as a whole, once the next frame's marker has
        begun (its opening edge is 50 cycles after this marker's):

        1. each edge gets the interval of sample positions where it can lie, from the two
           samples around it and the exposure (configured, or estimated from the share of
           partly lit samples among the window's edges; :func:`_edge_interval`): a point for
           a partly lit sample, the whole gap between two exposures for a sharp edge;
        2. the beacon's cycle in samples g is searched over the frame's length ÷ 50 ± 1.2
           samples, and for each g every lattice phase φ at which the lattice c·g + φ meets the
           most intervals (exactly: those phases are interval ends, taken modulo g) — the
           vernier of a rate mismatch pins g and φ down although each edge is known only to a
           sample;
        3. each edge gets its lattice cycle, run lengths are differences of those cycles (no
           rounding errors that add up, and the stamps' frame rate may be off the camera's —
           a video file's nominal rate), and a reading must give the marker 9 cycles, the
           frame 50 and no run under 2 (RLL's shortest).

        The distinct readings that meet the most edges are tried, the g nearest ``spc`` first,
        at most ``LATTICE_TRIES`` per candidate end; RLL, CRC and range decide, as for every
        reading. Yields :data:`PENDING` last while the frame's closing edge may still come.
        """
        # Where the frame ends: the next marker's opening edge, 41 cycles after this marker by
        # the plain reading give or take 4 (each candidate tried, nearest first).
        acc, ends, waiting = 0, [], False
        for j in range(k + 1, len(runs) + 1):
            if abs(acc - AFTER_MARKER) <= 4:
                if j < len(runs) and abs(runs[j].cycles - MARKER_RUN) <= 2:
                    ends.append((abs(acc - AFTER_MARKER), j))
                elif j == len(runs):
                    if open_run is None:
                        waiting = True
                    else:
                        ends.append((abs(acc - AFTER_MARKER), j))
            if j == len(runs) or acc > AFTER_MARKER + 4:
                waiting = waiting or (j == len(runs) and acc < AFTER_MARKER + 4)
                break
            acc += runs[j].cycles
        for _, end in sorted(ends):
            yield from self._lattice_to(runs, k, end, open_run, y, spc)
        if waiting or acc < AFTER_MARKER - 4:
            yield PENDING

    def _lattice_to(self, runs: list[_Run], k: int, end: int, open_run: _Run | None, y: np.ndarray,
                    spc: float) -> Iterator[tuple[list[_Run], _Run | None, float, float]]:
        """:meth:`_lattice` for the frame from marker ``runs[k]`` to the opening edge of run ``end``."""
        edges = runs[k:end] + ([open_run] if end == len(runs) else [runs[end]])
        if len(edges) < 6:
            return
        u = np.array([_edge_share(y, r) for r in edges])
        if self.config.exposure_s is not None:
            period = self.frame_period() or 1.0 / (self.config.beacon_hz * spc)
            least = most = min(1.0, self.config.exposure_s / period)
        else:
            # e estimated from every edge in the window (see _exposure_share).
            e = _exposure_share([_edge_share(y, r) for r in runs[1:] + ([open_run] if open_run else [])],
                                self._edges_seen, self._edges_partial)
            least, most = max(0.0, e - 0.1), min(1.0, e + 0.15)
        lo, hi = np.empty(len(edges)), np.empty(len(edges))
        for i, r in enumerate(edges):
            lo[i], hi[i] = _edge_interval(r.start, float(u[i]), least, most)
        origin = hi[0]
        lo, hi = lo - origin, hi - origin
        span = 0.5 * (lo[-1] + hi[-1])
        g = np.linspace((span - 1.2) / CYCLES_PER_FRAME, (span + 1.2) / CYCLES_PER_FRAME, LATTICE_STEPS)
        g = g[g > 0.2][:, None, None]
        # Lattice points c·g + φ: edge i is met when one lies in (lo_i, hi_i], i.e. when φ mod g
        # is on that arc of the circle of circumference g. The arcs that most overlap meet at
        # an arc's end, so those ends (φ = hi_j mod g) are the phases tried, exactly.
        phi = np.mod(hi[None, :, None], g)  # (g, j, 1)
        top = np.floor((hi[None, None, :] - phi) / g + 1e-9)  # (g, j, i): the lattice cycle of edge i
        met = top * g + phi > lo[None, None, :]
        count = met.sum(axis=2)
        gi, pj = np.nonzero(count == count.max())
        order = np.argsort(np.abs(g[gi, 0, 0] - spc), kind="stable")
        # Every assignment of cycles that meets the most edges, the cycle length nearest the
        # expected one first; the frame's length, the marker and RLL's shortest run sort out
        # most, RLL, CRC and range the rest.
        seen: set[tuple[int, ...]] = set()
        for n in order:
            cycles = top[gi[n], pj[n]].astype(int)
            cycles = cycles - cycles[0]
            key = tuple(cycles.tolist())
            if key in seen:
                continue
            seen.add(key)
            lengths = np.diff(cycles)
            if cycles[-1] != CYCLES_PER_FRAME or lengths[0] != MARKER_RUN or np.any(lengths < 2):
                continue
            yield (list(runs[:k]) + [replace(r, cycles=int(c)) for r, c in zip(edges, lengths)] + list(runs[end:]),
                   open_run, 0.0, float(g[gi[n], 0, 0]))
            if len(seen) >= LATTICE_TRIES:
                return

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
        shares = np.array([_edge_share(y, r) for r in runs[1:]])
        self._edges_seen += shares.size
        self._edges_partial += int(np.sum(np.abs(shares - 1.0) > 0.15))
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


def _exposure_share(shares: list[float], seen: int = 0, partial: int = 0) -> float:
    """The exposure as a share of the frame period, estimated from edges' ``u`` (see
    :func:`_edge_share`) and ``partial`` of ``seen`` edges counted before. An edge falls
    inside an exposure, leaving a sample partly lit, with probability e; the lit share of
    that sample is uniform, and it shows as |u − 1| > 0.15 unless within 0.15 of 0 or 1, so
    70 % of such edges count. A saturating sensor shows no partly lit sample either; for the
    edge's time it then reads as a short exposure, which puts the edge mid-sample — where a
    saturated sample leaves it too. 0.9 and above, and with no edges: the whole period."""
    total = seen + len(shares)
    if not total:
        return 1.0
    e = (partial + float(np.sum(np.abs(np.asarray(shares, float) - 1.0) > 0.15))) / total / 0.7
    return 1.0 if e >= 0.9 else max(0.05, e)


def _edge_share(y: np.ndarray, run: _Run) -> float:
    """u: how much (0 … 2) of the exposures of the two samples around ``run``'s opening edge saw its level."""
    pair = y[run.start - 1:run.start + 1]
    return float(np.clip((pair if run.level else 1.0 - pair).sum(), 0.0, 2.0))


def _edge_interval(s: int, u: float, least: float, most: float) -> tuple[float, float]:
    """Where, in samples, an edge between samples s − 1 and s can lie (sample j exposed from j
    for e of a frame period, e between ``least`` and ``most``), given that ``u`` (0 … 2) of
    the two exposures saw the new level: between the positions :func:`_edge_time` gives for
    the shortest and the longest exposure, ± 0.1·e for noise in u; when neither sample was
    partly lit (|u − 1| ≤ 0.1) and the exposure may be short, anywhere in the gap between
    the two exposures. ``LATTICE_MARGIN`` is added either side."""
    if abs(u - 1.0) <= 0.1 and least < 0.95:
        return s - 1.0 + 0.9 * least - LATTICE_MARGIN, s + 0.1 * most + LATTICE_MARGIN
    a = _edge_time(s - 1.0, float(s), u, 1.0, max(least, 1e-3))
    b = _edge_time(s - 1.0, float(s), u, 1.0, most)
    return min(a, b) - 0.1 * most - LATTICE_MARGIN, max(a, b) + 0.1 * most + LATTICE_MARGIN
