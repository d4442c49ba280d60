"""Seen before? A confirmed close-up against the network's recent captures (issue 13; thesis Alg. 6 l. 3–9).

Theorem 2 makes every *target id* captured once; a person whom the perceiver loses and finds
again under a new id, or hands from one track to the next, is a new target, and a camera
would capture him again. The cameras announce every confirmed capture on
``acn/<net>/capture/<camera>`` with where the person stood and a colour histogram of the
close-up (:class:`~acn_mw.layer1_comm.messages.CaptureReport` ``target_x_mm``,
``target_y_mm``, ``look``), and hear the perceivers' requests (``acn/<net>/tr/<P>``: their own
perceiver's and those of the cameras they follow, :class:`Following`), which say until when,
where and how fast each target id was still tracked. A new close-up of
target C is the same person as an earlier capture of another id when all hold:

- **not two people at once**: unless the two close-ups were taken within
  :data:`SAME_MOMENT_S` of each other at one place (``error_m + turn_m_s × Δt``: one spot at one moment: a camera may
  confirm the person beside its target), none of the earlier person's ids was still requested more than
  ``overlap_s`` after C's first request *somewhere else* — more than ``error_m`` from C's
  track, as the median over the instants both were requested (two tracks at the same time
  apart are two people; two together are one person split in two, which the perceiver's
  merge missed, or two walking side by side, which the colours tell apart);
- **position and time**: the person was last known (his ids' last request, or his latest
  capture) at most ``window_s`` before, and C stands within reach of where he would be now:
  that last position carried on at its velocity, give or take ``error_m + turn_m_s ×
  elapsed`` (a walker who strayed a little; both localisations' errors), *or* within
  ``error_m + walk_m_s × elapsed`` of that last position itself (the farthest a walker can
  have gone, whichever way: live on vtest, three men lost for 13–16 s had turned back or
  stopped, 14–32 m off their velocity's line);
- **not one who came in**: a track whose first request lay within ``edge_m`` of the border
  of the ground the perceiver sees, heading in, came into the view (even at one spot at one
  moment: exempting that ate 1-2 more rendered walkers); it is not a person whose
  track was lost *inside* the view (deeper than ``edge_m``, or at the border heading in) —
  only one who left it (at the border heading out, or standing there) can come back that way
  (rendered crowds: 3 of the 5 walkers the gate wrongly ate had walked in at the side where a
  lookalike had been lost in the middle 4–19 s before, or was still tracked 4 m away; live on
  vtest, 9 of the 16 right suppressions were people who walked out at the side and came
  back). The ground seen is learnt from the requests (:class:`View`, their convex hull, one
  per perceiver), and a first request beyond it so far says nothing; the rule holds only
  when both tracks are one perceiver's (one who walks from the ground of the next perceiver
  comes in at this one's border, as he should);
- **appearance**: the two close-ups' looks lie within Hellinger distance ``limit`` (``look``,
  or the appearance's own) (:func:`~acn_mw.layer2_positioning.tracker.hellinger`; the colour-histogram
  re-identification of Gray & Tao, ECCV 2008); looks of different lengths (the stripes'
  144 bins against a body or box look's 72, a node of another version) are never compared —
  the length is the only kind a look carries, so a body look and a box look (72 bins each)
  are compared, at this gate's limit.

The window is long (60 s: live on vtest, people walked out and came back 40–50 s later), so
after a long absence a walk takes a person anywhere and the colours alone decide: by default
those of his upper and of his lower body apart (:func:`~acn_mw.layer0_sensing.people.stripes_look`;
on 85 labelled live close-ups of 10 persons, ``benchmarks/bench_looks.py``, the limit 0.45 keeps
half of one person's pairs within it, as the GrabCut body look did at 0.35, with 29 lookalike
pairs of different persons within it instead of 94). Of several, the likeliest wins: the least
``h / limit + distance / reach + elapsed / window_s``. Such a close-up is not stored as a new person: the
camera marks the target observed (so nobody tries it again) and announces it with
``seen_before`` the earlier person's id; C's requests then speak for that person.

Two cameras may take one person (under two ids) at the same moment, each before the other's
capture report, which goes out only once its gate has judged. So a camera also says each
confirmed close-up at once, as a *sighting* (``acn/<net>/capture/<id>/seen``, the same
message, its time the exposure's); the gate judges ``observation_s`` after the exposure (by
then any earlier-exposed close-up whose verdict counted has been said), and of two
close-ups of one person the later-exposed one yields (the same instant: the higher camera id),
unless its gate has judged it already (its capture report came): then the other yields; a
sighting whose target the core then gave up (no capture) is withdrawn (:meth:`withdrawn`). A
close-up whose capture report says it was someone seen before is filed under him, its own
sighting with it: it no longer stands for a person of its own.

Measured (``benchmarks/bench_reid.py --gate``, rendered crowds with ground truth): see
README "Seeing for real".

Cost (``benchmarks/bench_gate_crowd.py``): a match asks first what is cheap — the window,
the walk's reach, the colours — and compares whole tracks ("tracked elsewhere") only for the
persons these leave; the tracks' requests are kept sorted by time in arrays
(:class:`Path`), so comparing two tracks is a binary search per request, not a scan of the
other's every request. The verdicts are the previous gate's (tests replay a crowd through
both); only which reason a passed-over person is logged under may differ.

Sans-IO: sightings and requests come in with their local-clock times; every call takes ``now``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acn_mw.config.node import PerceiverRef
from acn_mw.config.vision import SeenBeforeSection
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureReport, unpack_look
from acn_mw.layer1_comm.wire import TIM, seconds_from_timestamp
from acn_mw.layer2_positioning.tracker import hellinger

EXPIRE_EVERY_S = 1.0
"""How often target requests alone clear out what is older than the window (s)."""


@dataclass(frozen=True, slots=True)
class Sighting:
    """One confirmed capture: ``target_id`` seen by ``camera_id`` standing at (x, y) m at local
    time ``t`` s, with the colour histogram ``look`` (sums to 1)."""

    target_id: int
    camera_id: int
    x: float
    y: float
    t: float
    look: NDArray[np.float64]


CARRY_S = 3.0
"""Two ids' requests are compared at one instant when one's request lies this close (s) in
time to the other's, carried over at its velocity (perceivers request once per f_p period)."""
SAME_MOMENT_S = 3.0
"""Two close-ups this close in time (s), within ``error_m + turn_m_s × Δt`` of each other,
show one spot at one moment: whatever the tracks say, the colours decide (live, two cameras each took the man in
the red jacket, 1.1 and 2.3 s apart, under the ids of him and of the person walking beside him,
whose tracks were 2.0 m apart)."""
SPAN_S = 0.5
"""… and only while both were requested, give or take this (s): live, a track carried back
from its first request onto the one it took over from put them 3 m apart."""


