"""``acn-node --id N --config camN.toml``: one camera's daemon (thesis ch. 4, DESIGN.md §2).

The four layers on one asyncio loop:

- Layer 1: a Zenoh session (:class:`~acn_mw.layer1_comm.zenoh_link.NodeLink`) — keys by
  spatial cell, liveliness token, decoding, fault injection — whose callbacks only enqueue;
- Layers 2–3: the very :class:`~acn_mw.layer3_coordination.manager.ReconfigurationManager`
  the simulator runs, fed from the queue and its timer, in local-clock time;
- Layer 0: the actuator client of the socket protocol (``[actuator] address``), whose
  ``arrived`` events reach DRofACN as ``targetDestinationReached``; captures are judged by the
  simulated plant over Zenoh (``acn/<net>/capture/<id>``) when the driver is ``sim``.

SIGTERM / SIGINT: withdraw the liveliness token, stop the drive, flush the bag, close, exit 0.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import signal
import sys
from pathlib import Path

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureJudgement, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, DecodeError, Heartbeat
from acn_mw.layer3_coordination.actions import Capture, CaptureDone, CenterMoved, MoveTo, Send, Stop
from acn_mw.layer3_coordination.manager import ReconfigurationManager

log = logging.getLogger("acn.node")

ARRIVAL_TOLERANCE_M = 0.05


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

    # --- start and stop -------------------------------------------------------------------

    async def start(self) -> None:
        import zenoh

        from acn_mw.layer1_comm.session import open_session
        from acn_mw.layer1_comm.zenoh_link import NodeLink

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

    async def stop(self) -> None:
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
            now = self.clock.now()
            while item is not None:
                self._dispatch(item, now)
                item = self.inbox.get_nowait() if not self.inbox.empty() else None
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acn-node", description="One camera's daemon of an Active Camera Network.")
    parser.add_argument("--id", type=int, required=True, help="camera id; must match the config's id")
    parser.add_argument("--config", required=True, help="the node's TOML config (see acn config grid)")
    parser.add_argument("--stats", metavar="FILE", help="write the node's message counters here as JSON on exit")
    parser.add_argument("--trace-latency", action="store_true",
                        help="stamp camera-to-camera messages and record delivery latency in the stats (same host)")
    return parser


async def _amain(cfg: NodeConfig, stats_path: str | None, trace_latency: bool) -> int:
    node = Node(cfg, trace_latency)
    for signum in (signal.SIGINT, signal.SIGTERM):
        node.loop.add_signal_handler(signum, node.stopping.set)
    try:
        await node.start()
    except Exception as exc:  # every start failure ends in one clear line and exit 1
        log.error("cannot start: %s", exc)
        await node.stop()
        return 1
    try:
        await node.run()
    finally:
        stats = node.link.stats()
        stats["dropped_out_of_range"] = node.manager.dropped_out_of_range
        stats["neighbours_seen"] = sorted(node.neighbours_seen)
        await node.stop()
        if stats_path:
            Path(stats_path).write_text(json.dumps(stats), encoding="utf-8")
        log.info("stopped: %s", json.dumps(stats))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = load_toml(NodeConfig, args.config)
    except ConfigError as exc:
        print(exc.render(), file=sys.stderr)
        return 2
    if cfg.id != args.id:
        print(f"acn-node: --id {args.id} does not match id = {cfg.id} in {args.config}", file=sys.stderr)
        return 2
    logging.basicConfig(level=cfg.log_level, stream=sys.stdout,
                        format=f"%(asctime)s node {cfg.id} %(levelname)s %(name)s: %(message)s")
    return asyncio.run(_amain(cfg, args.stats, args.trace_latency))


if __name__ == "__main__":
    sys.exit(main())
