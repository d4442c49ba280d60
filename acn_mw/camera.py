"""The camera core: one camera's layers 1–3 wired together, with one input door (DESIGN.md §3).

It is the composition root that both drivers run — the daemon (:mod:`acn_mw.node`) over
Zenoh, the actuator socket and the host's clock, and the discrete-event simulator
(:mod:`acn_mw.sim.simulation`) over its virtual network and plant — the very same object,
driven the same way, as aioquic's ``QuicConnection``::

    core.start(now)
    core.receive(now, channel, sender, data)    # bytes heard on a channel (DESIGN.md §5)
    core.neighbour_left(now, node_id)           # a liveliness token withdrawn (another camera's)
    core.link_lost(now)                         # this camera's own token withdrawn: the router lost
    core.resumed(now)                           # the process was stopped whole and continued
    core.drive_state(now, x, y, vx, vy, orientation_deg)
    core.arrived(now, move_id)                  # the drive reached the pose of MoveTo(move_id)
    core.capture_result(now, target_id, success)
    core.frame(now, image)                      # a camera frame exposed at local time now
    core.handle_timer(now)                      # when now >= core.get_timer()
    for action in core.drain_actions(now): execute(action)
    core.has_actions()                          # whether a drain may give any (the simulator asks it first)

``now`` is always local-clock seconds (DESIGN.md §6). Layer 1 lives here: received bytes are
decoded (:data:`~acn_mw.layer1_comm.channels.DECODERS`; bad bytes are counted per channel and
logged once per sender, never raised); a heartbeat or ENRA update whose payload names another
sender than its key is dropped and counted; messages from a known neighbour beyond the
transmission range are dropped and counted (§5); heartbeats fill the neighbourhood cache
(Alg. 1); outgoing heartbeats, TIMs and ENRA updates go through the transport manager's
message bag and come out as :class:`~acn_mw.layer1_comm.channels.Transmit` (bytes for a
channel). Layer 3 is the :class:`~acn_mw.layer3_coordination.reconfiguration.ReconfigurationManager`.

Beyond the thesis, for a network that loses cameras (issue 14): a camera that has gone — its
liveliness token withdrawn, or its time to live over — is *gone*, and the targets it had
scheduled are released at once (:meth:`DRofACN.camera_gone`, takeover); a camera that hears a
neighbour claim its own target and lose the tie says so again (:meth:`DRofACN.reassert`); and a
camera that finds itself *back* after a gap in ``now`` long enough for its neighbours to have
given it up gives up the task it held and lets its neighbours' times to live start again,
since it could not hear them meanwhile. Its neighbours give a camera up on what they observe:
its silence beyond their time to live (:func:`away_after`), or its liveliness token withdrawn by
the router when its session fell silent for a lease — which only a stop of the whole process
(Zenoh's threads too) causes, not a stall of its Python loop while Zenoh keeps the link. A gap
longer than :func:`stopped_after` is therefore given up for only with evidence that the router
may have closed the session: the process was stopped and continued (:meth:`CameraCore.resumed`,
SIGCONT) or the session lost the router just after the gap (:meth:`CameraCore.link_lost`). A
camera TIM not newer than the last one from its sender about that target — a replay, or one
overtaken on the way — is dropped and counted ``stale``; one this camera made earlier and sends
later goes out as of its target cache's newest state (:mod:`~acn_mw.layer1_comm.freshness`).

Actions out: ``Transmit``, and from layer 3 ``MoveTo``, ``Stop``, ``Capture``, ``CaptureDone``,
``ListenSync``, ``AdjustClock``, ``SetClockRate``; from here ``CenterMoved`` (listen where the
center of movement now is), ``NeighbourFound`` and ``NeighbourLost`` (for the driver's log).

Sans-IO: no clock, no sockets, no randomness.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm.channels import (
    CENTER_OF_MOVEMENT,
    DECODERS,
    HEARTBEAT,
    SYNC,
    TARGET_REQUEST,
    TIM_CAMERA,
    SHARED_MEMO,
    DecodeMemo,
    Transmit,
    channel_of,
)
from acn_mw.layer1_comm.freshness import Freshness, later
from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache, Neighbour
from acn_mw.layer1_comm.transport import TransportManager, earliest
from acn_mw.layer1_comm.wire import TIM, DecodeError, EncodeError, Heartbeat, timestamp_ms, to_cdeg
from acn_mw.layer3_coordination.actions import Action, CaptureDone, Send, SendSync
from acn_mw.layer3_coordination.reconfiguration import ReconfigurationManager
from acn_mw.layer3_coordination.states import State
from acn_mw.logs import CameraLog, camera_log


@dataclass(frozen=True, slots=True)
class CenterMoved:
    """ENRA moved the center of movement (Alg. 7 l. 34): listen where the camera now is."""

    x: float
    y: float


@dataclass(frozen=True, slots=True)
class NeighbourFound:
    """A camera was heard within transmission range for the first time (or again)."""

    node_id: int


@dataclass(frozen=True, slots=True)
class NeighbourLost:
    """A neighbour is gone: its liveliness token was withdrawn (``left``) or its TTL ran out."""

    node_id: int
    why: str


def away_after(cfg: NodeConfig) -> float:
    """The longest gap in ``now`` after which the neighbours cannot have given this camera up for
    its silence: its time to live less a heartbeat (Alg. 1; nothing was sent meanwhile)."""
    t = cfg.timers
    return t.ttl_s - t.heartbeat_s


def stopped_after(cfg: NodeConfig) -> float:
    """The longest stop of the whole process after which the router cannot have closed its
    session: three quarters of the Zenoh lease less a scheduling period — the last keep-alive (4
    a lease) went up to a quarter lease before the stop (measured: ``benchmarks/bench_lease.py``).
    A stall of the Python loop alone does not count: Zenoh's own threads keep the lease."""
    return 0.75 * cfg.zenoh.lease_s - cfg.timers.scheduler_s