class Path:
    """A target id's requests within the gate's window, sorted by time: ``times`` (s) and
    ``states`` (x, y, vx, vy: m, m/s), in arrays that grow by doubling (the same instant twice:
    in the order heard). A perceiver's requests come in time order, so each goes at the end."""

    __slots__ = ("_t", "_s", "n")

    def __init__(self) -> None:
        self._t = np.empty(16)
        self._s = np.empty((16, 4))
        self.n = 0

    @property
    def times(self) -> NDArray[np.float64]:
        return self._t[:self.n]

    @property
    def states(self) -> NDArray[np.float64]:
        return self._s[:self.n]

    def add(self, t: float, x: float, y: float, vx: float, vy: float) -> None:
        n = self.n
        if n == len(self._t):
            self._t = np.resize(self._t, 2 * n)
            self._s = np.resize(self._s, (2 * n, 4))
        i = n if n == 0 or t >= self._t[n - 1] else int(np.searchsorted(self._t[:n], t, "right"))
        if i < n:
            self._t[i + 1:n + 1] = self._t[i:n]
            self._s[i + 1:n + 1] = self._s[i:n]
        self._t[i] = t
        self._s[i] = (x, y, vx, vy)
        self.n = n + 1

    def keep_from(self, now: float, keep: float) -> None:
        """Drop the requests older than ``keep`` s before ``now``."""
        if self.n == 0 or now - self._t[0] <= keep:
            return
        old = int(np.count_nonzero(now - self.times > keep))  # a prefix: the times are sorted
        if old:
            self.n -= old
            self._t[:self.n] = self._t[old:old + self.n]
            self._s[:self.n] = self._s[old:old + self.n]


