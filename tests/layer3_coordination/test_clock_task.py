"""The clock task (§4.2.5, §3.1.3; Alg. 10–11) through the camera core, hand-advanced ``now``."""

import math

import numpy as np
import pytest

from acn_mw.config.acfsync import AcfsyncSection
from acn_mw.config.node import NodeConfig
from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer3_coordination.acfsync.cooperative.protocol import State as Exchange
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState
from acn_mw.layer3_coordination.actions import AdjustClock, ListenSync, MoveTo, SendSync, SetClockRate
from acn_mw.layer3_coordination.clock_states import ClockEvent, ClockState, next_clock_state
from acn_mw.layer3_coordination.clock_task import ClockTask
from acn_mw.layer3_coordination.states import IllegalTransition
from acn_mw.logs import camera_log
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene
from acn_mw.sim.scenes import background, circle_camera

from ..harness import Camera, Wire, config, messages, of_type, request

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


def task_of(cam: Camera) -> ClockTask:
    return cam.core.clock_task


def run_frames(cam: Camera, frames, t0: float = 0.0, fps: float = 25.0) -> list:
    """Feed ``frames`` at true times t0 + k/fps, firing timers due before each."""
    out = []
    for k, frame in enumerate(frames):
        t = t0 + k / fps
        out += cam.run_until(t)
        out += cam.frame(t, frame)
    return out


def feed_until_adjusted(cam: Camera, renderer, first=0, t0=0.0):
    """Feed the rendered beacon frames from ``first`` on; the first clock step and its frame."""
    fps = renderer.scene.fps
    for j in range(first, renderer.frames):
        t = t0 + j / fps
        cam.run_until(t)
        adjust = of_type(cam.frame(t, renderer.frame(j)), AdjustClock)
        if adjust:
            return adjust, j
    return [], None


# --- the table -------------------------------------------------------------------------------


def test_an_event_the_table_does_not_allow_names_state_and_event():
    assert next_clock_state(ClockState.SYNCED, ClockEvent.DEADLINE) is ClockState.DUE
    with pytest.raises(IllegalTransition, match="'fix' is not allowed in state synced"):
        next_clock_state(ClockState.SYNCED, ClockEvent.FIX)
    with pytest.raises(IllegalTransition, match="'start_beacon' is not allowed in state cooperative"):
        next_clock_state(ClockState.COOPERATIVE, ClockEvent.START_BEACON)


# --- mode 2 between two cameras ---------------------------------------------------------------


def test_two_cameras_agree_on_seven_frames_and_correct_their_clocks(two_views):
    wire = Wire(latency_s=0.004)
    a = wire.add(with_frames(config(0), view_neighbours=[1]), offset_s=100.0)
    b = wire.add(with_frames(config(1), view_neighbours=[0]), offset_s=100.0 + OFFSET_FRAMES * T)
    for k in range(len(two_views[0])):
        t = k * T
        wire.deliver(t)
        for cam, view in ((a, two_views[0]), (b, two_views[1])):
            cam.frame(t, view[k])
            cam.step(t)
    ok = [[r for r in task_of(cam).measurements if r["ok"]] for cam in (a, b)]
    assert ok[0] and ok[1], (task_of(a).measurements, task_of(b).measurements)
    # One exchange: both computed θ from the same two curves; B's clock is 7 ± 1 frames ahead.
    assert {ok[0][0]["role"], ok[1][0]["role"]} == {"initiator", "responder"}
    assert ok[0][0]["offset_s"] == pytest.approx(ok[1][0]["offset_s"])
    assert abs(ok[0][0]["peer_offset_frames"] - OFFSET_FRAMES) <= 1.0
    assert abs(ok[1][0]["peer_offset_frames"] + OFFSET_FRAMES) <= 1.0
    # Split correction: each stepped half; the clocks now agree to within a frame.
    steps = [of_type(cam.actions, AdjustClock) for cam in (a, b)]
    assert len(steps[0]) == 1 and len(steps[1]) == 1 and steps[0][0].mode == "cooperative"
    assert steps[0][0].delta_s == pytest.approx(-steps[1][0].delta_s)
    assert abs(b.offset - a.offset) <= T
    # The next resynchronisation is due δ/ρ = 4,000 s later; DRofACN's heartbeats went on.
    for cam in (a, b):
        task = task_of(cam)
        assert task.state is ClockState.SYNCED and task.last_mode == "cooperative"
        assert task.get_timer() == pytest.approx(task.last_sync + 4000.0)
        assert len(messages(cam.actions, "hb")) >= 2
        assert task.coop.state is Exchange.IDLE


