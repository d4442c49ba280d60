"""The Reconfiguration Manager (thesis §4.2.5): one camera's layer-1 to layer-3 cores together.

It owns the neighborhood cache and the transport manager (layer 1), DRofACN and ENRA
(layer 3, running the mapping engine and pose manager of layer 2) and — for a camera with
frames — the clock's resynchronisation task
(:class:`~acn_mw.layer3_coordination.clock_sync.ClockSyncManager`, ACFSync); it routes every
input to the cores that need it, merges their timers and collects their actions. DRofACN
runs throughout, whatever the clock task does (§4.2.5's two system goals). The daemon and the
discrete-event simulator drive this very object the same way:

    manager.start(now)
    manager.handle_…(now, …)            # messages, drive events, capture results, frames
    manager.handle_timer(now)           # when now >= manager.get_timer()
    for action in manager.drain_actions(now): execute(action)

A camera whose ``[frames] source`` is ``none`` (every camera of the simulator) has no clock
task: ``clock_sync`` is None and costs nothing.

Sans-IO: no clock, no sockets, no randomness.
"""

from __future__ import annotations

import math

from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache
from acn_mw.layer1_comm.transport import TransportManager
from acn_mw.layer1_comm.wire import TIM, Heartbeat, timestamp_ms, to_cdeg
from acn_mw.layer3_coordination.actions import Action, CenterMoved, Send
from acn_mw.layer3_coordination.clock_sync import ClockSyncManager
from acn_mw.layer3_coordination.drofacn import DRofACN
from acn_mw.layer3_coordination.enra import Enra
from acn_mw.layer3_coordination.states import State


