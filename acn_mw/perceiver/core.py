"""What a perceiver makes of its detections: ground positions, tracks, target requests (thesis §3.2).

A perceiver "reports every salient target within its sensing range" once per 1/f_p as a
target request TR = (ID, p, t_occ) (Eq. 3.6); on the wire that is the 30-byte TIM of
DESIGN.md §4 with camera id ``NO_CAMERA`` and observed = scheduled = 0. Here, per frame:

1. each detection's foot point (pixels) is mapped onto the ground by the homography, and
   its pixel uncertainty — a share of the box's width across and of its height along
   (``[tracker] foot_std_frac``) — is carried onto the ground through the homography's
   Jacobian, so a far person is located with the larger uncertainty he deserves;
   detections above the horizon are dropped (counted);
2. the multi-target tracker (layer 2) associates them with its tracks;
3. once per f_p period — measured on the frames' exposure times, so the requests describe
   the newest frame — every salient track (confirmed, and meeting ``[salience]``) becomes a
   TIM: position and velocity of its filter at that frame's exposure time, t_occ that time.

Target ids: the perceiver's id in the top 12 bits and the track's number in the low 20, so
the ids of different perceivers never collide. The first track number is derived from the
clock when the perceiver starts (tenths of a second since midnight, mod 2²⁰), so a
restarted perceiver does not hand out again the ids the cameras still remember.

**Re-identification** (beyond the thesis): every new id of a person already requested is a
target the cameras capture again (Theorem 2 is exactly-once per target id, not per person). A
track ends when its person is not detected for ``max_coast_s`` (hidden behind a sign or
another walker, stopped long enough to fade into the background, lost in a group's blob) and
a new track starts when he is seen again. So when a track first becomes salient, the
requested tracks lost in the last ``[tracker] reassociate_s`` are predicted to that instant
(their filters' constant velocity, with the uncertainty grown over the time lost). A lost
track may hand its target id over if the new track stands within ``reassociate_m`` of that
prediction *and* within the tracker's gate of its uncertainty (squared Mahalanobis distance
of the two positions' difference), and its colours — the running colour histogram of its
detections (layer 0's :func:`~acn_mw.layer0_sensing.people.colour_histogram`, passed in as
numbers with each detection) — lie within ``reassociate_look`` (Hellinger distance) of the
lost track's. The candidate with the least d²/gate + h/reassociate_look takes it, and the new
track is requested as the old target. "Lost" means not detected since before the new track
was born (within ``OVERLAP_S``), so the lost track may still be coasting; it then no longer
speaks for the target.

Measured (``benchmarks/bench_reid.py --vtest``): on three rendered crowds of 16 walkers each
(ground truth), the people requested under more than one id fall from 11 (the previous gate:
3 s, 1.5 m, no colours) to 1, at the cost of 2 of the 48 walkers handed a wrong id; the same
wider gates without colours hand 8 walkers a wrong id. On vtest (no ground truth) the ids
requested fall from 36 to 26; live under load, where the perceiver skips most frames, the
README's runs still show a few people on two close-ups.

**Merging** (beyond the thesis): one person may also be two live tracks at once — a trolley,
a bag or a split-off piece of the silhouette boxed on its own, or two tracks taking turns at
one blob. :meth:`PerceiverCore._merge` absorbs the younger of two tracks that move together
into the older's target id. It lives here rather than in the layer-2 tracker because it needs
the detections' boxes (is this two people side by side, or one in pieces?), which the tracker
carries only as opaque payloads. Measured (``benchmarks/bench_reid.py --carts 8``: the three
crowds with every other walker pushing a trolley): walkers requested under more than one id
21 → 6 of 48. Two tracks once seen as two adults side by side (:func:`two_people`, heights
within :data:`APART_HEIGHT`) are never merged afterwards: vtest's couple (the man in the
red-and-navy jacket and the blonde woman in a black coat) walks on as one box most of the way,
and each merge of their tracks put one's target id on the other.

**Wrong hand-overs** (stop 25; ``benchmarks/bench_reid.py`` counts them per mechanism against
ground truth, five crowds of 16 walkers, with and without trolleys): a target id that moves to
another person is worse than a second id — the cameras' gate then finds the first person
"tracked elsewhere" and stores him twice. Three mechanisms move an id: the tracker's own
association (a coasting track picking up someone who steps into its gate; two walkers
crossing), re-identification, and merging. The tracker's look gate (``[tracker]
associate_look``, :mod:`~acn_mw.layer2_positioning.tracker`) and the merge rule above give,
before → after: tracks moved from one walker to another 11 → 7 (32 → 27 with trolleys), wrong
re-identifications 1 → 1 (4 → 2), wrong merges 0 → 0 (6 → 4), ids about more than one walker
16 → 14 (21 → 17); the other side of the trade-off, walkers requested under more than one id,
3 → 4 (10 → 14). On vtest, the hand-overs looked at one by one (every frame / every third, as
a loaded perceiver): wrong ones 6 → 1 and 2 → 0, most of them the couple's merges.
``[tracker] one_person_m`` (off by default) also refuses re-identification to or from a track
whose box is wider on the ground than one person (two people boxed as one). At 0.95 m it
removed a wrong vtest hand-over at every third frame (a box of two men handing the red-and-navy
man's id to the other) which the look gate, measured after, removes as well; on the crowds it
costs walkers under two ids, 4 → 5 (14 → 17 with trolleys: a person and his trolley make a wide
box).

Why here first: the perceiver alone saw both tracks, their motion and their colours in one
view at one scale. What it misses (a lost track it did not recover) the cameras' seen-before
gate catches on the close-ups (:mod:`acn_mw.layer2_positioning.seen_before`), where a wrong
match loses a person for good, so its gates are narrow.

Sans-IO: frames' times and detections in, TIMs out; the process around it is
:mod:`acn_mw.perceiver.process`.
"""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np