# --- what the task knows ----------------------------------------------------------------------


def test_without_frames_there_is_no_clock_task_and_drofacn_runs():
    cam = Camera(config(0))  # [frames] source = "none", as every grid config
    assert cam.core.cfg.acfsync.enabled and cam.core.clock_task is None
    cam.frame(0.0, np.zeros((288, 352, 3), np.uint8))  # ignored
    cam.receive(0.0, "sync", 1, b"\x81\xa1v\x01")  # not even decodable; counted, ignored
    cam.request(0.0, request(7, -2.0, 12.5, 0.0))  # a target walking +x at 1.5 m/s
    cam.request(1.0, request(7, -0.5, 12.5, 1.0))
    actions = cam.run_until(1.0)
    assert of_type(actions, MoveTo) and not of_type(actions, (SendSync, ListenSync, AdjustClock))
    assert cam.core.decode_errors["sync"] == 1


def test_a_moving_camera_does_not_listen_and_a_due_task_is_no_timer():
    cam = Camera(with_frames(config(0), view_neighbours=[1]))
    task = task_of(cam)
    assert of_type(cam.actions, ListenSync) == [ListenSync(frozenset({1}))]
    assert task.state is ClockState.DUE  # due at once, but Moving: nothing to do yet
    frames = noise_frames(130)
    # DRofACN drives the camera (a target was scheduled): every frame counts as Moving.
    cam.request(0.0, request(7, -2.0, 12.5, 0.0))
    cam.request(1.0, request(7, -0.5, 12.5, 1.0))
    (move,) = of_type(cam.run_until(1.0), MoveTo)
    for k in range(75):
        cam.frame(1.0 + k * T, next(frames))
    assert cam.core.state.name == "MOVING"
    assert task.meter.state is MotionState.MOVING and task.coop.state is Exchange.IDLE
    # The task is due but cannot act: it gives no timer in the past (no busy loop).
    assert task.state is ClockState.DUE and task.get_timer() is None
    # At rest (the target arrived, observed, processed) the still view calms the meter: after
    # listen_after_s the camera is Listening and the cooperative core is armed with camera 1.
    cam.arrived(3.5, move.move_id)
    cam.core.capture_result(cam.local(4.5), 7, True)
    run_frames(cam, (next(frames) for _ in range(55)), t0=4.6)
    assert cam.core.state.name == "IDLE"
    assert task.meter.state is MotionState.LISTENING
    assert task.state is ClockState.COOPERATIVE
    assert task.coop.state is Exchange.ARMED and task.coop.peer == 1


def test_view_neighbours_default_to_the_neighbours_in_range():
    cam = Camera(with_frames(config(0)))
    assert task_of(cam).view_neighbours == frozenset()
    found = cam.hear(0.1, "hb", Heartbeat(1, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500))
    assert task_of(cam).view_neighbours == {1} and ListenSync(frozenset({1})) in found
    cam.core.neighbour_left(cam.local(0.2), 1)
    assert task_of(cam).view_neighbours == frozenset() and ListenSync(frozenset()) in cam.drain(0.2)


def test_bad_sync_bytes_are_counted_not_raised():
    cam = Camera(with_frames(config(0), view_neighbours=[1]))
    cam.receive(0.1, "sync", 1, b"\xc1 not msgpack")
    cam.receive(0.2, "sync", 1, b"\x80")
    assert cam.core.decode_errors["sync"] == 2 and task_of(cam).coop.state is Exchange.IDLE


def test_failed_attempts_retry_soon_with_the_next_neighbour():
    log = camera_log("test", 0)
    task = ClockTask(0, AcfsyncSection(retry_s=30.0, listen_after_s=0.5), log)
    task.start(0.0)
    task.set_neighbours_in_range(0.0, {8, 3})
    for k, frame in enumerate(noise_frames(20)):
        task.handle_frame(k * T, frame)
    assert task.state is ClockState.COOPERATIVE and task.coop.peer == 3
    ends = task.attempt_ends
    task.handle_timer(ends)  # no event: the attempt's window closes
    assert task.state is ClockState.SYNCED and task.get_timer() == pytest.approx(ends + 30.0)
    task.handle_timer(task.get_timer())
    assert task.state is ClockState.COOPERATIVE and task.coop.peer == 8


