"""DRofACN (Alg. 2–6) driven with hand-advanced ``now``."""

import math

import pytest

from acn_mw.config.node import TimersSection
from acn_mw.layer1_comm.wire import TIM
from acn_mw.layer3_coordination.actions import Capture, CaptureDone, MoveTo, Send, Stop
from acn_mw.layer3_coordination.drofacn import DRofACN
from acn_mw.layer3_coordination.states import State

from ..harness import advance, config, request

THESIS = {"profile": "thesis"}  # Alg. 2-6 as the thesis writes them: what these tests check


def walk(t, x0=-2.0, y=12.5, vx=1.5):
    """A target walking +x along y = 12.5 m, at x0 at t = 0 (camera 0 is at (12.5, 12.5))."""
    return x0 + vx * t, y


def feed(core, tid, t, **kw):
    x, y = walk(t, **kw)
    core.handle_tim(t, request(tid, x, y, t), from_perceiver=True)


def sent(actions):
    return [a.message for a in actions if isinstance(a, Send) and isinstance(a.message, TIM)]


def test_schedule_move_observe_done():
    core = DRofACN(config(0, drofacn=THESIS))
    core.start(0.0)
    assert core.get_timer() == 0.5
    feed(core, 1, 0.0)
    core.handle_timer(0.5)
    assert core.state is State.IDLE and core.drain_actions() == []  # one request: no velocity yet
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    assert core.get_timer() == 1.5
    actions = core.drain_actions()
    assert core.state is State.MOVING and core.current == 1
    (tim,) = sent(actions)
    assert (tim.target_id, tim.camera_id, tim.scheduled, tim.observed) == (1, 0, 1, 0)
    (move,) = [a for a in actions if isinstance(a, MoveTo)]
    # The pose is ahead of the target on its path (y ≈ 12.5), facing back along it (β ≈ 0).
    assert abs(move.y - 12.5) <= 1.1 and move.x > walk(1.0)[0]
    assert abs(abs(move.orientation_deg) - 180.0) < 20.0
    assert core.q_cur > 0.75
    core.handle_arrived(core.goal.capture_time, move.move_id - 1)  # an older motion's arrival
    assert core.state is State.MOVING
    core.handle_arrived(core.goal.capture_time, move.move_id)
    assert core.state is State.OBSERVATION
    (capture,) = core.drain_actions()
    assert isinstance(capture, Capture) and capture.target_id == 1
    core.handle_capture_result(core.goal.capture_time, 1, True)
    end = core.goal.capture_time + 1.0  # observation: 1 s
    assert sent(advance(core, end - 1e-6)) == [] and core.state is State.OBSERVATION
    actions = advance(core, end)
    assert core.state is State.IDLE and core.current is None and core.q_cur == 0.0
    (tim,) = sent(actions)
    assert (tim.observed, tim.camera_id) == (1, 0)
    (done,) = [a for a in actions if isinstance(a, CaptureDone)]
    assert done.success and done.report.target_id == 1
    # Tombstoned: further requests do not bring the target back.
    feed(core, 1, 3.0)
    assert 1 not in core.cache and core.cache.observed_record(1) is not None


def test_failed_capture_releases_the_target():
    core = observing(False, observation_s=1.0)
    core.handle_capture_result(2.0, 1, False)
    core.drain_actions()
    actions = advance(core, 3.0)
    tim = sent(actions)[0]
    assert (tim.scheduled, tim.observed) == (0, 0)
    assert not [a for a in actions if isinstance(a, CaptureDone)][0].success
    assert 1 in core.cache  # released, and free to be scheduled again


def observing(ends_at_verdict, observation_s=3.0):
    """Camera 0 in OBSERVATION of target 1 since t = 2 s, its Capture drained."""
    timers = TimersSection(observation_s=observation_s, observation_ends_at_verdict=ends_at_verdict)
    core = DRofACN(config(0, drofacn=THESIS, timers=timers))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    (move,) = [a for a in core.drain_actions() if isinstance(a, MoveTo)]
    core.handle_arrived(2.0, move.move_id)
    assert core.state is State.OBSERVATION and core.get_timer() <= 5.0
    core.drain_actions()
    return core


