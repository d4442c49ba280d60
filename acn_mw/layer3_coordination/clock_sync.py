"""The clock part of the Reconfiguration Manager (thesis §4.2.5, §3.1.3, §5.3): ACFSync as a recovery task.

The Reconfiguration Manager's first system goal is to keep the camera's clock synchronised
(§4.2.5). A clock drifting by at most ρ = 10 ppm deviates by δ = 40 ms (one frame) after
δ/ρ = 4,000 s, so a resynchronisation is scheduled every δ/ρ as a recovery task (§3.1.3):
**mode 1** (the optical beacon, §5.3.3) when a beacon is in view, else **mode 2** (the
cooperative saliency correlation, §5.3.4, Alg. 10–11) with a neighbour sharing the view.
:class:`ClockSyncManager` is that task, sans-IO, built from the ACFSync cores:

- :class:`~acn_mw.layer3_coordination.acfsync.cooperative.saliency.SaliencyMeter` — every frame: the
  saliency value and the camera's state, Moving or Listening (a Moving camera does not listen
  for events; DRofACN's MOVING state, a movement the node commanded, counts as Moving too);
- :class:`~acn_mw.layer3_coordination.acfsync.cooperative.protocol.CooperativeSync` — the sync
  messages of Alg. 10–11, initiator and responder, and the offset both compute;
- :class:`~acn_mw.layer3_coordination.acfsync.resync.ResyncScheduler` — when and how;
- :class:`~acn_mw.layer3_coordination.acfsync.beacon.receiver.BeaconReceiver` — built for a
  mode-1 attempt and fed the frames until it decodes a beacon frame.

**Is a beacon in view?** ``[acfsync] beacon_in_view`` says so (``true``/``false``) or, by
default (``auto``), the task finds out: a *beacon watch*, one more receiver, is fed every
frame while the camera is Listening (0.2–0.7 ms per CIF frame; the saliency costs 3 ms). A
beacon frame it decodes — CRC- and range-checked, so a scene without a beacon does not
produce one — makes the beacon in view for ``beacon_lost_s``; a resynchronisation due then is
a mode-1 one, and the fix just decoded sets the clock at once — a mode-2 attempt that has
sent nothing yet gives way to it. A failed mode-1 attempt, or ``beacon_lost_s`` without a
decoded frame, makes it out of view again: mode 2 with a neighbour.

Frames in (:meth:`ClockSyncManager.handle_frame`, stamped with the local clock at exposure),
sync messages in (:meth:`handle_sync`) and out (:class:`SendSync`), clock corrections out
(:class:`AdjustClock`, and beyond the thesis :class:`SetClockRate` once several
resynchronisations give the drift, Eq. 5.5). The cores' own time stamps (the saliency FIFO,
the reply deadline) are moved with every step this object asks for, so the driver only has
to apply it to its clock before it stamps the next frame.

**View neighbours** (Alg. 11's isNeighbor): ``[acfsync] view_neighbours`` when it lists ids,
otherwise every camera in the neighbourhood cache (heard within transmission range). A
camera heard in range need not see what this one sees; the correlation's certainty
(``min_certainty``) then refuses the offset, the attempt ends after ``retry_s`` and the
scheduler tries the next neighbour.

**Failures** (declined, no reply, low certainty) leave the cooperative core armed, as it is
built to be: it tries again at the next salient event. The scheduler's attempt window
(``retry_s``) bounds that; when it closes the core is disarmed and the next attempt, with the
next view neighbour, comes ``retry_s`` later. A failed mode-1 attempt (no beacon frame
decoded in ``beacon_timeout_s``) makes the next attempt a mode-2 one when there is a view
neighbour (``beacon_timeout_s``'s "falls back to mode 2"); the one after is mode 1 again.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from acn_mw.config.acfsync import AcfsyncSection
from acn_mw.layer1_comm.wire import DecodeError
from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconFix, BeaconReceiver
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import ClockStep, CooperativeSync, Send, SyncResult
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import State as CoopState
from acn_mw.layer3_coordination.acfsync.resync import (
    Mode,
    ResyncScheduler,
    SetRate,
    StartBeaconSync,
    StartCooperativeSync,
    StopSync,
)
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyMeter
from acn_mw.layer1_comm.sync_messages import BROADCAST, SyncRequest, decode_sync
from acn_mw.layer3_coordination.actions import AdjustClock, ListenSync, SendSync, SetClockRate

log = logging.getLogger(__name__)

ClockAction = SendSync | ListenSync | AdjustClock | SetClockRate


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class ClockSyncManager:
    """One camera's resynchronisation task; call :meth:`start` first, then feed it."""

    def __init__(self, node_id: int, config: AcfsyncSection):
        self.node_id = node_id
        self.config = config
        self.view_neighbours: frozenset[int] = frozenset()
        self._fixed_view = frozenset(config.view_neighbours) or None
        self.receiver: BeaconReceiver | None = None
        self.frames = 0
        self.measurements: list[dict] = []
        """Every attempt's outcome, in order (for the node's stats)."""
        self.applied_s = 0.0
        """Sum of the steps asked for."""
        self._moving = True
        self._waiting = False
        self._beacon_fallback = False
        self._auto = config.beacon_in_view == "auto"
        self.watch: BeaconReceiver | None = BeaconReceiver(config.beacon) if self._auto else None
        """Auto mode: the receiver looking for a beacon in every Listening frame."""
        self.beacon_seen: float | None = None
        """Auto mode: local time of the last beacon frame the watch decoded."""
        self._out: list[ClockAction] = []

    # --- driver interface ------------------------------------------------------------------

    def start(self, now: float) -> None:
        c = self.config
        self.meter = SaliencyMeter(c, now)
        self.coop = CooperativeSync(self.node_id, c, self.meter.curve)
        self.scheduler = ResyncScheduler(c, now, beacon_in_view=c.beacon_in_view is True)
        if self._fixed_view is not None:
            self._set_view(now, self._fixed_view)
        self._check_waiting(now)

    def get_timer(self) -> float | None:
        times = [self.coop.get_timer(), None if self._waiting else self.scheduler.get_timer()]
        return min((t for t in times if t is not None), default=None)

    def handle_timer(self, now: float) -> None:
        self._cooperative(now, self.coop.handle_timer(now))
        if not self._waiting and now >= self.scheduler.get_timer():
            self._schedule(now, self.scheduler.handle_timer(now))

    def drain_actions(self) -> list[ClockAction]:
        out, self._out = self._out, []
        return out

    # --- inputs ----------------------------------------------------------------------------

    def handle_frame(self, now: float, frame: np.ndarray, commanded_moving: bool = False) -> None:
        """One camera frame exposed at local-clock ``now`` (Alg. 10 l. 6); ``commanded_moving``:
        the node drives the camera (DRofACN MOVING) — the thesis's accelerometer."""
        if commanded_moving or not self.frames:
            self.meter.mark_moving(now)  # at the first frame: calm is counted from the frames on
        sample = self.meter.feed(frame, now)
        self.frames += 1
        moving = sample.state is MotionState.MOVING
        if moving != self._moving:
            self._moving = moving
            log.debug("ACFSync: %s", "Moving" if moving else "Listening")
            if self._auto and not moving:
                self._new_watch()  # what it saw while the view moved is of another view
            self._schedule(now, self.scheduler.set_moving(now, moving))
        self.coop.reference = self.scheduler.clock_is_reference(now)
        self._cooperative(now, self.coop.on_frame(now, sample))
        receiver = self.receiver or (self.watch if not moving else None)
        fixes = receiver.feed(now, frame) if receiver is not None else []
        if fixes and self.scheduler.mode is Mode.BEACON:
            self._beacon_fix(now, fixes[-1])
        elif fixes:
            self._beacon_seen(now, fixes[-1])
        elif self._auto and self.scheduler.beacon_in_view and now - self.beacon_seen > self.config.beacon_lost_s \
                and self.scheduler.mode is not Mode.BEACON:
            log.info("ACFSync: no beacon frame decoded for %.0f s: beacon out of view", self.config.beacon_lost_s)
            self._schedule(now, self.scheduler.set_beacon_in_view(now, False))

    def handle_sync(self, now: float, data: bytes, sender: int | None) -> None:
        """Bytes heard on a view neighbour's ``acn/<net>/sync/<id>`` (bad ones are counted, dropped).

        A request that comes while this camera, Listening, waits for an event to send its own
        makes it answer instead: one exchange, whose two curves both cameras correlate."""
        self.coop.reference = self.scheduler.clock_is_reference(now)
        try:
            message = decode_sync(data)
        except DecodeError:
            self._cooperative(now, self.coop.on_bytes(now, data, sender))  # counts and logs it
            return
        if isinstance(message, SyncRequest) and message.sender_id in self.view_neighbours \
                and message.receiver_id in (self.node_id, BROADCAST) and not self._moving \
                and self.coop.state in (CoopState.ARMED, CoopState.EVENT_PENDING):
            self.coop.disarm(now)
        state = self.coop.state
        self._cooperative(now, self.coop.on_message(now, message))
        log.debug("ACFSync: %s %d from %d heard in %s, now %s", message.kind, message.sequence, message.sender_id,
                  state.value, self.coop.state.value)

    def set_neighbours_in_range(self, now: float, ids: set[int]) -> None:
        """The neighbourhood cache changed: they are the view neighbours unless the config lists them."""
        if self._fixed_view is None:
            self._set_view(now, frozenset(ids))

    # --- internals -------------------------------------------------------------------------

    def _set_view(self, now: float, ids: frozenset[int]) -> None:
        if ids == self.view_neighbours:
            return
        self.view_neighbours = ids
        self.coop.set_view_neighbours(set(ids))
        self._out.append(ListenSync(ids))
        self._schedule(now, self.scheduler.set_view_neighbours(now, sorted(ids)))

    def _check_waiting(self, now: float) -> None:
        """The scheduler is due but has nothing to sync with, or the camera moves: its deadline
        is in the past and stays there until an input changes, so it is no timer until then."""
        self._waiting = self.scheduler.mode is None and self.scheduler.get_timer() <= now

    def _schedule(self, now: float, actions) -> None:
        for action in actions:
            if isinstance(action, StartBeaconSync):
                log.info("ACFSync: resynchronising by the beacon (mode 1)")
                self.receiver = self.watch or BeaconReceiver(self.config.beacon)
            elif isinstance(action, StartCooperativeSync):
                log.info("ACFSync: resynchronising with camera %d (mode 2)", action.peer)
                self.coop.arm(now, action.peer)
            elif isinstance(action, StopSync):
                self._stopped(now, action.mode)
            elif isinstance(action, SetRate):
                log.info("ACFSync: drift %.2f ppm measured over the last resynchronisations", action.drift_ppm)
                self._out.append(SetClockRate(action.factor, action.drift_ppm))
        self._check_waiting(now)

    def _stopped(self, now: float, mode: Mode) -> None:
        if mode is Mode.BEACON:
            self.receiver = None
            self.measurements.append(self._record(now, "beacon", None, "", False, math.nan, math.nan, 0.0,
                                                  "no beacon frame decoded"))
            log.info("ACFSync: no beacon frame decoded in %.0f s", self.config.beacon_timeout_s)
            if self._auto:
                self._schedule(now, self.scheduler.set_beacon_in_view(now, False))
            elif self.view_neighbours and self.config.beacon_in_view:
                self._beacon_fallback = True
                self._schedule(now, self.scheduler.set_beacon_in_view(now, False))
        else:
            self.coop.disarm(now)
            log.info("ACFSync: no synchronisation within %.0f s", self.config.retry_s)
            self._end_fallback(now)

    def _end_fallback(self, now: float) -> None:
        if self._beacon_fallback:
            self._beacon_fallback = False
            self._schedule(now, self.scheduler.set_beacon_in_view(now, True))

    def _step(self, delta_s: float) -> None:
        """Every local-clock time stamp held moves with the clock."""
        self.meter.on_clock_step(delta_s)
        self.coop.on_clock_step(delta_s)
        self.applied_s += delta_s
        self.scheduler.on_clock_step(delta_s)
        if self.beacon_seen is not None:
            self.beacon_seen += delta_s
        # The receivers' σ(t) stamps are of the old time base.
        if self.receiver is not None and self.receiver is not self.watch:
            self.receiver = BeaconReceiver(self.config.beacon)
        if self._auto:
            self._new_watch()

    def _new_watch(self) -> None:
        following = self.receiver is not None and self.receiver is self.watch
        self.watch = BeaconReceiver(self.config.beacon)
        if following:
            self.receiver = self.watch

    def _beacon_seen(self, now: float, fix: BeaconFix) -> None:
        """Auto mode: the watch decoded a beacon frame; a resynchronisation due now uses it."""
        first = not self.scheduler.beacon_in_view
        self.beacon_seen = now
        if not first:
            return
        log.info("ACFSync: beacon frame %s decoded: a beacon is in view", fix.hhmmss)
        if self.scheduler.mode is Mode.COOPERATIVE and self.coop.state in (CoopState.ARMED, CoopState.EVENT_PENDING):
            log.info("ACFSync: the mode-2 attempt with camera %s gives way to the beacon", self.coop.peer)
            self.coop.disarm(now)
            self.scheduler.cancel()
        self._schedule(now, self.scheduler.set_beacon_in_view(now, True))
        if self.scheduler.mode is Mode.BEACON:
            self._beacon_fix(now, fix)

    def _cooperative(self, now: float, actions) -> None:
        steps: dict[int, float] = {}
        for action in actions:
            if isinstance(action, Send):
                m = action.message
                log.debug("ACFSync: sending %s %d to %d%s", m.kind, m.sequence, m.receiver_id,
                          "" if m.kind == "request" else " (accepted)" if m.accepted else " (declined)")
                self._out.append(SendSync(m))
            elif isinstance(action, ClockStep):
                self._step(action.delta_s)
                steps[action.peer_id] = steps.get(action.peer_id, 0.0) + action.delta_s
                self._out.append(AdjustClock(action.delta_s, Mode.COOPERATIVE.value, action.offset_s, action.peer_id))
            elif isinstance(action, SyncResult):
                step = steps.get(action.peer_id, 0.0)
                self.measurements.append(self._record(now, Mode.COOPERATIVE.value, action.peer_id, action.role,
                                                      action.ok, action.offset_s, action.certainty, step,
                                                      action.reason))
                if action.ok:
                    log.info("ACFSync: synchronised with camera %d as %s: offset %+.3f s (%+.2f frames), "
                             "certainty %.2f, step %+.3f s", action.peer_id, action.role, action.offset_s,
                             action.offset_s * self.config.fps, action.certainty, step)
                    after = now + step  # the clock's reading now that it was stepped
                    self._schedule(after, self.scheduler.on_synchronised(after, Mode.COOPERATIVE, step))
                    self._end_fallback(after)
                else:
                    log.info("ACFSync: sync with camera %d as %s failed: %s", action.peer_id, action.role,
                             action.reason)

    def _beacon_fix(self, now: float, fix: BeaconFix) -> None:
        self.receiver = None
        self.beacon_seen = now
        self._step(fix.offset_s)
        self._out.append(AdjustClock(fix.offset_s, Mode.BEACON.value, fix.offset_s))
        self.measurements.append(self._record(now, Mode.BEACON.value, None, "", True, fix.offset_s, math.nan,
                                              fix.offset_s, ""))
        log.info("ACFSync: beacon frame %s decoded: step %+.3f s", fix.hhmmss, fix.offset_s)
        after = now + fix.offset_s
        self._schedule(after, self.scheduler.on_synchronised(after, Mode.BEACON, fix.offset_s))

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
        return {"frames": self.frames, "state": self.meter.state.value,
                "view_neighbours": sorted(self.view_neighbours), "measurements": list(self.measurements),
                "applied_s": self.applied_s, "bad_messages": self.coop.dropped,
                "beacon_in_view": self.scheduler.beacon_in_view, "beacon_seen": self.beacon_seen,
                "last_sync": self.scheduler.last_sync,
                "last_mode": self.scheduler.last_mode.value if self.scheduler.last_mode else None}
