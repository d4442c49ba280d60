"""Driver 2, the discrete-event simulator: the world of DESIGN.md §7 driving the cameras' cores.

Each camera is a :class:`~acn_mw.camera.CameraCore` built from the same ``NodeConfig`` its
daemon would read (``acn config grid``); this module is only its I/O glue, like the daemon's:
it reads inputs — bytes delivered by the virtual network (:mod:`acn_mw.sim.network`: range,
latency, loss), the perceivers' 30-byte target requests, the drive's state and arrivals
(:class:`~acn_mw.layer0_sensing.sim_drive.SimulatedDrive`, the plant ``acn world`` serves
too), the plant's ground-truth judgement of captures (:mod:`acn_mw.sim.plant`) and timers —,
calls the core, and executes its actions. Time here is true time; every camera sees its own
local clock (:class:`~acn_mw.layer0_sensing.clock.LocalClock` on simulated time, with an
offset and a drift, DESIGN.md §6), corrected by the clock actions the core asks for. With
``[clocks] views`` the cameras also get frames (:mod:`acn_mw.sim.views`) and run their clock
task — ACFSync, resynchronising those clocks as the daemons would — and the report gains a
``clocks`` key: how far the cameras' clocks were from true time at the start and at the end.
With a fault schedule (:mod:`acn_mw.sim.faults`: kill, freeze, delay, loss, partition) the
report gains ``faults``, ``takeover`` and ``stuck_scheduled``; an interrupted run (Ctrl-C)
reports what it counted so far, marked ``partial``.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from contextlib import contextmanager
from functools import partial

from acn_mw.camera import CameraCore, CenterMoved, NeighbourFound, NeighbourLost
from acn_mw.config.faults import FaultSchedule
from acn_mw.config.grid import grid_centers, node_config
from acn_mw.config.node import NodeConfig
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer1_comm.channels import MEMO_SIZE, TARGET_REQUEST, TIM_CAMERA, DecodeMemo, Transmit
from acn_mw.layer1_comm.wire import timestamp_ms
from acn_mw.layer3_coordination.actions import (
    AdjustClock,
    Capture,
    CaptureDone,
    ListenSync,
    MoveTo,
    SetClockRate,
    Stop,
)
from acn_mw.logs import camera_log
from acn_mw.sim.engine import DELIVERY, DRIVE, FRAME, SAMPLE, TIMER, EventLoop
from acn_mw.sim.faults import SimFaults
from acn_mw.sim.metrics import Metrics
from acn_mw.sim.network import VirtualNetwork
from acn_mw.sim.perceivers import Perceivers
from acn_mw.sim.plant import CameraOptics, Judgement, judge_capture, simulated_drive
from acn_mw.sim.seeds import streams
from acn_mw.sim.targets import TargetPopulation
from acn_mw.sim.views import CameraViews


MEMO_PER_CAMERA = 64
"""Decoded messages the cameras' shared memo keeps, per camera: at the thesis's density a sampling
instant delivers about 40 target requests per camera, and the same bytes from the next perceiver
that senses the target come within it (DecodeMemo)."""


class Simulation:
    def __init__(self, scenario: ScenarioConfig, configs: list[NodeConfig] | None = None,
                 clock_offsets_s: list[float] | None = None, clock_drifts_ppm: list[float] | None = None,
                 faults: FaultSchedule | None = None):
        self.scenario = scenario
        n = scenario.cameras
        rng = streams(scenario.seed)
        self.targets = TargetPopulation.generate(scenario, rng.targets)
        clocks = scenario.clocks
        self.configs = configs or [node_config(scenario, k) for k in range(n)]
        if clocks.views != "none":
            self.configs = [with_views(cfg, clocks.fps) for cfg in self.configs]
        self.loop = EventLoop()
        now = partial(getattr, self.loop, "now")  # the simulated time, read without a Python frame (issue 17)
        self._memo = DecodeMemo(max(MEMO_SIZE, MEMO_PER_CAMERA * n))
        self.cores = [CameraCore(cfg, camera_log("acn.camera", cfg.id), self._memo) for cfg in self.configs]
        self.drives = [simulated_drive(cfg, now) for cfg in self.configs]
        self.optics = [CameraOptics.of(cfg) for cfg in self.configs]
        offsets = clock_offsets_s or rng.clocks.uniform(-clocks.offset_max_s, clocks.offset_max_s, n).tolist()
        drifts = clock_drifts_ppm or rng.clocks.uniform(-clocks.drift_max_ppm, clocks.drift_max_ppm, n).tolist()
        self.clocks = [LocalClock(offset, drift, monotonic=now, wall=_midnight) for offset, drift in zip(offsets, drifts)]
        self._clock_start = list(offsets)
        self._clock_actions = {"steps": 0, "rate_corrections": 0}
        centers = grid_centers(scenario.grid, scenario.area_m)
        self.network = VirtualNetwork(scenario, centers, rng.network)
        self._relay_rng = rng.relay
        relay = scenario.drofacn.observed_by_perceivers
        self.perceivers = Perceivers(centers, scenario.sensing_factor * scenario.actuation_radius_m,
                                     scenario.loc_error_m, rng.perceivers, relay=relay)
        self.metrics = Metrics(scenario, self.targets, n)
        self._timer_at: list[float | None] = [None] * n
        self._deadline: list[float | None] = [None] * n
        """The core's local deadline that ``_timer_at`` was last found for; None after its clock changed."""
        self._pending: list[Judgement | None] = [None] * n
        self._listeners: dict[int, list[int]] | None = None
        """Perceiver → the cameras listening to it; found again after a center of movement moved."""
        self._execute_action = {Transmit: self._transmit, MoveTo: self._move_to, Stop: self._stop, Capture: self._capture,
                                CaptureDone: self._capture_done, CenterMoved: self._center_moved,
                                ListenSync: self._listen_sync, AdjustClock: self._adjust_clock,
                                SetClockRate: self._set_clock_rate, NeighbourFound: _ignore, NeighbourLost: _ignore}
        phases = rng.phase.uniform(0.0, scenario.timers.scheduler_s, n)
        for k in range(n):
            self.loop.schedule(float(phases[k]), TIMER, self._start, k)
        self.loop.schedule(0.0, SAMPLE, self._sample, 0)
        self.views = CameraViews(clocks, scenario.grid, scenario.duration_s, rng.clocks) if clocks.views != "none" else None
        if self.views is not None:
            for k in range(n):  # the first frame exposed after the camera started
                first = math.floor((phases[k] - self.views.exposure(k, 0)) * clocks.fps) + 1
                self.loop.schedule(self.views.exposure(k, first), FRAME, self._frame, k, first)
        self.faults = SimFaults(self, faults, scenario.seed) if faults is not None and faults.fault else None

    # --- driving one camera --------------------------------------------------------------

    def _absent(self, k: int, callback=None, *args) -> bool:
        """A camera the fault schedule killed or froze takes no input (a frozen one's drive
        events wait for its thaw: ``callback(*args)``)."""
        return self.faults is not None and self.faults.absent(k, callback, *args)

    def _start(self, k: int) -> None:
        if self._absent(k, self._start, k):
            return
        self.cores[k].start(self.clocks[k].now())
        self._service(k)

    def _service(self, k: int) -> None:
        """Execute what camera ``k`` wants done, then re-arm its timer."""
        core, clock = self.cores[k], self.clocks[k]
        execute = self._execute_action
        while core.has_actions():  # most inputs leave nothing to do: no drain, no clock reading
            actions = core.drain_actions(clock.now())
            if not actions:
                break
            for action in actions:
                execute[type(action)](k, action)
        deadline = core.get_timer()
        if deadline is not None and (deadline != self._deadline[k] or self._timer_at[k] is None):
            # The same local deadline, on the same clock, with its timer pending, would give the same
            # instant: most inputs leave the core's timer where it was (issue 17).
            self._deadline[k] = deadline
            at = max(clock.monotonic_at(deadline), self.loop.now)
            if at != self._timer_at[k]:
                self._timer_at[k] = at
                self.loop.schedule(at, TIMER, self._on_timer, k, at, deadline)

    def _on_timer(self, k: int, at: float, deadline: float) -> None:
        if self._timer_at[k] != at or (self.faults is not None and self.faults.absent(k)):
            return  # superseded, or no timers run (a thaw re-arms it)
        self._timer_at[k] = None
        local = max(self.clocks[k].now(), deadline)
        self._drive_state(k, local)
        self.cores[k].handle_timer(local)
        self._service(k)

    def _drive_state(self, k: int, local: float) -> None:
        self.cores[k].drive_state(local, *self.drives[k].motion_at(self.loop.now))

    def _deliver(self, j: int, sender: int, channel: str, data: bytes) -> None:
        if self.faults is not None and self.faults.absent(j):  # self._absent(j), inline: the commonest event
            return
        self.cores[j].receive(self.clocks[j].now(), channel, sender, data)
        self._service(j)

    def _left(self, j: int, node: int) -> None:
        """Camera ``node``'s liveliness token withdrawn, as camera ``j`` hears it."""
        if self._absent(j):
            return
        self.cores[j].neighbour_left(self.clocks[j].now(), node)
        self._service(j)

    def _frame(self, k: int, j: int) -> None:
        """Camera ``k``'s frame ``j``, exposed now, stamped with its local clock (as the daemon's)."""
        if not self._absent(k):
            self.cores[k].frame(self.clocks[k].now(), self.views.frame(k, j))
            self._service(k)
        nxt = self.views.exposure(k, j + 1)
        if nxt <= self.scenario.duration_s:
            self.loop.schedule(nxt, FRAME, self._frame, k, j + 1)

    def _arrived(self, k: int, move_id: int) -> None:
        if self._absent(k, self._arrived, k, move_id):
            return
        local = self.clocks[k].now()
        self._drive_state(k, local)
        self.cores[k].arrived(local, move_id)
        self._service(k)

    # --- actions ---------------------------------------------------------------------------

    def _transmit(self, k: int, action: Transmit) -> None:
        t = self.loop.now
        if self.faults is not None:
            self.faults.transmitted(t, k, action)
        self.loop.schedule_after(self.network.broadcast(k, action.channel, t), DELIVERY, self._deliver, k,
                                 action.channel, action.data)
        if self.perceivers.relay and action.channel == TIM_CAMERA:
            self._relay_to_perceivers(k, action.data)

    def _relay_to_perceivers(self, k: int, data: bytes) -> None:
        """The perceivers within transmission range of camera ``k`` hear its observed TIM, as
        cameras do: after a latency, lost with the camera-to-camera loss (draws of their own
        stream, so the network's draws stay those of a run without the relay)."""
        tim = self._memo.decode(TIM_CAMERA, data)  # the message its receivers will decode
        if not tim.observed:
            return
        net = self.network
        if net.loss_c2c > 0 and self._relay_rng.random() < net.loss_c2c:
            return
        x, y = net.centers[k]
        self.loop.schedule(self.loop.now + float(self._relay_rng.uniform(*net.latency)), DELIVERY,
                           self.perceivers.hear_observed, tim.target_id, tim.camera_id, float(x), float(y), net.range)

    def _move_to(self, k: int, action: MoveTo) -> None:
        t = self.loop.now
        arrival = self.drives[k].go(t, action.x, action.y, action.orientation_deg)
        self.loop.schedule(arrival, DRIVE, self._arrived, k, action.move_id)
        self.metrics.state_changed(k, t, True)

    def _stop(self, k: int, action: Stop) -> None:
        t = self.loop.now
        self.drives[k].halt(t)
        self.metrics.state_changed(k, t, False)

    def _capture(self, k: int, action: Capture) -> None:
        t = self.loop.now
        x, y, _, _, orientation_deg = self.drives[k].motion_at(t)
        judgement = judge_capture(self.optics[k], self.targets, action.target_id, t, x, y, orientation_deg)
        self._pending[k] = judgement
        self.cores[k].capture_result(self.clocks[k].now(), action.target_id, judgement.success)

    def _capture_done(self, k: int, action: CaptureDone) -> None:
        t = self.loop.now
        judgement, self._pending[k] = self._pending[k], None
        if judgement is not None and judgement.target_id == action.report.target_id:
            self.metrics.capture_done(k, judgement, t)
        self.metrics.state_changed(k, t, False)

    def _center_moved(self, k: int, action: CenterMoved) -> None:
        self.network.move(k, action.x, action.y)
        self._listeners = None  # the perceiver it listens to may change

    def _listen_sync(self, k: int, action: ListenSync) -> None:
        self.network.listen_sync(k, action.node_ids)

    def _adjust_clock(self, k: int, action: AdjustClock) -> None:
        self.clocks[k].adjust(action.delta_s)
        self._deadline[k] = None
        self._clock_actions["steps"] += 1

    def _set_clock_rate(self, k: int, action: SetClockRate) -> None:
        self.clocks[k].set_rate(self.clocks[k].rate * action.factor)
        self._deadline[k] = None
        self._clock_actions["rate_corrections"] += 1

    # --- perceivers ---------------------------------------------------------------------

    def _sample(self, tick: int) -> None:
        t = self.loop.now
        listeners = self._listeners
        if listeners is None:  # a center of movement moved since the last sample (ENRA)
            listeners = self._listeners = {}
            for k, core in enumerate(self.cores):
                listeners.setdefault(core.perceiver_id, []).append(k)
        t_occ = timestamp_ms(t)  # perceivers keep true time (NTP, §3.2)
        for p, payloads in self.perceivers.requests(t, self.targets, set(listeners), t_occ).items():
            for k in listeners[p]:
                batch = self.network.kept_requests(payloads)
                if batch:
                    self.loop.schedule(t + self.network.request_latency(), DELIVERY, self._deliver_requests, k, p,
                                       batch)
        nxt = (tick + 1) / self.scenario.perceiver_rate_hz
        if nxt <= self.scenario.duration_s:
            self.loop.schedule(nxt, SAMPLE, self._sample, tick + 1)

    def _deliver_requests(self, k: int, perceiver: int, batch: list[bytes]) -> None:
        """One sampling instant's requests of one perceiver, as the daemon drains them from its inbox."""
        if self._absent(k):
            return
        core, now = self.cores[k], self.clocks[k].now()
        receive = core.receive
        for data in batch:
            receive(now, TARGET_REQUEST, perceiver, data)
        self._service(k)

    # --- running --------------------------------------------------------------------------

    def run(self, on_progress: Callable[[float], None] | None = None) -> dict:
        started = time.perf_counter()
        interrupted = False
        try:
            with _quiet_collector():
                self.loop.run(self.scenario.duration_s, on_progress)
        except KeyboardInterrupt:
            interrupted = True
            self.metrics.t1 = max(self.metrics.t0, min(self.loop.now, self.metrics.t1))
        report = self.metrics.report(time.perf_counter() - started)
        if interrupted:
            report.update(sim_seconds=self.loop.now, partial=True,
                          why=f"interrupted at t = {self.loop.now:.1f} s of {self.scenario.duration_s:g} s; targets "
                              "counted up to then")
        c = self.scenario.clocks
        if c.views != "none" or c.offset_max_s or c.drift_max_ppm or any(self._clock_start):
            report["clocks"] = self._clock_report()
        if self.faults is not None:
            report.update(self.faults.report())
        return report

    def _clock_report(self) -> dict:
        """How far the cameras' clocks were from true time at the start and at the end, ms."""
        end = [clock.now() - self.loop.now for clock in self.clocks]
        start = self._clock_start
        return {"error_start_max_ms": 1000 * max(abs(e) for e in start),
                "error_end_max_ms": 1000 * max(abs(e) for e in end),
                "error_end_rms_ms": 1000 * math.sqrt(sum(e * e for e in end) / len(end)),
                "spread_start_ms": 1000 * (max(start) - min(start)), "spread_end_ms": 1000 * (max(end) - min(end)),
                **self._clock_actions}