@pytest.mark.parametrize("success", [True, False])
def test_the_observation_ends_at_the_verdict_when_configured(success):
    """[timers] observation_ends_at_verdict: Alg. 6 l. 4-9 run on the verdict, 0.4 s into a 3 s
    observation — confirmed: observed at once; failed: released at once, not 2.6 s later."""
    core = observing(True)
    core.handle_capture_result(2.4, 1, success)
    actions = core.drain_actions()
    assert core.state is State.IDLE and core.current is None
    (tim,) = sent(actions)
    assert (tim.observed, tim.scheduled) == ((1, 1) if success else (0, 0))
    (done,) = [a for a in actions if isinstance(a, CaptureDone)]
    assert done.success is success and done.report.target_id == 1
    assert (1 in core.cache) is not success  # a failed target is free to be taken again
    # The observation's end is no longer due: nothing happens at 5 s but the scheduler's runs.
    assert not [a for a in advance(core, 5.0) if isinstance(a, CaptureDone)]
    state = core.state  # a failed target, still walking in, is scheduled again meanwhile
    core.handle_capture_result(5.0, 1, True)  # a second verdict on the ended observation
    assert core.state is state and not core.drain_actions()


def test_without_the_flag_a_verdict_waits_for_the_observation_time():
    core = observing(False)
    core.handle_capture_result(2.4, 1, False)
    assert core.state is State.OBSERVATION and not core.drain_actions()
    assert sent(advance(core, 5.0 - 1e-6)) == []
    assert [a.success for a in advance(core, 5.0) if isinstance(a, CaptureDone)] == [False]


def test_observation_s_bounds_an_observation_whose_verdict_never_comes():
    core = observing(True)
    core.handle_capture_result(2.4, 7, True)  # another target's: not this observation's verdict
    assert core.state is State.OBSERVATION
    assert sent(advance(core, 5.0 - 1e-6)) == []
    actions = advance(core, 5.0)
    assert [a.success for a in actions if isinstance(a, CaptureDone)] == [False]
    assert [(t.scheduled, t.observed) for t in sent(actions)][0] == (0, 0)  # released (then scheduled again)


def test_target_scheduled_by_a_neighbour_is_not_scheduled():
    core = DRofACN(config(0, drofacn=THESIS))
    core.start(0.0)
    feed(core, 1, 0.0)
    x, y = walk(0.5)
    core.handle_tim(0.5, request(1, x, y, 0.5, scheduled=1, camera_id=3), from_perceiver=False)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    assert core.state is State.IDLE and sent(core.drain_actions()) == []


def test_conflict_within_delta_lat_lower_id_keeps_the_target():
    """§5.2.5 case 2(b): both schedule in the same instant; TIMs cross; camera 1 yields."""
    cam0, cam1 = DRofACN(config(0, drofacn=THESIS)), DRofACN(config(1, drofacn=THESIS))
    # Give camera 1 the same actuation range (overlapping ranges), so both find a pose.
    cam1.handle_pose(0.0, 12.5, 12.5, 0.0, 0.0, 0.0)
    cam1.mapping.set_center((12.5, 12.5))
    for core in (cam0, cam1):
        core.start(0.0)
        feed(core, 1, 0.0)
        feed(core, 1, 1.0)
        core.handle_timer(1.0)
    tim0, tim1 = sent(cam0.drain_actions())[0], sent(cam1.drain_actions())[0]
    assert cam0.state is cam1.state is State.MOVING
    # Delivered 10 ms later, less than the observation time: both resolve the conflict.
    cam0.handle_tim(1.01, tim1, from_perceiver=False)
    cam1.handle_tim(1.01, tim0, from_perceiver=False)
    assert cam0.state is State.MOVING and cam0.current == 1
    assert cam1.state is State.IDLE and cam1.current is None
    assert any(isinstance(a, Stop) for a in cam1.drain_actions())
    assert cam1.cache.get(1).camera_id == 0 and cam1.cache.get(1).scheduled
    assert cam0.drain_actions() == []


