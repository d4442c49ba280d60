"""The target cache (thesis §4.2.5, Alg. 2 l. 9–14): what a camera knows of every target.

Target requests from perceivers carry a position and its time stamp t_occ; the last two
requests with distinct stamps give the target's velocity for the linear prediction of
Alg. 3 l. 12 (:mod:`acn_mw.layer2_positioning.prediction`). Beyond the thesis
(``drofacn.prediction = "kalman"``), every request is fused instead by a constant-velocity
Kalman filter per target, whose covariance the pose manager plans for; a record then holds the
filter's posterior at its newest request (x, y, vx, vy at t, and the covariance block p00, p01,
p11 per axis). TIMs from cameras carry the flags ``scheduled`` / ``observed`` and the id of
the camera that scheduled or observed the target; they create the entry when the camera has
not heard of the target yet, so a neighbour's "observed" arrives before the first request.

Beyond the thesis, two pieces of bookkeeping keep "exactly once" true when requests keep
arriving: a deleted observed target leaves a *tombstone*, so the next request for it (the
perceiver still sees it) does not bring it back as a new, unobserved target; and entries not
heard of for ``timeout_s`` are dropped, so the cache does not grow without bound — except that
the knowledge that a target was observed is kept while the target is still predicted to come
closer to the camera's center of movement. A neighbour's "observed" often arrives long before
the camera's own perceiver sees the target; forgetting it after ``timeout_s`` would make the
camera capture the target a second time. Sans-IO: every entry point takes ``now``.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, seconds_from_timestamp
from acn_mw.layer2_positioning.prediction import (
    covariance_at,
    extrapolate,
    fit_track,
    kalman_predict,
    kalman_update,
    two_request_velocity,
)

UNKNOWN_SPEED_STD = 1.5
"""Standard deviation of a new target's unknown velocity per axis, m/s (the Kalman filter's prior)."""
NEIGHBOUR_VELOCITY_STD = 0.3
"""What a neighbour's velocity is taken to be worth per axis, m/s: TIMs carry no covariance."""
MIN_MEASUREMENT_STD = 0.05
"""The filter's least measurement error per axis, m (positions are sent in mm; a perceiver is never exact)."""


@dataclass(slots=True)
class TargetRecord:
    """One target; positions in m, times in local-clock seconds, velocity in m/s."""

    target_id: int
    x: float
    y: float
    t: float
    t_occ_ms: int  # the wire stamp of (x, y, t), passed on unchanged in our own TIMs
    vx: float = 0.0
    vy: float = 0.0
    has_velocity: bool = False
    prev_x: float = 0.0
    prev_y: float = 0.0
    prev_t: float = float("nan")
    observed: bool = False
    scheduled: bool = False
    camera_id: int = NO_CAMERA
    last_heard: float = 0.0
    crossing: tuple[float, float] | None = None  # (t_in, t_out) of the predicted path through A_r
    track: deque | None = None  # the last requests (t, x, y) when the velocity is fitted to more than two
    version: int = 0  # set from the cache's sequence whenever the prediction changes
    exit_seq: int = -1  # the sequence number of its live entry in the cache's exit heap, -1 for none
    exit_at: float = math.inf  # that entry's time, never later than crossing[1]
    p00: float = 0.0  # Kalman: position variance per axis at t, m²
    p01: float = 0.0  # position–velocity covariance, m²/s
    p11: float = 0.0  # velocity variance, m²/s²

    def position_at(self, t: float) -> tuple[float, float]:
        """Alg. 3 l. 12: linear extrapolation from the latest request."""
        return extrapolate(self.x, self.y, self.vx, self.vy, self.t, t)

    def as_tim(self, camera_id: int, observed: bool, scheduled: bool) -> TIM:
        return TIM(
            target_id=self.target_id,
            camera_id=camera_id,
            x_mm=_mm(self.x),
            y_mm=_mm(self.y),
            vx_mm_s=_mm(self.vx),
            vy_mm_s=_mm(self.vy),
            t_occ_ms=self.t_occ_ms,
            observed=int(observed),
            scheduled=int(scheduled),
        )