def test_drift_is_fitted_from_the_steps_applied():
    """A clock 12 ppm fast: every 4,000 s a sync steps it back by 48 ms; three give the rate."""
    task = ClockTask(0, AcfsyncSection(), camera_log("test", 0))
    task.start(0.0)
    for k in range(1, 5):
        task._synchronised(k * 4000.0, "cooperative", -12e-6 * 4000.0)
    (rate,) = of_type(task.drain_actions(), SetClockRate)
    assert rate.drift_ppm == pytest.approx(12.0, abs=0.01)
    assert rate.factor == pytest.approx(1 - 12e-6)


# --- mode 1 -----------------------------------------------------------------------------------


def test_beacon_in_view_sets_the_clock_by_mode_1():
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(4.5 * scene.fps), np.random.default_rng(3))  # noon
    local0 = 50_000.0  # the camera's clock is 6,800 s off
    cam = Camera(with_frames(config(0), beacon_in_view=True), offset_s=local0)
    assert task_of(cam).state is ClockState.BEACON
    adjust, j = feed_until_adjusted(cam, renderer)
    (step,) = adjust
    assert step.mode == "beacon"
    assert abs(local0 + step.delta_s - renderer.exposure_start(0)) < 1.0 / scene.fps
    task = task_of(cam)
    # The schedule moved with the clock: the next resynchronisation is δ/ρ after this one, on
    # the corrected clock (not 6,800 s later).
    corrected = local0 + step.delta_s + j / scene.fps
    assert task.last_sync == pytest.approx(corrected)
    assert task.get_timer() == pytest.approx(corrected + 4000.0)
    assert task.last_mode == "beacon" and task.clock_is_reference(corrected + 10.0)
    assert task.receiver is None  # decoding stops until the next resynchronisation


def test_failed_beacon_falls_back_to_mode_2_once():
    cfg = with_frames(config(0), view_neighbours=[1], beacon_in_view=True, beacon_timeout_s=1.0, retry_s=1.0,
                      listen_after_s=0.5)
    cam = Camera(cfg)
    task = task_of(cam)
    assert task.state is ClockState.BEACON and task.receiver is not None
    states = []
    for k, frame in enumerate(noise_frames(80)):  # no beacon in these
        cam.run_until(k * T)
        cam.frame(k * T, frame)
        states.append(task.state)
    # mode 1 for 1 s, a failed attempt, then (1 s later) mode 2 with the view neighbour.
    assert states[0] is ClockState.BEACON and ClockState.COOPERATIVE in states
    started = states.index(ClockState.COOPERATIVE) * T
    assert started == pytest.approx(2.0, abs=2 * T)
    assert task.coop.state is Exchange.ARMED
    failures = [r for r in task.measurements if not r["ok"]]
    assert failures[0]["mode"] == "beacon" and failures[0]["reason"] == "no beacon frame decoded"
    assert math.isclose(task.get_timer(), started + max(1.0, 5.0 + 6.0), abs_tol=2 * T)
    # That attempt ends without an offset: the one after is mode 1 again.
    cam.run_until(task.get_timer() + 1.5)
    assert task.state is ClockState.BEACON


def test_auto_finds_the_beacon_in_view_and_sets_the_clock_by_mode_1():
    scene = BeaconScene(clutter=0.3, jpeg_quality=75)
    renderer = BeaconRenderer(scene, 43_200.0, int(12 * scene.fps), np.random.default_rng(5))
    local0 = 50_000.0
    cam = Camera(with_frames(config(0)), offset_s=local0)  # beacon_in_view = "auto" by default
    assert cam.core.cfg.acfsync.beacon_in_view == "auto"
    task = task_of(cam)
    assert task.state is ClockState.DUE and not task.beacon_in_view  # nothing to sync with yet
    adjust, j = feed_until_adjusted(cam, renderer)
    (step,) = adjust
    assert step.mode == "beacon" and j / scene.fps < 8.0  # Listening after 2 s, then a beacon frame or two
    assert abs(local0 + step.delta_s - renderer.exposure_start(0)) < 1.0 / scene.fps
    assert task.beacon_in_view and task.last_mode == "beacon"
    assert task.report()["beacon_in_view"] and task.receiver is None and task.watch is not None
    # The watch goes on: later beacon frames keep the beacon in view, without stepping the clock.
    seen = task.beacon_seen
    assert feed_until_adjusted(cam, renderer, first=j + 1) == ([], None)
    assert task.beacon_seen > seen + 2.0 and task.beacon_in_view