def test_conflict_resolved_even_in_observation():
    cam1 = DRofACN(config(1, drofacn=THESIS))
    cam1.mapping.set_center((12.5, 12.5))
    cam1.handle_pose(0.0, 12.5, 12.5, 0.0, 0.0, 0.0)
    cam1.start(0.0)
    feed(cam1, 1, 0.0)
    feed(cam1, 1, 1.0)
    cam1.handle_timer(1.0)
    (move,) = [a for a in cam1.drain_actions() if isinstance(a, MoveTo)]
    cam1.handle_arrived(1.2, move.move_id)
    assert cam1.state is State.OBSERVATION
    cam1.drain_actions()
    x, y = walk(1.0)
    cam1.handle_tim(1.21, request(1, x, y, 1.0, scheduled=1, camera_id=0), from_perceiver=False)
    assert cam1.state is State.IDLE
    cam1.handle_timer(2.2)
    assert not [a for a in cam1.drain_actions() if isinstance(a, CaptureDone)]


def test_reschedule_only_to_strictly_better_quality():
    core = DRofACN(config(0, drofacn=THESIS))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    core.drain_actions()
    q_first = core.q_cur
    # A second target far away: its quick quality exp(c1·d²) is below q_cur → not evaluated.
    feed(core, 2, 0.0, y=22.0, x0=25.0, vx=-1.5)
    feed(core, 2, 1.0, y=22.0, x0=25.0, vx=-1.5)
    core.handle_pose(1.5, 12.5, 12.5, 0.0, 0.0, 180.0)
    core.handle_timer(1.5)
    assert core.current == 1 and core.q_cur == q_first


def test_observed_target_forwarded_when_about_to_leave():
    core = DRofACN(config(0, drofacn=THESIS))
    core.start(0.0)
    # A neighbour observed target 5; it walks +x through camera 0's range (x from 0 to 25).
    for t in (20.0, 21.0):
        x, y = walk(t, x0=-10.0)
        core.handle_tim(t, request(5, x, y, t, observed=1, scheduled=1, camera_id=3, vx=1.5), from_perceiver=False)
    assert core.cache.get(5).observed
    for step in range(20, 60):
        t = step * 0.5
        feed(core, 5, t, x0=-10.0)
        core.handle_timer(t)
        msgs = sent(core.drain_actions())
        if msgs:
            break
    (tim,) = msgs
    assert (tim.target_id, tim.observed, tim.camera_id) == (5, 1, 3)
    assert walk(t, x0=-10.0)[0] == pytest.approx(12.5 + 12.5, abs=1.0)  # leaving at the range's edge
    assert 5 not in core.cache


def test_scheduled_tim_for_an_observed_target_is_answered():
    core = DRofACN(config(0, drofacn=THESIS))
    core.handle_tim(1.0, request(6, 0.0, 12.5, 1.0, observed=1, scheduled=1, camera_id=2, vx=1.5), False)
    core.handle_tim(1.1, request(6, 0.0, 12.5, 1.0, scheduled=1, camera_id=4), False)
    (tim,) = sent(core.drain_actions())
    assert (tim.target_id, tim.observed, tim.camera_id) == (6, 1, 2)


def test_nocoord_sends_no_tims():
    core = DRofACN(config(0, policy="nocoord", drofacn=THESIS))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    actions = core.drain_actions()
    assert core.state is State.MOVING and sent(actions) == []
    assert any(isinstance(a, MoveTo) for a in actions)


def test_ptz_camera_only_pans_and_waits_for_the_target():
    core = DRofACN(config(0, policy="ptz", drofacn=THESIS))
    core.start(0.0)
    # Walking straight at the ptz head at (12.5, 12.5): captured once close enough, not before.
    qualities = []
    for step in range(1, 30):
        t = step * 0.5
        if step % 2 == 0:
            feed(core, 1, t, x0=-5.0)
        core.handle_timer(t)
        if core.state is State.MOVING:
            (move,) = [a for a in core.drain_actions() if isinstance(a, MoveTo)]
            qualities.append(core.q_cur)
            break
    assert (move.x, move.y) == (12.5, 12.5)
    distance = 12.5 - walk(core.goal.capture_time, x0=-5.0)[0]
    assert 0 < distance < 7.9 and math.exp(core.c1 * distance**2) == pytest.approx(qualities[0], rel=1e-3)


