"""DRofACN (thesis §5.2, Alg. 2–6) for one camera, sans-IO.

Inputs carry ``now`` (local-clock seconds): target information messages
(:meth:`DRofACN.handle_tim`, Alg. 2), the camera's pose from its drive, the drive's
``targetDestinationReached`` (Alg. 5 l. 5) for the motion it names (every :class:`MoveTo`
carries a ``move_id``; an arrival of an older motion is ignored), the capture's result, and timer expiries
(:meth:`DRofACN.handle_timer`: the scheduling process of Alg. 3 every 0.5 s and the end of
image processing of Alg. 6). Outputs are :mod:`~acn_mw.layer3_coordination.actions`, drained
by the driver, and the next deadline from :meth:`DRofACN.get_timer`.

Beyond the thesis, and each said where it happens: a camera that gives up a scheduled target
(rescheduling to a better one, a failed capture, a target gone from the cache) *releases* it
with a TIM ``scheduled = 0`` so its neighbours may take it; image processing reports success
only when the capture actually succeeded (the simulated plant judges it by ground truth, as a
face detector would), and a failed capture releases the target instead of marking it observed;
``drofacn.replan`` re-plans the current target's pose from its newest requests;
``drofacn.last_chance_s`` (throughput) puts first the targets whose predicted path meets no
neighbour's actuation range — their last chance (issue 12 item 3, measured in docs/results.md);
``drofacn.idle_pose`` has an idle camera wait at its center or on the path of the next target
to enter its actuation range, and ``drofacn.pickup_released`` has an idle camera take up a
target a neighbour released at once (both measured without gain; off in both profiles);
``drofacn.repeat_observed`` sends an observed TIM again on the next scheduling runs and
``drofacn.repeat_claim`` says a held target's claim again every ``repeat_claim_s`` — against
camera-to-camera loss, which otherwise makes a second camera capture a target whose one
"observed" or "scheduled" TIM it missed (issue 12; measured in docs/results.md);
``drofacn.pose_slack_s`` (throughput) plans a target faster than the camera for its best quality
within that many seconds of its earliest capture, and its Kalman track starts from its first
two requests (issue 12: fast targets, docs/experiments/drofacn/target-speed.md);
``drofacn.idle_pose = "lane"`` has an idle camera that could not reach fast targets crossing its
actuation range wait on the lane they keep taking (:meth:`DRofACN._note_missed_lanes`; issue 12:
the narrow-entry-band cliff, docs/results.md).
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np

from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm.messages import CaptureReport
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms, to_cdeg
from acn_mw.layer2_positioning.mapping_engine import MappingEngine
from acn_mw.layer2_positioning.pose_manager import FAST_SPEED_RATIO, PoseChoice, PoseManager, entry_pose
from acn_mw.layer2_positioning.quality import zoomed_reach2
from acn_mw.layer3_coordination.actions import Action, Capture, CaptureDone, MoveTo, Send, Stop
from acn_mw.layer3_coordination.states import Event, State, next_state
from acn_mw.layer3_coordination.takeover import Disc, Offer, crossing, holding_pose, rank
from acn_mw.layer3_coordination.target_cache import TargetCache, TargetRecord


RESCHEDULE_GAIN_S = 1.0
"""throughput: a camera on its way drops its target for another only if it captures that one this much sooner."""
MISS_MARGIN_M = 1e-6
"""What the scheduler's test of a path that misses the actuation range adds to its radius, m:
the pose manager's own test (numpy's unit heading) may differ from it in the last bits."""
KEEP_PROBABILITY = 0.5
"""kalman: the current target is kept while its re-planned pose still succeeds with this probability."""
LANE_MEMORY_S = 120.0
"""idle_pose = "lane": a missed fast target counts toward its lane for this long, s."""
LANE_MISSES = 3
"""idle_pose = "lane": an idle camera goes to a lane once this many missed fast targets took it."""
LANE_SHARE = 0.5
"""idle_pose = "lane": … and at least this share of the fast targets it missed in ``LANE_MEMORY_S``:
traffic that keeps to a lane, not paths spread over the whole side (there, 2×2 at 20 m/s, a lane of
two chance misses had the cameras drive to it and lose 0.104 → 0.086 of TAR, measured)."""
LANE_WIDTH_M = 2.0
"""idle_pose = "lane": two missed paths are one lane when their closest points to the center are this
close, m, and they run parallel (either way) within ``LANE_ANGLE_SIN``."""
LANE_ANGLE_SIN = math.sin(math.radians(15.0))
LANE_SWITCH_RATIO = 1.5
"""idle_pose = "lane": a camera keeps the lane it waits on while ``LANE_MISSES`` fast targets took it,
and moves to another only once that one has this many times its count (and ``LANE_MISSES`` more):
two lanes of like traffic otherwise had it drive from one to the other (31 idle drives in 300 s,
issue 12 review)."""


def _entry_s(to_cx: float, to_cy: float, vx: float, vy: float, r2: float) -> float:
    """Seconds until a target moving at (vx, vy), the center (to_cx, to_cy) from it, enters the
    disc of squared radius ``r2`` on its straight path: 0 inside it, −inf where its path misses it
    or it has left it behind (those are the pose manager's to judge)."""
    c = to_cx * to_cx + to_cy * to_cy - r2
    if c <= 0.0:
        return 0.0
    a, b = vx * vx + vy * vy, -2.0 * (to_cx * vx + to_cy * vy)
    disc = b * b - 4.0 * a * c
    if disc < 0.0 or b >= 0.0:
        return -math.inf
    return (-b - math.sqrt(disc)) / (2.0 * a)


def _closest_point(cx: float, cy: float, x: float, y: float, ux: float, uy: float) -> tuple[float, float]:
    """The point of the path through (x, y) heading (ux, uy) (a unit vector) closest to (cx, cy)."""
    along = (cx - x) * ux + (cy - y) * uy
    return x + ux * along, y + uy * along


class DRofACN:
    def __init__(self, cfg: NodeConfig, neighbours: NeighborhoodCache | None = None):
        self.camera_id = cfg.id
        self.coordinated = cfg.coordination == "drofacn"
        self.c1, self.c2, self.q_min = cfg.quality.c1, cfg.quality.c2, cfg.quality.q_min
        self.scheduler_s = cfg.timers.scheduler_s
        self.observation_s = cfg.timers.observation_s
        self.ends_at_verdict = cfg.timers.observation_ends_at_verdict
        self.settings = cfg.drofacn.settings()
        self.replan = self.settings.replan
        self.neighbours = neighbours
        self._goal_credit = 0.0  # throughput: the current goal's last-chance credit, s
        act = cfg.actuation
        sensing = max((p.sensing_radius_m for p in cfg.perceivers), default=2 * act.actuation_radius_m)
        settings = self.settings
        self.kalman = settings.prediction == "kalman"
        self.throughput = settings.value == "throughput"
        # A perceiver's error is uniform in a disc of radius h: h/2 per axis (the worst perceiver's).
        h = max((p.localization_error_m for p in cfg.perceivers), default=0.0)
        self.cache = TargetCache(cfg.timers.target_timeout_s, sensing, cfg.timers.target_max_silence_s,
                                 cfg.timers.observed_memory_s, disc=(tuple(act.center), act.actuation_radius_m),
                                 fit_requests=settings.velocity_requests, kalman=self.kalman,
                                 process_noise=settings.process_noise_m2_s3, measurement_std=h / 2,
                                 fast_speed=FAST_SPEED_RATIO * act.v_max_m_s if settings.pose_slack_s > 0 else math.inf)
        self.mapping = MappingEngine(act.center, act.actuation_radius_m, cfg.mapping.grid_step_m,
                                     act.v_max_m_s, act.acceleration_m_s2, mobile=act.kind == "mobile")
        self.poses = PoseManager(self.c1, self.c2, self.q_min, act.pan_rate_deg_s, cfg.camera.span_angle_deg,
                                 settings.value, settings.success_probability, settings.process_noise_m2_s3,
                                 settings.replan_horizon_s if settings.replan else math.inf, zoom=cfg.quality.zoom(),
                                 slack_s=settings.pose_slack_s if settings.value == "throughput" else 0.0)
        self.state = State.IDLE
        self.current: int | None = None  # tr_cur
        self.q_cur = 0.0
        self.goal: PoseChoice | None = None
        self.x, self.y = act.center
        self.vx = self.vy = 0.0
        self.orientation_deg = 0.0
        self._tick_at: float | None = None
        self._observation_ends: float | None = None
        self._capture_ok: bool | None = None
        self._move_id = 0  # of the last MoveTo
        self._waiting_at: tuple[float, float, float] | None = None  # an idle camera's pose (idle_pose)
        self._fast_speed = FAST_SPEED_RATIO * act.v_max_m_s
        self._missed: dict[int, tuple[float, float, float, float, float]] = {}
        """idle_pose = "lane": target → (first noted, a point of its path x, y, heading ux, uy), oldest first."""
        self._missed_changed = True
        self._lane: tuple[float, float, float, float] | None = None
        """idle_pose = "lane": the lane waited on — a point of it x, y and the heading ux, uy it is faced from."""
        self._lane_center: tuple[float, float] | None = None  # the center the lane was chosen for
        self._actions: list[Action] = []
        self.expire_every_s = cfg.timers.target_timeout_s / 2
        self._expire_due = 0.0
        self.scheduler_runs = 0
        """Runs of the scheduling process (Alg. 3), for the node's metrics."""
        self._offers: dict[int, Offer] = {}  # released targets this camera may claim (takeover)
        self._gone_discs: dict[int, Disc] = {}  # the actuation ranges of cameras gone
        self._forwards: list[tuple[float, int, int, int, TIM]] = []  # (when, seq, target, camera, TIM)
        self._forwarding: set[tuple[int, int]] = set()  # (target, gone camera) with a forward due
        self._forward_seq = itertools.count()
        self._repeats: list[list] = []  # [observed TIM, runs left, sent at] (repeat_observed)
        self._claim_said = -math.inf  # when the current claim was last said (repeat_claim)
        self.waiting = False
        """Takeover: the current target was claimed ahead of time; the camera waits at a waiting pose."""
        self.queued: int | None = None
        self._gone: set[int] = set()  # cameras gone and not heard since (takeover)
        self._releases: dict[int, tuple[int, float]] = {}  # target → (camera a release named, when)
        """Takeover: a released target claimed while busy, taken up once the current task is done."""

    # --- driver interface -----------------------------------------------------------

    def start(self, now: float) -> None:
        """Alg. 2 l. 3: arm the scheduling timer; the first run is one period from ``now``."""
        self._tick_at = now + self.scheduler_s

    def get_timer(self) -> float | None:
        tick, ends = self._tick_at, self._observation_ends
        if ends is None:
            return tick
        return ends if tick is None or ends < tick else tick

    def drain_actions(self) -> list[Action]:
        out, self._actions = self._actions, []
        return out

    def has_actions(self) -> bool:
        """Whether :meth:`drain_actions` would return any."""
        return bool(self._actions)

    def handle_pose(self, now: float, x: float, y: float, vx: float, vy: float, orientation_deg: float) -> None:
        """The drive's latest state: where the camera is, how it moves, where it looks."""
        self.x, self.y, self.vx, self.vy, self.orientation_deg = x, y, vx, vy, orientation_deg

    def handle_timer(self, now: float) -> None:
        if self._observation_ends is not None and now >= self._observation_ends:
            self._finish_observation(now)
        if self._tick_at is not None and now >= self._tick_at:
            self._scheduling_process(now)
            self.scheduler_runs += 1
            self._tick_at = now + self.scheduler_s  # Alg. 3 l. 27

    def handle_tim(self, now: float, tim: TIM, from_perceiver: bool) -> TargetRecord | None:
        """Alg. 2 l. 9–25: update the target cache; resolve a conflict over tr_cur."""
        if from_perceiver:
            if not (tim.observed and self.settings.observed_by_perceivers):
                return self.cache.on_request(now, tim)
            # The perceiver relays that a camera observed the target: as a neighbour's TIM would.
            self.cache.on_camera_tim(now, tim)
            if self.current == tim.target_id and tim.camera_id != self.camera_id:
                self._yield(now)
            return self.cache.on_request(now, tim)
        rec = self.cache.on_camera_tim(now, tim)
        self._released_for_gone(now, rec, tim)
        if (self.settings.pickup_released and not tim.scheduled and not tim.observed
                and tim.camera_id != self.camera_id and self.state is State.IDLE and self._tick_at is not None):
            self._tick_at = min(self._tick_at, now)  # a release: take the target up now if it is ours
        if tim.scheduled and not tim.observed:
            known = self.cache.observed_record(tim.target_id)
            if known is not None:
                # Beyond the thesis: the scheduler never heard the target was observed (the
                # observer is out of its range); tell it, and it yields (Alg. 2 l. 16).
                self._send(known.as_tim(known.camera_id, True, True))
        if self.current == tim.target_id and tim.camera_id != self.camera_id:
            if tim.observed:
                self._yield(now)  # someone else captured it: the task is obsolete
            elif tim.scheduled and min(self.camera_id, tim.camera_id) != self.camera_id:
                self._yield(now)  # Alg. 2 l. 17–21: the lower id wins
        return rec

    def handle_arrived(self, now: float, move_id: int) -> None:
        """Alg. 5 l. 5–7: at the pose of motion ``move_id`` — capture (Alg. 6 l. 2) and process
        for observation_s."""
        if self.state is not State.MOVING or move_id != self._move_id:
            return  # a late arrival of a motion already abandoned or replaced
        if self.waiting:
            return  # at the waiting pose of a takeover: the target has not come yet
        self.state = next_state(self.state, Event.ARRIVED)
        self._observation_ends = now + self.observation_s
        self._capture_ok = None
        rec = self.cache.get(self.current)
        if rec is None:
            self._actions.append(Capture(self.current, self.q_cur))
        else:
            self._actions.append(Capture(self.current, self.q_cur, rec.x, rec.y, rec.vx, rec.vy, rec.t))

    def handle_capture_result(self, now: float, target_id: int, success: bool) -> None:
        """What image processing finds (Alg. 6 l. 3): the plant's ground-truth judgement, or
        vision's verdict. With ``[timers] observation_ends_at_verdict`` the observation ends
        with it (Alg. 6 l. 4–9 at once, ``observation_s`` only its bound): a confirmed target
        is observed now, a failed one released now — the camera is free for the next target
        instead of waiting out the time, and a neighbour may try the released one at once."""
        if self.state is State.OBSERVATION and target_id == self.current:
            self._capture_ok = success
            if self.ends_at_verdict:
                self._finish_observation(now)

    def set_center(self, center: tuple[float, float]) -> None:
        """ENRA moved the center of movement."""
        self.mapping.set_center(center)
        self.cache.set_disc(self.mapping.center, self.mapping.actuation_radius)

    # --- beyond the thesis: cameras that go and come back (issue 14) -----------------------

    def camera_gone(self, now: float, camera_id: int, others: list[Disc] = (), gone: Disc | None = None) -> int:
        """Camera ``camera_id`` has gone (its liveliness token withdrawn, or its heartbeat's time
        to live over): the targets it had scheduled are free at once, and the scheduling process
        runs now. Each freed target is offered to this camera by its rank among the cameras it
        knows (``others``: the neighbours' actuation discs) that the target will reach
        (:mod:`~acn_mw.layer3_coordination.takeover`): the first claims it at once and waits for
        it, the next a scheduling period later if it is still free; Alg. 2 settles two that claim
        together. A freed target whose path misses this camera's disc but enters a neighbour's is
        told released (a TIM ``scheduled = 0`` naming the gone camera), since that neighbour may
        not know it yet; a camera that hears such a release for a camera it knows gone offers
        the target to itself the same way — also when that release came up to a scheduling period
        before this camera heard the camera go.

        It also forwards for the gone camera (``gone``: its actuation range) what Alg. 3 l. 4–6
        had it forward: every observed target this camera knows of whose predicted path is in or
        enters that range is told observed again when it is predicted to leave it — else the
        chain of forwarded "observed" TIMs breaks there and the camera after it captures the
        target again. Returns how many targets were set free."""
        if gone is not None:
            self._gone_discs[camera_id] = gone
            for rec in self.cache.known_observed():
                self._forward_for(now, rec, gone)
        self._gone.add(camera_id)
        freed = self.cache.release_camera(camera_id)
        others = [d for d in others if d.camera_id != camera_id]
        # A neighbour's release for it may have come before this camera heard it go.
        for tid, (named, at) in list(self._releases.items()):
            if now - at > self.scheduler_s:
                del self._releases[tid]
            elif named == camera_id:
                del self._releases[tid]
                rec = self.cache.get(tid)
                if rec is not None and not rec.scheduled and not rec.observed and tid not in self._offers:
                    self._offer(now, rec, others)
        for rec in freed:
            if not self._offer(now, rec, others) and any(crossing(rec, now, d) is not None for d in others):
                # Not on its path, but a neighbour is, which may not know the target: tell it.
                self._send(rec.as_tim(camera_id, False, False))
        if freed and self._tick_at is not None:
            self._tick_at = min(self._tick_at, now)
        return len(freed)

    def _offer(self, now: float, rec: TargetRecord, others: list[Disc]) -> bool:
        """Offer a freed target to this camera by its rank among ``others`` (takeover); whether
        its path enters this camera's disc at all."""
        place = rank(rec, now, self._disc(), others)
        if place is None:
            return False
        alone = all(crossing(rec, now, d) is None for d in others if d.camera_id != self.camera_id)
        self._offers[rec.target_id] = Offer(rec.target_id, now + place * self.scheduler_s, alone)
        if self._tick_at is not None:
            self._tick_at = min(self._tick_at, now)
        return True

    def _released_for_gone(self, now: float, rec: TargetRecord | None, tim: TIM) -> None:
        """A neighbour's release of a target for a camera this camera also knows is gone
        (:meth:`camera_gone`): the target is offered here as if this camera had freed it."""
        if rec is None or tim.scheduled or tim.observed:
            return
        if tim.camera_id not in self._gone:
            self._releases[rec.target_id] = (tim.camera_id, now)  # in case the camera is heard gone next
            return
        if rec.scheduled or rec.observed or rec.target_id in self._offers or self.neighbours is None:
            return
        others = [Disc(n.node_id, n.com_x, n.com_y, n.actuation_radius_m) for n in self.neighbours.neighbours()
                  if n.node_id != tim.camera_id]
        self._offer(now, rec, others)

    def observed_heard(self, now: float, target_id: int) -> None:
        """A TIM said ``target_id`` is observed: if its path is in or enters a gone camera's
        range, forward it for that camera (:meth:`camera_gone`)."""
        if self._gone_discs:
            rec = self.cache.observed_record(target_id)
            if rec is not None:
                for disc in self._gone_discs.values():
                    self._forward_for(now, rec, disc)

    def camera_back(self, camera_id: int) -> None:
        """A gone camera is heard again: it forwards for itself."""
        self._gone_discs.pop(camera_id, None)
        self._gone.discard(camera_id)

    def _forward_for(self, now: float, rec: TargetRecord, gone: Disc) -> None:
        """Tell ``rec`` observed when it is predicted to leave the gone camera's range ``gone``
        (one scheduling run before, as Alg. 3 l. 4 would have it told)."""
        key = (rec.target_id, gone.camera_id)
        if key in self._forwarding:
            return
        window = crossing(rec, now, gone)
        if window is not None and window[1] < math.inf:
            self._forwarding.add(key)
            heapq.heappush(self._forwards, (window[1] - self.scheduler_s, next(self._forward_seq), *key,
                                            rec.as_tim(rec.camera_id, True, True)))

    def came_back(self, now: float) -> None:
        """This camera was away (its process stopped, its host starved) long enough for the
        neighbours to have given its target to another camera: give the task up, with a release,
        rather than capture what someone else may hold."""
        if self.queued is not None:
            self._release(now, self.queued)
            self.queued = None
        if self.current is not None:
            self._abandon(now)

    def reassert(self, now: float, tim: TIM) -> None:
        """A neighbour scheduled the target this camera holds and loses the tie (Alg. 2 l. 17):
        say so again, in case it never heard this camera's claim (lost, or sent while it was
        away) — otherwise both would capture it."""
        if (tim.scheduled and not tim.observed and tim.target_id in (self.current, self.queued)
                and tim.camera_id != NO_CAMERA and tim.camera_id > self.camera_id):
            rec = self.cache.get(tim.target_id)
            if rec is not None:
                self._send(rec.as_tim(self.camera_id, False, True))

    def claims(self) -> dict[int, int]:
        """How many targets each other camera holds scheduled, as this camera's cache says."""
        out: dict[int, int] = {}
        for rec in self.cache.records.values():
            if rec.scheduled and not rec.observed and rec.camera_id not in (self.camera_id, NO_CAMERA):
                out[rec.camera_id] = out.get(rec.camera_id, 0) + 1
        return out

    # --- Alg. 3: the asynchronous scheduling process ----------------------------------

    def _scheduling_process(self, now: float) -> None:
        if now >= self._expire_due:
            self._expire_due = now + self.expire_every_s
            self._releases = {t: r for t, r in self._releases.items() if now - r[1] <= self.scheduler_s}
            held = tuple(t for t in (self.current if self.waiting else None, self.queued) if t is not None)
            for tid in self.cache.expire(now, self.mapping.center, held):
                if tid == self.current:
                    self._abandon(now)
                elif tid == self.queued:
                    self.queued = None
        # Alg. 3 l. 4–6: observed targets inside A_r now and outside at the next run are
        # forwarded to the neighbours and deleted.
        for rec in self.cache.leaving(now, now + self.scheduler_s):
            self._send_observed(now, rec.as_tim(rec.camera_id, True, True))
            self.cache.delete(now, rec.target_id)
        self._send_repeats(now)
        while self._forwards and self._forwards[0][0] <= now:
            _, _, tid, camera_id, tim = heapq.heappop(self._forwards)  # for a gone camera (camera_gone)
            self._forwarding.discard((tid, camera_id))
            self._send(tim)
        if self.state is not State.IDLE:
            self._queue_offered(now)
        elif self.queued is not None:
            self._start_queued(now)
        scheduling = self.state is not State.OBSERVATION
        if not scheduling:
            return
        if self.waiting:
            self._wait_for_current(now)
        elif self.replan and self.current is not None:
            self._replan_current(now)
        if not self._schedule_best(now) and self.state is State.IDLE and self.settings.idle_pose != "stay":
            self._wait(now)
        self._repeat_claim(now)

    def _schedule_best(self, now: float) -> bool:
        """Alg. 3 l. 7–25: schedule the best target, if one is better than the current; returns
        whether one was scheduled."""
        candidates: list[TargetRecord] = []
        records = self.cache.records
        if records:
            # Alg. 3 l. 9 compares exp(c1·d²) with q_cur, i.e. d² with ln(q_cur)/c1.
            d2_max = math.log(self.q_cur) / self.c1 if self.q_cur > 0 and not self.throughput else math.inf
            d2_max = zoomed_reach2(d2_max, self.poses.zoom)  # a zoom head reaches further
            cam_x, cam_y = self.x, self.y
            (cx, cy), reach = self.mapping.center, self.mapping.actuation_radius + MISS_MARGIN_M
            r2 = self.mapping.actuation_radius ** 2
            # throughput, busy: a target can replace the goal only if captured before ``late`` s from
            # now (its key, capture time less at most last_chance_s, must beat the goal's by
            # RESCHEDULE_GAIN_S), and it is captured inside A_r, so not before it enters A_r.
            late = math.inf
            if self.throughput and self.goal is not None:
                late = (self.goal.capture_time - self._goal_credit - RESCHEDULE_GAIN_S
                        + max(self.settings.last_chance_s, 0.0) - now + MISS_MARGIN_M)
            for rec in records.values():
                if rec.observed or rec.scheduled or not rec.has_velocity:
                    continue  # Alg. 3 l. 8: a scheduled target has q_i = 0
                dt = now - rec.t  # rec.position_at(now), inline: every record on every run
                x, y = rec.x + rec.vx * dt, rec.y + rec.vy * dt
                dx, dy = x - cam_x, y - cam_y
                if dx * dx + dy * dy < d2_max:
                    # A path that surely misses A_r, or has left it behind, has no pose (the pose
                    # manager's first test, with a margin): not asked for.
                    speed = math.hypot(rec.vx, rec.vy)
                    to_cx, to_cy = cx - x, cy - y
                    if speed == 0.0 or abs(rec.vx * to_cy - rec.vy * to_cx) > reach * speed or \
                            rec.vx * to_cx + rec.vy * to_cy < -reach * speed:
                        continue
                    if late < math.inf and _entry_s(to_cx, to_cy, rec.vx, rec.vy, r2) > late:
                        continue
                    candidates.append(rec)
        if not candidates:
            self._claim_offered(now)
            return False
        choices = self._evaluate(now, candidates)
        if self.settings.idle_pose == "lane" and self.state is State.IDLE and self.mapping.mobile and (
                len(choices) < len(candidates) or self._lane is not None):
            self._note_missed_lanes(now, candidates, choices)
        if not choices:
            self._claim_offered(now)
            return False
        if self.throughput:
            credit = self._last_chance_credit(now, [candidates[c.target_index] for c in choices])
            keys = [c.capture_time - k for c, k in zip(choices, credit)]
            i = min(range(len(choices)), key=lambda j: (keys[j], -choices[j].probability))
            best, best_key = choices[i], keys[i]
            better = self.goal is None or best_key < self.goal.capture_time - self._goal_credit - RESCHEDULE_GAIN_S
        else:
            best = max(choices, key=lambda c: (c.quality, -c.capture_time))
            better = best.quality > self.q_cur and best.quality > self.q_min
        rec = candidates[best.target_index]
        # Alg. 3 l. 21: the final check on the (up-to-date) target cache.
        if better and not rec.scheduled:
            self._schedule(now, rec, best)
            if self.throughput:
                self._goal_credit = best.capture_time - best_key
            return True
        self._claim_offered(now)
        return False

    def _last_chance_credit(self, now: float, records: list[TargetRecord]) -> list[float]:
        """``last_chance_s`` for each target whose predicted path (a ray from where it is now)
        meets no neighbour's actuation range — no camera after this one will see it — else 0."""
        bonus = self.settings.last_chance_s
        if bonus <= 0 or self.neighbours is None:
            return [0.0] * len(records)
        nx, ny, nr = self.neighbours.centers()
        if nx.size == 0:
            return [bonus] * len(records)
        tx, ty, tvx, tvy = self.cache.arrays(records, now)
        speed = np.maximum(np.hypot(tvx, tvy), 1e-9)[:, None]
        dx, dy = nx[None, :] - tx[:, None], ny[None, :] - ty[:, None]
        along = (dx * tvx[:, None] + dy * tvy[:, None]) / speed
        miss2 = dx * dx + dy * dy - along * along
        r2 = (nr * nr)[None, :]
        ahead = (miss2 <= r2) & (along + np.sqrt(np.maximum(r2 - miss2, 0.0)) > 0)
        return [0.0 if hit else bonus for hit in ahead.any(axis=1)]

    def _note_missed_lanes(self, now: float, candidates: list[TargetRecord], choices: list[PoseChoice]) -> None:
        """``idle_pose = "lane"``: remember the paths of the fast targets (faster than
        ``FAST_SPEED_RATIO`` times the camera's top speed) that cross the actuation range but have
        no pose from where the idle camera stands — and those on the lane it waits on, which it can
        reach there: they are that lane's traffic still — on paths further than the distance limit D
        from the center (a path near the center is near where the camera comes back to; on odd grids,
        where the bands run through the centers, waiting on it lost TAR: 5×5 at 12 m/s 0.740 → 0.702,
        measured). Such a target cannot be chased: in narrow entry bands (4×4, 2.5 m, 12 m/s)
        every path runs along the border of two actuation ranges, and
        from its center a camera needs 8.0 s to reach it while the target leaves A_r at most 4.1 s
        after its velocity is known (measured, issue 12) — so it waits where they keep passing.
        A target is stamped on its first note only."""
        self._prune_misses(now)
        chosen = {c.target_index for c in choices}
        (cx, cy), radius = self.mapping.center, self.mapping.actuation_radius
        for i, rec in enumerate(candidates):
            speed = math.hypot(rec.vx, rec.vy)
            if speed <= self._fast_speed or rec.target_id in self._missed:
                continue
            ux, uy = rec.vx / speed, rec.vy / speed
            x, y = rec.position_at(now)
            if i in chosen and (self._lane is None or not self._on_lane(self._lane, x, y, ux, uy)):
                continue
            px, py = _closest_point(cx, cy, x, y, ux, uy)
            if self.poses.distance_limit < math.hypot(px - cx, py - cy) < radius:
                self._missed[rec.target_id] = (now, px, py, ux, uy)
                self._missed_changed = True

    def _prune_misses(self, now: float) -> None:
        """Forget the misses older than ``LANE_MEMORY_S`` and those of targets a neighbour has
        observed or scheduled since (they are not lost)."""
        missed = self._missed
        while missed:
            tid, m = next(iter(missed.items()))
            if now - m[0] <= LANE_MEMORY_S:
                break
            del missed[tid]
            self._missed_changed = True
        for tid in list(missed):
            rec = self.cache.observed_record(tid) or self.cache.get(tid)
            if rec is not None and (rec.observed or rec.scheduled) and rec.camera_id != self.camera_id:
                del missed[tid]
                self._missed_changed = True

    def _on_lane(self, lane: tuple[float, float, float, float], x: float, y: float, ux: float, uy: float) -> bool:
        """Whether the path through (x, y) heading (ux, uy) is on ``lane``: its closest point to the
        lane's closest point to the center within ``LANE_WIDTH_M``, parallel within ``LANE_ANGLE_SIN``."""
        if abs(lane[2] * uy - lane[3] * ux) > LANE_ANGLE_SIN:
            return False
        qx, qy = _closest_point(*self.mapping.center, *lane)
        px, py = _closest_point(qx, qy, x, y, ux, uy)
        return math.hypot(px - qx, py - qy) <= LANE_WIDTH_M

    def _choose_lane(self) -> tuple[float, float, float, float] | None:
        """The lane to wait on: the one the most remembered fast targets took (ties: the one first
        noted last), if at least ``LANE_MISSES`` and ``LANE_SHARE`` of them did — but the lane already
        waited on while ``LANE_MISSES`` took it, unless the other has ``LANE_SWITCH_RATIO`` times as
        many. Paths are compared by their closest points to the current center (ENRA moves it)."""
        misses = np.array(list(self._missed.values())).reshape(-1, 5)
        n = len(misses)
        if n < LANE_MISSES:
            return None
        (cx, cy) = self.mapping.center
        when, x, y, ux, uy = misses.T
        along = (cx - x) * ux + (cy - y) * uy
        px, py = x + ux * along, y + uy * along
        same = (np.hypot(px[:, None] - px[None, :], py[:, None] - py[None, :]) <= LANE_WIDTH_M) & (
            np.abs(ux[:, None] * uy[None, :] - uy[:, None] * ux[None, :]) <= LANE_ANGLE_SIN)
        counts = same.sum(axis=1)
        best = int(np.lexsort((when, counts))[-1])
        if self._lane is not None:
            held = sum(self._on_lane(self._lane, *m[1:]) for m in misses)
            if held >= LANE_MISSES and (
                    counts[best] < max(LANE_SWITCH_RATIO * held, held + LANE_MISSES)
                    or self._on_lane(self._lane, *misses[best, 1:])):
                return self._lane
        if counts[best] < LANE_MISSES or counts[best] < LANE_SHARE * n:
            return None
        lane = same[best]
        return float(px[lane].mean()), float(py[lane].mean()), float(ux[best]), float(uy[best])

    def _lane_pose(self, now: float) -> tuple[float, float, float] | None:
        """The waiting pose on the lane (:meth:`_choose_lane`, chosen anew only when the misses or
        the center changed), if the camera is mobile and not within the distance limit D of it
        already: the lane's closest point to the center (inside A_r by half a grid step), facing the
        way the targets come in (kept while the lane is: a lane taken both ways does not turn it)."""
        if not self.mapping.mobile:
            return None
        self._prune_misses(now)
        if self._missed_changed or self._lane_center != self.mapping.center:
            self._lane = self._choose_lane()
            self._missed_changed, self._lane_center = False, self.mapping.center
        if self._lane is None:
            return None
        lx, ly, ux, uy = self._lane
        (cx, cy), radius = self.mapping.center, self.mapping.actuation_radius
        px, py = _closest_point(cx, cy, lx, ly, ux, uy)
        if abs((self.x - px) * uy - (self.y - py) * ux) <= self.poses.distance_limit:
            return None  # within reach of the lane already: stay
        off = math.hypot(px - cx, py - cy)
        inside = radius - self.mapping.step / 2
        if off >= radius:
            return None  # the center moved (ENRA): the lane no longer crosses A_r
        if off > inside:
            px, py = cx + (px - cx) * inside / off, cy + (py - cy) * inside / off
        return px, py, math.degrees(math.atan2(-uy, -ux))

    def _wait(self, now: float) -> None:
        """Beyond the thesis (``drofacn.idle_pose``): an idle camera waits where it will catch
        the next target soonest — on the path of the target that enters its actuation range
        first (``entry``), facing it, or at its center of movement (``center``, and ``entry``
        when no target is coming); or, ``lane``, where it is until fast targets it cannot reach
        keep to one lane, then on that lane (:meth:`_lane_pose`)."""
        pose = None
        if self.settings.idle_pose == "lane":
            pose = self._lane_pose(now)
            if pose is None:
                return  # no lane yet: stay, as the thesis
        elif self.settings.idle_pose == "entry":
            soonest = math.inf
            for rec in self.cache.records.values():
                if rec.observed or rec.scheduled or not rec.has_velocity:
                    continue
                x, y = rec.position_at(now)
                wait = entry_pose(self.mapping.center, self.mapping.actuation_radius, self.poses.distance_limit,
                                    x, y, rec.vx, rec.vy)
                if wait is not None and wait[3] < soonest:
                    soonest, pose = wait[3], wait[:3]
        if pose is None:
            pose = (*self.mapping.center, self.orientation_deg)
        if not self.mapping.mobile:
            pose = (*self.mapping.center, pose[2])
        here = self._waiting_at or (self.x, self.y, self.orientation_deg)
        if math.hypot(pose[0] - here[0], pose[1] - here[1]) <= self.mapping.step / 2 and abs(
                (pose[2] - here[2] + 180.0) % 360.0 - 180.0) < 10.0:
            return  # there, or on the way
        self._waiting_at = pose
        self._move_id = (self._move_id + 1) & 0xFFFFFFFF
        self._actions.append(MoveTo(self._move_id, *pose))

    def _evaluate(self, now: float, records: list[TargetRecord], p_min: float | None = None) -> list[PoseChoice]:
        """Alg. 3 l. 10–17 for many targets at once: the pose manager's heat map."""
        tx, ty, tvx, tvy, cov = self.cache.predicted(records, now, self.kalman)
        camera = (self.x, self.y, self.vx, self.vy, self.orientation_deg)
        return self.poses.best_poses(now, camera, self.mapping, tx, ty, tvx, tvy, cov, p_min)

    def _schedule(self, now: float, rec: TargetRecord, choice: PoseChoice) -> None:
        """Alg. 3 l. 22–25."""
        if self.current is not None:
            self._release(now, self.current)  # rescheduling to a strictly better target
        self.waiting = False
        self.state = next_state(self.state, Event.SCHEDULE)
        self._waiting_at = None
        self.current, self.q_cur, self.goal = rec.target_id, choice.quality, choice
        rec.scheduled, rec.camera_id = True, self.camera_id
        self._send(rec.as_tim(self.camera_id, False, True))
        self._claim_said = now
        self._move(choice)

    def _replan_current(self, now: float) -> None:
        rec = self.cache.get(self.current)
        keep = KEEP_PROBABILITY if self.kalman else None
        choices = self._evaluate(now, [rec], keep) if rec is not None and rec.has_velocity else []
        if not choices:
            self._abandon(now)
            return
        choice = choices[0]
        self.q_cur = choice.quality
        if self.goal is None or math.hypot(choice.x - self.goal.x, choice.y - self.goal.y) > self.mapping.step / 2:
            self.goal = choice
            self._move(choice)

    def _move(self, choice: PoseChoice) -> None:
        self._move_id = (self._move_id + 1) & 0xFFFFFFFF
        zoom = choice.zoom if self.poses.zoom is not None else None  # only a head that plans its zoom
        self._actions.append(MoveTo(self._move_id, choice.x, choice.y, choice.orientation_deg, zoom))

    # --- beyond the thesis: claiming a gone camera's target ahead of time (takeover) -------------

    def _disc(self) -> Disc:
        (cx, cy), radius = self.mapping.center, self.mapping.actuation_radius
        return Disc(self.camera_id, cx, cy, radius)

    def _claim_offered(self, now: float) -> None:
        """An IDLE camera claims the first released target offered to it whose turn has come
        and that nobody has claimed since; it drives to the target's waiting pose."""
        if not self._offers or self.state is not State.IDLE:
            return
        own = self._disc()
        camera = (self.x, self.y, self.vx, self.vy, self.orientation_deg)
        for tid, offer in sorted(self._offers.items(), key=lambda item: item[1].claim_at):
            rec = self.cache.get(tid)
            if rec is None or rec.observed or rec.scheduled or crossing(rec, now, own) is None:
                del self._offers[tid]
                continue
            if now < offer.claim_at:
                continue
            del self._offers[tid]
            self._schedule(now, rec, holding_pose(self.poses, self.mapping, rec, now, camera, own))
            self.waiting = True
            return

    def _busy_until(self) -> float | None:
        """When the current task's capture is predicted to be processed (local s); None when
        idle, or waiting for a target claimed ahead of time (its capture time is not known)."""
        if self.state is State.OBSERVATION:
            return self._observation_ends
        if self.state is State.MOVING and not self.waiting and self.goal is not None:
            return self.goal.capture_time + self.observation_s
        return None

    def _queue_offered(self, now: float) -> None:
        """A busy camera claims the first released target offered to it whose turn has come and
        that enters its disc only after the current task is done — or, when no other camera's
        disc is on its path, that is still inside it then; it takes it up when idle."""
        end = self._busy_until()
        if self.queued is not None or not self._offers or end is None:
            return
        own = self._disc()
        for tid, offer in sorted(self._offers.items(), key=lambda item: item[1].claim_at):
            rec = self.cache.get(tid)
            window = None if rec is None or rec.observed or rec.scheduled else crossing(rec, now, own)
            if window is None:
                del self._offers[tid]
                continue
            if now < offer.claim_at or (window[0] <= end and not (offer.alone and window[1] > end)):
                continue
            del self._offers[tid]
            rec.scheduled, rec.camera_id = True, self.camera_id
            self.queued = tid
            self._send(rec.as_tim(self.camera_id, False, True))
            return

    def _start_queued(self, now: float) -> None:
        """Idle again: drive to the queued target's waiting pose — unless another camera won it
        or it was observed meanwhile (dropped), or its path no longer enters the disc (released)."""
        tid, self.queued = self.queued, None
        rec = self.cache.get(tid)
        if rec is None or rec.observed or not rec.scheduled or rec.camera_id != self.camera_id:
            return
        own = self._disc()
        if crossing(rec, now, own) is None:
            self._release(now, tid)
            return
        camera = (self.x, self.y, self.vx, self.vy, self.orientation_deg)
        self._schedule(now, rec, holding_pose(self.poses, self.mapping, rec, now, camera, own))
        self.waiting = True

    def _wait_for_current(self, now: float) -> None:
        """At (or on the way to) a waiting pose: once a pose is found just in time (Alg. 3
        l. 10–17), go on as DRofACN does; a target whose path no longer enters the disc is released."""
        rec = self.cache.get(self.current)
        if rec is None or crossing(rec, now, self._disc()) is None:
            self._abandon(now)
            return
        choices = self._evaluate(now, [rec]) if rec.has_velocity else []
        if choices:
            self.waiting = False
            self.q_cur, self.goal = choices[0].quality, choices[0]
            self._move(choices[0])

    # --- Alg. 6: the end of OBSERVATION ---------------------------------------------------

    def _finish_observation(self, now: float) -> None:
        tid, ok = self.current, self._capture_ok is True
        self.state = next_state(self.state, Event.PROCESSED)
        rec = self.cache.get(tid)
        if rec is not None:
            if ok:  # Alg. 6 l. 6–9
                rec.observed = True
                self._send_observed(now, rec.as_tim(self.camera_id, True, True))
                self.cache.delete(now, tid)
            else:
                rec.scheduled, rec.camera_id = False, NO_CAMERA
                self._send(rec.as_tim(self.camera_id, False, False))
        goal = self.goal
        self._actions.append(CaptureDone(
            CaptureReport(camera_id=self.camera_id, target_id=tid, timestamp_ms=timestamp_ms(now),
                          x_mm=round(self.x * 1000), y_mm=round(self.y * 1000),
                          orientation_cdeg=to_cdeg(goal.orientation_deg if goal else self.orientation_deg),
                          expected_quality=min(max(self.q_cur, 0.0), 1.0)),
            ok))
        self._clear_task()

    # --- giving a task up ------------------------------------------------------------

    def _yield(self, now: float) -> None:
        """Alg. 2 l. 19–20: a neighbour wins (or the target is done): stop and replan."""
        self.state = next_state(self.state, Event.YIELD)
        self._actions.append(Stop())
        self._clear_task()

    def _abandon(self, now: float) -> None:
        """The current target cannot be had any more: release it and go IDLE."""
        self._release(now, self.current)
        self._yield(now)

    def _release(self, now: float, target_id: int) -> None:
        rec = self.cache.get(target_id)
        if rec is not None:
            rec.scheduled, rec.camera_id = False, NO_CAMERA
            self._send(rec.as_tim(self.camera_id, False, False))

    def _clear_task(self) -> None:
        self.current, self.q_cur, self.goal = None, 0.0, None
        self.waiting = False
        self._observation_ends, self._capture_ok = None, None

    def _send(self, tim: TIM) -> None:
        if self.coordinated:
            self._actions.append(Send(tim))

    # --- beyond the thesis: saying it again against camera-to-camera loss (issue 12) ---------

    def _send_observed(self, now: float, tim: TIM) -> None:
        """Send an observed TIM now and again on the next ``repeat_observed`` scheduling runs:
        with independent loss p a neighbour misses all 1 + n copies with probability p^(1+n)."""
        self._send(tim)
        if self.settings.repeat_observed > 0:
            self._repeats.append([tim, self.settings.repeat_observed, now])

    def _send_repeats(self, now: float) -> None:
        """The repeats due: one per entry on each scheduling run after the one it was sent in."""
        if not self._repeats:
            return
        for entry in self._repeats:
            if now > entry[2]:
                self._send(entry[0])
                entry[1] -= 1
        self._repeats = [entry for entry in self._repeats if entry[1] > 0]

    def _repeat_claim(self, now: float) -> None:
        """``repeat_claim``: say the claim on the target held again, ``repeat_claim_s`` after it
        was last said (never on the run that made it), so a neighbour that missed it does not
        schedule the target too, and one that scheduled it meanwhile settles the tie by Alg. 2
        l. 17."""
        if (not self.settings.repeat_claim or self.current is None or self.state is not State.MOVING
                or now <= self._claim_said or now - self._claim_said < self.settings.repeat_claim_s):
            return
        rec = self.cache.get(self.current)
        if rec is not None and rec.scheduled and rec.camera_id == self.camera_id:
            self._send(rec.as_tim(self.camera_id, False, True))
            self._claim_said = now
