"""The Reconfiguration Manager's clock task (§4.2.5, §3.1.3; Alg. 10–11), hand-advanced ``now``."""

import math

import numpy as np
import pytest

from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import State as CoopState
from acn_mw.layer3_coordination.acfsync.resync import Mode
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState
from acn_mw.layer3_coordination.actions import (
    AdjustClock,
    ListenSync,
    MoveTo,
    Send,
    SendSync,
    SetClockRate,
)
from acn_mw.layer3_coordination.manager import ReconfigurationManager
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene
from acn_mw.sim.scenes import background, circle_camera

from .helpers import config, request

T = 0.040
OFFSET_FRAMES = 7


def with_frames(cfg: NodeConfig, **acfsync) -> NodeConfig:
    data = cfg.model_dump()
    data["frames"] = {"source": "file", "uri": "view.mkv"}
    data["acfsync"] = {**data["acfsync"], **acfsync}
    return NodeConfig.model_validate(data)


def noise_frames(n, seed=0):
    """A still camera: the same view with fresh sensor noise in every frame (so none is a duplicate)."""
    rng = np.random.default_rng(seed)
    still = background(circle_camera(0.0)).astype(np.float32)
    for _ in range(n):
        yield np.clip(still + rng.normal(0, 2.0, still.shape), 0, 255).astype(np.uint8)


class Camera:
    """One camera's driver: a local clock as an offset to true time, the manager, what it did."""

    def __init__(self, cfg, offset_s):
        self.m = ReconfigurationManager(cfg)
        self.offset = offset_s
        self.adjustments, self.heartbeats, self.moves = [], 0, 0
        self.m.start(self.local(0.0))

    def local(self, t):
        return t + self.offset

    def step(self, t, wire, other_id):
        now = self.local(t)
        deadline = self.m.get_timer()
        if deadline is not None and now >= deadline:
            self.m.handle_timer(now)
        for action in self.m.drain_actions(now):
            if isinstance(action, SendSync):
                wire.append((t + 0.004, other_id, self.m.node_id, action.message.encode()))
            elif isinstance(action, AdjustClock):
                self.offset += action.delta_s
                self.adjustments.append(action)
            elif isinstance(action, Send) and isinstance(action.message, Heartbeat):
                self.heartbeats += 1
            elif isinstance(action, MoveTo):
                self.moves += 1


def run_pair(views, a_cfg, b_cfg, b_offset):
    a, b = Camera(a_cfg, 100.0), Camera(b_cfg, 100.0 + b_offset)
    wire = []  # (deliver at true time, to, from, bytes)
    for k in range(len(views[0])):
        t = k * T
        for cam, other, frame in ((a, b, views[0][k]), (b, a, views[1][k])):
            for msg in [w for w in wire if w[0] <= t and w[1] == cam.m.node_id]:
                wire.remove(msg)
                cam.m.handle_sync(cam.local(t), msg[3], msg[2])
            cam.m.handle_frame(cam.local(t), frame)
            cam.step(t, wire, other.m.node_id)
    return a, b


def test_two_managers_agree_on_seven_frames_and_correct_their_clocks(two_views):
    a_cfg = with_frames(config(0), view_neighbours=[1])
    b_cfg = with_frames(config(1), view_neighbours=[0])
    a, b = run_pair(two_views, a_cfg, b_cfg, OFFSET_FRAMES * T)
    ok = [[r for r in cam.m.clock_sync.measurements if r["ok"]] for cam in (a, b)]
    assert ok[0] and ok[1], (a.m.clock_sync.measurements, b.m.clock_sync.measurements)
    # One exchange: both computed θ from the same two curves; B's clock is 7 ± 1 frames ahead.
    assert {ok[0][0]["role"], ok[1][0]["role"]} == {"initiator", "responder"}
    assert ok[0][0]["offset_s"] == pytest.approx(ok[1][0]["offset_s"])
    assert abs(ok[0][0]["peer_offset_frames"] - OFFSET_FRAMES) <= 1.0
    assert abs(ok[1][0]["peer_offset_frames"] + OFFSET_FRAMES) <= 1.0
    # Split correction: each stepped half; the clocks now agree to within a frame.
    assert len(a.adjustments) == 1 and len(b.adjustments) == 1
    assert a.adjustments[0].delta_s == pytest.approx(-b.adjustments[0].delta_s)
    assert abs(b.offset - a.offset) <= T
    # The next resynchronisation is due δ/ρ = 4,000 s later; DRofACN's heartbeats went on.
    for cam in (a, b):
        sync = cam.m.clock_sync
        assert sync.scheduler.last_mode is Mode.COOPERATIVE
        assert sync.scheduler.get_timer() == pytest.approx(sync.scheduler.last_sync + 4000.0)
        assert cam.heartbeats >= 2
        assert sync.coop.state is CoopState.IDLE