def test_a_perceivers_observed_request_tells_a_camera_out_of_the_observers_range():
    """The observed state travels with the target (``drofacn.observed_by_perceivers``): a
    request that a perceiver marks observed by camera 7 — a camera this one never hears — makes
    the target observed here, and a camera on its way to it yields."""
    core = DRofACN(config(0, drofacn=THESIS))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    core.drain_actions()
    assert core.state is State.MOVING and core.current == 1
    x, y = walk(1.5)
    core.handle_tim(1.5, request(1, x, y, 1.5, scheduled=1, observed=1, camera_id=7), from_perceiver=True)
    assert core.state is State.IDLE and core.current is None
    assert any(isinstance(a, Stop) for a in core.drain_actions())
    assert core.cache.observed_record(1) is not None or core.cache.get(1).observed
    advance(core, 3.0)
    assert core.current is None  # never scheduled again


def test_without_the_relay_a_perceivers_observed_flag_is_ignored():
    core = DRofACN(config(0, drofacn={**THESIS, "observed_by_perceivers": False}))
    core.start(0.0)
    feed(core, 1, 0.0)
    x, y = walk(1.0)
    core.handle_tim(1.0, request(1, x, y, 1.0, scheduled=1, observed=1, camera_id=7), from_perceiver=True)
    core.handle_timer(1.0)
    assert core.state is State.MOVING and core.current == 1


def test_the_robust_profile_tracks_the_target_and_takes_a_likely_pose():
    """Kalman tracking, throughput value: the camera schedules from the filter's estimate, its
    pose is likely to succeed, and a faster capture than the thesis's highest-Q one."""
    robust = DRofACN(config(0, drofacn={"profile": "robust"}))
    assert (robust.settings.prediction, robust.settings.value, robust.replan) == ("kalman", "throughput", True)
    thesis = DRofACN(config(0, drofacn=THESIS))
    for core in (robust, thesis):
        core.start(0.0)
        for t in (0.0, 1.0, 2.0):
            feed(core, 1, t)
        core.handle_timer(2.0)
        assert core.state is State.MOVING and core.current == 1
    assert robust.goal.probability >= robust.settings.success_probability
    assert robust.goal.capture_time < thesis.goal.capture_time
    rec = robust.cache.get(1)
    assert (rec.vx, rec.vy) == pytest.approx((1.5, 0.0), abs=1e-3) and rec.p11 < 0.1


def test_an_idle_camera_waits_on_the_path_of_the_next_target_and_catches_it_as_it_enters():
    """``idle_pose = "entry"``: a target still outside A_r (walking +x toward camera 0's disc
    x ∈ [0, 25]) draws the idle camera to its path past the entry, facing it; the camera stays
    IDLE, sends no TIM, moves once, and captures head-on soon after the target enters."""
    core = DRofACN(config(0, drofacn={"idle_pose": "entry"}))
    core.start(0.0)
    core.handle_pose(0.0, 20.0, 20.0, 0.0, 0.0, 0.0)  # left where the last capture was
    for t in (0.0, 1.0):
        feed(core, 1, t, x0=-12.0)
    core.handle_timer(1.0)
    actions = core.drain_actions()
    assert core.state is State.IDLE and sent(actions) == []
    (move,) = [a for a in actions if isinstance(a, MoveTo)]
    assert (move.x, move.y) == pytest.approx((0.6 * 7.9, 12.5), abs=0.05) and abs(move.orientation_deg) > 179
    core.handle_pose(1.5, move.x, move.y, 0.0, 0.0, move.orientation_deg)
    feed(core, 1, 1.5, x0=-12.0)
    core.handle_timer(1.5)
    assert core.drain_actions() == []  # there already: no second motion
    t = 1.5
    while core.state is State.IDLE:
        t += 0.5
        feed(core, 1, t, x0=-12.0)
        core.handle_timer(t)
    assert walk(t, x0=-12.0)[0] <= 1.0  # scheduled as the target enters A_r (x = 0)