def disc_crossing(rec: TargetRecord, center: tuple[float, float], radius: float) -> tuple[float, float] | None:
    """Roots of |p + v·(t − t₀) − c| = r for the linear prediction of ``rec`` (absolute times,
    entry then exit); None for a standing target or a path that misses the disc."""
    a = rec.vx * rec.vx + rec.vy * rec.vy
    if a == 0.0:
        return None
    dx, dy = rec.x - center[0], rec.y - center[1]
    b = 2 * (dx * rec.vx + dy * rec.vy)
    c = dx * dx + dy * dy - radius * radius
    disc = b * b - 4 * a * c
    if disc < 0:
        return None
    root = math.sqrt(disc)
    return rec.t + (-b - root) / (2 * a), rec.t + (-b + root) / (2 * a)


def _approaching(rec: TargetRecord, now: float, center: tuple[float, float]) -> bool:
    """Whether the target's predicted motion still brings it closer to ``center``."""
    x, y = rec.position_at(now)
    return rec.has_velocity and (center[0] - x) * rec.vx + (center[1] - y) * rec.vy > 0


def _exit_order(rec: TargetRecord) -> tuple[float, int]:
    return rec.crossing[1], rec.version


def _mm(metres: float) -> int:
    return max(-(2**31), min(2**31 - 1, round(metres * 1000.0)))