def test_without_frames_there_is_no_clock_task_and_drofacn_runs():
    m = ReconfigurationManager(config(0))  # [frames] source = "none", as every grid config
    assert m.cfg.acfsync.enabled and m.clock_sync is None
    m.start(0.0)
    m.handle_frame(0.0, np.zeros((288, 352, 3), np.uint8))  # ignored
    m.handle_sync(0.0, b"\x81\xa1v\x01", 1)  # ignored
    m.handle_tim(0.0, request(7, -2.0, 12.5, 0.0), None)  # a target walking +x at 1.5 m/s
    m.handle_tim(1.0, request(7, -0.5, 12.5, 1.0), None)
    m.handle_timer(1.0)
    actions = m.drain_actions(1.0)
    assert any(isinstance(x, MoveTo) for x in actions)
    assert not any(isinstance(x, (SendSync, ListenSync, AdjustClock)) for x in actions)


def test_a_moving_camera_does_not_listen_and_an_idle_scheduler_is_no_timer():
    cfg = with_frames(config(0), view_neighbours=[1])
    m = ReconfigurationManager(cfg)
    m.start(0.0)
    assert m.drain_actions(0.0) == [ListenSync(frozenset({1}))]
    sync = m.clock_sync
    frames = noise_frames(130)
    # DRofACN drives the camera (a target was scheduled): every frame counts as Moving.
    m.handle_tim(0.0, request(7, -2.0, 12.5, 0.0), None)
    m.handle_tim(1.0, request(7, -0.5, 12.5, 1.0), None)
    m.handle_timer(1.0)
    assert any(isinstance(x, MoveTo) for x in m.drain_actions(1.0))
    for k in range(75):
        m.handle_frame(1.0 + k * T, next(frames))
    assert m.state.name == "MOVING"
    assert sync.meter.state is MotionState.MOVING and sync.coop.state is CoopState.IDLE
    # The scheduler is due but cannot act: it gives no timer in the past (no busy loop).
    assert sync.get_timer() is None
    # At rest (the target arrived, observed, processed) the still view calms the meter: after
    # listen_after_s the camera is Listening and the cooperative core is armed with camera 1.
    m.handle_arrived(3.5)
    m.handle_capture_result(4.5, 7, True)
    for k in range(55):
        now = 4.6 + k * T
        if m.get_timer() <= now:
            m.handle_timer(now)
        m.handle_frame(now, next(frames))
    assert m.state.name == "IDLE"
    assert sync.meter.state is MotionState.LISTENING
    assert sync.coop.state is CoopState.ARMED and sync.coop.peer == 1
    assert sync.scheduler.mode is Mode.COOPERATIVE


def test_view_neighbours_default_to_the_neighbours_in_range():
    m = ReconfigurationManager(with_frames(config(0)))
    m.start(0.0)
    assert m.clock_sync.view_neighbours == frozenset()
    m.handle_heartbeat(0.1, Heartbeat(1, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500))
    assert m.clock_sync.view_neighbours == {1}
    assert ListenSync(frozenset({1})) in m.drain_actions(0.1)
    m.handle_neighbour_left(0.2, 1)
    assert m.clock_sync.view_neighbours == frozenset()
    assert ListenSync(frozenset()) in m.drain_actions(0.2)


def test_bad_sync_bytes_are_counted_not_raised():
    m = ReconfigurationManager(with_frames(config(0), view_neighbours=[1]))
    m.start(0.0)
    m.handle_sync(0.1, b"\xc1 not msgpack", 1)
    m.handle_sync(0.2, b"\x80", 1)
    assert m.clock_sync.report()["bad_messages"] == 2