def test_without_a_target_coming_an_idle_camera_waits_at_its_center():
    core = DRofACN(config(0, drofacn={"idle_pose": "center"}))
    core.start(0.0)
    core.handle_pose(0.0, 20.0, 20.0, 0.0, 0.0, 30.0)
    core.handle_timer(0.5)
    (move,) = core.drain_actions()
    assert (move.x, move.y, move.orientation_deg) == (12.5, 12.5, 30.0) and core.state is State.IDLE
    core.handle_timer(1.0)
    assert core.drain_actions() == []
    stays = DRofACN(config(0, drofacn={"idle_pose": "stay"}))
    stays.start(0.0)
    stays.handle_pose(0.0, 20.0, 20.0, 0.0, 0.0, 30.0)
    stays.handle_timer(0.5)
    assert stays.drain_actions() == []


@pytest.mark.parametrize("pickup", [True, False])
def test_a_released_target_is_taken_up_at_once_by_an_idle_neighbour(pickup):
    core = DRofACN(config(0, drofacn={"pickup_released": pickup}))
    core.start(0.0)
    feed(core, 1, 0.0)
    core.handle_tim(0.2, request(1, *walk(0.2), 0.2, scheduled=1, camera_id=3), from_perceiver=False)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    assert core.state is State.IDLE  # camera 3 holds it
    core.handle_tim(1.2, request(1, *walk(1.2), 1.2, scheduled=0, camera_id=3), from_perceiver=False)
    assert core.get_timer() == (1.2 if pickup else 1.5)
    core.handle_timer(core.get_timer())
    assert core.state is State.MOVING and core.current == 1


@pytest.mark.parametrize("credit, chosen", [(0.0, 1), (5.0, 2)])
def test_a_target_on_its_last_chance_comes_first(credit, chosen):
    """``last_chance_s``: camera 0 (12.5, 12.5) faces −x; target 1 walks +x toward neighbour 1's
    range (37.5, 12.5) and is the sooner capture; target 2 walks −x, out of the grid, where no
    neighbour will see it: with the credit it is taken first."""
    from acn_mw.layer1_comm.neighborhood import NeighborhoodCache
    from acn_mw.layer1_comm.wire import Heartbeat

    neighbours = NeighborhoodCache(10.0)
    neighbours.on_heartbeat(0.0, Heartbeat(1, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500))
    core = DRofACN(config(0, drofacn={"last_chance_s": credit, "replan": False}), neighbours)
    core.start(0.0)
    core.handle_pose(0.0, 12.5, 12.5, 0.0, 0.0, 180.0)
    for t in (0.0, 1.0):
        feed(core, 1, t, x0=4.0)
        feed(core, 2, t, x0=21.0, vx=-1.5)
    core.handle_timer(1.0)
    assert core.state is State.MOVING and core.current == chosen


def test_against_loss_the_claim_is_said_on_every_run_and_the_observation_three_times():
    """repeat_claim / repeat_observed (issue 12): a neighbour that lost one TIM hears the next."""
    core = DRofACN(config(0, drofacn={**THESIS, "repeat_claim": True, "repeat_claim_s": 0.0, "repeat_observed": 2}))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    actions = core.drain_actions()
    flags = lambda tims: [(m.target_id, m.camera_id, m.scheduled, m.observed) for m in tims]  # noqa: E731
    assert flags(sent(actions)) == [(1, 0, 1, 0)]  # the claim, once on the run that makes it
    (move,) = [a for a in actions if isinstance(a, MoveTo)]
    runs = [1.5 + 0.5 * k for k in range(int((core.goal.capture_time - 1.5) / 0.5) + 1)]
    assert runs, "the drive takes at least one scheduling period"
    for t in runs:
        assert flags(sent(advance(core, t))) == [(1, 0, 1, 0)]  # said again on every run while moving
    core.handle_arrived(runs[-1], move.move_id)
    core.drain_actions()
    core.handle_capture_result(runs[-1], 1, True)
    actions = advance(core, runs[-1] + 1.0)  # the end of image processing (Alg. 6)
    assert flags(sent(actions)) == [(1, 0, 1, 1)]
    later = [flags(sent(advance(core, runs[-1] + 1.0 + 0.5 * k))) for k in (1, 2, 3)]
    assert later == [[(1, 0, 1, 1)], [(1, 0, 1, 1)], []]  # twice more, then no more


