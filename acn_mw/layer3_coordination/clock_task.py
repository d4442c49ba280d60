"""The clock task of the Reconfiguration Manager (thesis §4.2.5, §3.1.3, §5.3): ACFSync as recovery.

The Reconfiguration Manager's first system goal is to keep the camera's clock synchronised
(§4.2.5): every δ/ρ (40 ms / 10 ppm = 4,000 s) a resynchronisation, **mode 1** (the optical
beacon, §5.3.3) when a beacon is in view, else **mode 2** (the cooperative saliency
correlation, §5.3.4, Alg. 10–11) with a view neighbour. :class:`ClockTask` is that task,
sans-IO; its life is the table of :mod:`~acn_mw.layer3_coordination.clock_states`, and it runs
the ACFSync cores:

- :class:`~acn_mw.layer3_coordination.acfsync.cooperative.saliency.SaliencyMeter` — every frame:
  the saliency value and the camera's state, Moving or Listening (a Moving camera does not
  listen for events; DRofACN's MOVING, a movement the node commanded, counts as Moving too);
- :class:`~acn_mw.layer3_coordination.acfsync.cooperative.protocol.CooperativeSync` — the sync
  messages of Alg. 10–11, initiator and responder, and the offset both compute;
- :class:`~acn_mw.layer3_coordination.acfsync.beacon.receiver.BeaconReceiver` — fed the frames
  of a mode-1 attempt until it decodes a beacon frame.

**Is a beacon in view?** ``[acfsync] beacon_in_view`` says so (``true``/``false``) or, by
default (``auto``), the task finds out: a *beacon watch*, one more receiver, is fed every frame
while the camera is Listening (0.2–0.7 ms per CIF frame). A beacon frame it decodes — CRC- and
range-checked, so a scene without a beacon does not produce one — puts the beacon in view for
``beacon_lost_s``; a resynchronisation due then is a mode-1 one, and the fix just decoded sets
the clock at once (a mode-2 attempt that has sent nothing yet gives way to it). A failed mode-1
attempt, or ``beacon_lost_s`` without a decoded frame, puts it out of view: mode 2. With
``true``, a failed mode-1 attempt makes the next one mode 2 when there is a view neighbour
(``beacon_timeout_s``'s "falls back to mode 2"); the one after is mode 1 again.

**View neighbours** (Alg. 11's isNeighbor): ``[acfsync] view_neighbours`` when it lists ids,
otherwise every camera in the neighbourhood cache. A camera heard in range need not see what
this one sees; the correlation's certainty (``min_certainty``) then refuses the offset, the
attempt ends after its window and the next attempt, ``retry_s`` later, asks the next neighbour.
Failures (declined, no reply, low certainty) leave the cooperative core armed — it tries again
at the next salient event — until the attempt's window closes.

**Clock steps.** Every local-clock time stamp the task and its cores hold moves with each step
it asks for (:class:`AdjustClock`), so the driver only has to apply it to its clock before it
stamps the next frame. Beyond the thesis, the offsets of the last resynchronisations give the
drift (Eq. 5.5's rate, a robust fit) and a rate correction (:class:`SetClockRate`).
"""

from __future__ import annotations

import math

import numpy as np

from acn_mw.config.acfsync import AcfsyncSection
from acn_mw.layer1_comm.sync_messages import BROADCAST, SyncReply, SyncRequest
from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconFix, BeaconReceiver
from acn_mw.layer3_coordination.acfsync.cooperative.correlation import fit_drift
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import CooperativeSync
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import State as Exchange
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyMeter
from acn_mw.layer3_coordination.actions import AdjustClock, ListenSync, SendSync, SetClockRate, SyncOutcome
from acn_mw.layer3_coordination.clock_states import ClockEvent, ClockState, next_clock_state
from acn_mw.logs import CameraLog