def test_beacon_in_view_sets_the_clock_by_mode_1():
    scene = BeaconScene()
    start = 43_200.0  # beacon time of the first frame: noon
    renderer = BeaconRenderer(scene, start, int(4.5 * scene.fps), np.random.default_rng(3))
    m = ReconfigurationManager(with_frames(config(0), beacon_in_view=True))
    local0 = 50_000.0  # the camera's clock is 6,800 s off
    m.start(local0)
    adjust, j = feed_until_adjusted(m, renderer, local0, scene.fps)
    (step,) = adjust
    assert step.mode == "beacon"
    exposure0 = renderer.exposure_start(0)  # beacon time at which frame 0's exposure starts
    assert abs(local0 + step.delta_s - exposure0) < 1.0 / scene.fps
    sync = m.clock_sync
    # The schedule moved with the clock: the next resynchronisation is δ/ρ after this one, on
    # the corrected clock (not 6,800 s later).
    corrected = local0 + step.delta_s + j / scene.fps
    assert sync.scheduler.last_sync == pytest.approx(corrected)
    assert sync.scheduler.get_timer() == pytest.approx(corrected + 4000.0)
    assert sync.scheduler.last_mode is Mode.BEACON and sync.scheduler.clock_is_reference(corrected + 10.0)
    assert sync.receiver is None  # decoding stops until the next resynchronisation


def test_failed_beacon_falls_back_to_mode_2_once():
    cfg = with_frames(config(0), view_neighbours=[1], beacon_in_view=True, beacon_timeout_s=1.0, retry_s=1.0,
                      listen_after_s=0.5)
    m = ReconfigurationManager(cfg)
    m.start(0.0)
    sync = m.clock_sync
    assert sync.scheduler.mode is Mode.BEACON and sync.receiver is not None
    frames = noise_frames(80)  # no beacon in these
    modes = []
    for k in range(80):
        now = k * T
        if m.get_timer() <= now:
            m.handle_timer(now)
        m.handle_frame(now, next(frames))
        modes.append(sync.scheduler.mode)
    # mode 1 for 1 s, a failed attempt, then (1 s later) mode 2 with the view neighbour.
    assert modes[0] is Mode.BEACON and Mode.COOPERATIVE in modes
    assert modes.index(Mode.COOPERATIVE) * T == pytest.approx(2.0, abs=2 * T)
    assert sync.coop.state is CoopState.ARMED
    failures = [r for r in sync.measurements if not r["ok"]]
    assert failures[0]["mode"] == "beacon" and failures[0]["reason"] == "no beacon frame decoded"
    assert math.isclose(sync.scheduler.get_timer(), modes.index(Mode.COOPERATIVE) * T + max(1.0, 5.0 + 6.0),
                        abs_tol=2 * T)


def feed_until_adjusted(m, renderer, local0, fps, first=0):
    """Feed the rendered beacon frames from ``first`` on; the first clock step and its frame."""
    for j in range(first, renderer.frames):
        now = local0 + j / fps
        if m.get_timer() is not None and m.get_timer() <= now:
            m.handle_timer(now)
        m.handle_frame(now, renderer.frame(j))
        adjust = [x for x in m.drain_actions(now) if isinstance(x, AdjustClock)]
        if adjust:
            return adjust, j
    return [], None


def test_auto_finds_the_beacon_in_view_and_sets_the_clock_by_mode_1():
    scene = BeaconScene(clutter=0.3, jpeg_quality=75)
    renderer = BeaconRenderer(scene, 43_200.0, int(12 * scene.fps), np.random.default_rng(5))
    m = ReconfigurationManager(with_frames(config(0)))  # beacon_in_view = "auto" by default
    assert m.cfg.acfsync.beacon_in_view == "auto"
    local0 = 50_000.0
    m.start(local0)
    sync = m.clock_sync
    assert sync.scheduler.mode is None and not sync.scheduler.beacon_in_view  # nothing to sync with yet
    adjust, j = feed_until_adjusted(m, renderer, local0, scene.fps)
    (step,) = adjust
    assert step.mode == "beacon" and j / scene.fps < 8.0  # Listening after 2 s, then a beacon frame or two
    assert abs(local0 + step.delta_s - renderer.exposure_start(0)) < 1.0 / scene.fps
    assert sync.scheduler.beacon_in_view and sync.scheduler.last_mode is Mode.BEACON
    assert sync.report()["beacon_in_view"] and sync.receiver is None and sync.watch is not None
    # The watch goes on: later beacon frames keep the beacon in view, without stepping the clock.
    local0 += step.delta_s
    seen = sync.beacon_seen
    assert feed_until_adjusted(m, renderer, local0, scene.fps, first=j + 1) == ([], None)
    assert sync.beacon_seen > seen + 2.0 and sync.scheduler.beacon_in_view


