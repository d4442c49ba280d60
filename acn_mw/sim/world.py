"""The simulated plant as its own process, ``acn world`` (DESIGN.md §2).

In real time, the world is authoritative for everything the cameras cannot know:

- target motion — the same :class:`~acn_mw.sim.targets.TargetPopulation` the simulator
  draws for the scenario's seed;
- perceivers publishing 30-byte TIMs at f_p on ``acn/<net>/tr/<perceiver>``;
- camera kinematics: one :class:`~acn_mw.layer0_sensing.sim_drive.SimulatedDrive` per camera
  behind the actuator socket protocol, at the addresses of ``[[world.actuators]]``;
- capture judgement by ground truth: a queryable on ``acn/<net>/capture/<id>`` answers a
  camera's capture with a :class:`~acn_mw.layer1_comm.messages.CaptureJudgement`, and the
  camera's :class:`~acn_mw.layer1_comm.messages.CaptureReport` at the end of image processing
  counts it;
- the report of DESIGN.md §8 at the end. A camera's load is read off its drive: busy from a
  ``move_to`` until ``stop`` or the end of the capture it led to (the DRofACN transitions
  out of IDLE and back, Alg. 4–6).

Scenario time starts once every camera's liveliness token is seen (or ``--wait-nodes``
seconds have passed), so early targets do not cross an empty network. From then on the world
publishes its scenario clock once a second on ``acn/<net>/world/time``
(:class:`~acn_mw.layer1_comm.faults.ScenarioClock`), by which the nodes time the link faults
of a fault schedule; a camera whose liveliness token goes (killed, or its link lost) counts
as IDLE from then on.
"""

from __future__ import annotations

import asyncio
import logging
import time

import zenoh

from acn_mw.config.grid import grid_centers, node_config
from acn_mw.config.scenario import WorldConfig
from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.actuator_server import ActuatorServer
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.faults import ScenarioClock
from acn_mw.layer1_comm.messages import CaptureJudgement, CaptureReport
from acn_mw.layer1_comm.zenoh_io.session import open_session
from acn_mw.layer1_comm.wire import TIM, DecodeError, Heartbeat, timestamp_ms
from acn_mw.progress import Progress
from acn_mw.sim.metrics import Metrics
from acn_mw.sim.perceivers import Perceivers
from acn_mw.sim.plant import CameraOptics, Judgement, drive_settings, judge_capture
from acn_mw.sim.seeds import streams
from acn_mw.sim.targets import TargetPopulation

log = logging.getLogger("acn.world")