@dataclass(slots=True)
class Requested:
    """A target id's requests: the first one's time, the last one's state (m, m/s, s), and
    every request within the gate's window (:class:`Path`)."""

    first_t: float
    x: float
    y: float
    vx: float
    vy: float
    t: float
    path: Path = field(default_factory=Path)
    came_in: bool = False
    perceiver: int | None = None
    """The perceiver that requested it (its view says where it came in or was lost)."""

    def at(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Where the request nearest in time to each instant of ``t`` (sorted, within this id's
        requests, give or take :data:`SPAN_S`) puts the target then — x, y, and whether that
        request lies within :data:`CARRY_S` (of two as near, the earlier). A binary search per
        instant: a linear scan per instant made ``match()`` hold the gate's lock seconds on a
        crowd (40 tracks of 600 requests, issue 13)."""
        times, states = self.path.times, self.path.states
        j = np.searchsorted(times, t, "left")
        right = np.minimum(j, len(times) - 1)
        left = np.searchsorted(times, times[np.maximum(j - 1, 0)], "left")  # of one instant twice, the first heard
        dl, dr = np.abs(times[left] - t), np.abs(times[right] - t)
        nearer = np.where(dr < dl, right, left)
        s = states[nearer]
        dt = t - times[nearer]
        return s[:, 0] + s[:, 2] * dt, s[:, 1] + s[:, 3] * dt, np.minimum(dl, dr) <= CARRY_S

    def span(self) -> tuple[float, float]:
        """The instants its requests speak for: from its first kept request to its last, give or
        take :data:`SPAN_S`."""
        return self.path.times[0] - SPAN_S, self.t + SPAN_S


def hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The convex hull of ``points``, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) < 3:
        return pts

    def chain(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) \
                    - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return chain(pts) + chain(pts[::-1])


class View:
    """The ground one perceiver sees, learnt from its requests: the convex hull of every
    position it requested. A track that ends within ``edge_m`` of its border, heading out, has
    left the view; one that begins there heading in has come into it."""

    def __init__(self) -> None:
        self.corners: list[tuple[float, float]] = []

    def add(self, x: float, y: float) -> None:
        if len(self.corners) < 3 or not self.contains(x, y):
            self.corners = hull(self.corners + [(x, y)])

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) lies within the ground seen (its border included): the test of every
        request heard, so it stops at the first edge it lies beyond."""
        for (ax, ay), (bx, by) in zip(self.corners, self.corners[1:] + self.corners[:1]):
            if (bx - ax) * (y - ay) - (by - ay) * (x - ax) < 0:
                return False
        return True

    def depth(self, x: float, y: float) -> float:
        """How far (m) inside the border (x, y) lies; negative outside; -inf with no area yet."""
        if len(self.corners) < 3:
            return -math.inf
        inside, nearest = True, math.inf
        for (ax, ay), (bx, by) in zip(self.corners, self.corners[1:] + self.corners[:1]):
            ex, ey = bx - ax, by - ay
            length2 = ex * ex + ey * ey
            u = min(1.0, max(0.0, ((x - ax) * ex + (y - ay) * ey) / length2)) if length2 else 0.0
            nearest = min(nearest, math.hypot(x - ax - u * ex, y - ay - u * ey))
            inside &= ex * (y - ay) - ey * (x - ax) >= 0
        return nearest if inside else -nearest

    def crossing(self, x: float, y: float, vx: float, vy: float, edge_m: float) -> str:
        """Where a track at (x, y) m moving at (vx, vy) m/s stands: ``"inside"`` (deeper than
        ``edge_m``), at the border heading ``"out"`` or ``"in"``, ``"standing"`` there, or
        ``"unknown"`` (outside the ground seen so far, or none seen yet)."""
        d = self.depth(x, y)
        if d < 0:
            return "unknown"
        if d > edge_m:
            return "inside"
        if math.hypot(vx, vy) < MOVING_M_S:
            return "standing"
        return "out" if self.depth(x + vx * STEP_S, y + vy * STEP_S) < d else "in"


MOVING_M_S = 0.3
"""Slower than this (m/s), a track is standing: it heads neither out nor in."""
STEP_S = 0.5
"""Heading out or in: whether the velocity takes the track deeper in this long (s) later."""


@dataclass(frozen=True, slots=True)
class Match:
    """The earlier capture a close-up repeats: the ``person`` (the target id of his first
    capture), the sighting it matched, how far from his predicted position (m) and how far in
    appearance (Hellinger)."""

    person: int
    sighting: Sighting
    distance_m: float
    look_distance: float


class SeenBefore:
    """The recent captures of the network, one record per person, and the requests' ids."""

    def __init__(self, settings: SeenBeforeSection):
        self.s = settings
        self.latest: dict[int, Sighting] = {}
        """Person (the target id of his first capture) → his newest capture."""
        self.person_of: dict[int, int] = {}
        """Target id → the person it was found to be."""
        self.requests: dict[int, Requested] = {}
        """Target id → its requests (perceivers' TIMs)."""
        self.passed: list[str] = []
        """Why the last :meth:`match` passed over each earlier person (for the log)."""
        self.judged: set[int] = set()
        """Target ids whose camera's gate has judged them (their capture report came)."""
        self.seen_at: dict[int, float] = {}
        """Target id → when its close-up was exposed (its sighting's time, or its report's,
        whichever came first)."""
        self.said_by: dict[int, set[int]] = {}
        """Target id → the cameras whose sighting or capture report of it was heard (two
        cameras may observe one target: one's withdrawal leaves the other's sighting)."""
        self._expired_at = float("-inf")
        self.views: dict[int | None, View] = {}
        """Perceiver → the ground it sees (its requests' positions)."""

    def view(self, perceiver: int | None = None) -> View:
        """The ground ``perceiver`` sees, as far as its requests have told."""
        return self.views.setdefault(perceiver, View())

    def requested(self, now: float, tim: TIM, perceiver: int | None = None) -> None:
        """Perceiver ``perceiver``'s target request (its t_occ on this camera's synchronised local clock)."""
        t = seconds_from_timestamp(tim.t_occ_ms, now)
        x, y, vx, vy = tim.x_mm / 1000, tim.y_mm / 1000, tim.vx_mm_s / 1000, tim.vy_mm_s / 1000
        view = self.view(perceiver)
        known = self.requests.get(tim.target_id)
        if known is None:
            known = self.requests[tim.target_id] = Requested(t, x, y, vx, vy, t, perceiver=perceiver)
            known.came_in = self.s.edge_m > 0 and view.crossing(x, y, vx, vy, self.s.edge_m) == "in"
        elif t >= known.t:
            known.x, known.y, known.vx, known.vy, known.t = x, y, vx, vy, t
        known.path.add(t, x, y, vx, vy)
        view.add(x, y)
        if now - self._expired_at >= EXPIRE_EVERY_S:  # a quiet site confirms nothing for hours
            self._expire(now)

    def heard(self, now: float, sighting: Sighting, seen_before: int | None = None, judged: bool = False) -> None:
        """A confirmed capture (this camera's or a neighbour's); ``seen_before``: the person the
        capturing camera found it to be; ``judged``: its camera's gate has judged it (its
        capture report, or this camera's own verdict), not only said it (a sighting)."""
        t = self.seen_at.setdefault(sighting.target_id, sighting.t)
        self.said_by.setdefault(sighting.target_id, set()).add(sighting.camera_id)
        if judged:
            self.judged.add(sighting.target_id)
        if sighting.t > t:  # the capture report after the sighting: its time is the report's
            sighting = replace(sighting, t=t)
        key = seen_before if seen_before is not None else sighting.target_id
        person = self.person_of.get(key, key)
        if person != sighting.target_id and self.person_of.get(sighting.target_id, sighting.target_id) \
                == sighting.target_id:
            self._merge(sighting.target_id, person)
        self.person_of[sighting.target_id] = person
        old = self.latest.get(person)
        if old is None or sighting.t >= old.t:
            self.latest[person] = sighting
        self._expire(now)

    def _merge(self, was: int, person: int) -> None:
        """Target ``was``, filed as a person of its own (its sighting), turns out to be
        ``person`` (its capture report's ``seen_before``): its record goes under ``person``, so it
        no longer stands for a second one — left there, it was judged now and no longer "came
        later", and the camera that had made the other camera yield matched it and yielded too:
        the person was stored nowhere."""
        for tid, p in self.person_of.items():
            if p == was:
                self.person_of[tid] = person
        mine = self.latest.pop(was, None)
        old = self.latest.get(person)
        if mine is not None and (old is None or mine.t > old.t):
            self.latest[person] = mine

    def withdrawn(self, target_id: int, camera_id: int) -> bool:
        """Camera ``camera_id`` took back its sighting of ``target_id`` (its core gave the target
        up after the close-up was said: no capture): forgotten, unless its capture report came
        or another camera's sighting of the same target was heard (the camera that yielded to
        it withdraws its own, not that one). True when forgotten."""
        if target_id in self.judged or target_id not in self.person_of:
            return False
        cameras = self.said_by.get(target_id, set())
        cameras.discard(camera_id)
        if cameras:
            return False
        person = self.person_of.pop(target_id)
        self.seen_at.pop(target_id, None)
        self.said_by.pop(target_id, None)
        if (seen := self.latest.get(person)) is not None and seen.target_id == target_id:
            del self.latest[person]
        return True

    def heard_report(self, now: float, report: CaptureReport, judged: bool = True) -> bool:
        """A capture announcement (``judged``: a capture report; a sighting is not): kept when it
        is a confirmed capture that says where the person stood and how he looks (its time: the
        report's, on this camera's synchronised local clock). True when kept."""
        if not report.success or report.look is None or report.target_x_mm is None or report.target_y_mm is None:
            return False
        look = np.asarray(unpack_look(report.look))
        if look.size == 0:
            return False
        self.heard(now, Sighting(report.target_id, report.camera_id, report.target_x_mm / 1000,
                                 report.target_y_mm / 1000, seconds_from_timestamp(report.timestamp_ms, now), look),
                   report.seen_before, judged)
        return True

    def match(self, now: float, target_id: int, x: float, y: float, t: float, look: ArrayLike,
              camera_id: int | None = None) -> Match | None:
        """The earlier person this close-up of ``target_id`` (at (x, y) m, local time ``t``,
        histogram ``look``) shows, or None: a new person. With ``camera_id``, another camera's
        close-up counts only if it came first (exposed earlier, or at the same instant by a
        lower camera id) or has been judged already: of two cameras that took one person at
        once, the later-exposed one yields, unless its gate judged first (live, a loaded camera
        judged the earlier close-up 1.7 s after the other camera had judged and stored the
        later one, and both were stored)."""
        self._expire(now)
        self.passed = []
        if not self.s.enabled or len(look) == 0:
            return None
        mine = self.person_of.get(target_id, target_id)
        own = self.requests.get(target_id)
        mine_first = own.first_t if own is not None else t
        came_in = own is not None and own.came_in
        ids: dict[int, list[int]] = {}
        for tid, person in self.person_of.items():
            ids.setdefault(person, []).append(tid)
        best: Match | None = None
        best_score = math.inf
        for person, seen in self.latest.items():
            if person == mine or len(seen.look) != len(look):
                continue
            if camera_id is not None and (seen.t, seen.camera_id) > (t, camera_id) \
                    and seen.target_id not in self.judged:
                self.passed.append(f"{person}: came later")
                continue  # this camera came first: the other one yields
            tracked = {tid: self.requests[tid] for tid in ids.get(person, ()) if tid in self.requests}
            last = max(tracked.values(), key=lambda r: r.t, default=None)
            if last is not None and last.t >= seen.t:
                elapsed = t - last.t
                lx, ly, vx, vy = last.x, last.y, last.vx, last.vy
            else:
                elapsed = t - seen.t
                lx, ly, vx, vy = seen.x, seen.y, 0.0, 0.0
            if abs(elapsed) > self.s.window_s:
                self.passed.append(f"{person}: last known {abs(elapsed):.1f} s before")
                continue
            if came_in and last is not None and last.perceiver == own.perceiver and \
                    self.view(own.perceiver).crossing(last.x, last.y, last.vx, last.vy, self.s.edge_m) \
                    in ("inside", "in"):
                self.passed.append(f"{person}: lost inside the view, this one came into it")
                continue
            # on along his velocity give or take a turn, or anywhere a walk from where he was last
            # known takes him (live, the men lost for 13-16 s had turned back or stopped)
            on = math.hypot(x - lx - vx * elapsed, y - ly - vy * elapsed)
            walked = math.hypot(x - lx, y - ly)
            h = float(hellinger(look, seen.look))
            if on <= (reach := self.s.error_m + self.s.turn_m_s * abs(elapsed)):
                distance = on
            elif walked <= (reach := self.s.error_m + self.s.walk_m_s * abs(elapsed)):
                distance = walked
            else:
                self.passed.append(f"{person}: {walked:.1f} m from where he was {abs(elapsed):.1f} s before, "
                                   f"{on:.1f} m off his walk (look {h:.2f})")
                continue
            if h > self.s.limit:
                self.passed.append(f"{person}: look {h:.2f} ({distance:.1f} m off)")
                continue
            moment = abs(t - seen.t)
            same_spot = moment <= SAME_MOMENT_S and \
                math.hypot(x - seen.x, y - seen.y) <= self.s.error_m + self.s.turn_m_s * moment
            # Two ids tracked at once that mostly stood within error_m of each other are one person
            # in two tracks, or two walking side by side: their colours must tell. Asked last, of
            # those near enough and alike: it compares two tracks' every request, and the cheap
            # tests leave few (issue 13: first, it held the lock 9 s a match on 40 tracks of 600).
            apart = None if same_spot else next(
                ((tid, r, d) for tid, r in tracked.items()
                 if r.t > mine_first + self.s.overlap_s and (d := self._apart(r, own)) > self.s.error_m), None)
            if apart is not None:
                tid, r, d = apart
                self.passed.append(f"{person}: tracked elsewhere meanwhile (id {tid} {d:.1f} m "
                                   f"off, {r.t - mine_first:.1f} s after this one began)")
                continue  # tracked elsewhere while this target was: someone else
            # the likeliest of several: alike, near where he would be, and lately known
            score = h / self.s.limit + distance / reach + abs(elapsed) / self.s.window_s
            if best is None or score < best_score:
                best, best_score = Match(person, seen, distance, h), score
        return best

    @staticmethod
    def _apart(a: Requested, b: Requested | None) -> float:
        """How far apart two ids were while both were tracked (m): the median over ``a``'s
        requests of the distance to where ``b``'s put him at that instant — one instant swings
        with the perceiver's errors (live, the two ids of a man and the woman beside him came
        1.9 m apart at their last requests, median 1.4 m, and were taken for
        two people, the man captured under both ids 2.3 s apart). Without a common instant:
        at the earlier of their last requests' times, the other carried to it at its velocity;
        inf without ``b``."""
        if b is None:
            return math.inf
        if a.path.n and b.path.n:
            lo, hi = b.span()
            times = a.path.times
            i, k = np.searchsorted(times, lo, "left"), np.searchsorted(times, hi, "right")
            if k > i:
                bx, by, near = b.at(times[i:k])
                s = a.path.states[i:k]
                gaps = np.hypot(s[:, 0] - bx, s[:, 1] - by)[near]
                if gaps.size:
                    return float(np.median(gaps))
        t = min(a.t, b.t)
        ax, ay = a.x + a.vx * (t - a.t), a.y + a.vy * (t - a.t)
        bx, by = b.x + b.vx * (t - b.t), b.y + b.vy * (t - b.t)
        return math.hypot(ax - bx, ay - by)

    def _expire(self, now: float) -> None:
        self._expired_at = now
        keep = self.s.window_s + self.s.overlap_s
        self.requests = {tid: r for tid, r in self.requests.items() if now - r.t <= keep}
        for r in self.requests.values():
            r.path.keep_from(now, keep)
        gone = [p for p, seen in self.latest.items()
                if now - seen.t > keep and not any(self.person_of.get(tid) == p for tid in self.requests)]
        for person in gone:
            del self.latest[person]
        self.seen_at = {tid: t for tid, t in self.seen_at.items() if now - t <= keep}
        self.judged &= self.seen_at.keys()
        self.said_by = {tid: c for tid, c in self.said_by.items() if tid in self.seen_at}
        if gone:
            dropped = set(gone)
            self.person_of = {t: p for t, p in self.person_of.items() if p not in dropped}


@dataclass(slots=True)
class Followed:
    """A camera the gate follows: the cell its heartbeats last came from, the perceiver it
    listens to, and when it was last heard (local-clock s)."""

    cell: tuple[int, int]
    perceiver: int
    heard: float


class Following:
    """Whom the gate listens to (DESIGN.md §5; the link's 3×3 cells, thesis §3.1): the cameras
    whose heartbeats come from the 3×3 cells around this camera's cell, and the perceivers
    they and this camera listen to — a person captured by a neighbour was tracked by the
    neighbour's perceiver, and only its requests say that he was tracked elsewhere while this
    camera's target was (two people, not one).

    A camera's perceiver is the one nearest its center of movement among ``perceivers``
    (:attr:`acn_mw.camera.CameraCore.perceiver_id`'s rule, with this camera's list: the
    perceivers near it, which hold those of the cameras around it), or its own id without
    any. After a center move (ENRA, mobility; :meth:`place`) only the cameras whose last
    heartbeat came from the new 3×3 cells are kept, a heartbeat from beyond them (one still
    queued on an old cell's subscription) follows no one, and a camera not heard for
    ``ttl_s`` (its heartbeats now come from elsewhere, or it is gone) is dropped.

    Sans-IO: the driver declares and undeclares the subscriptions :meth:`cameras` and
    :meth:`perceivers` name."""

    def __init__(self, camera_id: int, perceivers: Sequence[PerceiverRef], cell_size_m: float, ttl_s: float):
        self.camera_id = camera_id
        self.perceiver_refs = list(perceivers)
        self.cell_size_m = cell_size_m
        self.ttl_s = ttl_s
        self.cell: tuple[int, int] | None = None
        self.perceiver: int | None = None
        self.followed: dict[int, Followed] = {}

    def perceiver_of(self, camera: int, center: tuple[float, float]) -> int:
        """The perceiver a camera whose center of movement is ``center`` listens to."""
        if not self.perceiver_refs:
            return camera
        cx, cy = center
        return min(self.perceiver_refs,
                   key=lambda p: ((p.position[0] - cx) ** 2 + (p.position[1] - cy) ** 2, p.id)).id

    def near(self, cell: tuple[int, int]) -> bool:
        """Whether ``cell`` is one of the 3×3 around this camera's."""
        return self.cell is not None and abs(cell[0] - self.cell[0]) <= 1 and abs(cell[1] - self.cell[1]) <= 1

    def place(self, cell: tuple[int, int], perceiver: int) -> None:
        """This camera's (new) cell and perceiver: the cameras heard beyond its 3×3 cells are dropped."""
        self.cell, self.perceiver = cell, perceiver
        self.followed = {c: f for c, f in self.followed.items() if self.near(f.cell)}

    def heartbeat(self, now: float, camera: int, center: tuple[float, float]) -> None:
        """Camera ``camera``'s heartbeat, its center of movement ``center`` (m)."""
        cell = keys.cell_of(center[0], center[1], self.cell_size_m)
        if camera == self.camera_id or not self.near(cell):
            return
        self.followed[camera] = Followed(cell, self.perceiver_of(camera, center), now)

    def expire(self, now: float) -> None:
        self.followed = {c: f for c, f in self.followed.items() if now - f.heard <= self.ttl_s}

    def cameras(self) -> set[int]:
        return set(self.followed)

    def perceivers(self) -> set[int]:
        """This camera's perceiver and those of the cameras it follows."""
        own = set() if self.perceiver is None else {self.perceiver}
        return own | {f.perceiver for f in self.followed.values()}
