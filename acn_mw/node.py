"""``acn-node --id N --config camN.toml``: one camera's daemon (thesis ch. 4, DESIGN.md §2).

The four layers on one asyncio loop:

- Layer 1: a Zenoh session (:class:`~acn_mw.layer1_comm.zenoh_io.link.NodeLink`) — keys by
  spatial cell, liveliness token, decoding, fault injection — whose callbacks only enqueue;
- Layers 2–3: the very :class:`~acn_mw.layer3_coordination.manager.ReconfigurationManager`
  the simulator runs, fed from the queue and its timer, in local-clock time;
- Layer 0: the actuator client of the socket protocol (``[actuator] address``), whose
  ``arrived`` events reach DRofACN as ``targetDestinationReached``; captures are judged by the
  simulated plant over Zenoh (``acn/<net>/capture/<id>``) when the driver is ``sim``;
- the frame source (``[frames]``), read in a thread of its own, for ACFSync: each frame is
  stamped with the host's monotonic clock when it is exposed and handed to the manager on the
  loop in local-clock time (the local clock read then, less the frame's age at the clock's
  rate), so a clock step between exposure and processing moves queued frames with it; the
  manager's clock corrections (``AdjustClock``, ``SetClockRate``) are applied to the node's
  :class:`~acn_mw.layer0_sensing.clock.LocalClock` at once and logged. A ``file`` is played
  as live (:mod:`acn_mw.layer0_sensing.live`). A node without frames never synchronises.

SIGTERM / SIGINT: withdraw the liveliness token, stop the drive, flush the bag, close, exit 0.
"""

from __future__ import annotations

import asyncio
import logging
import math
import queue
import threading
import time

import cv2

from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.frames import FrameSource, open_source
from acn_mw.layer0_sensing.live import HostClock, LivePlayback, start_instant
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureJudgement, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, DecodeError, EncodeError, Heartbeat
from acn_mw.layer3_coordination.actions import (
    AdjustClock,
    Capture,
    CaptureDone,
    CenterMoved,
    ListenSync,
    MoveTo,
    Send,
    SendSync,
    SetClockRate,
    Stop,
)
from acn_mw.layer3_coordination.manager import ReconfigurationManager

log = logging.getLogger("acn.node")

ARRIVAL_TOLERANCE_M = 0.05


class _Monotonic:
    """The frame thread's stamp: the host's monotonic clock, turned into local time on the loop."""

    @staticmethod
    def now() -> float:
        return time.monotonic()