class World:
    def __init__(self, cfg: WorldConfig):
        self.cfg = cfg
        s = cfg.scenario
        self.scenario = s
        rng = streams(s.seed)  # the simulator's streams: the same targets per seed
        self.targets = TargetPopulation.generate(s, rng.targets)
        relay = s.drofacn.observed_by_perceivers
        self.perceivers = Perceivers(grid_centers(s.grid, s.area_m), s.sensing_factor * s.actuation_radius_m,
                                     s.loc_error_m, rng.perceivers, relay=relay)
        self.camera_centers = {k: tuple(c) for k, c in enumerate(grid_centers(s.grid, s.area_m).tolist())}
        self.metrics = Metrics(s, self.targets, s.cameras)
        self.cameras = [node_config(s, k) for k in range(s.cameras)]
        self.optics = [CameraOptics.of(c) for c in self.cameras]
        self.perceiver_clock = LocalClock(cfg.world.clock_offset_s)
        self.started = time.monotonic()
        self.begin: float | None = None  # world time at scenario t = 0
        self.drives = {}
        self.servers = []
        self.alive: set[int] = set()
        self._pending: dict[tuple[int, int], Judgement] = {}
        self.stop = asyncio.Event()
        self.linger = False
        self.published = 0

    def world_now(self) -> float:
        return time.monotonic() - self.started

    def scenario_now(self) -> float:
        return self.world_now() - (self.begin if self.begin is not None else self.world_now())

    # --- load: read off the drive commands -------------------------------------------------

    def _set_busy(self, camera: int, busy: bool) -> None:
        if self.begin is not None:
            self.metrics.state_changed(camera, self.scenario_now(), busy)

    # --- Zenoh callbacks (Zenoh's threads: hand over to the loop) ---------------------------

    def _on_alive(self, sample) -> None:
        import zenoh

        node = keys.parse_sender(str(sample.key_expr).removesuffix("/alive"))
        if node is not None:
            self.loop.call_soon_threadsafe(self._alive_changed, node, sample.kind == zenoh.SampleKind.PUT)

    def _alive_changed(self, node: int, alive: bool) -> None:
        if alive:
            self.alive.add(node)
        else:
            self.alive.discard(node)
            if node < len(self.cameras):
                self._set_busy(node, False)  # a camera that is gone does no work
    def _on_capture_query(self, query) -> None:
        camera = keys.parse_sender(str(query.key_expr))
        target = query.parameters.get("target")
        if camera is None or camera >= len(self.cameras) or target is None or not target.isdigit():
            query.reply_err(b"expected acn/<net>/capture/<camera>?target=<id>")
            return
        future = asyncio.run_coroutine_threadsafe(self._judge(camera, int(target)), self.loop)
        try:
            result = future.result(timeout=1.0)
        except (TimeoutError, asyncio.CancelledError):
            query.reply_err(b"world busy")
            return
        query.reply(query.key_expr, result.encode())

    async def _judge(self, camera: int, target: int) -> CaptureJudgement:
        state = self.drives[camera].state_at(self.world_now())
        t = self.scenario_now()
        j = judge_capture(self.optics[camera], self.targets, target, t, state.x, state.y, state.orientation_deg)
        self._pending[(camera, target)] = j
        return CaptureJudgement(camera_id=camera, target_id=target, success=j.success,
                                quality=min(max(j.quality, 0.0), 1.0))

    def _on_camera_tim(self, sample) -> None:
        """Perceivers hear the cameras' observed TIMs (``drofacn.observed_by_perceivers``)."""
        sender = keys.parse_sender(str(sample.key_expr))
        try:
            tim = TIM.decode(sample.payload.to_bytes())
        except DecodeError:
            return  # the cameras count bad TIMs; the world only listens for observed ones
        if tim.observed and sender is not None:
            self.loop.call_soon_threadsafe(self._heard_observed, sender, tim)

    def _heard_observed(self, sender: int, tim: TIM) -> None:
        x, y = self.camera_centers.get(sender, (float("nan"), float("nan")))
        s = self.scenario
        self.perceivers.hear_observed(tim.target_id, tim.camera_id, x, y, s.transmission_factor * s.actuation_radius_m)

    def _on_heartbeat(self, sample) -> None:
        """Where each camera's center of movement is now (ENRA moves it): who hears its TIMs."""
        try:
            hb = Heartbeat.decode(sample.payload.to_bytes())
        except DecodeError:
            return
        self.loop.call_soon_threadsafe(self.camera_centers.__setitem__, hb.sender_id,
                                       (hb.com_x_mm / 1000.0, hb.com_y_mm / 1000.0))

    def _on_capture_report(self, sample) -> None:
        try:
            report = CaptureReport.decode(sample.payload.to_bytes())
        except DecodeError as exc:
            log.warning("dropping a bad capture report on %s: %s", sample.key_expr, exc)
            return
        self.loop.call_soon_threadsafe(self._capture_done, report)

    def _capture_done(self, report: CaptureReport) -> None:
        camera = report.camera_id
        judgement = self._pending.pop((camera, report.target_id), None)
        if camera < len(self.cameras):
            self._set_busy(camera, False)
        if judgement is not None and self.begin is not None:
            self.metrics.capture_done(camera, judgement, self.scenario_now())

    # --- running ---------------------------------------------------------------------------

    async def run(self, wait_nodes: float, progress: Progress, finished=None, started=None) -> dict:
        """Serve the scenario; ``started(monotonic)`` is called when scenario time starts (with
        the host's monotonic clock then), ``finished(report)`` at its end, before the drives
        close, and the world then waits for ``stop`` if ``self.linger``."""
        self.loop = asyncio.get_running_loop()
        bindings = {a.camera_id: a.address for a in self.cfg.world.actuators}
        missing = [k for k in range(self.scenario.cameras) if k not in bindings]
        if missing:
            raise RuntimeError(f"[[world.actuators]] has no address for camera(s) {missing}")
        for k, cam in enumerate(self.cameras):
            drive = LoadTrackingDrive(self, k, cam)
            server = ActuatorServer(drive, bindings[k])
            await server.start()
            self.drives[k] = drive
            self.servers.append(server)
        net = self.cfg.world.network
        self.session = open_session(self.cfg.world.zenoh)
        subs = [
            self.session.liveliness().declare_subscriber(f"acn/{net}/node/*/alive", self._on_alive, history=True),
            self.session.declare_queryable(f"acn/{net}/capture/*", self._on_capture_query),
            self.session.declare_subscriber(f"acn/{net}/capture/*", self._on_capture_report),
        ]
        if self.perceivers.relay:
            subs += [self.session.declare_subscriber(f"acn/{net}/tim/*/*", self._on_camera_tim),
                     self.session.declare_subscriber(f"acn/{net}/hb/*/*", self._on_heartbeat)]
        publishers = {p: self.session.declare_publisher(keys.perceiver_key(net, p), priority=zenoh.Priority.DATA)
                      for p in range(self.scenario.cameras)}
        clock_pub = self.session.declare_publisher(keys.world_time_key(net), express=True)
        log.info("ready: %d drives, waiting for %d camera(s)", len(self.drives), self.scenario.cameras)
        deadline = self.world_now() + wait_nodes
        while len(self.alive) < self.scenario.cameras and self.world_now() < deadline and not self.stop.is_set():
            await asyncio.sleep(0.05)
        if len(self.alive) < self.scenario.cameras:
            log.warning("starting with %d of %d cameras up", len(self.alive), self.scenario.cameras)
        self.begin = self.world_now()
        if started is not None:
            started(self.started + self.begin)
        log.info("scenario started: %g s, %d targets drawn", self.scenario.duration_s, len(self.targets))
        wall0 = time.perf_counter()
        period = 1.0 / self.scenario.perceiver_rate_hz
        tick = 0
        everyone = set(range(self.scenario.cameras))
        while not self.stop.is_set():
            t_sample = tick * period
            if t_sample > self.scenario.duration_s:
                break
            delay = t_sample - self.scenario_now()
            if delay > 0:
                try:
                    await asyncio.wait_for(self.stop.wait(), timeout=delay)
                    break
                except TimeoutError:
                    pass
            clock_pub.put(ScenarioClock(self.scenario_now()).encode())
            t_occ = timestamp_ms(self.perceiver_clock.now())
            for p, payloads in self.perceivers.requests(t_sample, self.targets, everyone, t_occ).items():
                for data in payloads:
                    publishers[p].put(data)
                self.published += len(payloads)
            progress.update(t_sample)
            tick += 1
        remaining = self.scenario.duration_s - self.scenario_now()
        if remaining > 0 and not self.stop.is_set():
            try:
                await asyncio.wait_for(self.stop.wait(), timeout=remaining)
            except TimeoutError:
                pass
        elapsed = self.scenario_now()
        if elapsed < self.scenario.duration_s:  # stopped early: count what could have been seen by then
            self.metrics.t1 = max(self.metrics.t0, elapsed)
        report = self.metrics.report(time.perf_counter() - wall0)
        if finished is not None:
            finished(report)
        if self.linger:
            await self.stop.wait()
        for sub in subs:
            sub.undeclare()
        for pub in publishers.values():
            pub.undeclare()
        clock_pub.undeclare()
        for server in self.servers:
            await server.close()
        self.session.close()
        if elapsed < self.scenario.duration_s - 1.0:
            log.warning("stopped early at t = %.1f s of %g s", elapsed, self.scenario.duration_s)
        return report


class LoadTrackingDrive(SimulatedDrive):
    """A simulated drive whose commands also tell the world when its camera leaves IDLE."""

    def __init__(self, world: World, camera: int, cfg: NodeConfig):
        super().__init__(world.world_now, **drive_settings(cfg))
        self._world, self._camera = world, camera

    async def move_to(self, x, y, z, orientation_deg, zoom=None):
        self._world._set_busy(self._camera, True)
        return await super().move_to(x, y, z, orientation_deg, zoom)

    async def stop(self):
        self._world._set_busy(self._camera, False)
        return await super().stop()