from acn_mw.config.perceiver import TRACK_ID_BITS, PerceiverConfig
from acn_mw.layer0_sensing.people import Detection
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms, to_mm
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.layer2_positioning.tracker import (MultiTargetTracker, Track, TrackerSettings, hellinger, mahalanobis2,
                                               predict_many)

TRACK_MASK = (1 << TRACK_ID_BITS) - 1
OVERLAP_S = 0.5
"""A lost track seen longer than this after a new one was born is another person's."""
MERGE_FRAMES = 3
"""Frames two tracks must be seen together, besides ``[tracker] merge_s``, before they merge."""
APART_HEIGHT = 0.8
"""Two people side by side (:func:`two_people`) whose boxes' heights are this close (the shorter's
share of the taller's) are never merged afterwards, even when they walk on as one box: two adults
side by side, not a person and a trolley or a bag he pushes or carries beside him."""
SIDE_BY_SIDE_HEIGHT = 0.6
"""Two detections of one frame are two people side by side if both are person-shaped
(:data:`PERSON_ASPECT`), the shorter is this share of the taller's height or more, and they
overlap by less than :data:`SIDE_BY_SIDE_OVERLAP`."""
PERSON_ASPECT = 1.5
"""A standing person's box is at least this many times taller than wide (≈ 2.5–4 walking)."""
SIDE_BY_SIDE_OVERLAP = 0.5
"""Share of the smaller box the two boxes share."""


def two_people(a: Detection, b: Detection) -> bool:
    """Whether two detections of one frame are two people, not one person in two pieces: boxes
    of a person's shape and size each (taller than :data:`PERSON_ASPECT` × wide, the shorter ≥
    :data:`SIDE_BY_SIDE_HEIGHT` of the taller) that overlap by less than
    :data:`SIDE_BY_SIDE_OVERLAP` of the smaller. A fragment — a bag, a trolley, a piece of a
    silhouette split off by background subtraction — is squat, much shorter, or lies inside
    the person's box."""
    if min(a.h, b.h) < SIDE_BY_SIDE_HEIGHT * max(a.h, b.h) or a.h < PERSON_ASPECT * a.w or b.h < PERSON_ASPECT * b.w:
        return False
    across = min(a.x + a.w, b.x + b.w) - max(a.x, b.x)
    down = min(a.y + a.h, b.y + b.h) - max(a.y, b.y)
    shared = max(0.0, across) * max(0.0, down)
    return shared < SIDE_BY_SIDE_OVERLAP * min(a.w * a.h, b.w * b.h)


