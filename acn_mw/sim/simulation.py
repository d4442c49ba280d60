"""One discrete-event run: the world of DESIGN.md §7 driving the cameras' own cores.

Each camera is a :class:`~acn_mw.layer3_coordination.manager.ReconfigurationManager` built
from the same ``NodeConfig`` its daemon would read (``acn config grid``); this module is only
its I/O glue, like the daemon's. It feeds the manager messages from the virtual network,
target requests from the perceivers, its drive's pose and arrivals and the plant's judgement
of its captures, fires its timers, and executes its actions. Time here is true time; every
camera sees its own local clock (offset and drift, DESIGN.md §6).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from acn_mw.config.grid import grid_centers, node_config
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, Heartbeat, timestamp_ms
from acn_mw.layer3_coordination.actions import Capture, CaptureDone, CenterMoved, MoveTo, Send, Stop
from acn_mw.layer3_coordination.manager import ReconfigurationManager
from acn_mw.layer3_coordination.states import State
from acn_mw.sim.engine import DELIVERY, DRIVE, SAMPLE, TIMER, EventLoop
from acn_mw.sim.metrics import Metrics
from acn_mw.sim.network import VirtualNetwork
from acn_mw.sim.perceivers import Perceivers
from acn_mw.sim.plant import CameraDrive, Judgement
from acn_mw.sim.targets import TargetPopulation


class Simulation:
    def __init__(self, scenario: ScenarioConfig, configs: list[NodeConfig] | None = None,
                 clock_offsets_s: list[float] | None = None, clock_drifts_ppm: list[float] | None = None):
        self.scenario = scenario
        n = scenario.cameras
        seeds = np.random.SeedSequence(scenario.seed).spawn(4)
        rng_targets, rng_perceivers, rng_network, rng_phase = (np.random.default_rng(s) for s in seeds)
        self.targets = TargetPopulation.generate(scenario, rng_targets)
        self.configs = configs or [node_config(scenario, k) for k in range(n)]
        self.managers = [ReconfigurationManager(cfg) for cfg in self.configs]
        self.drives = [CameraDrive(cfg) for cfg in self.configs]
        centers = grid_centers(scenario.grid, scenario.area_m)
        self.network = VirtualNetwork(scenario, centers, rng_network)
        self.perceivers = Perceivers(centers, scenario.sensing_factor * scenario.actuation_radius_m,
                                     scenario.loc_error_m, rng_perceivers)
        self.metrics = Metrics(scenario, self.targets, n)
        self.loop = EventLoop()
        self.offsets = list(clock_offsets_s or [0.0] * n)
        self.rates = [1.0 + p * 1e-6 for p in (clock_drifts_ppm or [0.0] * n)]
        self._timer_at: list[float | None] = [None] * n
        self._pending: list[Judgement | None] = [None] * n
        self._busy = [False] * n
        phases = rng_phase.uniform(0.0, scenario.timers.scheduler_s, n)
        for k in range(n):
            self.loop.schedule(float(phases[k]), TIMER, self._start, k)
        self.loop.schedule(0.0, SAMPLE, self._sample, 0)

    # --- clocks ---------------------------------------------------------------------------

    def local(self, k: int, t: float) -> float:
        return t * self.rates[k] + self.offsets[k]

    def true_time(self, k: int, local: float) -> float:
        return (local - self.offsets[k]) / self.rates[k]

    # --- driving one camera --------------------------------------------------------------

    def _start(self, k: int) -> None:
        t = self.loop.now
        self.managers[k].start(self.local(k, t))
        self._service(k, t)

    def _service(self, k: int, t: float) -> None:
        """Execute what camera ``k`` wants done, then re-arm its timer."""
        mgr = self.managers[k]
        local = t * self.rates[k] + self.offsets[k]
        actions = mgr.drain_actions(local)
        while actions:
            for action in actions:
                self._execute(k, t, action)
            actions = mgr.drain_actions(local)
        busy = mgr.state is not State.IDLE
        if busy != self._busy[k]:
            self._busy[k] = busy
            self.metrics.state_changed(k, t, busy)
        deadline = mgr.get_timer()
        if deadline is not None:
            at = max((deadline - self.offsets[k]) / self.rates[k], t)
            if at != self._timer_at[k]:
                self._timer_at[k] = at
                self.loop.schedule(at, TIMER, self._on_timer, k, at, deadline)

    def _on_timer(self, k: int, at: float, deadline: float) -> None:
        if self._timer_at[k] != at:
            return  # superseded
        self._timer_at[k] = None
        t = self.loop.now
        local = max(self.local(k, t), deadline)
        mgr = self.managers[k]
        mgr.handle_pose(local, *self.drives[k].pose(t))
        mgr.handle_timer(local)
        self._service(k, t)

    def _execute(self, k: int, t: float, action) -> None:
        mgr = self.managers[k]
        if isinstance(action, Send):
            for j, latency in self.network.broadcast(k):
                self.loop.schedule(t + latency, DELIVERY, self._deliver, j, k, action.message)
        elif isinstance(action, MoveTo):
            arrival, token = self.drives[k].move_to(t, action.x, action.y, action.orientation_deg)
            self.loop.schedule(arrival, DRIVE, self._arrived, k, token)
        elif isinstance(action, Stop):
            self.drives[k].stop(t)
        elif isinstance(action, Capture):
            judgement = self.drives[k].judge(t, action.target_id, self.targets)
            self._pending[k] = judgement
            mgr.handle_capture_result(self.local(k, t), action.target_id, judgement.success)
        elif isinstance(action, CaptureDone):
            judgement = self._pending[k]
            self._pending[k] = None
            if judgement is not None and judgement.target_id == action.report.target_id:
                self.metrics.capture_done(k, judgement, t)
        elif isinstance(action, CenterMoved):
            self.network.move(k, action.x, action.y)

    def _deliver(self, j: int, sender: int, message) -> None:
        t = self.loop.now
        local = self.local(j, t)
        mgr = self.managers[j]
        if isinstance(message, TIM):
            mgr.handle_tim(local, message, sender)
        elif isinstance(message, Heartbeat):
            mgr.handle_heartbeat(local, message)
        elif isinstance(message, CenterOfMovementUpdate):
            mgr.handle_com(local, message)
        self._service(j, t)

    def _arrived(self, k: int, token: int) -> None:
        drive = self.drives[k]
        if token != drive.token:
            return  # a motion since replaced
        t = self.loop.now
        local = self.local(k, t)
        mgr = self.managers[k]
        mgr.handle_pose(local, *drive.pose(t))
        mgr.handle_arrived(local)
        self._service(k, t)

    # --- perceivers ---------------------------------------------------------------------

    def _sample(self, tick: int) -> None:
        t = self.loop.now
        listeners: dict[int, list[int]] = {}
        for k, mgr in enumerate(self.managers):
            listeners.setdefault(mgr.perceiver_id, []).append(k)
        t_occ = timestamp_ms(t)  # perceivers keep true time (NTP, §3.2)
        for p, (ids, xs, ys) in self.perceivers.sample(t, self.targets, set(listeners)).items():
            # The TIM fields, in wire units (DESIGN.md §4), without building TIM objects.
            x_mm = np.clip(np.round(xs * 1000.0), -(2**31), 2**31 - 1).astype(np.int64)
            y_mm = np.clip(np.round(ys * 1000.0), -(2**31), 2**31 - 1).astype(np.int64)
            for k in listeners[p]:
                kept = self.network.keep_requests(ids.size)
                if kept.any():
                    batch = (ids[kept].tolist(), x_mm[kept].tolist(), y_mm[kept].tolist(), t_occ)
                    self.loop.schedule(t + self.network.request_latency(), DELIVERY, self._deliver_requests, k, batch)
        nxt = (tick + 1) / self.scenario.perceiver_rate_hz
        if nxt <= self.scenario.duration_s:
            self.loop.schedule(nxt, SAMPLE, self._sample, tick + 1)

    def _deliver_requests(self, k: int, batch: tuple) -> None:
        t = self.loop.now
        self.managers[k].handle_requests(self.local(k, t), *batch)
        self._service(k, t)

    # --- running --------------------------------------------------------------------------

    def run(self, on_progress: Callable[[float], None] | None = None) -> dict:
        started = time.perf_counter()
        self.loop.run(self.scenario.duration_s, on_progress)
        return self.metrics.report(time.perf_counter() - started)


def simulate(scenario: ScenarioConfig, on_progress: Callable[[float], None] | None = None) -> dict:
    """Run ``scenario`` and return the report of DESIGN.md §8."""
    return Simulation(scenario).run(on_progress)