YOUNG_THRESHOLD = 20_000
"""Allocations between two collections of the youngest generation during a run (CPython's
default: 700). Most of a run's objects — decoded messages, tuples of the event heap — die
young; collected less often, fewer of them survive into the older generations, whose
collections traverse the whole heap (issue 17: the collector's share grew with the heap,
1.4 → 6.5 % over a 16×16 run)."""


@contextmanager
def _quiet_collector():
    """The garbage collector during a run: what the set-up made (configs, cores, the
    population's arrays) frozen — it lives as long as the run, so no collection need traverse
    it — and the young generation collected every ``YOUNG_THRESHOLD`` allocations; both
    undone after the run. Collection decides nothing in the cores, so a run computes the same."""
    threshold = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(YOUNG_THRESHOLD, *threshold[1:])
    try:
        yield
    finally:
        gc.set_threshold(*threshold)
        gc.unfreeze()


def with_views(cfg: NodeConfig, fps: float) -> NodeConfig:
    """A camera of the grid given frames (rendered by the simulator at ``fps``): it runs the clock task."""
    data = cfg.model_dump()
    data["frames"].update(source="synthetic", fps=fps)
    data["acfsync"].update(fps=fps, process_width=0)
    return NodeConfig.model_validate(data)


def _midnight() -> float:
    """The simulated wall clock at the start: every camera's local clock counts from 00:00."""
    return 0.0


def _ignore(k: int, action) -> None:
    """The simulator keeps no log of the neighbourhood's changes."""


def runner(scenario: ScenarioConfig, faults: FaultSchedule | None = None):
    """What runs ``scenario``: the simulator of the cameras' cores, or for ``policy = "oracle"``
    the clairvoyant planner (:mod:`acn_mw.sim.oracle`, no fault schedule); both have
    ``run(on_progress) -> report``."""
    if scenario.policy == "oracle":
        from acn_mw.sim.oracle import ClairvoyantPlanner

        return ClairvoyantPlanner(scenario)
    return Simulation(scenario, faults=faults)


def simulate(scenario: ScenarioConfig, on_progress: Callable[[float], None] | None = None,
             faults: FaultSchedule | None = None) -> dict:
    """Run ``scenario`` (with a fault schedule) and return the report of DESIGN.md §8."""
    return runner(scenario, faults).run(on_progress)