def test_repeat_claim_s_spaces_the_claims_said_again():
    """repeat_claim_s (issue 12): the claim is said again only that long after it was last said."""
    core = DRofACN(config(0, drofacn={**THESIS, "repeat_claim": True, "repeat_claim_s": 1.0}))
    core.start(0.0)
    feed(core, 1, 0.0)
    feed(core, 1, 1.0)
    core.handle_timer(1.0)
    core.drain_actions()
    runs = [1.5 + 0.5 * k for k in range(int((core.goal.capture_time - 1.5) / 0.5) + 1)]
    assert len(runs) >= 2, "the drive takes at least two scheduling periods"
    said = [t for t in runs if sent(advance(core, t))]
    assert said == [t for t in runs if (t - 1.0) % 1.0 == 0]  # every other run: 2.0, 3.0, …


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("busy", [False, True])
def test_the_scheduler_leaves_out_only_targets_that_cannot_be_chosen(seed, busy):
    """The scheduler does not ask the pose manager about a target whose path surely misses the
    actuation range, nor, when busy (throughput), about one that enters it too late to beat the
    goal: every target it leaves out gets no pose when asked alone, or one whose key (capture
    time less the most last-chance credit) cannot beat the goal's — among random targets, many
    passing the disc's edge within a few millimetres (robust default)."""
    import numpy as np

    from acn_mw.layer3_coordination.drofacn import RESCHEDULE_GAIN_S

    rng = np.random.default_rng(seed)
    core = DRofACN(config(0))
    core.start(0.0)
    (cx, cy), radius = core.mapping.center, core.mapping.actuation_radius
    if busy:  # a goal first: a target walking at the camera
        for t in (0.0, 1.0):
            core.handle_tim(t, request(999, cx - 9.0 + 1.5 * t, cy, t), from_perceiver=True)
        core._schedule_best(1.0)
        assert core.goal is not None
    for tid in range(1, 200):
        heading = rng.uniform(-math.pi, math.pi)
        ux, uy = math.cos(heading), math.sin(heading)
        miss = radius + rng.choice([-0.01, -0.002, 0.0, 0.002, 0.01]) if tid % 2 else rng.uniform(0.0, 3 * radius)
        back = rng.uniform(-3 * radius, 3 * radius)  # along the path from its closest approach
        x0, y0 = cx - uy * miss + ux * back, cy + ux * miss + uy * back
        for t in (0.0, 1.0):
            core.handle_tim(t, request(tid, x0 + 1.5 * ux * t, y0 + 1.5 * uy * t, t), from_perceiver=True)
    asked = []
    evaluate = core._evaluate
    core._evaluate = lambda now, records, p_min=None: asked.extend(records) or evaluate(now, records, p_min)
    goal, credit = core.goal, core._goal_credit
    eligible = [rec for rec in core.cache.records.values() if rec.has_velocity and not rec.scheduled]
    core._schedule_best(1.0)
    left_out = [rec for rec in eligible if rec not in asked]
    assert len(left_out) > 50 and len(asked) > 10
    for rec in left_out:
        choices = evaluate(1.0, [rec])
        assert choices == [] or (busy and choices[0].capture_time - core.settings.last_chance_s
                                 >= goal.capture_time - credit - RESCHEDULE_GAIN_S)


def fast_pass(core, tid, t0, y, until=None, back=False):
    """A target at 12 m/s (2.4× the camera's top speed) running +x along ``y``, at x = −12 m at
    ``t0`` (``back``: −x from x = 37 m): one perceiver request a second, the scheduling process
    every 0.5 s, until ``until`` (else until it has left camera 0's disc x ∈ [0, 25]); the actions
    drained on the way."""
    out, t = [], t0
    end = t0 + 3.5 if until is None else until
    while t <= end + 1e-9:
        if abs((t - t0) - round(t - t0)) < 1e-9:
            x = 37.0 - 12.0 * (t - t0) if back else -12.0 + 12.0 * (t - t0)
            core.handle_tim(t, request(tid, x, y, t), from_perceiver=True)
        core.handle_timer(t)
        out += core.drain_actions()
        t += 0.5
    return out


