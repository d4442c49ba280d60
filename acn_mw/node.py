"""Driver 1, the daemon of one camera (thesis ch. 4, DESIGN.md §2): glue around its camera core.

:class:`Node` reads inputs, calls the :class:`~acn_mw.camera.CameraCore` and executes its
actions — the same core the simulator drives — all on one asyncio loop, in local-clock time
(:class:`~acn_mw.layer0_sensing.clock.LocalClock`, offset and drift from ``[clock]``):

- Zenoh (:class:`~acn_mw.layer1_comm.zenoh_io.link.NodeLink`): the bytes heard on each
  channel with the sender of its key, and liveliness tokens withdrawn; its callbacks (Zenoh's
  threads) only enqueue (:class:`Inbox`: one wake-up of the loop per burst);
- the actuator client of the socket protocol (``[actuator] address``): the drive's state with
  its velocity, and its ``arrived`` events with the ``goal`` (move id) of the motion they end.
  The drive pushes its state with every event (``moving``, ``arrived``, ``stopped``); it is
  queried before a timer only while the core cannot know it from those — a command in flight,
  a motion under way, a drive that stopped answering, or a state older than a heartbeat period
  (a drive moved by something that does not tell this node) — so a camera at rest makes no
  round trip to its drive for each of its timers (issue 17: ≤ 1 % CPU);
- the frame source (``[frames]``, only for a camera that synchronises its clock), read in a
  thread of its own: each frame is stamped with the host's monotonic clock when it is exposed,
  published once on the frame bus, and handed to the core in local-clock time (the local clock
  read then, less the frame's age at the clock's rate), so a clock step between exposure and
  processing moves queued frames with it. A ``file`` is played as live
  (:mod:`acn_mw.layer0_sensing.live`);
- captures are judged by the simulated plant over Zenoh (``acn/<net>/capture/<id>``) when the
  driver is ``sim``; with a real drive the node's vision (:mod:`acn_mw.vision`) takes the
  camera's image, runs the person detector off the loop and hands what it found back as an
  input, which layer 2 judges; a confirmed close-up goes to the capture store and into the
  capture report.

The core's clock corrections (``AdjustClock``, ``SetClockRate``) are applied to the local clock
at once and logged. ``acn-node`` (:mod:`acn_mw.commands.node`) runs it.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from acn_mw.camera import CameraCore, CenterMoved, NeighbourFound, NeighbourLost
from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import Transmit
from acn_mw.layer1_comm.messages import CaptureJudgement
from acn_mw.layer1_comm.wire import DecodeError
from acn_mw.layer2_positioning.quality import zoom_steps
from acn_mw.layer3_coordination.actions import (
    AdjustClock,
    Capture,
    CaptureDone,
    ListenSync,
    MoveTo,
    SetClockRate,
    Stop,
)
from acn_mw.layer3_coordination.states import State
from acn_mw.logs import camera_log

if TYPE_CHECKING:  # OpenCV, the frame sources and the sync stack load only for a camera with frames
    from acn_mw.layer0_sensing.frames import FrameSource

log = logging.getLogger("acn.node")

STOP_WATCH_S = 0.25
"""The stop watch thread's tick: a SIGCONT finds it more than 4 ticks late only if the whole
process was stopped (a stalled loop leaves it running: the GIL is handed on every 5 ms)."""


class _Monotonic:
    """The frame thread's stamp: the host's monotonic clock, turned into local time on the loop."""

    @staticmethod
    def now() -> float:
        return time.monotonic()


class Inbox:
    """The loop's inputs in arrival order, put from any thread, and the loop's one wait.

    Instead of ``asyncio.Queue`` under ``asyncio.wait_for`` (a task and a timeout context for
    every wait): a deque, and one future the loop awaits with a timer beside it. A thread that
    puts wakes the loop only if no wake-up is already on its way, so a burst of samples from
    Zenoh costs the loop one wake-up (the self-pipe's write and read), not one each. The timer
    of a wait that an input ended is kept for the next wait to the same deadline: most wake-ups
    are inputs, between two timers of the core."""

    TIMER_SLACK_S = 1e-4
    """A kept timer serves a wait whose end is within this of it (two readings of the clocks)."""

    def __init__(self, loop: asyncio.AbstractEventLoop):
        self.loop = loop
        self._items: deque = deque()
        self._waiter: asyncio.Future | None = None
        self._wake_sent = False  # a wake-up is queued on the loop and has not run yet
        self._timer: asyncio.TimerHandle | None = None

    def put_threadsafe(self, item: tuple) -> None:
        """From any thread (Zenoh's, the frame reader, the delay line)."""
        self._items.append(item)
        if not self._wake_sent:
            self._wake_sent = True
            self.loop.call_soon_threadsafe(self.wake)  # RuntimeError once the loop is closed

    def put_nowait(self, item: tuple) -> None:
        """From the loop's own thread."""
        self._items.append(item)
        self.wake()

    def wake(self) -> None:
        """On the loop: end the current wait, if any."""
        self._wake_sent = False
        waiter = self._waiter
        if waiter is not None and not waiter.done():
            waiter.set_result(None)

    def _timer_fired(self) -> None:
        self._timer = None
        self.wake()

    async def wait(self, timeout_s: float) -> None:
        """Until an item is put or woken, or ``timeout_s`` s have passed; at once if items wait."""
        if self._items or timeout_s <= 0:
            return
        loop = self.loop
        when = loop.time() + timeout_s
        timer = self._timer
        if timer is None or abs(timer.when() - when) > self.TIMER_SLACK_S:
            if timer is not None:
                timer.cancel()
            self._timer = loop.call_at(when, self._timer_fired)
        self._waiter = waiter = loop.create_future()
        try:
            await waiter
        finally:
            self._waiter = None

    def get(self) -> tuple | None:
        """The oldest item, or None."""
        return self._items.popleft() if self._items else None

    def qsize(self) -> int:
        return len(self._items)


class _Stopping(asyncio.Event):
    """``Node.stopping``: setting it also ends the loop's wait, so a stop is handled at once."""

    def __init__(self, inbox: Inbox):
        super().__init__()
        self._inbox = inbox

    def set(self) -> None:
        super().set()
        self._inbox.wake()


class Node:
    """The I/O glue around one CameraCore."""

    def __init__(self, cfg: NodeConfig, trace_latency: bool = False, clock: LocalClock | None = None):
        self.cfg = cfg
        self.trace_latency = trace_latency
        self.clock = clock or LocalClock(cfg.clock.offset_s, cfg.clock.drift_ppm)
        self.core = CameraCore(cfg, camera_log("acn.camera", cfg.id))
        self.loop = asyncio.get_running_loop()
        self.inbox = Inbox(self.loop)
        self.stopping = _Stopping(self.inbox)
        self.link = None
        self.actuator = None
        self.session = None
        self._tasks: set[asyncio.Task] = set()
        self._drive_lost = False
        self._drive_commands = 0  # move_to / stop sent, not yet answered
        self._drive_moving = True  # as last told (unknown at first: ask)
        self._drive_told_at = float("-inf")  # host monotonic time of the last state heard
        self.neighbours_seen: set[int] = set()
        self.source: FrameSource | None = None
        self.frames: queue.Queue = queue.Queue(maxsize=cfg.frames.queue_frames)
        self.frames_dropped = 0
        self._frames_stop = threading.Event()
        self._frame_thread: threading.Thread | None = None
        self.frame_publisher = None
        self.tick: Callable[[], None] = lambda: None
        """Called on every turn of the loop: the systemd watchdog's ping (a hung loop stops it)."""
        self.vision = None
        self._stopped_whole = False
        """Set by :meth:`continued` (SIGCONT after a real stop): handed to the core before its next input."""
        self._ticked = time.monotonic()
        self._stop_seen = float("-inf")
        self._watch_end = threading.Event()
        self._stop_watch = threading.Thread(target=self._watch_stops, name="stop-watch", daemon=True)
        self._inputs = {"rx": self.core.receive, "left": self.core.neighbour_left, "lost": self.core.link_lost,
                        "drive": self._drive_event,
                        "frame": self._frame, "judged": self.core.capture_result, "seen": self._seen}
        self._actions = {Transmit: self._transmit, MoveTo: self._move_to, Stop: self._stop_drive,
                         Capture: self._judge, CaptureDone: self._capture_done, CenterMoved: self._center_moved,
                         ListenSync: self._listen_sync, AdjustClock: self._adjust_clock,
                         SetClockRate: self._set_clock_rate, NeighbourFound: self._neighbour_found,
                         NeighbourLost: self._neighbour_lost}

    # --- start and stop -------------------------------------------------------------------

    async def start(self) -> None:
        import zenoh

        from acn_mw.layer1_comm.zenoh_io.link import NodeLink
        from acn_mw.layer1_comm.zenoh_io.session import open_session

        if self.cfg.actuator.driver != "sim":
            self._open_vision()  # first: a missing detector model or capture store fails at once
        if self.core.clock_task is not None:
            import cv2

            # One OpenCV worker: the saliency of a CIF frame takes ~7 ms on one core, and
            # OpenCV's pool of spinning workers would compete with the other nodes of the host.
            cv2.setNumThreads(1)
            self.source = await self.loop.run_in_executor(None, self._open_source)
        elif self.cfg.frames.source != "none":
            log.info("frames not read: acfsync.enabled is false")
        if self.cfg.actuator.driver != "none":
            from acn_mw.layer0_sensing.actuator_client import ActuatorClient

            from acn_mw.config.node import read_token

            token_file = self.cfg.actuator.token_file
            self.actuator = ActuatorClient(self.cfg.actuator.address,
                                           token=read_token(token_file) if token_file else None)
            await self.actuator.connect(retry_for=10.0)
            self.actuator.on_event(lambda event: self.inbox.put_nowait(("drive", event)))
        try:
            self.session = open_session(self.cfg.zenoh)
        except zenoh.ZError as exc:
            raise RuntimeError(f"cannot open the Zenoh session ({self.cfg.zenoh.mode}, "
                               f"connect {self.cfg.zenoh.connect}): {exc}") from None
        self.link = NodeLink(self.session, self.cfg, self._enqueue_rx, self._enqueue_left, self.trace_latency,
                             link_lost=self._enqueue_link_lost)
        if self.vision is not None:
            self._attach_vision()
        self.link.place(self.core.center, self.core.perceiver_id)
        if self.vision is not None:
            self.vision.place(self.core.center, self.core.perceiver_id)
        self.core.start(self.clock.now())
        self._stop_watch.start()
        log.info("started: center (%.1f, %.1f) m, a_r %.1f m, actuator %s %s",
                 *self.core.center, self.cfg.actuation.actuation_radius_m,
                 self.cfg.actuator.driver, self.cfg.actuator.address)
        if self.source is not None:
            if self.cfg.frames.publish:
                from acn_mw.cross_layer.frame_bus import FramePublisher

                self.frame_publisher = FramePublisher(self.session, self.cfg.network, self.cfg.id)
                log.info("frames published on %s", self.frame_publisher.key)
            self._frame_thread = threading.Thread(target=self._read_frames, name="frames", daemon=True)
            self._frame_thread.start()

    def _open_source(self) -> FrameSource:
        from acn_mw.layer0_sensing.frames import open_source
        from acn_mw.layer0_sensing.live import HostClock, LivePlayback, start_instant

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
        self._watch_end.set()
        if self._frame_thread is not None:
            await self.loop.run_in_executor(None, self._frame_thread.join, 5.0)
        if self.source is not None:
            self.source.close()
        if self.frame_publisher is not None:
            self.frame_publisher.close()
        if self.vision is not None:
            await self.vision.close()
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

    def _enqueue_rx(self, channel: str, sender: int | None, data: bytes) -> None:
        self.inbox.put_threadsafe(("rx", channel, sender, data))

    def _enqueue_left(self, node_id: int) -> None:
        self.inbox.put_threadsafe(("left", node_id))

    def _enqueue_link_lost(self) -> None:
        self.inbox.put_threadsafe(("lost",))

    def continued(self, signum: int | None = None, frame=None) -> None:
        """The SIGCONT handler (:mod:`acn_mw.commands.node` installs it). SIGCONT also comes to a
        running process (``acn up`` and systemd send it with SIGTERM); the stop watch tells
        whether the whole process, Zenoh's threads too, was stopped. Only a flag: the loop tells
        the core before anything else."""
        now = time.monotonic()
        if now - self._ticked > 4 * STOP_WATCH_S or now - self._stop_seen < 1.0:
            self._stopped_whole = True

    def _watch_stops(self) -> None:
        """The stop watch thread: ticks, and notes when it finds itself ticking late."""
        while not self._watch_end.wait(STOP_WATCH_S):
            now = time.monotonic()
            if now - self._ticked > 4 * STOP_WATCH_S:
                self._stop_seen = now
            self._ticked = now

    def _read_frames(self) -> None:
        """The frame thread: read, publish on the frame bus, queue for this node's core (drop
        when it falls behind; it takes the frame from the queue, not a round trip through the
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
                    log.warning("frames dropped: the core falls behind (further drops are counted)")
                self.frames_dropped += 1
                continue
            try:
                self.inbox.put_threadsafe(("frame",))
            except RuntimeError:  # the loop is closed: the node is stopping
                return

    def _local_time(self, monotonic_s: float) -> float:
        """Local-clock time of a monotonic-clock instant, in the clock's current time base."""
        return self.clock.now() - (time.monotonic() - monotonic_s) * self.clock.rate

    def _frame(self, now: float) -> None:
        """One token per frame, so messages heard meanwhile keep their turn."""
        frame = self.frames.get_nowait()
        self.core.frame(self._local_time(frame.capture_time), frame.image)

    def _drive_event(self, now: float, event) -> None:
        state = event.state
        self._drive_told(state)
        self.core.drive_state(now, state.x, state.y, state.vx, state.vy, state.orientation_deg)
        if event.event == "arrived" and event.goal is not None:
            self.core.arrived(now, event.goal)

    # --- the loop ---------------------------------------------------------------------------

    async def run(self) -> None:
        core = self.core
        inbox = self.inbox
        while not self.stopping.is_set():
            self.tick()
            deadline = core.get_timer()
            await inbox.wait(1.0 if deadline is None else deadline - self.clock.now())
            if self._stopped_whole:
                self._stopped_whole = False
                core.resumed(self.clock.now())
            item = inbox.get()
            while item is not None:  # each input's actions at once: a clock step applies before the next stamp
                now = self.clock.now()
                self._inputs[item[0]](now, *item[1:])
                self._execute(core.drain_actions(now))
                item = inbox.get()
            now = self.clock.now()
            if deadline is not None and now >= deadline:
                if self.actuator is not None and self._drive_unsettled():
                    await self._query_pose()
                    now = self.clock.now()
                core.handle_timer(max(now, deadline))
            self._execute(core.drain_actions(now))

    def _drive_unsettled(self) -> bool:
        """Whether the drive's state may have changed since it was last told: a command not yet
        answered, a motion under way, a drive that stopped answering, or no word from it for a
        heartbeat period. A drive at rest pushes an event whenever it starts to move."""
        return (self._drive_commands > 0 or self._drive_moving or self._drive_lost
                or time.monotonic() - self._drive_told_at > self.cfg.timers.heartbeat_s)

    def _drive_told(self, state) -> None:
        self._drive_moving = state.moving
        self._drive_told_at = time.monotonic()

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
        self._drive_told(state)
        self.core.drive_state(self.clock.now(), state.x, state.y, state.vx, state.vy, state.orientation_deg)

    # --- actions ----------------------------------------------------------------------------

    def _execute(self, actions) -> None:
        for action in actions:
            self._actions[type(action)](action)
        if self.vision is not None and self.core.state is not State.OBSERVATION:
            # the capture done, or the target given up mid-observation (no CaptureDone): told now,
            # before the next input — an observation's result already queued is late
            self.vision.end(any(isinstance(a, CaptureDone) and a.success for a in actions))

    def _transmit(self, action: Transmit) -> None:
        self.link.send(action.channel, action.data)

    def _move_to(self, action: MoveTo) -> None:
        if self.actuator is not None:
            zoom = None if action.zoom is None else zoom_steps(self.cfg.vision.zoom_table, action.zoom)
            self._spawn(self._drive_command(self.actuator.move_to(
                action.x, action.y, 0.0, action.orientation_deg, goal=action.move_id, zoom=zoom)), "move_to")

    def _stop_drive(self, action: Stop) -> None:
        if self.actuator is not None:
            self._spawn(self._drive_command(self.actuator.stop()), "stop")

    async def _drive_command(self, command) -> None:
        """A motion command, counted while it is unanswered: the drive pushes the ``moving`` of
        the motion before its answer, so once answered the node knows whether it moves."""
        self._drive_commands += 1
        try:
            await command
        finally:
            self._drive_commands -= 1

    def _capture_done(self, action: CaptureDone) -> None:
        log.info("capture of target %d done (%s)", action.report.target_id, "success" if action.success else "failed")
        if self.vision is None:
            self.link.report_capture(action.report)
            return

        async def announce():  # after the close-up is stored, so the report can name it
            self.link.report_capture(await self.vision.deliver(action.report, action.success))

        self._spawn(announce(), "capture report")

    def _center_moved(self, action: CenterMoved) -> None:
        self.link.place((action.x, action.y), self.core.perceiver_id)
        if self.vision is not None:
            self.vision.place((action.x, action.y), self.core.perceiver_id)

    def _listen_sync(self, action: ListenSync) -> None:
        self.link.listen_sync(action.node_ids)
        log.info("view neighbours: %s", sorted(action.node_ids) or "none")

    def _adjust_clock(self, action: AdjustClock) -> None:
        self.clock.adjust(action.delta_s)
        peer = f" with camera {action.peer_id}" if action.peer_id is not None else ""
        log.info("clock stepped %+.4f s (%s%s, offset measured %+.4f s); clock offset now %+.4f s",
                 action.delta_s, action.mode, peer, action.offset_s, self.clock.offset_s)

    def _set_clock_rate(self, action: SetClockRate) -> None:
        self.clock.set_rate(self.clock.rate * action.factor)
        log.info("clock rate corrected by %+.3f ppm (drift measured %+.3f ppm); rate now %.9f",
                 (action.factor - 1) * 1e6, action.drift_ppm, self.clock.rate)

    def _neighbour_found(self, action: NeighbourFound) -> None:
        log.info("neighbour %d found", action.node_id)
        self.neighbours_seen.add(action.node_id)

    def _neighbour_lost(self, action: NeighbourLost) -> None:
        log.info("neighbour %d %s", action.node_id, "left" if action.why == "left" else "timed out")

    def _spawn(self, coroutine, what: str) -> None:
        async def guarded():
            try:
                await coroutine
            except Exception as exc:  # report, keep running: the next plan will retry
                log.warning("actuator %s failed: %s", what, exc)

        task = asyncio.create_task(guarded())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # --- the observation step: the plant judges a simulated camera, vision a real one ---------

    def _open_vision(self) -> None:
        from acn_mw.vision import Vision, VisionError

        try:
            self.vision = Vision(self.cfg, self.clock)
        except VisionError as exc:
            raise RuntimeError(str(exc)) from None

    def _attach_vision(self) -> None:
        from acn_mw.vision import VisionError

        try:
            self.vision.attach(self.session)
        except VisionError as exc:
            raise RuntimeError(str(exc)) from None

    def _seen(self, now: float, seen) -> None:
        self.core.capture_result(now, seen.target_id, self.vision.decide(now, seen))

    def _judge(self, action: Capture) -> None:
        """Ask the simulated plant what image processing will find, or look with vision."""
        target_id = action.target_id
        if self.cfg.actuator.driver != "sim":
            if self.vision is None or self.actuator is None:
                self.inbox.put_nowait(("judged", target_id, False))  # nothing to look with
                return

            observation = self.vision.begin()

            async def observe():
                self.inbox.put_nowait(("seen", await self.vision.observe(action, self.actuator, observation)))

            self._spawn(observe(), "observation")
            return

        def on_reply(reply) -> None:
            success = False
            if reply.ok is not None:
                try:
                    judgement = CaptureJudgement.decode(reply.ok.payload.to_bytes())
                    success = judgement.success and judgement.target_id == target_id
                except DecodeError as exc:
                    log.warning("bad capture judgement for target %d: %s", target_id, exc)
            self.inbox.put_threadsafe(("judged", target_id, success))

        from acn_mw.layer1_comm.zenoh_io.link import on_zenoh_thread

        self.session.get(f"{keys.capture_key(self.cfg.network, self.cfg.id)}?target={target_id}",
                         on_zenoh_thread(on_reply), timeout=self.cfg.timers.observation_s / 2)

    # --- stats ------------------------------------------------------------------------------

    def stats(self) -> dict:
        """The node's counters, clock and ACFSync measurements, for ``--stats``."""
        out = self.link.stats() if self.link is not None else {"node": self.cfg.id}
        core = self.core.stats()
        out["decode_errors"] = core["decode_errors"]
        out["dropped"] = core["dropped"]
        out["takeover"] = core["takeover"]
        out["neighbours_seen"] = sorted(self.neighbours_seen)
        out["clock"] = {"offset_s": self.clock.offset_s, "rate": self.clock.rate}
        out["sync"] = self._sync_stats()
        out["vision"] = self.vision.stats() if self.vision is not None else None
        return out

    def _sync_stats(self) -> dict | None:
        if self.core.clock_task is None:
            return None
        out = self.core.clock_task.report()
        out["bad_messages"] = self.core.decode_errors.get("sync", 0)
        out["frames_dropped"] = self.frames_dropped
        out["frames_skipped"] = getattr(self.source, "skipped", 0)
        out["frames_reconnects"] = getattr(self.source, "reconnects", 0)
        out["frames_published"] = self.frame_publisher.stats.published if self.frame_publisher else 0
        return out