class CameraCore:
    def __init__(self, cfg: NodeConfig, log: CameraLog | None = None, memo: DecodeMemo | None = None):
        """``memo``: where decoded messages are remembered — the process's own by default; the
        simulator's cameras share one of its size (:class:`~acn_mw.layer1_comm.channels.DecodeMemo`)."""
        self.cfg = cfg
        memo = SHARED_MEMO if memo is None else memo
        self._decode = memo.decode
        self._remembered = {channel: memo.remembered(channel) for channel in DECODERS}
        """Each channel's table of the memo, or None (issue 17: a remembered message costs no call)."""
        self.node_id = cfg.id
        self.log = log or camera_log("acn.camera", cfg.id)
        self.transmission_range = cfg.network_reach.transmission_range_m
        self.neighbours = NeighborhoodCache(cfg.timers.ttl_s)
        self.transport = TransportManager(cfg.timers.heartbeat_s, cfg.timers.bag_flush_s,
                                          cfg.timers.ttl_s / 2, self._heartbeat)
        self.layer3 = ReconfigurationManager(cfg, self.neighbours, self.log)
        self._mapping = self.layer3.drofacn.mapping
        self.x, self.y = cfg.actuation.center
        self.orientation_deg = 0.0
        self.received: Counter[str] = Counter()
        self.decode_errors: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        """Messages decoded but not used, by reason: out_of_range, sender_mismatch, disabled, unsendable, stale."""
        self.dropped_by_channel: Counter[tuple[str, str]] = Counter()
        """The same, by (channel, reason)."""
        self.captures: Counter[str] = Counter()
        """Finished observations (``CaptureDone``) by outcome: confirmed (a successful capture) or failed."""
        self._logged_bad: set[tuple[str, int | None]] = set()
        self.gone: set[int] = set()
        """Cameras that left or timed out and have not been heard from since."""
        self.takeover: Counter[str] = Counter()
        """Beyond the thesis: released (targets freed when their camera went), came_back (tasks
        given up after a gap), long_gaps (gaps longer than :func:`stopped_after`)."""
        self._away_after = away_after(cfg)
        self._stopped_after = stopped_after(cfg)
        self._doubtful_gap: tuple[float, float] | None = None
        """(gap, end) of the last gap longer than a stop the router outlasts, while not known
        whether the process was stopped whole (Zenoh too) or only its loop stalled."""
        self._last_now: float | None = None
        self._message_id = 0
        self._expire_at: float | None = None
        self._out: list[Action] = []
        self.freshness = Freshness(cfg.timers.observed_memory_s)
        """Beyond the thesis: a camera TIM not newer than the last from its sender about its target is stale."""

    # --- what the drivers read ---------------------------------------------------------

    @property
    def state(self) -> State:
        return self.layer3.state

    @property
    def center(self) -> tuple[float, float]:
        return self.layer3.center

    @property
    def clock_task(self):
        """The clock task (ACFSync), or None for a camera without frames."""
        return self.layer3.clock_task

    @property
    def perceiver_id(self) -> int:
        """The perceiver this camera listens to: the one nearest its center of movement (§3.2)."""
        if not self.cfg.perceivers:
            return self.node_id
        cx, cy = self.center
        return min(self.cfg.perceivers,
                   key=lambda p: ((p.position[0] - cx) ** 2 + (p.position[1] - cy) ** 2, p.id)).id

    def stats(self) -> dict:
        """Counters of layer 1's input, for the node's ``--stats`` and the simulator; what layer 3
        did (captures, scheduler runs) and holds (targets, neighbours), for the node's metrics;
        ``takeover``: targets released because their camera went, returns after a gap (and the
        gaps longer than a stop the router outlasts), the
        targets each other camera holds by this camera's cache (``claims``), and the cameras known
        gone."""
        by_channel: dict[str, dict[str, int]] = {}
        for (channel, reason), n in self.dropped_by_channel.items():
            by_channel.setdefault(channel, {})[reason] = n
        claims = {str(k): n for k, n in sorted(self.layer3.drofacn.claims().items())}
        return {"received": dict(self.received), "decode_errors": dict(self.decode_errors),
                "dropped": dict(self.dropped), "dropped_by_channel": by_channel,
                "captures": {"confirmed": self.captures["confirmed"], "failed": self.captures["failed"]},
                "scheduler_runs": self.layer3.drofacn.scheduler_runs,
                "targets_known": len(self.layer3.drofacn.cache.records),
                "neighbours": len(self.neighbours.neighbours()),
                "takeover": {"released": self.takeover["released"], "came_back": self.takeover["came_back"],
                             "long_gaps": self.takeover["long_gaps"], "claims": claims, "gone": sorted(self.gone)}}

    # --- timers and actions ------------------------------------------------------------

    def start(self, now: float) -> None:
        self._last_now = now
        self.layer3.start(now)
        self.transport.start(now)
        self._expire_at = now + self.cfg.timers.heartbeat_s  # Alg. 1 l. 17 runs with the heartbeat

    def get_timer(self) -> float | None:
        return earliest(self._expire_at, self.layer3.get_timer(), self.transport.get_timer())

    def handle_timer(self, now: float) -> None:
        self._catch_up(now)
        if self._expire_at is not None and now >= self._expire_at:
            known = {n.node_id: n for n in self.neighbours.neighbours()}
            gone = self.neighbours.expire(now)
            self._out.extend(NeighbourLost(node_id, "ttl") for node_id in gone)
            for node_id in gone:
                self._camera_gone(now, node_id, known[node_id])
            if gone:
                self.layer3.neighbourhood_changed(now)
            self._expire_at = now + self.cfg.timers.heartbeat_s
        center = self.layer3.handle_timer(now)
        if center is not None:
            self._center_moved(now, center)
        self.transport.handle_timer(now)

    def has_actions(self) -> bool:
        """Whether :meth:`drain_actions` may return any: a driver that has executed a batch asks
        this before draining again (issue 17: most inputs leave nothing to do)."""
        return bool(self._out) or self.layer3.has_actions() or self.transport.has_ready()

    def drain_actions(self, now: float) -> list[Action]:
        """Everything the cores want done as of ``now``; messages pass through the bag."""
        for action in self.layer3.drain_actions():
            if isinstance(action, Send):
                message = action.message
                if type(message) is TIM:
                    message = self.freshness.stamp(now, self._as_of_newest(message))
                self.transport.queue(now, message)
            elif isinstance(action, SendSync):
                self._transmit(SYNC, action.message)
            else:
                if isinstance(action, CaptureDone):
                    self.captures["confirmed" if action.success else "failed"] += 1
                self._out.append(action)
        for message in self.transport.drain():
            self._transmit(channel_of(message), message)
        out, self._out = self._out, []
        return out

    # --- inputs ------------------------------------------------------------------------

    def receive(self, now: float, channel: str, sender: int | None, data: bytes) -> None:
        """Bytes heard on ``channel`` (hb, tim, com, tr, sync) from ``sender`` (the id in the key:
        a camera, or the perceiver for ``tr``)."""
        try:
            table = self._remembered[channel]
        except (KeyError, TypeError):
            raise ValueError(f"channel {channel!r} is not one of {', '.join(DECODERS)}") from None
        last = self._last_now
        if last is not None and now > last:  # _catch_up's own test, inline: a batch of requests shares its now
            self._catch_up(now)
        self.received[channel] += 1
        message = table.get(data) if table is not None and type(data) is bytes else None
        if message is None:
            try:
                message = self._decode(channel, data)
            except DecodeError as exc:
                self.decode_errors[channel] += 1
                if (channel, sender) not in self._logged_bad:
                    self._logged_bad.add((channel, sender))
                    self.log.warning("dropping a bad %s message from %s: %s (further ones from it are counted only)",
                                     channel, sender, exc)
                return
        if channel == TARGET_REQUEST:
            self.layer3.target_information(now, message, from_perceiver=True)
        elif sender == self.node_id:
            return  # our own broadcast
        elif channel == HEARTBEAT:
            self._heartbeat_heard(now, sender, message)
        elif channel == TIM_CAMERA:
            if sender is not None and not self.freshness.fresh(now, sender, message):
                self._drop(channel, "stale")  # a replay, or overtaken by a newer TIM on the way
            elif self._sender_in_range(sender):
                self.neighbours.touch(now, sender)
                self.layer3.target_information(now, message, from_perceiver=False)
                self.layer3.drofacn.reassert(now, message)
        elif channel == CENTER_OF_MOVEMENT:
            if self.layer3.enra is None:
                self._drop(channel, "disabled")  # ENRA is off in this network: nobody moves
            elif self._sender_is(sender, message.sender_id, channel):
                self.neighbours.on_center_of_movement(now, message)
        elif channel == SYNC:
            if self.clock_task is None:
                self._drop(channel, "disabled")
            elif self._sender_is(sender, message.sender_id, channel):
                self.layer3.sync_message(now, message)

    def neighbour_left(self, now: float, node_id: int) -> None:
        """A camera's liveliness token was withdrawn: forget it at once, and release what it held
        (whether or not it was heard as a neighbour yet)."""
        self._catch_up(now)
        if node_id == self.node_id:
            return
        neighbour = self.neighbours.get(node_id)
        if self.neighbours.remove(node_id):
            self._out.append(NeighbourLost(node_id, "left"))
            self.layer3.neighbourhood_changed(now)
        self._camera_gone(now, node_id, neighbour)

    def resumed(self, now: float) -> None:
        """The process was stopped whole and continued (SIGCONT; the simulator's thaw): the last
        long gap silenced Zenoh too, so the router may have withdrawn this camera's token."""
        self._catch_up(now)
        self._gap_seen(now, "stopped")

    def link_lost(self, now: float) -> None:
        """This camera's session lost the router (its own token withdrawn): after a long gap, the
        router closed it for silence and the neighbours heard the token go. Alone it is a router
        restart or a broken link, which the neighbours do not take for a departure."""
        self._catch_up(now)
        self._gap_seen(now, "its link lost")

    def drive_state(self, now: float, x: float, y: float, vx: float, vy: float, orientation_deg: float) -> None:
        """The drive's latest state: where the camera is, how it moves, where it looks."""
        self._catch_up(now)
        self.x, self.y, self.orientation_deg = x, y, orientation_deg
        self.layer3.pose(now, x, y, vx, vy, orientation_deg)

    def arrived(self, now: float, move_id: int) -> None:
        self._catch_up(now)
        self.layer3.arrived(now, move_id)

    def capture_result(self, now: float, target_id: int, success: bool) -> None:
        self._catch_up(now)
        self.layer3.capture_result(now, target_id, success)

    def frame(self, now: float, image) -> None:
        self._catch_up(now)
        self.layer3.frame(now, image)

    # --- cameras that go and come back (beyond the thesis) -----------------------------------

    def _camera_gone(self, now: float, node_id: int, neighbour: Neighbour | None = None) -> None:
        self.gone.add(node_id)
        freed = self.layer3.camera_gone(now, node_id, neighbour)
        if freed:
            self.takeover["released"] += freed
            self.log.info("camera %d is gone: released %d target(s) it had scheduled", node_id, freed)

    def _catch_up(self, now: float) -> None:
        """Notice a gap in ``now`` long enough for the neighbours to have given this camera up."""
        last = self._last_now
        if last is None or now <= last:
            return
        self._last_now = now
        gap = now - last
        if gap > self._stopped_after:
            self.takeover["long_gaps"] += 1  # each of them gave the task up before the evidence rule
        if gap > self._away_after:
            self._give_up(now, gap, "silent past the neighbours' time to live")
        elif gap > self._stopped_after:
            self._doubtful_gap = (gap, now)

    def _gap_seen(self, now: float, why: str) -> None:
        """Evidence that the last doubtful gap, if it ended within a lease, was seen by the router."""
        doubtful, self._doubtful_gap = self._doubtful_gap, None
        if doubtful is not None and now - doubtful[1] <= self.cfg.zenoh.lease_s:
            self._give_up(now, doubtful[0], why)

    def _give_up(self, now: float, gap: float, why: str) -> None:
        self._doubtful_gap = None
        self.takeover["came_back"] += 1
        self.log.warning("back after %.1f s without running (%s): giving up the current task; the neighbours' "
                         "time to live starts again", gap, why)
        for n in self.neighbours.neighbours():
            n.expires += gap  # they could not be heard meanwhile, which says nothing about them
        self.layer3.drofacn.came_back(now)

    def _as_of_newest(self, tim: TIM) -> TIM:
        """A TIM made earlier and sent now (a forward for a gone camera, a repeat) told from the
        target cache's newest state of its target, when that is later (issue 14: freshness)."""
        rec = self.layer3.drofacn.cache.get(tim.target_id)
        if rec is None or not later(rec.t_occ_ms, tim.t_occ_ms):
            return tim
        return rec.as_tim(tim.camera_id, bool(tim.observed), bool(tim.scheduled))

    # --- layer 1 -----------------------------------------------------------------------

    def _heartbeat_heard(self, now: float, sender: int | None, hb: Heartbeat) -> None:
        if not self._sender_is(sender, hb.sender_id, HEARTBEAT):
            return
        if hb.sender_id == self.node_id or not self._in_range(hb.com_x_mm / 1000.0, hb.com_y_mm / 1000.0):
            return
        if hb.sender_id in self.gone:
            self.gone.discard(hb.sender_id)
            self.layer3.drofacn.camera_back(hb.sender_id)
        if self.neighbours.on_heartbeat(now, hb):
            self._out.append(NeighbourFound(hb.sender_id))
            self.layer3.neighbourhood_changed(now)

    def _sender_is(self, sender: int | None, claimed: int, channel: str) -> bool:
        """The payload's sender id must be the key's (a camera speaks only for itself)."""
        if sender is None or claimed == sender:
            return True
        self._drop(channel, "sender_mismatch")
        if ("mismatch", sender) not in self._logged_bad:
            self._logged_bad.add(("mismatch", sender))
            self.log.warning("dropping a %s message on camera %d's key claiming to be from %d", channel, sender,
                             claimed)
        return False

    def _drop(self, channel: str, reason: str) -> None:
        self.dropped[reason] += 1
        self.dropped_by_channel[channel, reason] += 1

    def _in_range(self, x: float, y: float) -> bool:
        cx, cy = self._mapping.center  # self.center without two properties: every message asks it
        return math.hypot(x - cx, y - cy) <= self.transmission_range

    def _sender_in_range(self, sender_id: int) -> bool:
        """DESIGN.md §5: drop messages from senders known to be beyond transmission range."""
        n = self.neighbours.get(sender_id)
        if n is None or self._in_range(n.com_x, n.com_y):
            return True
        self._drop(TIM_CAMERA, "out_of_range")
        return False

    def _transmit(self, channel: str, message) -> None:
        try:
            self._out.append(Transmit(channel, message.encode()))
        except EncodeError as exc:
            self._drop(channel, "unsendable")
            self.log.warning("%s message not sent: %s", channel, exc)

    def _center_moved(self, now: float, center: tuple[float, float]) -> None:
        """Alg. 7 l. 34–35: the new center of movement, told to the neighbours at once."""
        self._out.append(CenterMoved(*center))
        self.transport.queue(now, CenterOfMovementUpdate(
            sender_id=self.node_id, timestamp_ms=timestamp_ms(now),
            com_x_mm=round(center[0] * 1000), com_y_mm=round(center[1] * 1000),
            actuation_radius_mm=round(self.cfg.actuation.actuation_radius_m * 1000)))

    def _heartbeat(self, now: float) -> Heartbeat:
        """Alg. 1 l. 16: the 40-byte heartbeat with the camera's current pose and range."""
        self._message_id = (self._message_id + 1) & 0xFFFFFFFF
        return Heartbeat(
            sender_id=self.node_id, message_id=self._message_id, timestamp_ms=timestamp_ms(now),
            x_mm=round(self.x * 1000), y_mm=round(self.y * 1000), z_mm=0,
            orientation_cdeg=to_cdeg(self.orientation_deg),
            span_cdeg=round(self.cfg.camera.span_angle_deg * 100),
            actuation_radius_mm=round(self.cfg.actuation.actuation_radius_m * 1000),
            com_x_mm=round(self._mapping.center[0] * 1000), com_y_mm=round(self._mapping.center[1] * 1000),
        )