class ReconfigurationManager:
    def __init__(self, cfg: NodeConfig):
        self.cfg = cfg
        self.node_id = cfg.id
        self.transmission_range = cfg.network_reach.transmission_range_m
        self.neighbours = NeighborhoodCache(cfg.timers.ttl_s)
        self.drofacn = DRofACN(cfg)
        self.enra = Enra(cfg) if cfg.enra.enabled else None
        self.transport = TransportManager(cfg.timers.heartbeat_s, cfg.timers.bag_flush_s,
                                          cfg.timers.ttl_s / 2, self._heartbeat)
        self._message_id = 0
        self._expire_at: float | None = None
        self._actions: list[Action] = []
        self.dropped_out_of_range = 0
        self.clock_sync = ClockSyncManager(cfg.id, cfg.acfsync) \
            if cfg.acfsync.enabled and cfg.frames.source != "none" else None
        self._timed = [c for c in (self.drofacn, self.transport, self.enra, self.clock_sync) if c is not None]

    # --- state the drivers read --------------------------------------------------------

    @property
    def state(self) -> State:
        return self.drofacn.state

    @property
    def center(self) -> tuple[float, float]:
        return self.drofacn.mapping.center

    @property
    def perceiver_id(self) -> int:
        """The perceiver this camera listens to: the one nearest its center of movement (§3.2)."""
        if not self.cfg.perceivers:
            return self.node_id
        cx, cy = self.center
        return min(self.cfg.perceivers,
                   key=lambda p: ((p.position[0] - cx) ** 2 + (p.position[1] - cy) ** 2, p.id)).id

    # --- driver interface ------------------------------------------------------------

    def start(self, now: float) -> None:
        self.drofacn.start(now)
        self.transport.start(now)
        if self.enra is not None:
            self.enra.start(now)
        if self.clock_sync is not None:
            self.clock_sync.start(now)
        self._expire_at = now + self.cfg.timers.heartbeat_s  # Alg. 1 l. 17 runs with the heartbeat

    def get_timer(self) -> float | None:
        best = self._expire_at
        for core in self._timed:
            t = core.get_timer()
            if t is not None and (best is None or t < best):
                best = t
        return best

    def handle_timer(self, now: float) -> None:
        if self._expire_at is not None and now >= self._expire_at:
            if self.neighbours.expire(now):
                self._neighbourhood_changed(now)
            self._expire_at = now + self.cfg.timers.heartbeat_s
        if self.clock_sync is not None:
            self.clock_sync.handle_timer(now)
        if self.enra is not None:
            center = self.enra.handle_timer(now)
            if center is not None:
                self._move_center(now, center)
        self.drofacn.handle_timer(now)
        self.transport.handle_timer(now)

    def drain_actions(self, now: float) -> list[Action]:
        """Everything the cores want done as of ``now``; messages pass through the bag."""
        for action in self.drofacn.drain_actions():
            if isinstance(action, Send):
                self.transport.queue(now, action.message)
            else:
                self._actions.append(action)
        self._actions.extend(Send(m) for m in self.transport.drain())
        if self.clock_sync is not None:
            self._actions.extend(self.clock_sync.drain_actions())
        out, self._actions = self._actions, []
        return out

    # --- inputs ------------------------------------------------------------------------

    def handle_heartbeat(self, now: float, hb: Heartbeat) -> None:
        if hb.sender_id == self.node_id or not self._in_range(hb.com_x_mm / 1000.0, hb.com_y_mm / 1000.0):
            return
        if self.neighbours.on_heartbeat(now, hb):
            self._neighbourhood_changed(now)

    def handle_tim(self, now: float, tim: TIM, sender_id: int | None) -> None:
        """A TIM from a perceiver (``sender_id`` None) or from camera ``sender_id``."""
        if sender_id is not None:
            if sender_id == self.node_id or not self._sender_in_range(sender_id):
                return
            self.neighbours.touch(now, sender_id)
        rec = self.drofacn.handle_tim(now, tim, from_perceiver=sender_id is None)
        if self.enra is not None and rec is not None:
            x, y = tim.x_mm / 1000.0, tim.y_mm / 1000.0
            self.enra.observe(x, y, self._in_neighbour_range(x, y))  # Alg. 7 l. 9–20

    def handle_requests(self, now: float, target_ids, x_mm, y_mm, t_occ_ms: int) -> None:
        """Many perceiver requests of one sampling instant, as sequences of their fields.

        The same as ``handle_tim(now, tim, None)`` for each, without building the TIMs.
        """
        drofacn, enra = self.drofacn, self.enra
        for tid, x, y in zip(target_ids, x_mm, y_mm):
            rec = drofacn.handle_request(now, tid, x, y, t_occ_ms)
            if enra is not None and rec is not None:
                enra.observe(x / 1000.0, y / 1000.0, self._in_neighbour_range(x / 1000.0, y / 1000.0))

    def handle_com(self, now: float, msg: CenterOfMovementUpdate) -> None:
        if msg.sender_id != self.node_id:
            self.neighbours.on_center_of_movement(now, msg)

    def handle_neighbour_left(self, now: float, node_id: int) -> None:
        """The neighbour's liveliness token was withdrawn: forget it at once."""
        if self.neighbours.remove(node_id):
            self._neighbourhood_changed(now)

    def handle_pose(self, now: float, x: float, y: float, vx: float, vy: float, orientation_deg: float) -> None:
        self.drofacn.handle_pose(now, x, y, vx, vy, orientation_deg)

    def handle_arrived(self, now: float) -> None:
        self.drofacn.handle_arrived(now)

    def handle_capture_result(self, now: float, target_id: int, success: bool) -> None:
        self.drofacn.handle_capture_result(now, target_id, success)

    def handle_frame(self, now: float, frame) -> None:
        """A camera frame (ndarray) exposed at local-clock ``now``: ACFSync's input (§5.3).

        While DRofACN drives the camera (MOVING) the frame counts as Moving: no events."""
        if self.clock_sync is not None:
            self.clock_sync.handle_frame(now, frame, self.drofacn.state is State.MOVING)

    def handle_sync(self, now: float, data: bytes, sender_id: int | None) -> None:
        """Bytes heard on a view neighbour's ``acn/<net>/sync/<id>`` (Alg. 10–11)."""
        if self.clock_sync is not None:
            self.clock_sync.handle_sync(now, data, sender_id)

    # --- internals ---------------------------------------------------------------------

    def _neighbourhood_changed(self, now: float) -> None:
        if self.clock_sync is not None:
            self.clock_sync.set_neighbours_in_range(now, {n.node_id for n in self.neighbours.neighbours()})

    def _in_range(self, x: float, y: float) -> bool:
        cx, cy = self.center
        return math.hypot(x - cx, y - cy) <= self.transmission_range

    def _sender_in_range(self, sender_id: int) -> bool:
        """DESIGN.md §5: drop messages from senders known to be beyond transmission range."""
        n = self.neighbours.get(sender_id)
        if n is None or self._in_range(n.com_x, n.com_y):
            return True
        self.dropped_out_of_range += 1
        return False

    def _in_neighbour_range(self, x: float, y: float) -> bool:
        return any(math.hypot(x - n.com_x, y - n.com_y) <= n.actuation_radius_m for n in self.neighbours.neighbours())

    def _move_center(self, now: float, center: tuple[float, float]) -> None:
        self.drofacn.set_center(center)
        self._actions.append(CenterMoved(*center))
        self.transport.queue(now, CenterOfMovementUpdate(
            sender_id=self.node_id, timestamp_ms=timestamp_ms(now),
            com_x_mm=round(center[0] * 1000), com_y_mm=round(center[1] * 1000),
            actuation_radius_mm=round(self.cfg.actuation.actuation_radius_m * 1000)))

    def _heartbeat(self, now: float) -> Heartbeat:
        """Alg. 1 l. 16: the 40-byte heartbeat with the camera's current pose and range."""
        self._message_id = (self._message_id + 1) & 0xFFFFFFFF
        d = self.drofacn
        return Heartbeat(
            sender_id=self.node_id, message_id=self._message_id, timestamp_ms=timestamp_ms(now),
            x_mm=round(d.x * 1000), y_mm=round(d.y * 1000), z_mm=0,
            orientation_cdeg=to_cdeg(d.orientation_deg),
            span_cdeg=round(self.cfg.camera.span_angle_deg * 100),
            actuation_radius_mm=round(self.cfg.actuation.actuation_radius_m * 1000),
            com_x_mm=round(self.center[0] * 1000), com_y_mm=round(self.center[1] * 1000),
        )