def first_track_number(now: float) -> int:
    """The first track number of a perceiver started at local time ``now`` (s since midnight)."""
    return int(now * 10) & TRACK_MASK


def inside(polygon: np.ndarray, x: float, y: float) -> bool:
    """Even–odd rule: whether (x, y) lies in the polygon (K×2)."""
    xs, ys = polygon[:, 0], polygon[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    crosses = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(crosses & (x < at)) % 2)


class PerceiverCore:
    """Detections per frame in, target requests once per f_p period out."""

    def __init__(self, cfg: PerceiverConfig, homography: GroundHomography, first_track: int = 1):
        t = cfg.tracker
        self.cfg = cfg
        self.homography = homography
        self.tracker = MultiTargetTracker(
            TrackerSettings(q=t.process_noise, speed_std=t.speed_std_m_s, gate=t.gate, confirm_hits=t.confirm_hits,
                            confirm_window=t.confirm_window, max_coast_s=t.max_coast_s,
                            look_gate=t.associate_look),
            first_id=first_track)
        self.period = 1.0 / cfg.f_p_hz
        self.region = np.asarray(cfg.salience.region, dtype=float) if cfg.salience.region else None
        self.frame_time: float | None = None
        self.next_due: float | None = None
        self.frames = 0
        self.detections = 0
        self.off_ground = 0
        self.periods = 0
        self.published = 0
        self.salient_ids: set[int] = set()
        self.reassociated = 0
        self._number: dict[int, int] = {}  # track id → the track number its target id carries
        self._decided: set[int] = set()  # live tracks already checked for a lost one to take over
        self._retired: set[int] = set()  # coasting tracks whose id a new track took over
        self._live: dict[int, Track] = {}
        self._lost: list[tuple[Track, int]] = []  # requested tracks that ended, with their number
        self.merged = 0
        self._absorbed: dict[int, int] = {}  # live track id → the live track it was merged into
        self._together: dict[tuple[int, int], tuple[float, int]] = {}  # (older, younger) → (since, frames)
        self._pending: set[int] = set()  # younger tracks of those pairs: not requested until merged or apart
        self._apart: set[tuple[int, int]] = set()  # (older, younger) once seen side by side: never merged

    def target_id(self, track: Track) -> int:
        return (self.cfg.id << TRACK_ID_BITS) | (self._number.get(track.id, track.id) & TRACK_MASK)

    def on_frame(self, t: float, detections: list[Detection]) -> None:
        """The detections of the frame exposed at local time ``t`` (s)."""
        self.frames += 1
        self.detections += len(detections)
        self.frame_time = t
        if self.next_due is None:
            self.next_due = t + self.period
        positions, covariances, kept = self._ground(detections)
        self.tracker.step(t, positions, covariances, kept, [d.look for d in kept])
        alive = {track.id: track for track in self.tracker.tracks}
        for tid, track in self._live.items():
            if tid not in alive:
                absorbed = self._absorbed.pop(tid, None) is not None
                if not absorbed and not self._pass_on(tid, alive) and tid not in self._retired \
                        and self.target_id(track) in self.salient_ids:
                    self._lost.append((track, self._number.get(tid, tid)))
                self._number.pop(tid, None)
                self._decided.discard(tid)
                self._retired.discard(tid)
        self._live = alive
        self._merge(t)
        # kept until a track born within reassociate_s of the loss has had time to become salient
        keep_s = self.cfg.tracker.reassociate_s + self.cfg.salience.min_age_s + self.period
        self._lost = [(track, n) for track, n in self._lost if t - track.last_seen <= keep_s]

    def _pass_on(self, ended: int, alive: dict[int, Track]) -> bool:
        """An ended track's target id passes to the live track merged into it that was seen
        last (it already carries the id); the others merged into it follow that one. False when
        none is alive."""
        heirs = [alive[k] for k, into in self._absorbed.items() if into == ended and k in alive]
        if not heirs:
            return False
        heir = max(heirs, key=lambda track: track.last_seen)
        del self._absorbed[heir.id]
        for k, into in self._absorbed.items():
            if into == ended:
                self._absorbed[k] = heir.id
        return True

    def _merge(self, t: float) -> None:
        """One person, one track (beyond the thesis): two confirmed tracks that stay within
        ``[tracker] merge_m`` of each other, with velocities within ``merge_speed_m_s``, for
        ``merge_s`` and :data:`MERGE_FRAMES` frames, and are never detected in one frame as two
        people side by side (:func:`two_people`), are one person — a silhouette that background
        subtraction split, or one blob two tracks take turns at. The younger is absorbed: it
        carries the older's target id and is not requested while the older lives; should the
        older end first, it speaks for the target under that id. While a pair is undecided the
        younger is not requested either, so it is never a target of its own first."""
        s = self.cfg.tracker
        if s.merge_m <= 0:
            return
        tracks = [track for track in self.tracker.tracks
                  if track.confirmed and track.id not in self._absorbed and track.id not in self._retired]
        together: dict[tuple[int, int], tuple[float, int]] = {}
        if len(tracks) >= 2:
            x, _ = predict_many([track.filter for track in tracks], t)
            for i, j in combinations(range(len(tracks)), 2):
                a, b = sorted((tracks[i], tracks[j]), key=lambda track: (track.born, track.id))
                if a.id in self._absorbed or b.id in self._absorbed:
                    continue  # merged in this very step
                if math.dist(x[i, :2], x[j, :2]) > s.merge_m or math.dist(x[i, 2:], x[j, 2:]) > s.merge_speed_m_s:
                    continue
                if (a.id, b.id) in self._apart:
                    continue  # seen as two people side by side once: two people for good
                if a.detection is not None and b.detection is not None and two_people(a.payload, b.payload):
                    if min(a.payload.h, b.payload.h) >= APART_HEIGHT * max(a.payload.h, b.payload.h):
                        self._apart.add((a.id, b.id))
                    continue
                since, frames = self._together.get((a.id, b.id), (t, 0))
                if t - since >= s.merge_s and frames + 1 >= MERGE_FRAMES:
                    self._absorb(b, a)
                else:
                    together[(a.id, b.id)] = (since, frames + 1)
        self._together = together
        self._pending = {b for _, b in together}
        self._apart = {(a, b) for a, b in self._apart if a in self._live and b in self._live}

    def _absorb(self, younger: Track, older: Track) -> None:
        self._absorbed[younger.id] = older.id
        for k, into in self._absorbed.items():
            if into == younger.id:
                self._absorbed[k] = older.id
        number = self._number.get(older.id, older.id)
        for k, into in self._absorbed.items():
            if into == older.id:
                self._number[k] = number
                self._decided.add(k)  # it carries the older's id: no lost one to take over
        self.merged += 1

    def _reassociate(self, t: float, track: Track) -> None:
        """A track salient for the first time takes over the id of a requested track lost near
        it: one that ended, or one still coasting, undetected since before the new one was born."""
        if track.id in self._decided:
            return
        s = self.cfg.tracker
        if self._wider_than_one(track):
            return  # perhaps two people in one box: decided once it is one
        self._decided.add(track.id)
        coasting = [(other, self._number.get(other.id, other.id)) for other in self.tracker.tracks
                    if other is not track and other.id not in self._retired and other.id not in self._absorbed
                    and self.target_id(other) in self.salient_ids]
        here, spread = track.filter.position_at(t)
        best = None
        for k, (lost, number) in enumerate(self._lost + coasting):
            if lost.last_seen > track.born + OVERLAP_S:
                continue  # still seen after the new one was born: another person
            if track.born - lost.last_seen > s.reassociate_s:
                continue
            if self._wider_than_one(lost):
                continue  # last seen as two people in one box: whose id is it?
            there, lost_spread = lost.filter.position_at(t)
            if math.dist(here, there) > s.reassociate_m:
                continue
            d2 = float(mahalanobis2(np.r_[there, 0.0, 0.0], np.pad(lost_spread, (0, 2)), here, spread))
            if d2 > s.gate:
                continue
            cost = d2 / s.gate
            if track.look is not None and lost.look is not None:
                h = float(hellinger(track.look, lost.look))
                if h > s.reassociate_look:
                    continue
                cost += h / s.reassociate_look
            if best is None or cost < best[0]:
                best = (cost, k, number, lost)
        if best is None:
            return
        _, k, number, lost = best
        self._number[track.id] = number
        if k < len(self._lost):
            del self._lost[k]
        else:
            self._retired.add(lost.id)  # should it be seen again, it no longer speaks for the target
        self.reassociated += 1

    def _wider_than_one(self, track: Track) -> bool:
        """Whether the track's latest box stands wider on the ground than one person (``[tracker]
        one_person_m``): two people walking close, boxed as one."""
        d = track.payload
        if self.cfg.tracker.one_person_m <= 0 or not isinstance(d, Detection):
            return False
        left, right = self.homography.to_ground(np.array([[d.x, d.y + d.h], [d.x + d.w, d.y + d.h]]))
        return bool(np.isfinite(left).all() and np.isfinite(right).all()
                    and math.dist(left, right) > self.cfg.tracker.one_person_m)

    def _ground(self, detections: list[Detection]) -> tuple[np.ndarray, np.ndarray, list[Detection]]:
        if not detections:
            return np.zeros((0, 2)), np.zeros((0, 2, 2)), []
        feet = np.array([d.foot for d in detections])
        ground = self.homography.to_ground(feet)
        ok = np.isfinite(ground).all(axis=1)
        self.off_ground += int((~ok).sum())
        across, along = self.cfg.tracker.foot_std_frac
        floor = self.cfg.tracker.min_foot_std_px
        su = np.maximum([across * d.w for d in detections], floor)
        sv = np.maximum([along * d.h for d in detections], floor)
        pixel_cov = np.zeros((len(detections), 2, 2))
        pixel_cov[:, 0, 0], pixel_cov[:, 1, 1] = su**2, sv**2
        cov = self.homography.covariance_to_ground(feet[ok], pixel_cov[ok])
        return ground[ok], cov, [d for d, good in zip(detections, ok) if good]

    def salient(self, t: float) -> list[Track]:
        """The confirmed tracks that meet the ``[salience]`` rules at ``t``."""
        s = self.cfg.salience
        out = []
        for track in self.tracker.tracks:
            if not track.confirmed or t - track.born < s.min_age_s or t - track.last_seen > s.max_coast_s:
                continue
            if track.id in self._retired or track.id in self._absorbed or track.id in self._pending:
                continue
            x, p = track.filter.predict(t)
            if math.hypot(x[2], x[3]) < s.min_speed_m_s:
                continue
            if math.sqrt(max(np.linalg.eigvalsh(p[:2, :2]))) > s.max_position_std_m:
                continue
            if self.region is not None and not inside(self.region, x[0], x[1]):
                continue
            out.append(track)
        return out

    def requests(self) -> list[TIM]:
        """The TIMs due after the latest frame: one per salient track once per period, else []."""
        t = self.frame_time
        if t is None or self.next_due is None or t < self.next_due:
            return []
        self.periods += 1
        self.next_due += self.period * max(1, math.floor((t - self.next_due) / self.period) + 1)
        out = []
        for track in self.salient(t):
            if self.cfg.tracker.reassociate_s > 0:
                self._reassociate(t, track)
            x, _ = track.filter.predict(t)
            target = self.target_id(track)
            out.append(TIM(target, NO_CAMERA, to_mm(x[0], "x"), to_mm(x[1], "y"), to_mm(x[2], "vx"),
                           to_mm(x[3], "vy"), timestamp_ms(t), 0, 0))
            self.salient_ids.add(target)
        self.published += len(out)
        return out
