"""The Reconfiguration Manager (thesis §4.2.5): layer 3 of one camera.

It pursues the camera's two system goals at once: acquiring targets (DRofACN, §5.2, which
runs throughout) and keeping the clock synchronised (ACFSync as a recovery task, §3.1.3,
§5.3 — for a camera with frames only); ENRA (§5.2.6) moves the center of movement toward
activity. It routes the inputs layer 1 has decoded to the cores that need them, merges their
timers and collects their actions:

- target information (a perceiver's request or a neighbour's TIM) → DRofACN's target cache,
  and ENRA's event matrix with the weight of Alg. 7 l. 15–20 (inside a neighbour's actuation
  range or not, from the neighbourhood cache of layer 1);
- the drive's pose, its arrivals, the capture results → DRofACN;
- frames and ACFSync messages → the clock task, which sees DRofACN's MOVING as Moving;
- every ``ttu`` ENRA's new center → DRofACN (mapping engine, target cache), and back to the
  camera core, which tells the neighbours (Alg. 7 l. 34–35).

Sans-IO: no clock, no sockets, no randomness; the camera core (:mod:`acn_mw.camera`) is its
only caller.
"""

from __future__ import annotations

import math

from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache, Neighbour
from acn_mw.layer1_comm.sync_messages import SyncReply, SyncRequest
from acn_mw.layer1_comm.transport import earliest
from acn_mw.layer1_comm.wire import TIM
from acn_mw.layer3_coordination.actions import Action
from acn_mw.layer3_coordination.drofacn import DRofACN
from acn_mw.layer3_coordination.enra import Enra
from acn_mw.layer3_coordination.states import State
from acn_mw.layer3_coordination.takeover import Disc
from acn_mw.logs import CameraLog


class ReconfigurationManager:
    def __init__(self, cfg: NodeConfig, neighbours: NeighborhoodCache, log: CameraLog):
        self.neighbours = neighbours
        self.drofacn = DRofACN(cfg, neighbours)
        self.enra = Enra(cfg) if cfg.enra.enabled else None
        self.clock_task = None
        if cfg.acfsync.enabled and cfg.frames.source != "none":
            # The sync stack (OpenCV among it) loads only for a camera with frames.
            from acn_mw.layer3_coordination.clock_task import ClockTask

            self.clock_task = ClockTask(cfg.id, cfg.acfsync, log.child("acn.acfsync"))
        self._timed = [c for c in (self.drofacn, self.enra, self.clock_task) if c is not None]
        self._timed_alone = self._timed == [self.drofacn]

    @property
    def state(self) -> State:
        return self.drofacn.state

    @property
    def center(self) -> tuple[float, float]:
        return self.drofacn.mapping.center

    # --- timers and actions ------------------------------------------------------------

    def start(self, now: float) -> None:
        for core in self._timed:
            core.start(now)

    def get_timer(self) -> float | None:
        if self._timed_alone:
            return self.drofacn.get_timer()  # asked after every input: no list for one core
        return earliest(*[core.get_timer() for core in self._timed])

    def handle_timer(self, now: float) -> tuple[float, float] | None:
        """Run what is due; returns ENRA's new center of movement when it moved (Alg. 7 l. 33)."""
        if self.clock_task is not None:
            self.clock_task.handle_timer(now)
        center = None
        if self.enra is not None and self.enra.get_timer() is not None and now >= self.enra.get_timer():
            center = self.enra.handle_timer(now, [(n.com_x, n.com_y) for n in self.neighbours.neighbours()])
        if center is not None:
            self.drofacn.set_center(center)
        self.drofacn.handle_timer(now)
        return center

    def drain_actions(self) -> list[Action]:
        actions = self.drofacn.drain_actions()
        if self.clock_task is not None:
            actions.extend(self.clock_task.drain_actions())
        return actions

    def has_actions(self) -> bool:
        """Whether :meth:`drain_actions` may return any (a clock task is always asked)."""
        return self.clock_task is not None or self.drofacn.has_actions()

    # --- inputs ------------------------------------------------------------------------

    def target_information(self, now: float, tim: TIM, from_perceiver: bool) -> None:
        """Alg. 2 l. 9–25 (DRofACN) and Alg. 7 l. 9–20 (ENRA) for one TIM."""
        rec = self.drofacn.handle_tim(now, tim, from_perceiver)
        if tim.observed:
            self.drofacn.observed_heard(now, tim.target_id)
        if self.enra is not None and (rec is not None or from_perceiver):
            x, y = tim.x_mm / 1000.0, tim.y_mm / 1000.0
            if from_perceiver:
                self.enra.traffic(x, y, tim.target_id)
            if rec is not None:
                self.enra.observe(x, y, self._in_neighbour_range(x, y))

    def pose(self, now: float, x: float, y: float, vx: float, vy: float, orientation_deg: float) -> None:
        self.drofacn.handle_pose(now, x, y, vx, vy, orientation_deg)

    def arrived(self, now: float, move_id: int) -> None:
        self.drofacn.handle_arrived(now, move_id)

    def capture_result(self, now: float, target_id: int, success: bool) -> None:
        self.drofacn.handle_capture_result(now, target_id, success)

    def frame(self, now: float, image) -> None:
        """A camera frame exposed at local-clock ``now``: ACFSync's input (§5.3). While DRofACN
        drives the camera (MOVING) the frame counts as Moving: no events."""
        if self.clock_task is not None:
            self.clock_task.handle_frame(now, image, self.drofacn.state is State.MOVING)

    def sync_message(self, now: float, message: SyncRequest | SyncReply) -> None:
        if self.clock_task is not None:
            self.clock_task.handle_sync(now, message)

    def camera_gone(self, now: float, camera_id: int, last_known: Neighbour | None = None) -> int:
        """A camera has gone: DRofACN releases its targets and offers them by the actuation
        ranges of the neighbours left, and forwards for it the observed targets in its range
        (``last_known``: its entry in the neighbourhood cache, if it was heard); takeover, issue
        14. Returns how many targets were released."""
        discs = [_disc(n) for n in self.neighbours.neighbours() if n.node_id != camera_id]
        return self.drofacn.camera_gone(now, camera_id, discs, None if last_known is None else _disc(last_known))

    def neighbourhood_changed(self, now: float) -> None:
        if self.clock_task is not None:
            self.clock_task.set_neighbours_in_range(now, {n.node_id for n in self.neighbours.neighbours()})

    def _in_neighbour_range(self, x: float, y: float) -> bool:
        return any(math.hypot(x - n.com_x, y - n.com_y) <= n.actuation_radius_m for n in self.neighbours.neighbours())


def _disc(n: Neighbour) -> Disc:
    return Disc(n.node_id, n.com_x, n.com_y, n.actuation_radius_m)