def test_auto_beacon_out_of_view_falls_back_to_mode_2():
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(14 * scene.fps), np.random.default_rng(3))
    cam = Camera(with_frames(config(0), view_neighbours=[1], beacon_lost_s=3.0))
    task = task_of(cam)
    # No beacon yet and a view neighbour: mode 2 at once (once Listening).
    frames = noise_frames(400)
    for k in range(60):
        cam.frame(k * T, next(frames))
    assert task.state is ClockState.COOPERATIVE and not task.beacon_in_view
    cam.run_until(cam.true_time(task.get_timer()))  # that attempt ends without an event: no answer from camera 1
    assert task.state is ClockState.SYNCED
    # The beacon comes into view after the retry period: the next attempt is mode 1, with the
    # frame the watch decoded.
    t0 = cam.true_time(task.get_timer()) + 10.0
    adjust, j = feed_until_adjusted(cam, renderer, first=int(2.4 * scene.fps), t0=t0)
    assert adjust and adjust[0].mode == "beacon" and task.beacon_in_view
    # It leaves the view: beacon_lost_s later it is out of view again.
    t = t0 + (j + 1) / scene.fps
    for k in range(int(4.0 / T)):
        cam.frame(t + k * T, next(frames))
    assert not task.beacon_in_view and not task.report()["beacon_in_view"]


def test_beacon_in_view_false_never_looks_for_one():
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(6 * scene.fps), np.random.default_rng(3))
    cam = Camera(with_frames(config(0), beacon_in_view=False), offset_s=50_000.0)
    assert task_of(cam).watch is None
    assert feed_until_adjusted(cam, renderer) == ([], None)
    assert not task_of(cam).beacon_in_view and task_of(cam).beacon_seen is None


def test_a_drifting_clock_is_resynchronised_every_period_and_its_rate_corrected():
    """The whole loop of §3.1.3 with Eq. 5.5 beyond the thesis: a clock 800 ppm fast, ρ_max =
    1,000 ppm (δ/ρ = 40 s), a beacon in view (found by the watch). Every period a beacon fix steps
    it back by about 32 ms; once three fixes span half a period the fitted drift corrects the
    rate, and the next fix finds almost nothing left to correct."""
    fps, period = 25.0, 40.0
    scene = BeaconScene()
    renderer = BeaconRenderer(scene, 43_200.0, int(200 * fps), np.random.default_rng(7))
    cam = Camera(with_frames(config(0), max_drift_ppm=1000.0, beacon_lost_s=3.0), offset_s=43_200.3,
                 drift_ppm=800.0)
    task = task_of(cam)
    assert task.period_s == pytest.approx(period)
    steps, rates, j = [], [], 0
    while len(steps) < 5 and j < renderer.frames:
        t = renderer.exposure_start(j) - 43_200.0  # seconds since the renderer's start
        actions = cam.run_until(t) + cam.frame(t, renderer.frame(j))
        stepped = of_type(actions, AdjustClock)
        steps += [(t, a.delta_s) for a in stepped]
        rates += [(len(steps), a.drift_ppm) for a in of_type(actions, SetClockRate)]
        # Between resynchronisations the camera is not watched frame by frame: skip to 3 s before
        # the next one is due (the watch then has to find the beacon again).
        j = j + 1 if not stepped else j + max(1, int((task.deadline - cam.local(t) - 3.0) * fps))
    assert len(steps) == 5, steps
    at = [t for t, _ in steps]
    assert all(period - 1.0 < b - a < period + 10.0 for a, b in zip(at, at[1:])), at  # one per δ/ρ
    assert steps[0][1] == pytest.approx(-0.3, abs=0.005)  # the initial offset (0.3 s + 800 ppm × a few s)
    for _, delta in steps[1:3]:  # the drift of one period, before the rate is corrected
        assert delta == pytest.approx(-800e-6 * period, abs=0.006)
    (after, drift_ppm), = rates  # fitted once, from the first three
    assert after == 3 and drift_ppm == pytest.approx(800.0, abs=20.0)
    assert cam.clock.rate == pytest.approx(1.0, abs=20e-6)
    for _, delta in steps[3:]:  # what is left: within a few ms
        assert abs(delta) < 0.003, steps