class TargetCache:
    """The records, and a watch on observed targets about to leave the actuation range.

    ``disc``: the actuation range (center, radius); :meth:`leaving` answers Alg. 3 l. 4 —
    which observed targets are inside it now and predicted outside at the next run — from a
    heap of predicted exit times, so a run does not test every observed target.

    ``timeout_s``: silence after which a target is dropped, unless it is predicted to be
    within ``keep_radius`` of the center — where the perceiver should still see it, so the
    silence means lost requests — in which case it is kept up to ``max_silence_s``. That a
    target was observed is remembered longer, ``observed_memory_s``, while it is predicted to
    approach the center or to be within ``keep_radius``: the chain of forwarded TIMs that
    keeps "exactly once" true across the network must not break on lost requests.

    The heap holds at most one live entry per record, at a time never later than its predicted
    exit: a new prediction is pushed only when it leaves earlier than the live entry says, and an
    entry due whose record now leaves later is pushed again at that later time (issue 17: every
    request of an observed target pushed its exit, and the stale entries piled up until due).
    :meth:`leaving` answers what a heap of every prediction, its stale ones skipped, would.

    ``fast_speed`` (Kalman): a target whose first two requests say it moves faster than this (m/s)
    starts from their two-point velocity instead of the walkers' prior (issue 12)."""

    def __init__(self, timeout_s: float, keep_radius: float = 0.0, max_silence_s: float | None = None,
                 observed_memory_s: float | None = None,
                 disc: tuple[tuple[float, float], float] = ((0.0, 0.0), 0.0), fit_requests: int = 2,
                 kalman: bool = False, process_noise: float = 0.0, measurement_std: float = MIN_MEASUREMENT_STD,
                 fast_speed: float = math.inf):
        self.timeout_s = timeout_s
        self.fast_speed = fast_speed
        self.fit_requests = fit_requests
        self.kalman = kalman
        self.q = process_noise
        self.r = max(measurement_std, MIN_MEASUREMENT_STD) ** 2
        self.keep_radius = keep_radius
        self.max_silence_s = max(max_silence_s or timeout_s, timeout_s)
        self.observed_memory_s = max(observed_memory_s or self.max_silence_s, self.max_silence_s)
        self.records: dict[int, TargetRecord] = {}
        self._tombstones: dict[int, TargetRecord] = {}
        self._stamp = (-1, 0.0, 0.0)  # the last wire stamp converted: (t_occ_ms, local seconds, at now)
        self.disc = disc
        self._exits: list[tuple[float, int, int]] = []  # (exit at, seq, target id): no record is kept alive
        self._seq = itertools.count()

    def __len__(self) -> int:
        return len(self.records)

    def __contains__(self, target_id: int) -> bool:
        return target_id in self.records

    def get(self, target_id: int) -> TargetRecord | None:
        return self.records.get(target_id)

    def is_tombstoned(self, target_id: int) -> bool:
        return target_id in self._tombstones

    def observed_record(self, target_id: int) -> TargetRecord | None:
        """The record of ``target_id`` if it is known to be observed (tombstones included)."""
        rec = self.records.get(target_id) or self._tombstones.get(target_id)
        return rec if rec is not None and rec.observed else None

    def known_observed(self) -> list[TargetRecord]:
        """Every target known to be observed: records and tombstones."""
        return [rec for rec in (*self.records.values(), *self._tombstones.values()) if rec.observed]

    def on_request(self, now: float, tim: TIM) -> TargetRecord | None:
        """A perceiver's target request; returns the updated record, or None if ignored."""
        return self.on_position(now, tim.target_id, tim.x_mm, tim.y_mm, tim.t_occ_ms)

    def on_position(self, now: float, tid: int, x_mm: int, y_mm: int, t_occ_ms: int) -> TargetRecord | None:
        """The fields of a target request that matter here, in wire units."""
        stone = self._tombstones.get(tid)
        if stone is not None:
            stone.last_heard = now
            return None
        if t_occ_ms != self._stamp[0] or abs(now - self._stamp[2]) > 3600.0:
            self._stamp = (t_occ_ms, seconds_from_timestamp(t_occ_ms, now), now)  # one per sampling instant
        t = self._stamp[1]
        x, y = x_mm / 1000.0, y_mm / 1000.0
        rec = self.records.get(tid)
        if rec is None:
            rec = TargetRecord(tid, x, y, t, t_occ_ms, last_heard=now, p00=self.r, p11=UNKNOWN_SPEED_STD**2)
            self.records[tid] = rec
            return rec
        rec.last_heard = now
        if t <= rec.t:
            return rec  # the same sample from another perceiver, or an old one
        if self.kalman:
            dt = t - rec.t
            if not rec.has_velocity and math.hypot(x - rec.x, y - rec.y) > self.fast_speed * dt:
                # Two-point differencing (Bar-Shalom et al. 2001 §5.5.3) for a target faster than
                # ``fast_speed``: the walkers' prior (UNKNOWN_SPEED_STD) would shrink its first
                # velocity toward 0 (by 0.9 % at 0.5 s between requests: 1.4 m off after 8 s at 20 m/s).
                r = rec.p00
                rec.vx, rec.vy = (x - rec.x) / dt, (y - rec.y) / dt
                rec.x, rec.y, rec.p00, rec.p01, rec.p11 = x, y, self.r, self.r / dt, (r + self.r) / (dt * dt)
                rec.t, rec.t_occ_ms = t, t_occ_ms
                rec.has_velocity = True
                self._moved(rec)
                return rec
            p00, p01, p11 = kalman_predict(rec.p00, rec.p01, rec.p11, dt, self.q)
            rec.x, rec.y, rec.vx, rec.vy, rec.p00, rec.p01, rec.p11 = kalman_update(
                rec.x + rec.vx * dt, rec.y + rec.vy * dt, rec.vx, rec.vy, p00, p01, p11, x, y, self.r)
            rec.t, rec.t_occ_ms = t, t_occ_ms
            rec.has_velocity = True
            self._moved(rec)
            return rec
        if self.fit_requests > 2:
            if rec.track is None:
                rec.track = deque([(rec.t, rec.x, rec.y)], maxlen=self.fit_requests)
            rec.track.append((t, x, y))
        rec.prev_x, rec.prev_y, rec.prev_t = rec.x, rec.y, rec.t
        rec.x, rec.y, rec.t, rec.t_occ_ms = x, y, t, t_occ_ms
        if rec.track is not None and len(rec.track) > 2:
            rec.x, rec.y, rec.vx, rec.vy = fit_track(rec.track, rec.t)
            rec.has_velocity = True
        elif rec.prev_t == rec.prev_t:  # not NaN: two requests with distinct stamps
            rec.vx, rec.vy = two_request_velocity(rec.prev_x, rec.prev_y, rec.prev_t, rec.x, rec.y, rec.t)
            rec.has_velocity = True
        self._moved(rec)
        return rec

    def on_camera_tim(self, now: float, tim: TIM) -> TargetRecord | None:
        """A neighbour's target update: flags, and a first estimate if the target is new."""
        tid = tim.target_id
        stone = self._tombstones.get(tid)
        if stone is not None:
            stone.last_heard = now
            return None
        rec = self.records.get(tid)
        if rec is None:
            t = seconds_from_timestamp(tim.t_occ_ms, now)
            rec = TargetRecord(tid, tim.x_mm / 1000.0, tim.y_mm / 1000.0, t, tim.t_occ_ms, last_heard=now,
                               p00=self.r, p11=UNKNOWN_SPEED_STD**2)
            rec.vx, rec.vy = tim.vx_mm_s / 1000.0, tim.vy_mm_s / 1000.0
            rec.has_velocity = tim.vx_mm_s != 0 or tim.vy_mm_s != 0
            if rec.has_velocity:
                rec.p11 = NEIGHBOUR_VELOCITY_STD**2
            self.records[tid] = rec
        elif not rec.has_velocity and (tim.vx_mm_s or tim.vy_mm_s):
            # Our own requests gave no velocity yet (one request, or lost ones): take theirs.
            t = seconds_from_timestamp(tim.t_occ_ms, now)
            if t >= rec.t:
                rec.x, rec.y, rec.t, rec.t_occ_ms = tim.x_mm / 1000.0, tim.y_mm / 1000.0, t, tim.t_occ_ms
            rec.vx, rec.vy = tim.vx_mm_s / 1000.0, tim.vy_mm_s / 1000.0
            rec.has_velocity = True
            rec.p01, rec.p11 = 0.0, NEIGHBOUR_VELOCITY_STD**2
            self._moved(rec)
        rec.last_heard = now
        if rec.observed:
            return rec  # settled: later scheduling news is stale
        if tim.observed:
            rec.observed = True
            rec.camera_id = tim.camera_id
            self._moved(rec)
        elif tim.scheduled:
            # Concurrent schedulers: the lowest id keeps the target (Alg. 2 l. 17).
            rec.camera_id = tim.camera_id if not rec.scheduled else min(rec.camera_id, tim.camera_id)
            rec.scheduled = True
        elif rec.scheduled and rec.camera_id == tim.camera_id:
            # The camera that had it scheduled released it (beyond the thesis).
            rec.scheduled = False
            rec.camera_id = NO_CAMERA
        return rec

    def release_camera(self, camera_id: int) -> list[TargetRecord]:
        """Beyond the thesis (issue 14): camera ``camera_id`` has gone, so no target it had
        scheduled is taken any more; returns the records set free."""
        freed = [rec for rec in self.records.values()
                 if rec.scheduled and not rec.observed and rec.camera_id == camera_id]
        for rec in freed:
            rec.scheduled, rec.camera_id = False, NO_CAMERA
        return freed

    def set_disc(self, center: tuple[float, float], radius: float) -> None:
        """The actuation range moved (ENRA): watch every observed target against the new one."""
        self.disc = (center, radius)
        for rec in self.records.values():
            self._moved(rec)

    def _moved(self, rec: TargetRecord) -> None:
        # One sequence for all records: a record made anew for a target forgotten before must
        # not match the old record's entries in the exit heap.
        rec.version = next(self._seq)
        if rec.observed:
            rec.crossing = crossing = disc_crossing(rec, *self.disc)
            if crossing is not None and (rec.exit_seq < 0 or crossing[1] < rec.exit_at):
                self._push_exit(rec, crossing[1])

    def _push_exit(self, rec: TargetRecord, t_out: float) -> None:
        seq = next(self._seq)
        rec.exit_seq, rec.exit_at = seq, t_out
        heapq.heappush(self._exits, (t_out, seq, rec.target_id))

    def leaving(self, now: float, next_run: float) -> list[TargetRecord]:
        """Observed targets inside the actuation range now and outside it at ``next_run``: those
        whose latest prediction, not yet answered, leaves before ``next_run`` — in the order of
        that exit, then of the prediction."""
        out = []
        exits = self._exits
        while exits and exits[0][0] < next_run:
            _, seq, target_id = heapq.heappop(exits)
            rec = self.records.get(target_id)
            if rec is None or seq != rec.exit_seq:
                continue  # forgotten, or superseded by an earlier exit pushed since
            rec.exit_seq = -1
            crossing = rec.crossing
            if crossing is None:
                continue  # its path misses the range now
            if crossing[1] >= next_run:
                self._push_exit(rec, crossing[1])  # predicted to leave later since
            elif crossing[0] <= now <= crossing[1]:
                out.append(rec)
        if len(out) > 1:
            out.sort(key=_exit_order)
        return out

    def delete(self, now: float, target_id: int) -> None:
        """Alg. 3 l. 6 / Alg. 6 l. 9: forget an observed target, keeping its tombstone."""
        rec = self.records.pop(target_id, None)
        if rec is not None:
            rec.observed = True
            rec.last_heard = now
            self._tombstones[target_id] = rec

    def expire(self, now: float, center: tuple[float, float], held: tuple[int, ...] = ()) -> list[int]:
        """Drop what was not heard of for long enough; returns the dropped target ids.

        Observed targets (and tombstones) still predicted to approach ``center`` are kept, and
        so are the targets ``held`` (claimed ahead of time by this camera, issue 14's takeover:
        far from its perceiver, they go unheard until they come).
        """
        gone = [tid for tid, rec in self.records.items() if self._stale(rec, now, center, tid in held)]
        for tid in gone:
            del self.records[tid]
        for tid in [tid for tid, rec in self._tombstones.items() if self._stale(rec, now, center)]:
            del self._tombstones[tid]
        return gone

    def _stale(self, rec: TargetRecord, now: float, center: tuple[float, float], held: bool = False) -> bool:
        silence = now - rec.last_heard
        if silence <= self.timeout_s:
            return False
        if not rec.has_velocity or silence > (self.observed_memory_s if rec.observed else self.max_silence_s):
            return True
        if (rec.observed or held) and _approaching(rec, now, center):
            return False
        x, y = rec.position_at(now)
        return (x - center[0]) ** 2 + (y - center[1]) ** 2 > self.keep_radius**2

    def arrays(self, records: list[TargetRecord], now: float) -> tuple[np.ndarray, ...]:
        """Positions predicted to ``now`` and velocities of ``records``, as arrays."""
        return self.predicted(records, now, False)[:4]

    def covariances(self, records: list[TargetRecord], now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kalman: the covariance blocks (position, position–velocity, velocity) of ``records`` at ``now``."""
        return self.predicted(records, now, True)[4]

    def predicted(self, records: list[TargetRecord], now: float, covariances: bool) -> tuple:
        """(x, y, vx, vy, covariance blocks or None) of ``records`` at ``now``: :meth:`arrays` and,
        with ``covariances``, :meth:`covariances`, read in one pass (the pose manager's input;
        a call per scheduling run and camera, usually of one or two records)."""
        if covariances:
            table = [(r.x, r.y, r.vx, r.vy, r.t, r.p00, r.p01, r.p11) for r in records]
        else:
            table = [(r.x, r.y, r.vx, r.vy, r.t) for r in records]
        columns = np.array(table, dtype=float).reshape(len(records), 8 if covariances else 5).T.copy()  # each field contiguous
        x, y, vx, vy, t = columns[:5]
        px, py = extrapolate(x, y, vx, vy, t, now)
        cov = covariance_at(columns[5], columns[6], columns[7], now - t, self.q) if covariances else None
        return px, py, vx, vy, cov
