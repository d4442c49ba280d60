"""Target tracking: a constant-velocity Kalman filter per target, and a multi-target tracker.

Beyond the thesis. Alg. 3 l. 12 (§5.2.1) predicts a target by linear extrapolation of its
last two requests; DESIGN.md §12 ("Tracking") asks for a per-target filter fed by every
request and TIM, carrying its uncertainty, so that noisy perceivers (a person detector on the
ground plane is off by tens of centimetres) and late or out-of-order messages are weighed
rather than taken at face value.

**Model.** Nearly constant velocity with continuous white-noise acceleration (Bar-Shalom, Li
& Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001, §6.2.2):
state (x, y, vx, vy) in m and m/s, F(Δt) = [[I, Δt·I], [0, I]],
Q(Δt) = q·[[Δt³/3·I, Δt²/2·I], [Δt²/2·I, Δt·I]], and the measurement is the position with
its own covariance R. The power spectral density q (m²/s³) sets how fast the velocity may
change: over Δt its standard deviation grows by √(q·Δt). :data:`WALKING_Q` = 0.3 m²/s³
lets a walker (≈ 1.4 m/s) change speed by ≈ 0.55 m/s within a second and turn through ≈ 25°
— people stop, start and turn at that pace; a target's first velocity is unknown
(zero mean, :data:`WALKING_SPEED_STD` = 1.5 m/s per axis).

**Why a small numpy filter and not a library.** filterpy 2.0 (the tests cross-check against
it) keeps one mutable filter object per target and has no batched prediction; Stone Soup
is a framework of its own (types, hypothesisers, deleters) far larger than this model. What
the network needs — the prediction of many targets at many candidate instants for the pose
manager, the gating distance of every track to every detection, out-of-sequence TIMs —
is ~100 lines of numpy whose batched functions (:func:`predict`, :func:`update`,
:func:`mahalanobis2`) work over any leading dimensions.

**Out-of-sequence updates.** TIMs of different senders arrive in any order. A
:class:`TargetFilter` keeps its last :data:`HISTORY` measurements with the posterior after
each; a measurement older than the newest is inserted at its place and the later ones are
filtered again — the exact result, not an approximation. One older than the history is
refused (``update`` returns False).

**Multi-target tracker** (:class:`MultiTargetTracker`, for a perceiver's detections):
every step predicts the tracks to the frame's instant, gates detection–track pairs by the
squared Mahalanobis distance of the innovation (χ² with 2 degrees of freedom; 13.8 keeps
99.9 % of true pairs), assigns them as ``scipy.optimize.linear_sum_assignment`` does (the minimal
total distance, :func:`assign` — unlike a greedy choice it keeps two tracks apart where they cross), starts a
tentative track at each unassigned detection, confirms a track after M hits within its first
N steps and drops one not seen for ``max_coast_s``. Ids count up from ``first_id`` and are
never reused within one tracker.

**Appearance** (optional): detections may come with a look — a histogram that sums to 1, such
as layer 0's colour histogram of the person. A track then keeps the running mean of its looks
(:data:`LOOK_RATE` per hit), for whoever re-identifies a lost track (:func:`hellinger`
compares two). The looks also gate the assignment (as DeepSORT gates with its appearance
feature, Wojke, Bewley & Paulus, ICIP 2017, §2.2): once a track has :data:`LOOK_HITS` hits, a
detection farther than ``look_gate`` from its running look is not its, however near. That is
what hands a target id to someone else: a track coasting while its walker is hidden picks up
another who steps into its gate, or two walkers crossing swap tracks. On the rendered crowds
of ``benchmarks/bench_reid.py`` (ground truth) a walker's own detections are 0.14 from his
track's look (median; 99th percentile 0.40–0.47, the largest 0.67), those a track wrongly
moved on to 0.3–0.98; a gate of 0.8 cuts the tracks that moved from one walker to another
from 11 to 7 on five crowds of 16 walkers, and from 32 to 27 with a trolley pushed by every
other walker. Adding the looks' distance to the assignment's *cost* instead changed nothing
there and broke slightly more vtest tracks (122 started against 119); gating only where two
tracks or two detections compete left 10 of the 11, so most wrong moves are a lone coasting
track's.

Sans-IO: every entry point takes the time; nothing reads a clock.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

WALKING_Q = 0.3
"""Acceleration power spectral density for walking people, m²/s³."""
WALKING_SPEED_STD = 1.5
"""Standard deviation of a new target's unknown velocity, per axis, m/s."""
HISTORY = 16
"""Measurements a :class:`TargetFilter` keeps for out-of-sequence updates."""
GATE_CHI2_2DOF_999 = 13.8
"""χ²(2) quantile 0.999: a detection this far (squared Mahalanobis) from a track is not its."""