ClockAction = SendSync | ListenSync | AdjustClock | SetClockRate
BEACON, COOPERATIVE = "beacon", "cooperative"


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class ClockTask:
    """One camera's resynchronisation task; call :meth:`start` first, then feed it."""

    def __init__(self, node_id: int, config: AcfsyncSection, log: CameraLog):
        self.node_id = node_id
        self.config = config
        self.log = log
        self.state = ClockState.SYNCED
        self.view_neighbours: frozenset[int] = frozenset()
        self._fixed_view = frozenset(config.view_neighbours) or None
        self._peers: list[int] = []
        self._next_peer = 0
        self.moving = True
        self.auto = config.beacon_in_view == "auto"
        self.beacon_in_view = config.beacon_in_view is True
        self._fallback = False  # beacon_in_view = true, but the last mode-1 attempt failed: mode 2 once
        self.receiver: BeaconReceiver | None = None
        """The receiver of a mode-1 attempt in progress (auto: the watch itself)."""
        self.watch: BeaconReceiver | None = BeaconReceiver(config.beacon, log=log) if self.auto else None
        """Auto mode: the receiver looking for a beacon in every Listening frame."""
        self.beacon_seen: float | None = None
        """Auto mode: local time of the last beacon frame the watch decoded."""
        self.deadline = 0.0
        """When the next resynchronisation is due (SYNCED)."""
        self.attempt_ends: float | None = None
        self.last_sync: float | None = None
        self.last_mode: str | None = None
        self._history: list[tuple[float, float]] = []  # (time, step) of the resynchronisations, for the drift
        self.frames = 0
        self.measurements: list[dict] = []
        """Every attempt's outcome, in order (for the node's stats)."""
        self.applied_s = 0.0
        """Sum of the steps asked for."""
        self.meter: SaliencyMeter | None = None
        self.coop: CooperativeSync | None = None
        self._out: list[ClockAction] = []

    @property
    def period_s(self) -> float:
        return self.config.resync_period_s

    # --- driver interface ------------------------------------------------------------------

    def start(self, now: float) -> None:
        c = self.config
        self.meter = SaliencyMeter(c, now, log=self.log)
        self.coop = CooperativeSync(self.node_id, c, self.meter.curve)
        self.coop.set_view_neighbours(set(self.view_neighbours))  # heard before the start
        self.deadline = now  # a fresh camera synchronises as soon as it can
        if self._fixed_view is not None:
            self._set_view(now, self._fixed_view)
        self._update(now)

    def get_timer(self) -> float | None:
        if self.coop is None:
            return None  # not started
        own = {ClockState.SYNCED: self.deadline, ClockState.DUE: None}.get(self.state, self.attempt_ends)
        times = [t for t in (self.coop.get_timer(), own) if t is not None]
        return min(times, default=None)

    def handle_timer(self, now: float) -> None:
        if self.coop is None:
            return
        self._cooperative(now, self.coop.handle_timer(now))
        self._update(now)

    def drain_actions(self) -> list[ClockAction]:
        out, self._out = self._out, []
        return out

    # --- inputs ----------------------------------------------------------------------------

    def handle_frame(self, now: float, frame: np.ndarray, commanded_moving: bool = False) -> None:
        """One camera frame exposed at local-clock ``now`` (Alg. 10 l. 6); ``commanded_moving``:
        the node drives the camera (DRofACN MOVING) — the thesis's accelerometer. Frames before
        :meth:`start` are dropped."""
        if self.meter is None:
            return
        if commanded_moving or not self.frames:
            self.meter.mark_moving(now)  # at the first frame: calm is counted from the frames on
        sample = self.meter.feed(frame, now)
        self.frames += 1
        moving = sample.state is MotionState.MOVING
        if moving != self.moving:
            self.moving = moving
            self.log.debug("ACFSync: %s", "Moving" if moving else "Listening")
            if self.auto and not moving:
                self._new_watch()  # what it saw while the view moved is of another view
            self._update(now)
        self.coop.reference = self.clock_is_reference(now)
        self._cooperative(now, self.coop.on_frame(now, sample))
        receiver = self.receiver or (self.watch if not moving else None)
        fixes = receiver.feed(now, frame) if receiver is not None else []
        if fixes and self.state is ClockState.BEACON:
            self._beacon_fix(now, fixes[-1])
        elif fixes:
            self._beacon_seen(now, fixes[-1])
        elif self.auto and self.beacon_in_view and now - self.beacon_seen > self.config.beacon_lost_s \
                and self.state is not ClockState.BEACON:
            self.log.info("ACFSync: no beacon frame decoded for %.0f s: beacon out of view",
                          self.config.beacon_lost_s)
            self.beacon_in_view = False
            self._update(now)

    def handle_sync(self, now: float, message: SyncRequest | SyncReply) -> None:
        """A message heard on a view neighbour's ``acn/<net>/sync/<id>`` (Alg. 10–11), decoded.

        A request that comes while this camera, Listening, waits for an event to send its own
        makes it answer instead: one exchange, whose two curves both cameras correlate. Messages
        before :meth:`start` are dropped."""
        if self.coop is None:
            return
        self.coop.reference = self.clock_is_reference(now)
        if isinstance(message, SyncRequest) and message.sender_id in self.view_neighbours \
                and message.receiver_id in (self.node_id, BROADCAST) and not self.moving \
                and self.coop.state in (Exchange.ARMED, Exchange.EVENT_PENDING):
            self.coop.disarm(now)
        before = self.coop.state
        self._cooperative(now, self.coop.on_message(now, message))
        self.log.debug("ACFSync: %s %d from %d heard in %s, now %s", message.kind, message.sequence,
                       message.sender_id, before.value, self.coop.state.value)

    def set_neighbours_in_range(self, now: float, ids: set[int]) -> None:
        """The neighbourhood cache changed: they are the view neighbours unless the config lists them."""
        if self._fixed_view is None:
            self._set_view(now, frozenset(ids))

    def clock_is_reference(self, now: float) -> bool:
        """Set by a beacon (mode 1) less than δ/ρ ago: within δ of the beacon's time, so in mode 2
        the neighbours adopt this clock (``CooperativeSync.reference``)."""
        return self.last_mode == BEACON and self.last_sync is not None and now - self.last_sync < self.period_s

    # --- the table ---------------------------------------------------------------------------

    def _fire(self, event: ClockEvent) -> None:
        self.state = next_clock_state(self.state, event)

    def _update(self, now: float) -> None:
        """Act on what is known at ``now``: end an attempt whose time is up, become due, start one."""
        if self.state in (ClockState.BEACON, ClockState.COOPERATIVE) and now >= self.attempt_ends:
            self._attempt_failed(now)
        if self.state is ClockState.SYNCED and now >= self.deadline:
            self._fire(ClockEvent.DEADLINE)
        if self.state is ClockState.DUE:
            self._start_attempt(now)

    def _start_attempt(self, now: float) -> None:
        c = self.config
        if self.beacon_in_view:
            self._fire(ClockEvent.START_BEACON)
            self.attempt_ends = now + c.beacon_timeout_s
            self.receiver = self.watch or BeaconReceiver(c.beacon, log=self.log)
            self.log.info("ACFSync: resynchronising by the beacon (mode 1)")
        elif self._peers and not self.moving:
            peer = self._peers[self._next_peer % len(self._peers)]
            self._fire(ClockEvent.START_COOPERATIVE)
            self.attempt_ends = now + self.attempt_window_s
            self.coop.arm(now, peer)
            self.log.info("ACFSync: resynchronising with camera %d (mode 2)", peer)

    def _attempt_failed(self, now: float) -> None:
        mode = self.state
        self._fire(ClockEvent.FAILED)
        self.attempt_ends = None
        self.deadline = now + self.config.retry_s
        if mode is ClockState.BEACON:
            self.receiver = None
            self.measurements.append(self._record(now, BEACON, None, "", False, math.nan, math.nan, 0.0,
                                                  "no beacon frame decoded"))
            self.log.info("ACFSync: no beacon frame decoded in %.0f s", self.config.beacon_timeout_s)
            if self.auto:
                self.beacon_in_view = False
            elif self._peers and self.config.beacon_in_view:
                self._fallback, self.beacon_in_view = True, False
        else:
            self._next_peer += 1
            self.coop.disarm(now)
            self.log.info("ACFSync: no synchronisation within %.0f s", self.attempt_window_s)
            self._end_fallback()

    @property
    def attempt_window_s(self) -> float:
        """A mode-2 attempt lasts long enough for an event to happen: the retry period, at least
        the reply's wait after a request's worth of frames."""
        c = self.config
        return max(c.retry_s, c.reply_timeout_s + 3 * c.horizon_frames * c.frame_period_s)

    def _synchronised(self, after: float, mode: str, step: float) -> None:
        """An attempt gave an offset; ``after`` is the clock's reading once stepped by ``step``."""
        self.receiver = None
        self.attempt_ends = None
        self.last_sync, self.last_mode = after, mode
        self.deadline = after + self.period_s
        self._history = (self._history + [(after, step)])[-self.config.drift_window:]
        self._rate_correction()

    def _end_fallback(self) -> None:
        if self._fallback:
            self._fallback, self.beacon_in_view = False, True

    # --- outcomes ----------------------------------------------------------------------------

    def _beacon_fix(self, now: float, fix: BeaconFix) -> None:
        self.receiver = None
        self.beacon_seen = now
        self._step(fix.offset_s)
        self._out.append(AdjustClock(fix.offset_s, BEACON, fix.offset_s))
        self.measurements.append(self._record(now, BEACON, None, "", True, fix.offset_s, math.nan, fix.offset_s, ""))
        self.log.info("ACFSync: beacon frame %s decoded: step %+.3f s", fix.hhmmss, fix.offset_s)
        self._fire(ClockEvent.FIX)
        self._synchronised(now + fix.offset_s, BEACON, fix.offset_s)

    def _beacon_seen(self, now: float, fix: BeaconFix) -> None:
        """Auto mode: the watch decoded a beacon frame; a resynchronisation due now uses it."""
        first = not self.beacon_in_view
        self.beacon_seen = now
        if not first:
            return
        self.log.info("ACFSync: beacon frame %s decoded: a beacon is in view", fix.hhmmss)
        if self.state is ClockState.COOPERATIVE and self.coop.state in (Exchange.ARMED, Exchange.EVENT_PENDING):
            self.log.info("ACFSync: the mode-2 attempt with camera %s gives way to the beacon", self.coop.peer)
            self.coop.disarm(now)
            self._fire(ClockEvent.GIVE_WAY)
            self.attempt_ends = None
        self.beacon_in_view = True
        self._update(now)
        if self.state is ClockState.BEACON:
            self._beacon_fix(now, fix)

    def _cooperative(self, now: float, actions) -> None:
        steps: dict[int, float] = {}
        for action in actions:
            if isinstance(action, SendSync):
                m = action.message
                self.log.debug("ACFSync: sending %s %d to %d%s", m.kind, m.sequence, m.receiver_id,
                               "" if m.kind == "request" else " (accepted)" if m.accepted else " (declined)")
                self._out.append(action)
            elif isinstance(action, AdjustClock):
                self._step(action.delta_s)
                steps[action.peer_id] = steps.get(action.peer_id, 0.0) + action.delta_s
                self._out.append(action)
            elif isinstance(action, SyncOutcome):
                self._outcome(now, action, steps.get(action.peer_id, 0.0))

    def _outcome(self, now: float, outcome: SyncOutcome, step: float) -> None:
        self.measurements.append(self._record(now, COOPERATIVE, outcome.peer_id, outcome.role, outcome.ok,
                                              outcome.offset_s, outcome.certainty, step, outcome.reason))
        if not outcome.ok:
            self.log.info("ACFSync: sync with camera %d as %s failed: %s", outcome.peer_id, outcome.role,
                          outcome.reason)
            return
        self.log.info("ACFSync: synchronised with camera %d as %s: offset %+.3f s (%+.2f frames), "
                      "certainty %.2f, step %+.3f s", outcome.peer_id, outcome.role, outcome.offset_s,
                      outcome.offset_s * self.config.fps, outcome.certainty, step)
        self._fire(ClockEvent.SYNCHRONISED)
        self._synchronised(now + step, COOPERATIVE, step)
        self._end_fallback()

    # --- internals ---------------------------------------------------------------------------

    def _set_view(self, now: float, ids: frozenset[int]) -> None:
        if ids == self.view_neighbours:
            return
        self.view_neighbours = ids
        self._peers = sorted(ids)
        self._out.append(ListenSync(ids))
        if self.coop is not None:  # else start() passes them on
            self.coop.set_view_neighbours(set(ids))
            self._update(now)

    def _step(self, delta_s: float) -> None:
        """Every local-clock time stamp held moves with the clock."""
        self.meter.on_clock_step(delta_s)
        self.coop.on_clock_step(delta_s)
        self.applied_s += delta_s
        self.deadline += delta_s
        if self.attempt_ends is not None:
            self.attempt_ends += delta_s
        if self.last_sync is not None:
            self.last_sync += delta_s
        self._history = [(t + delta_s, step) for t, step in self._history]
        if self.beacon_seen is not None:
            self.beacon_seen += delta_s
        # The receivers' σ(t) stamps are of the old time base.
        if self.receiver is not None and self.receiver is not self.watch:
            self.receiver = BeaconReceiver(self.config.beacon, log=self.log)
        if self.auto:
            self._new_watch()

    def _new_watch(self) -> None:
        following = self.receiver is not None and self.receiver is self.watch
        self.watch = BeaconReceiver(self.config.beacon, log=self.log)
        if following:
            self.receiver = self.watch

    def _rate_correction(self) -> None:
        """Eq. 5.5's rate from the steps applied: each step is the drift accumulated since the last."""
        if len(self._history) < 3:
            return
        times = np.array([t for t, _ in self._history])
        if times[-1] - times[0] < self.period_s / 2:
            return
        # Cumulative steps at each sync form θ(t) of a clock left free; its slope is the drift.
        cumulative = np.cumsum([step for _, step in self._history])
        fit = fit_drift(times, cumulative, inlier_floor=self.config.frame_period_s / 2)
        slope = fit.rate - 1.0  # steps add up to −drift·t
        if not math.isfinite(slope) or abs(slope) < 1e-7:
            return
        self._history = []
        self.log.info("ACFSync: drift %.2f ppm measured over the last resynchronisations", -slope * 1e6)
        self._out.append(SetClockRate(1.0 + slope, -slope * 1e6))

    def _record(self, now: float, mode: str, peer: int | None, role: str, ok: bool, offset_s: float,
                certainty: float, step_s: float, reason: str) -> dict:
        """One attempt for the stats JSON. ``offset_s`` is as measured (mode 2: θ, the responder's
        clock minus the initiator's, the same at both); ``peer_offset_s`` the peer's clock minus
        this camera's. Non-finite numbers (no offset; a single Ψ peak's certainty) are null."""
        peer_offset = offset_s if role == "initiator" else -offset_s if role == "responder" else math.nan
        return {"at": round(now, 3), "mode": mode, "peer": peer, "role": role, "ok": ok,
                "offset_s": _finite(offset_s), "peer_offset_s": _finite(peer_offset),
                "peer_offset_frames": _finite(peer_offset * self.config.fps),
                "certainty": _finite(certainty), "step_s": step_s, "reason": reason}

    def report(self) -> dict:
        """What the node's ``--stats`` JSON shows of the task."""
        return {"task": self.state.value, "frames": self.frames, "state": self.meter.state.value,
                "view_neighbours": sorted(self.view_neighbours), "measurements": list(self.measurements),
                "applied_s": self.applied_s, "beacon_in_view": self.beacon_in_view, "beacon_seen": self.beacon_seen,
                "last_sync": self.last_sync, "last_mode": self.last_mode}