class Node:
    """The I/O glue around one ReconfigurationManager."""

    def __init__(self, cfg: NodeConfig, trace_latency: bool = False):
        self.cfg = cfg
        self.trace_latency = trace_latency
        self.clock = LocalClock(cfg.clock.offset_s, cfg.clock.drift_ppm)
        self.manager = ReconfigurationManager(cfg)
        self.inbox: asyncio.Queue = asyncio.Queue()
        self.stopping = asyncio.Event()
        self.loop = asyncio.get_running_loop()
        self.link = None
        self.actuator = None
        self.session = None
        self._goal: MoveTo | None = None
        self._last_pose: tuple[float, float, float] | None = None  # (now, x, y)
        self._tasks: set[asyncio.Task] = set()
        self._drive_lost = False
        self.neighbours_seen: set[int] = set()
        self.source: FrameSource | None = None
        self.frames: queue.Queue = queue.Queue(maxsize=cfg.frames.queue_frames)
        self.frames_dropped = 0
        self._frames_stop = threading.Event()
        self._frame_thread: threading.Thread | None = None
        self.frame_publisher = None

    # --- start and stop -------------------------------------------------------------------

    async def start(self) -> None:
        import zenoh

        from acn_mw.layer1_comm.zenoh_io.session import open_session
        from acn_mw.layer1_comm.zenoh_io.link import NodeLink

        if self.manager.clock_sync is not None:
            # One OpenCV worker: the saliency of a CIF frame takes ~7 ms on one core, and
            # OpenCV's pool of spinning workers would compete with the other nodes of the host.
            cv2.setNumThreads(1)
            self.source = await self.loop.run_in_executor(None, self._open_source)
        elif self.cfg.frames.source != "none":
            log.info("frames not read: acfsync.enabled is false")
        if self.cfg.actuator.driver != "none":
            from acn_mw.layer0_sensing.actuator_client import ActuatorClient

            self.actuator = ActuatorClient(self.cfg.actuator.address)
            await self.actuator.connect(retry_for=10.0)
            self.actuator.on_event(self._on_actuator_event)
        try:
            self.session = open_session(self.cfg.zenoh)
        except zenoh.ZError as exc:
            raise RuntimeError(f"cannot open the Zenoh session ({self.cfg.zenoh.mode}, "
                               f"connect {self.cfg.zenoh.connect}): {exc}") from None
        self.link = NodeLink(self.session, self.cfg, self._from_zenoh, self._neighbour_left, self.trace_latency)
        self.link.place(self.manager.center, self.manager.perceiver_id)
        self.manager.start(self.clock.now())
        log.info("started: center (%.1f, %.1f) m, a_r %.1f m, actuator %s %s",
                 *self.manager.center, self.cfg.actuation.actuation_radius_m,
                 self.cfg.actuator.driver, self.cfg.actuator.address)
        if self.source is not None:
            if self.cfg.frames.publish:
                from acn_mw.cross_layer.frame_bus import FramePublisher

                self.frame_publisher = FramePublisher(self.session, self.cfg.network, self.cfg.id)
                log.info("frames published on %s", self.frame_publisher.key)
            self._frame_thread = threading.Thread(target=self._read_frames, name="frames", daemon=True)
            self._frame_thread.start()

    def _open_source(self) -> FrameSource:
        f = self.cfg.frames
        if f.source != "file":
            source = open_source(f.source, f.uri, _Monotonic(), f.fps, reconnect_max_s=f.reconnect_max_s,
                                 wait=self._frames_stop.wait)
            log.info("frames from %s%s", f.source, "" if f.source == "synthetic" else f" {f.uri}")
            return source
        host = HostClock()
        start = start_instant(host.now(), f.start_at, f.start_align_s)
        source = LivePlayback(f.uri, _Monotonic(), start, f.fps, host, loop=f.loop, wait=self._frames_stop.wait)
        log.info("playing %s as live at %g fps from host time %.3f (in %.1f s)", f.uri, f.fps, start,
                 start - host.now())
        return source

    async def stop(self) -> None:
        self._frames_stop.set()
        if self._frame_thread is not None:
            await self.loop.run_in_executor(None, self._frame_thread.join, 5.0)
        if self.source is not None:
            self.source.close()
        if self.frame_publisher is not None:
            self.frame_publisher.close()
        if self.link is not None:
            self.link.close()  # the liveliness token goes first
        if self.actuator is not None:
            try:
                await asyncio.wait_for(self.actuator.stop(), 2.0)
            except Exception as exc:  # the drive may already be gone at shutdown
                log.warning("could not stop the drive: %s", exc)
            await self.actuator.close()
        for task in list(self._tasks):
            task.cancel()
        if self.session is not None:
            self.session.close()

    # --- inputs (other threads only enqueue) ------------------------------------------

    def _from_zenoh(self, channel: str, sender: int | None, message) -> None:
        self.loop.call_soon_threadsafe(self.inbox.put_nowait, ("msg", channel, sender, message))

    def _neighbour_left(self, node_id: int) -> None:
        self.loop.call_soon_threadsafe(self.inbox.put_nowait, ("left", node_id))

    def _on_actuator_event(self, event) -> None:
        self.inbox.put_nowait(("drive", event))

    def _read_frames(self) -> None:
        """The frame thread: read, publish on the frame bus, queue for this node's cores (drop
        when they fall behind; they take the frame from the queue, not a round trip through the
        bus), wake the loop."""
        while not self._frames_stop.is_set():
            try:
                frame = self.source.read()
            except Exception as exc:  # a broken stream must not take the camera's other layers down
                log.error("frame source failed: %s", exc)
                return
            if frame is None:
                if not self._frames_stop.is_set():
                    log.info("frame source ended")
                return
            if self.frame_publisher is not None:
                self.frame_publisher.publish(frame.index, self._local_time(frame.capture_time), frame.image)
            try:
                self.frames.put_nowait(frame)
            except queue.Full:
                if not self.frames_dropped:
                    log.warning("frames dropped: the cores fall behind (further drops are counted)")
                self.frames_dropped += 1
                continue
            try:
                self.loop.call_soon_threadsafe(self.inbox.put_nowait, ("frame",))
            except RuntimeError:  # the loop is closed: the node is stopping
                return

    def _local_time(self, monotonic_s: float) -> float:
        """Local-clock time of a monotonic-clock instant, in the clock's current time base."""
        return self.clock.now() - (time.monotonic() - monotonic_s) * self.clock.rate

    def _dispatch(self, item, now: float) -> None:
        kind = item[0]
        m = self.manager
        if kind == "msg":
            _, channel, sender, message = item
            if isinstance(message, Heartbeat):
                known = message.sender_id in m.neighbours
                m.handle_heartbeat(now, message)
                if not known and message.sender_id in m.neighbours:
                    log.info("neighbour %d found", message.sender_id)
                    self.neighbours_seen.add(message.sender_id)
            elif isinstance(message, TIM):
                m.handle_tim(now, message, sender)
            elif isinstance(message, CenterOfMovementUpdate):
                m.handle_com(now, message)
            elif channel == "sync":
                m.handle_sync(now, message, sender)
        elif kind == "frame":  # one token per frame: messages heard meanwhile keep their turn
            frame = self.frames.get_nowait()
            m.handle_frame(self._local_time(frame.capture_time), frame.image)
            self._execute(m.drain_actions(now))  # a clock step applies before the next frame's stamp
        elif kind == "left":
            if item[1] in m.neighbours:
                log.info("neighbour %d left", item[1])
            m.handle_neighbour_left(now, item[1])
        elif kind == "drive":
            event = item[1]
            state = event.state
            self._pose(now, state)
            if event.event == "arrived" and self._goal is not None and math.hypot(
                    state.x - self._goal.x, state.y - self._goal.y) <= ARRIVAL_TOLERANCE_M:
                self._goal = None
                m.handle_arrived(now)
        elif kind == "judged":
            _, target_id, success = item
            m.handle_capture_result(now, target_id, success)

    def _pose(self, now: float, state) -> None:
        vx = vy = 0.0
        if state.moving and self._last_pose is not None and now > self._last_pose[0]:
            dt = now - self._last_pose[0]
            vx, vy = (state.x - self._last_pose[1]) / dt, (state.y - self._last_pose[2]) / dt
        self._last_pose = (now, state.x, state.y)
        self.manager.handle_pose(now, state.x, state.y, vx, vy, state.orientation_deg)

    # --- the loop ---------------------------------------------------------------------------

    async def run(self) -> None:
        m = self.manager
        while not self.stopping.is_set():
            deadline = m.get_timer()
            wait = 1.0 if deadline is None else max(0.0, deadline - self.clock.now())
            try:
                item = await asyncio.wait_for(self.inbox.get(), timeout=wait)
            except TimeoutError:
                item = None
            while item is not None:
                self._dispatch(item, self.clock.now())
                item = self.inbox.get_nowait() if not self.inbox.empty() else None
            now = self.clock.now()
            if deadline is not None and now >= deadline:
                if self.actuator is not None:
                    await self._query_pose()
                    now = self.clock.now()
                m.handle_timer(max(now, deadline))
            self._execute(m.drain_actions(now))

    async def _query_pose(self) -> None:
        try:
            state = await self.actuator.query()
        except Exception as exc:  # a lost drive must not stop the camera's Layer 1
            if not self._drive_lost:
                log.warning("drive query failed: %s (further failures are not logged)", exc)
            self._drive_lost = True
            return
        if self._drive_lost:
            log.info("drive answers again")
        self._drive_lost = False
        self._pose(self.clock.now(), state)

    def _execute(self, actions) -> None:
        for action in actions:
            if isinstance(action, Send):
                self.link.send(action.message)
            elif isinstance(action, MoveTo):
                self._goal = action
                self._spawn(self.actuator.move_to(action.x, action.y, 0.0, action.orientation_deg) if self.actuator
                            else None, "move_to")
            elif isinstance(action, Stop):
                self._goal = None
                self._spawn(self.actuator.stop() if self.actuator else None, "stop")
            elif isinstance(action, Capture):
                self._judge(action.target_id)
            elif isinstance(action, CaptureDone):
                self.link.report_capture(action.report)
                log.info("capture of target %d done (%s)", action.report.target_id,
                         "success" if action.success else "failed")
            elif isinstance(action, CenterMoved):
                self.link.place((action.x, action.y), self.manager.perceiver_id)
            elif isinstance(action, SendSync):
                try:
                    self.link.send_sync(action.message.encode())
                except EncodeError as exc:
                    log.warning("sync message not sent: %s", exc)
            elif isinstance(action, ListenSync):
                self.link.listen_sync(action.node_ids)
                log.info("view neighbours: %s", sorted(action.node_ids) or "none")
            elif isinstance(action, AdjustClock):
                self.clock.adjust(action.delta_s)
                peer = f" with camera {action.peer_id}" if action.peer_id is not None else ""
                log.info("clock stepped %+.4f s (%s%s, offset measured %+.4f s); clock offset now %+.4f s",
                         action.delta_s, action.mode, peer, action.offset_s, self.clock.offset_s)
            elif isinstance(action, SetClockRate):
                self.clock.set_rate(self.clock.rate * action.factor)
                log.info("clock rate corrected by %+.3f ppm (drift measured %+.3f ppm); rate now %.9f",
                         (action.factor - 1) * 1e6, action.drift_ppm, self.clock.rate)

    def sync_stats(self) -> dict | None:
        """The clock task's measurements and the final clock, for ``--stats``; None without one."""
        if self.manager.clock_sync is None:
            return None
        out = self.manager.clock_sync.report()
        out["frames_dropped"] = self.frames_dropped
        out["frames_skipped"] = getattr(self.source, "skipped", 0)
        out["frames_reconnects"] = getattr(self.source, "reconnects", 0)
        out["frames_published"] = self.frame_publisher.stats.published if self.frame_publisher else 0
        return out

    def _spawn(self, coroutine, what: str) -> None:
        if coroutine is None:
            return

        async def guarded():
            try:
                await coroutine
            except Exception as exc:  # report, keep running: the next plan will retry
                log.warning("actuator %s failed: %s", what, exc)

        task = asyncio.create_task(guarded())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _judge(self, target_id: int) -> None:
        """Ask the simulated plant what image processing will find; a real drive has no judge."""
        if self.cfg.actuator.driver != "sim":
            self.inbox.put_nowait(("judged", target_id, True))
            return

        def on_reply(reply) -> None:
            success = False
            if reply.ok is not None:
                try:
                    judgement = CaptureJudgement.decode(reply.ok.payload.to_bytes())
                    success = judgement.success and judgement.target_id == target_id
                except DecodeError as exc:
                    log.warning("bad capture judgement for target %d: %s", target_id, exc)
            self.loop.call_soon_threadsafe(self.inbox.put_nowait, ("judged", target_id, success))

        self.session.get(f"{keys.capture_key(self.cfg.network, self.cfg.id)}?target={target_id}", on_reply,
                         timeout=self.cfg.timers.observation_s / 2)