def test_auto_beacon_out_of_view_falls_back_to_mode_2():
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(14 * scene.fps), np.random.default_rng(3))
    cfg = with_frames(config(0), view_neighbours=[1], beacon_lost_s=3.0)
    m = ReconfigurationManager(cfg)
    m.start(0.0)
    sync = m.clock_sync
    # No beacon yet and a view neighbour: mode 2 at once (once Listening).
    frames = noise_frames(400)
    for k in range(60):
        m.handle_frame(k * T, next(frames))
    assert sync.scheduler.mode is Mode.COOPERATIVE and not sync.scheduler.beacon_in_view
    sync.handle_timer(sync.get_timer())  # that attempt ends without an event: no answer from camera 1
    assert sync.scheduler.mode is None
    # The beacon comes into view after the retry period: the next attempt is mode 1, with the
    # frame the watch decoded.
    local0 = sync.get_timer() + 10.0
    adjust, j = feed_until_adjusted(m, renderer, local0, scene.fps, first=int(2.4 * scene.fps))
    assert adjust and adjust[0].mode == "beacon"
    assert sync.scheduler.beacon_in_view
    # It leaves the view: beacon_lost_s later it is out of view again.
    now = local0 + adjust[0].delta_s + (j + 1) / scene.fps
    for k in range(int(4.0 / T)):
        m.handle_frame(now + k * T, next(frames))
    assert not sync.scheduler.beacon_in_view and not sync.report()["beacon_in_view"]


def test_beacon_in_view_false_never_looks_for_one():
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(6 * scene.fps), np.random.default_rng(3))
    m = ReconfigurationManager(with_frames(config(0), beacon_in_view=False))
    m.start(50_000.0)
    assert m.clock_sync.watch is None
    assert feed_until_adjusted(m, renderer, 50_000.0, scene.fps) == ([], None)
    assert not m.clock_sync.scheduler.beacon_in_view and m.clock_sync.beacon_seen is None


def test_a_drifting_clock_is_resynchronised_every_period_and_its_rate_corrected():
    """The whole loop of §3.1.3 with Eq. 5.5 beyond the thesis: a clock 800 ppm fast, ρ_max =
    1,000 ppm (δ/ρ = 40 s), a beacon in view (found by the watch). Every period a beacon fix steps
    it back by about 32 ms; once three fixes span half a period the fitted drift corrects the
    rate, and the next fix finds almost nothing left to correct."""
    fps, period = 25.0, 40.0
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(200 * fps), np.random.default_rng(7))
    true_s = [0.0]  # seconds since the renderer's start
    clock = LocalClock(0.3, 800.0, monotonic=lambda: true_s[0], wall=lambda: 43_200.0)
    m = ReconfigurationManager(with_frames(config(0), max_drift_ppm=1000.0, beacon_lost_s=3.0))
    m.start(clock.now())
    assert m.clock_sync.scheduler.period_s == pytest.approx(period)
    steps, rates, j = [], [], 0
    while len(steps) < 5 and j < renderer.frames:
        true_s[0] = renderer.exposure_start(j) - 43_200.0
        now = clock.now()
        if m.get_timer() is not None and m.get_timer() <= now:
            m.handle_timer(now)
        m.handle_frame(now, renderer.frame(j))
        stepped = False
        for action in m.drain_actions(now):
            if isinstance(action, AdjustClock):
                clock.adjust(action.delta_s)
                steps.append((true_s[0], action.delta_s))
                stepped = True
            elif isinstance(action, SetClockRate):
                clock.set_rate(clock.rate * action.factor)
                rates.append((len(steps), action.drift_ppm))
        # Between resynchronisations the camera is not watched frame by frame: skip to 3 s before
        # the next one is due (the watch then has to find the beacon again).
        due = m.clock_sync.scheduler.get_timer()
        j = j + 1 if not stepped else j + max(1, int((due - clock.now() - 3.0) * fps))
    assert len(steps) == 5, steps
    at = [t for t, _ in steps]
    assert all(period - 1.0 < b - a < period + 10.0 for a, b in zip(at, at[1:])), at  # one per δ/ρ
    assert steps[0][1] == pytest.approx(-0.3, abs=0.005)  # the initial offset (0.3 s + 800 ppm × a few s)
    for _, delta in steps[1:3]:  # the drift of one period, before the rate is corrected
        assert delta == pytest.approx(-800e-6 * period, abs=0.006)
    (after, drift_ppm), = rates  # fitted once, from the first three
    assert after == 3 and drift_ppm == pytest.approx(800.0, abs=20.0)
    assert clock.rate == pytest.approx(1.0, abs=20e-6)
    for _, delta in steps[3:]:  # what is left: within a few ms
        assert abs(delta) < 0.003, steps