def test_an_idle_camera_waits_on_the_lane_of_fast_targets_it_could_not_reach():
    """Issue 12's cliff: fast targets keep passing along the edge of A_r (y ≈ 24, 11.5 m from the
    center; in A_r for 0.8 s), known 1 s before they enter. From its center the camera needs 4.3 s
    to get there, so none has a pose: with ``idle_pose = "stay"`` (the thesis) it never moves and
    never captures one. With ``"lane"`` (robust) the third miss on the lane sends the idle camera
    to the lane's closest point to its center, facing the way they come, and the next is scheduled."""
    stays = DRofACN(config(0, drofacn={"idle_pose": "stay"}))
    lane = DRofACN(config(0))
    assert lane.settings.idle_pose == "lane"
    for core in (stays, lane):
        core.start(0.0)
    passes = [(1, 0.0, 24.0), (2, 5.0, 24.2), (3, 10.0, 23.8)]
    assert [a for tid, t0, y in passes for a in fast_pass(stays, tid, t0, y) if isinstance(a, MoveTo)] == []
    for tid, t0, y in passes[:2]:
        assert fast_pass(lane, tid, t0, y) == [] and lane.state is State.IDLE  # not a lane yet
    actions = fast_pass(lane, *passes[2])
    assert lane.state is State.IDLE and sent(actions) == []
    (move,) = [a for a in actions if isinstance(a, MoveTo)]
    assert (move.x, move.y) == pytest.approx((12.5, 24.0), abs=0.01) and abs(move.orientation_deg) == 180.0
    lane.handle_pose(15.0, move.x, move.y, 0.0, 0.0, move.orientation_deg)
    stays.handle_pose(15.0, 12.5, 12.5, 0.0, 0.0, 0.0)
    fast_pass(lane, 4, 15.0, 23.9, until=16.0)
    fast_pass(stays, 4, 15.0, 23.9, until=16.0)
    assert (lane.state, lane.current) == (State.MOVING, 4) and lane.goal.quality > 0.75
    assert stays.state is State.IDLE and stays.current is None


def test_fast_targets_missed_on_paths_spread_over_the_range_make_no_lane():
    """Three misses on one lane but four elsewhere (less than half of the misses): the idle camera
    stays — paths spread over the whole side are no lane to wait on (2×2 at 20 m/s lost TAR so)."""
    core = DRofACN(config(0))
    core.start(0.0)
    passes = [(1, 0.0, 1.0), (2, 5.0, 3.5), (3, 10.0, 21.0), (4, 15.0, 4.4), (5, 20.0, 24.0), (6, 25.0, 24.2),
              (7, 30.0, 23.8)]
    actions = [a for tid, t0, y in passes for a in fast_pass(core, tid, t0, y)]
    assert len(core._missed) == 7 and actions == [] and core.state is State.IDLE


def test_fast_targets_missed_near_the_center_or_near_the_camera_make_no_move():
    """A lane within the distance limit D (7.9 m) of the center is none (odd grids' bands run through
    the centers, where the camera comes back to anyway); a camera within D of a lane stays."""
    core = DRofACN(config(0))
    core.start(0.0)
    actions = [a for tid, t0, y in [(1, 0.0, 17.0), (2, 5.0, 17.2), (3, 10.0, 16.8)] for a in fast_pass(core, tid, t0, y)]
    assert core._missed == {} and actions == []
    near = DRofACN(config(0))
    near.start(0.0)
    near.handle_pose(0.0, 12.5, 18.0, 0.0, 0.0, 0.0)  # 6 m from the lane at y = 24
    actions = [a for tid, t0, y in [(1, 0.0, 24.0), (2, 5.0, 24.2), (3, 10.0, 23.8)] for a in fast_pass(near, tid, t0, y)]
    assert len(near._missed) == 3 and [a for a in actions if isinstance(a, MoveTo)] == []


def moves(actions):
    return [a for a in actions if isinstance(a, MoveTo)]


def test_a_ptz_head_never_drives_to_a_lane_nor_sends_a_move_on_every_run():
    """A ptz head cannot stand on a lane: the misses make no pose, and no MoveTo is sent again and
    again (it was, on every idle run: its position is always its center, never within D of the lane)."""
    core = DRofACN(config(0, policy="ptz"))
    assert core.settings.idle_pose == "lane"
    core.start(0.0)
    actions = [a for tid, t0 in [(1, 0.0), (2, 5.0), (3, 10.0), (4, 15.0), (5, 20.0)]
               for a in fast_pass(core, tid, t0, 24.0)]
    assert moves(actions) == [] and core.state is State.IDLE