LOOK_RATE = 0.2
"""Weight of a new look in a track's running mean (the last ~5 hits count)."""
LOOK_HITS = 5
"""Hits after which a track's running look is its person's, and the look gate applies."""

H_POSITION = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
"""The measurement matrix: a measurement is the position."""


def transition(dt: ArrayLike) -> NDArray[np.float64]:
    """F(Δt), shape (..., 4, 4)."""
    dt = np.asarray(dt, dtype=float)
    f = np.broadcast_to(np.eye(4), dt.shape + (4, 4)).copy()
    f[..., 0, 2] = dt
    f[..., 1, 3] = dt
    return f


def process_noise(dt: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """Q(Δt) of the continuous white-noise acceleration model, shape (..., 4, 4); Δt ≥ 0."""
    dt = np.abs(np.asarray(dt, dtype=float))
    q = np.asarray(q, dtype=float)
    dt, q = np.broadcast_arrays(dt, q)
    out = np.zeros(dt.shape + (4, 4))
    pp, pv, vv = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
    for i in (0, 1):
        out[..., i, i] = pp
        out[..., i, i + 2] = out[..., i + 2, i] = pv
        out[..., i + 2, i + 2] = vv
    return out


def predict(x: ArrayLike, p: ArrayLike, dt: ArrayLike, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """States (..., 4) and covariances (..., 4, 4) carried forward by Δt (...)."""
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    f = transition(dt)
    x_new = np.einsum("...ij,...j->...i", f, x)
    p_new = f @ p @ np.swapaxes(f, -1, -2) + process_noise(dt, q)
    return x_new, p_new


def innovation(x: ArrayLike, p: ArrayLike, z: ArrayLike, r: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Innovation ν = z − Hx (..., 2) and its covariance S = HPHᵀ + R (..., 2, 2)."""
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    nu = np.asarray(z, dtype=float) - x[..., :2]
    s = p[..., :2, :2] + np.asarray(r, dtype=float)
    return nu, s


def mahalanobis2(x: ArrayLike, p: ArrayLike, z: ArrayLike, r: ArrayLike) -> NDArray[np.float64]:
    """Squared Mahalanobis distance νᵀS⁻¹ν of measurements from predicted states (broadcasting)."""
    nu, s = innovation(x, p, z, r)
    return np.einsum("...i,...ij,...j->...", nu, np.linalg.inv(s), nu)


def update(x: ArrayLike, p: ArrayLike, z: ArrayLike, r: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The Kalman update with a position measurement z (..., 2), covariance r (..., 2, 2).

    Joseph form, so the covariance stays symmetric positive definite over long runs."""
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    nu, s = innovation(x, p, z, r)
    k = p[..., :, :2] @ np.linalg.inv(s)  # P Hᵀ S⁻¹, (..., 4, 2)
    x_new = x + np.einsum("...ij,...j->...i", k, nu)
    i_kh = np.eye(4) - k @ H_POSITION
    p_new = i_kh @ p @ np.swapaxes(i_kh, -1, -2) + k @ np.asarray(r, dtype=float) @ np.swapaxes(k, -1, -2)
    return x_new, 0.5 * (p_new + np.swapaxes(p_new, -1, -2))


def initial_state(position: ArrayLike, covariance: ArrayLike, velocity: ArrayLike | None = None,
                  speed_std: float = WALKING_SPEED_STD) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A state from a first measurement: its position and covariance, velocity ``velocity`` or 0 ± ``speed_std``."""
    x = np.zeros(4)
    x[:2] = np.asarray(position, dtype=float)
    p = np.zeros((4, 4))
    p[:2, :2] = np.asarray(covariance, dtype=float)
    if velocity is not None:
        x[2:] = np.asarray(velocity, dtype=float)
    p[2, 2] = p[3, 3] = speed_std**2
    return x, p


@dataclass
class _Measurement:
    t: float
    z: NDArray[np.float64]
    r: NDArray[np.float64]
    x: NDArray[np.float64]  # posterior after this measurement
    p: NDArray[np.float64]


class TargetFilter:
    """One target's constant-velocity Kalman filter, fed position measurements with their times.

    The state is the posterior at the newest measurement's time :attr:`t`; :meth:`predict`
    gives the state at any instant without changing the filter.
    """

    def __init__(self, t: float, position: ArrayLike, covariance: ArrayLike, *, velocity: ArrayLike | None = None,
                 q: float = WALKING_Q, speed_std: float = WALKING_SPEED_STD, history: int = HISTORY):
        if q < 0 or speed_std <= 0 or history < 1:
            raise ValueError(f"q {q}, speed_std {speed_std}, history {history}: need q ≥ 0, speed_std > 0, history ≥ 1")
        self.q = q
        x, p = initial_state(position, covariance, velocity, speed_std)
        self._first = _Measurement(float(t), x[:2].copy(), p[:2, :2].copy(), x, p)
        self._history: deque[_Measurement] = deque(maxlen=history)
        self.updates = 1
        self.refused = 0

    @property
    def _newest(self) -> _Measurement:
        return self._history[-1] if self._history else self._first

    @property
    def t(self) -> float:
        return self._newest.t

    @property
    def x(self) -> NDArray[np.float64]:
        return self._newest.x

    @property
    def covariance(self) -> NDArray[np.float64]:
        return self._newest.p

    def predict(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """State (4,) and covariance (4, 4) at ``t``. Before :attr:`t` the state is extrapolated
        backwards with the same growth of uncertainty (no smoothing)."""
        return predict(self.x, self.covariance, t - self.t, self.q)

    def position_at(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Predicted position (2,) and its covariance (2, 2) at ``t``."""
        x, p = self.predict(t)
        return x[:2], p[:2, :2]

    def update(self, t: float, position: ArrayLike, covariance: ArrayLike) -> bool:
        """Fuse a position measured at ``t``; False (and counted) when it is older than the history."""
        z = np.asarray(position, dtype=float)
        r = np.asarray(covariance, dtype=float)
        t = float(t)
        if t >= self.t:
            self._append(t, z, r, self._newest)
            return True
        oldest_kept = self._history[0].t if len(self._history) == self._history.maxlen else self._first.t
        if t < oldest_kept:
            self.refused += 1
            return False
        later = [m for m in self._history if m.t > t]
        for _ in later:
            self._history.pop()
        self._append(t, z, r, self._newest)
        for m in later:
            self._append(m.t, m.z, m.r, self._newest)
        self.updates -= len(later)
        return True

    def _append(self, t: float, z: NDArray[np.float64], r: NDArray[np.float64], prior: _Measurement) -> None:
        x, p = predict(prior.x, prior.p, t - prior.t, self.q)
        x, p = update(x, p, z, r)
        self._history.append(_Measurement(t, z, r, x, p))
        self.updates += 1


def predict_many(filters: list[TargetFilter], t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The states (N, 4) and covariances (N, 4, 4) of N filters at ``t`` (a scalar or N instants)."""
    if not filters:
        return np.zeros((0, 4)), np.zeros((0, 4, 4))
    x = np.stack([f.x for f in filters])
    p = np.stack([f.covariance for f in filters])
    t0 = np.array([f.t for f in filters])
    q = np.array([f.q for f in filters])
    return predict(x, p, np.asarray(t, dtype=float) - t0, q)


# --- the multi-target tracker ------------------------------------------------------------


@dataclass(frozen=True)
class TrackerSettings:
    """Parameters of :class:`MultiTargetTracker` (the perceiver's ``[tracker]`` section)."""

    q: float = WALKING_Q
    speed_std: float = WALKING_SPEED_STD
    gate: float = GATE_CHI2_2DOF_999
    confirm_hits: int = 3
    confirm_window: int = 5
    max_coast_s: float = 1.0
    look_gate: float = 1.0
    """A detection whose look is farther than this (Hellinger) from a track's is not that
    track's, once the track has :data:`LOOK_HITS` hits (1: positions only)."""


@dataclass
class Track:
    """One tracked target: a stable id, its filter and its life so far."""

    id: int
    filter: TargetFilter
    born: float
    last_seen: float
    hits: int = 1
    steps: int = 1
    confirmed: bool = False
    detection: int | None = None
    """Index of the detection it was updated with in the latest step (None: coasting)."""
    payload: object = field(default=None, repr=False)
    """What the caller attached to that detection (a pixel box, a score …)."""
    look: NDArray[np.float64] | None = field(default=None, repr=False)
    """Running mean of the looks of its detections (None: none had one)."""

    def see(self, look: NDArray[np.float64] | None) -> None:
        """Fold a detection's look (a histogram summing to 1, or None) into :attr:`look`."""
        if look is None:
            return
        self.look = look.copy() if self.look is None else (1 - LOOK_RATE) * self.look + LOOK_RATE * look


def assign(cost: NDArray[np.float64], gate: float) -> list[tuple[int, int]]:
    """The (track, detection) pairs of ``scipy.optimize.linear_sum_assignment`` on ``cost`` with
    the pairs beyond ``gate`` priced out, those within it kept: the most pairs within the gate,
    and of those the least total cost. That problem splits into the connected groups of pairs
    within the gate; a group of at most :data:`SMALL_GROUP` pairs is solved by trying its
    matchings, a larger one by SciPy (≈ 1.2–1.8 s of CPU to import, so loaded only then). The
    same pairs, in the same order (rows ascending), unless two matchings tie exactly."""
    within = cost <= gate
    if (within.sum(axis=0) <= 1).all() and (within.sum(axis=1) <= 1).all():
        return [(int(i), int(j)) for i, j in zip(*np.nonzero(within))]
    pairs: list[tuple[int, int]] = []
    for rows, cols in _groups(within):
        if int(within[np.ix_(rows, cols)].sum()) <= SMALL_GROUP:
            pairs += _best_matching(cost, within, rows, cols)
        else:
            from scipy.optimize import linear_sum_assignment

            sub = cost[np.ix_(rows, cols)]
            r, c = linear_sum_assignment(np.where(sub <= gate, sub, gate * 1e3))
            pairs += [(rows[i], cols[j]) for i, j in zip(r, c) if sub[i, j] <= gate]
    return sorted(pairs)


SMALL_GROUP = 12
"""Most pairs within the gate in a group :func:`assign` solves by trying its matchings."""


def _groups(within: NDArray[np.bool_]) -> list[tuple[list[int], list[int]]]:
    """The connected groups of rows and columns joined by pairs within the gate."""
    seen_rows: set[int] = set()
    out = []
    for start in map(int, np.flatnonzero(within.any(axis=1))):
        if start in seen_rows:
            continue
        rows, cols, todo = {start}, set(), [start]
        while todo:
            i = todo.pop()
            for j in map(int, np.flatnonzero(within[i])):
                if j not in cols:
                    cols.add(j)
                    for k in map(int, np.flatnonzero(within[:, j])):
                        if k not in rows:
                            rows.add(k)
                            todo.append(k)
        seen_rows |= rows
        out.append((sorted(rows), sorted(cols)))
    return out


def _best_matching(cost: NDArray[np.float64], within: NDArray[np.bool_], rows: list[int],
                   cols: list[int]) -> list[tuple[int, int]]:
    """Of the matchings of a group's pairs within the gate, the one with the most pairs, then
    the least cost (depth first over the rows)."""
    options = [[j for j in cols if within[i, j]] for i in rows]
    best: tuple[int, float, list[tuple[int, int]]] = (0, 0.0, [])

    def search(k: int, used: set[int], chosen: list[tuple[int, int]], total: float) -> None:
        nonlocal best
        if k == len(rows):
            if len(chosen) > best[0] or (len(chosen) == best[0] and total < best[1]):
                best = (len(chosen), total, list(chosen))
            return
        if len(chosen) + len(rows) - k < best[0]:
            return  # cannot reach the most pairs any more
        for j in options[k]:
            if j not in used:
                used.add(j)
                chosen.append((rows[k], j))
                search(k + 1, used, chosen, total + float(cost[rows[k], j]))
                chosen.pop()
                used.discard(j)
        search(k + 1, used, chosen, total)

    search(0, set(), [], 0.0)
    return best[2]


def hellinger(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hellinger distance √(1 − Σ√(aᵢbᵢ)) of histograms summing to 1 (last axis; broadcasting)."""
    coefficient = np.sum(np.sqrt(np.asarray(a, dtype=float) * np.asarray(b, dtype=float)), axis=-1)
    return np.sqrt(np.clip(1.0 - coefficient, 0.0, None))


class MultiTargetTracker:
    """Tracks of targets from per-step detections (positions with covariances), with stable ids."""

    def __init__(self, settings: TrackerSettings = TrackerSettings(), first_id: int = 1):
        if settings.confirm_hits > settings.confirm_window:
            raise ValueError(f"confirm_hits {settings.confirm_hits} exceeds confirm_window {settings.confirm_window}")
        self.settings = settings
        self.next_id = first_id
        self.tracks: list[Track] = []
        self.started = 0
        self.confirmed_total = 0
        self.ended = 0

    def step(self, t: float, positions: ArrayLike, covariances: ArrayLike,
             payloads: list[object] | None = None, looks: list[ArrayLike | None] | None = None) -> list[Track]:
        """Associate the detections made at ``t`` (N×2 positions, N×2×2 covariances; optional
        looks: N histograms, each () or None where there is none) and update, start, confirm
        and end tracks. Returns the live tracks."""
        z = np.asarray(positions, dtype=float).reshape(-1, 2)
        r = np.asarray(covariances, dtype=float).reshape(-1, 2, 2)
        payloads = payloads if payloads is not None else [None] * len(z)
        seen = [None if a is None or len(a) == 0 else np.asarray(a, dtype=float)
                for a in (looks if looks is not None else [None] * len(z))]
        s = self.settings
        pairs: list[tuple[int, int]] = []
        if self.tracks and len(z):
            x, p = predict_many([tr.filter for tr in self.tracks], t)
            cost = mahalanobis2(x[:, None, :], p[:, None, :, :], z[None, :, :], r[None, :, :, :])
            if s.look_gate < 1.0:
                cost[self._look_distances(seen) > s.look_gate] = np.inf
            pairs = assign(cost, s.gate)
        assigned = {i: j for i, j in pairs}
        used = set(assigned.values())
        for i, track in enumerate(self.tracks):
            track.steps += 1
            j = assigned.get(i)
            track.detection = j
            if j is None:
                continue
            track.filter.update(t, z[j], r[j])
            track.hits += 1
            track.last_seen = t
            track.payload = payloads[j]
            track.see(seen[j])
        for track in self.tracks:
            if not track.confirmed and track.steps <= s.confirm_window and track.hits >= s.confirm_hits:
                track.confirmed = True
                self.confirmed_total += 1
        alive = []
        for track in self.tracks:
            hopeless = not track.confirmed and track.hits + (s.confirm_window - track.steps) < s.confirm_hits
            if hopeless or t - track.last_seen > s.max_coast_s:
                self.ended += 1
            else:
                alive.append(track)
        self.tracks = alive
        for j in range(len(z)):
            if j not in used:
                self._start(t, z[j], r[j], j, payloads[j], seen[j])
        return self.tracks

    def _look_distances(self, looks: list[NDArray[np.float64] | None]) -> NDArray[np.float64]:
        """Hellinger distance of each track's running look to each detection's (T×N); 0 where
        either has none or the track has fewer than :data:`LOOK_HITS` hits."""
        out = np.zeros((len(self.tracks), len(looks)))
        rows = [i for i, tr in enumerate(self.tracks) if tr.look is not None and tr.hits >= LOOK_HITS]
        cols = [j for j, look in enumerate(looks) if look is not None]
        if rows and cols:
            mine = np.stack([self.tracks[i].look for i in rows])
            theirs = np.stack([looks[j] for j in cols])
            out[np.ix_(rows, cols)] = hellinger(mine[:, None, :], theirs[None, :, :])
        return out

    def _start(self, t: float, z: NDArray[np.float64], r: NDArray[np.float64], j: int, payload: object,
               look: NDArray[np.float64] | None = None) -> None:
        s = self.settings
        track = Track(self.next_id, TargetFilter(t, z, r, q=s.q, speed_std=s.speed_std), t, t, detection=j,
                      payload=payload)
        track.see(look)
        if s.confirm_hits <= 1:
            track.confirmed = True
            self.confirmed_total += 1
        self.next_id += 1
        self.started += 1
        self.tracks.append(track)

    def confirmed(self) -> list[Track]:
        return [t for t in self.tracks if t.confirmed]