def test_a_camera_between_two_lanes_keeps_to_the_one_it_chose():
    """Fast targets take two lanes in turn (y = 24 and y = 1, both 11.5 m from the center): the
    idle camera drives to one and stays on it — it used to drive back and forth on every pass."""
    core = DRofACN(config(0))
    core.start(0.0)
    actions = [a for k in range(10) for a in fast_pass(core, k + 1, 5.0 * k, 24.0 if k % 2 == 0 else 1.0)]
    (move,) = moves(actions)
    assert len(core._missed) == 10 and move.y in (pytest.approx(24.0, abs=0.01), pytest.approx(1.0, abs=0.01))


def test_a_camera_leaves_its_lane_for_one_with_clearly_more_traffic():
    """Past the margin (``LANE_SWITCH_RATIO`` times the held lane's misses, and three more) the
    camera does go to the busier lane."""
    core = DRofACN(config(0))
    core.start(0.0)
    passes = [24.0] * 3 + [1.0] * 7
    actions = [a for k, y in enumerate(passes) for a in fast_pass(core, k + 1, 5.0 * k, y)]
    first, second = moves(actions)
    assert first.y == pytest.approx(24.0, abs=0.01) and second.y == pytest.approx(1.0, abs=0.01)


def test_a_lane_taken_both_ways_does_not_turn_the_camera_on_its_way():
    """Targets run the lane y = 24 both ways: one MoveTo, its facing kept (it flipped 180° with
    the direction of the last one missed)."""
    core = DRofACN(config(0))
    core.start(0.0)
    actions = [a for k in range(8) for a in fast_pass(core, k + 1, 5.0 * k, 24.0, back=k % 2 == 1)]
    (move,) = moves(actions)
    assert move.y == pytest.approx(24.0, abs=0.01)


def test_misses_are_forgotten_when_noted_and_when_a_neighbour_takes_the_target():
    """Misses older than ``LANE_MEMORY_S`` go at the next note (a camera that schedules on every
    idle run never asks for a lane pose); a miss whose target a neighbour then observed goes too,
    so two misses and a neighbour's capture are no lane."""
    from acn_mw.layer3_coordination.drofacn import LANE_MEMORY_S
    core = DRofACN(config(0))
    core.start(0.0)
    for tid, t0 in [(1, 0.0), (2, 5.0)]:
        fast_pass(core, tid, t0, 24.0)
    core._note_missed_lanes(LANE_MEMORY_S + 4.0, [], [])  # 1 first noted at 1–3 s, 2 at 6–8 s
    assert list(core._missed) == [2]
    fresh = DRofACN(config(0))
    fresh.start(0.0)
    fast_pass(fresh, 1, 0.0, 24.0)
    fast_pass(fresh, 2, 5.0, 24.0)
    fresh.handle_tim(9.0, request(1, 40.0, 24.0, 9.0, observed=1, camera_id=1, vx=12.0), from_perceiver=False)
    actions = fast_pass(fresh, 3, 10.0, 24.0)
    assert sorted(fresh._missed) == [2, 3] and moves(actions) == []


def test_after_an_enra_move_the_lane_pose_is_taken_from_the_new_center():
    """The lane y = 24, noted while the camera stood within D of it; ENRA then moves the center to
    x = 16.5: the camera waits at the lane's closest point to the new center, (16.5, 24)."""
    core = DRofACN(config(0))
    core.start(0.0)
    core.handle_pose(0.0, 12.5, 18.0, 0.0, 0.0, 0.0)
    assert moves([a for tid, t0 in [(1, 0.0), (2, 5.0), (3, 10.0)] for a in fast_pass(core, tid, t0, 24.0)]) == []
    core.set_center((16.5, 12.5))
    core.handle_pose(14.0, 16.5, 12.5, 0.0, 0.0, 0.0)
    core.handle_timer(14.0)
    (move,) = moves(core.drain_actions())
    assert (move.x, move.y) == pytest.approx((16.5, 24.0), abs=0.01)
