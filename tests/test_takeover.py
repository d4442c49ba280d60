"""Takeover (issue 14): a camera that has gone no longer holds its targets; one that comes back
after its neighbours gave it up drops its task; a winner of a tie says so again.

Camera 0 of the 2×2 grid on 50 m (center (12.5, 12.5), a_r 12.5 m) and camera 1's messages
as bytes. Target 5 walks +x along y = 12.5 at 1.5 m/s and passes camera 0's center at t ≈ 9.7 s.
"""

from acn_mw.layer1_comm.wire import TIM, Heartbeat
from acn_mw.layer3_coordination.actions import Capture, MoveTo, Stop

from .harness import Camera, config, messages, of_type, request


def heartbeat(sender, com_x_mm=37_500, com_y_mm=12_500):
    return Heartbeat(sender, 1, 0, com_x_mm, com_y_mm, 0, 0, 4800, 12_500, com_x_mm, com_y_mm)


def walker(t: float) -> TIM:
    return request(5, -2.0 + 1.5 * t, 12.5, t)


def claims_of(actions, target=5) -> list[TIM]:
    return [m for m in messages(actions, "tim") if m.target_id == target and m.scheduled and not m.observed]


def camera_with_a_claim_of_camera_1(until: float = 2.0) -> Camera:
    """Camera 0 hears camera 1, then camera 1's claim on target 5 before scheduling it itself."""
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.request(0.1, walker(0.1))
    cam.hear(0.15, "tim", request(5, -1.8, 12.5, 0.1, scheduled=1, camera_id=1, vx=1.5), sender=1)
    feed(cam, 0.1, until)
    return cam


def feed(cam: Camera, start: float, until: float) -> list:
    """Perceiver requests once a second from ``start``, every timer fired on time, up to ``until``."""
    out = []
    t = start
    while t + 1.0 <= until:
        t += 1.0
        out += cam.run_until(t)
        out += cam.request(t, walker(t))
    return out + cam.run_until(until)


def test_a_departed_cameras_target_is_taken_at_once():
    cam = camera_with_a_claim_of_camera_1(until=3.0)
    assert claims_of(cam.actions) == []  # camera 1 holds it
    assert cam.core.stats()["takeover"]["claims"] == {"1": 1}
    cam.core.neighbour_left(cam.local(3.0), 1)  # its liveliness token is withdrawn
    taken = cam.run_until(3.0)
    (claim,) = claims_of(taken)
    assert claim.camera_id == 0 and of_type(taken, MoveTo)
    stats = cam.core.stats()["takeover"]
    assert stats["released"] == 1 and stats["claims"] == {} and stats["gone"] == [1]


def test_a_silent_cameras_target_is_taken_when_its_time_to_live_runs_out():
    cam = camera_with_a_claim_of_camera_1(until=10.0)  # last heard at 0.15 s; TTL 10 s
    assert claims_of(cam.actions) == []
    taken = feed(cam, 10.0, 13.0)
    claims = claims_of(taken)  # the robust profile says its claim again while it holds the target (repeat_claim)
    assert claims and {claim.camera_id for claim in claims} == {0}
    assert cam.core.stats()["takeover"]["gone"] == [1]


def test_an_unknown_cameras_claim_is_released_too_and_a_heartbeat_brings_it_back():
    cam = Camera(config(0))
    cam.request(0.1, walker(0.1))
    cam.hear(0.15, "tim", request(5, -1.8, 12.5, 0.1, scheduled=1, camera_id=7, vx=1.5), sender=7)
    feed(cam, 0.1, 2.0)
    cam.core.neighbour_left(cam.local(2.0), 7)  # never heard as a neighbour
    assert claims_of(cam.run_until(2.0))
    cam.hear(2.5, "hb", heartbeat(7, 30_000, 30_000))
    assert cam.core.gone == set()


def test_its_own_token_is_no_departure():
    cam = camera_with_a_claim_of_camera_1()
    cam.core.neighbour_left(cam.local(2.0), 0)
    assert cam.core.gone == set() and cam.drain(2.0) == []


def scheduled_camera() -> tuple[Camera, MoveTo]:
    cam = Camera(config(0, drofacn={"profile": "thesis"}))  # one motion: no re-planning
    cam.hear(0.05, "hb", heartbeat(1))
    cam.request(0.1, walker(0.1))
    feed(cam, 0.1, 2.0)
    (move,) = of_type(cam.actions, MoveTo)
    return cam, move


def test_a_camera_back_after_its_neighbours_gave_it_up_drops_its_task():
    cam, move = scheduled_camera()
    # Stopped from 2 s to 14 s: more than TTL − heartbeat (7.5 s) without running. Its drive
    # arrived meanwhile; that arrival is the first thing it sees.
    after = cam.arrived(14.0, move.move_id)
    assert of_type(after, Capture) == [] and of_type(after, Stop)
    (release,) = [m for m in messages(after, "tim") if m.target_id == 5]
    assert (release.camera_id, release.scheduled, release.observed) == (0, 0, 0)
    assert cam.core.takeover["came_back"] == 1
    assert 1 in cam.core.neighbours  # it could not hear camera 1, which says nothing of camera 1
    assert cam.core.neighbours.get(1).expires > cam.local(14.0)


def test_a_short_pause_keeps_the_task():
    cam, move = scheduled_camera()
    # 1.5 s without running: less than 3/4 of the lease (3 s) less a period, 1.75 s.
    (capture,) = of_type(cam.arrived(3.5, move.move_id), Capture)
    assert capture.target_id == 5 and cam.core.takeover["came_back"] == 0


def assert_gave_up(after, cam):
    assert of_type(after, Capture) == [] and of_type(after, Stop)
    (release,) = [m for m in messages(after, "tim") if m.target_id == 5]
    assert (release.scheduled, release.observed) == (0, 0)
    assert cam.core.takeover["came_back"] == 1


def test_a_camera_stopped_past_its_lease_drops_its_task():
    """Stopped whole (SIGCONT says so) for 3 s — within its neighbours' TTL (10 s) but past the
    Zenoh lease (3 s): the router withdrew its token and the neighbours released its target and
    may have taken it, so it must not capture it (a duplicate) but release it."""
    cam, move = scheduled_camera()
    cam.core.resumed(cam.local(5.0))
    assert_gave_up(cam.arrived(5.0, move.move_id), cam)


def test_a_camera_whose_link_drops_just_after_a_long_gap_drops_its_task():
    """Stopped in a way no signal tells (a frozen cgroup, a starved host): the first sign is its
    session losing the router a moment after the gap."""
    cam, move = scheduled_camera()
    cam.core.handle_timer(cam.local(5.0))
    assert cam.core.takeover["came_back"] == 0
    cam.core.link_lost(cam.local(5.02))
    assert_gave_up(cam.arrived(5.05, move.move_id), cam)


def test_a_stalled_loop_whose_link_stayed_keeps_its_task():
    """3 s (and 7 s) without running but no sign the process was stopped whole: Zenoh's threads
    kept the lease, the neighbours heard no departure, and their TTL (10 s) has not run out."""
    for back in (5.0, 9.0):
        cam, move = scheduled_camera()
        (capture,) = of_type(cam.arrived(back, move.move_id), Capture)
        assert capture.target_id == 5 and cam.core.takeover["came_back"] == 0


def test_a_lost_link_without_a_gap_or_long_after_one_keeps_the_task():
    """A router restart: every camera loses it and none takes it for a departure (NodeLink)."""
    cam, move = scheduled_camera()
    cam.core.link_lost(cam.local(2.2))
    cam.core.handle_timer(cam.local(5.0))  # a stall
    cam.run_until(8.5)
    cam.core.link_lost(cam.local(8.5))  # more than a lease after it
    (capture,) = of_type(cam.arrived(8.6, move.move_id), Capture)
    assert capture.target_id == 5 and cam.core.takeover["came_back"] == 0


def test_a_short_stop_keeps_the_task():
    cam, move = scheduled_camera()
    cam.core.resumed(cam.local(3.5))  # stopped 1.5 s: less than 3/4 of the lease less a period
    (capture,) = of_type(cam.arrived(3.5, move.move_id), Capture)
    assert capture.target_id == 5 and cam.core.takeover["came_back"] == 0


def test_the_winner_of_a_tie_says_so_again_and_the_loser_yields():
    cam, _ = scheduled_camera()  # camera 0 holds target 5
    again = cam.hear(2.1, "tim", request(5, 1.0, 12.5, 2.0, scheduled=1, camera_id=3, vx=1.5), sender=3)
    (claim,) = claims_of(again)
    assert claim.camera_id == 0
    # Seen from camera 3's side: camera 0's repeated claim makes it yield (Alg. 2 l. 17).
    loser = Camera(config(1, drofacn={"profile": "thesis"}))
    loser.request(0.1, request(5, 27.0, 12.5, 0.1))
    loser.request(1.1, request(5, 28.5, 12.5, 1.1))
    loser.run_until(2.0)
    assert claims_of(loser.actions)[0].camera_id == 1, "camera 1 schedules target 5 itself"
    out = loser.hear(2.2, "tim", claim, sender=0)
    assert of_type(out, Stop) and claims_of(out) == []


# --- claiming a gone camera's target before it arrives (the waiting pose) ---------------------
# Target 6 walks −x along y = 12.5 from x = 45 (camera 1's disc) at 1.5 m/s and enters camera
# 0's disc (x < 25) at t ≈ 13.3 s: no pose is reachable just in time before about then.


def incomer(t: float) -> TIM:
    return request(6, 45.0 - 1.5 * t, 12.5, t)


def camera_0_with_camera_1_holding_the_incomer(until: float) -> Camera:
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.request(0.1, incomer(0.1))
    cam.hear(0.15, "tim", request(6, 44.8, 12.5, 0.1, scheduled=1, camera_id=1, vx=-1.5), sender=1)
    t = 0.1
    while t + 1.0 <= until:
        t += 1.0
        cam.run_until(t)
        cam.request(t, incomer(t))
    cam.run_until(until)
    return cam


def test_a_gone_cameras_target_is_claimed_at_once_and_waited_for():
    cam = camera_0_with_camera_1_holding_the_incomer(until=2.5)
    cam.core.neighbour_left(cam.local(2.5), 1)
    taken = cam.run_until(2.5)
    (claim,) = [m for m in claims_of(taken, target=6)]
    assert claim.camera_id == 0
    (wait,) = of_type(taken, MoveTo)
    assert 0 <= wait.x <= 25 and abs(wait.y - 12.5) < 2, "it waits on the target's path, in its own disc"
    assert cam.core.layer3.drofacn.waiting
    cam.run_until(6.0)
    assert cam.arrived(6.0, wait.move_id) == [], "no capture at the waiting pose before the target comes"
    out = []
    t = 5.1
    while t + 1.0 <= 20.0 and not of_type(out, Capture):
        t += 1.0
        cam.pose(t, wait.x, wait.y)
        out += cam.run_until(t)
        out += cam.request(t, incomer(t))
        for move in of_type(out, MoveTo):
            out += cam.arrived(t, move.move_id)
    (capture,) = of_type(out, Capture)
    assert capture.target_id == 6 and 9.0 < t < 20.0  # when the target came by (it enters at 13.3 s)
    assert not cam.core.layer3.drofacn.waiting


def test_a_waited_for_target_that_turns_away_is_released():
    cam = camera_0_with_camera_1_holding_the_incomer(until=2.5)
    cam.core.neighbour_left(cam.local(2.5), 1)
    cam.run_until(2.5)
    # It turns north (+y) at x = 40.5 and will never enter camera 0's disc.
    cam.request(3.1, request(6, 40.4, 12.5, 3.1))
    out = cam.request(4.1, request(6, 40.4, 14.0, 4.1)) + cam.run_until(4.7)
    (release,) = [m for m in messages(out, "tim") if m.target_id == 6]
    assert (release.camera_id, release.scheduled) == (0, 0) and of_type(out, Stop)
    assert not cam.core.layer3.drofacn.waiting


def camera_1_hears_camera_3_go() -> Camera:
    """Camera 1 (disc x ∈ [25, 50]) knows cameras 0 and 3; target 6, scheduled by camera 3, walks
    +x along y = 12.5 from x = 2 (through camera 0's disc first); camera 3 leaves at t = 2 s."""
    cam = Camera(config(1))
    cam.hear(0.05, "hb", heartbeat(0, 12_500, 12_500))
    cam.hear(0.06, "hb", heartbeat(3, 37_500, 37_500))
    cam.request(0.1, request(6, 2.0, 12.5, 0.1))
    cam.request(1.1, request(6, 3.5, 12.5, 1.1))
    cam.hear(1.15, "tim", request(6, 3.5, 12.5, 1.1, scheduled=1, camera_id=3, vx=1.5), sender=3)
    cam.run_until(2.0)
    cam.core.neighbour_left(cam.local(2.0), 3)
    return cam


def test_the_camera_the_target_reaches_later_leaves_it_to_the_first():
    """Camera 1 (disc x ∈ [25, 50]) hears camera 3 go while target 6 walks +x along y = 12.5
    from x = 2 — through camera 0's disc first: camera 1 is second, so it waits a period and
    claims only if camera 0 has not."""
    cam = camera_1_hears_camera_3_go()
    assert claims_of(cam.run_until(2.0), target=6) == []
    cam.hear(2.1, "tim", request(6, 5.0, 12.5, 2.0, scheduled=1, camera_id=0, vx=1.5), sender=0)
    assert claims_of(cam.run_until(4.0), target=6) == [], "camera 0 claimed it: no second claim"


def test_the_second_camera_claims_when_the_first_does_not():
    cam = camera_1_hears_camera_3_go()
    (claim,) = claims_of(cam.run_until(2.6), target=6)  # one scheduling period later
    assert claim.camera_id == 1


# --- forwarding "observed" for a gone camera (Alg. 3 l. 4–6) ---------------------------------
# Target 7, observed by camera 2, walks +x along y = 20 from x = 26 at 1.5 m/s: through camera 1's
# range (x 27.5 … 47.5 on that line), never camera 0's. Camera 1 would tell it observed when it
# leaves (t ≈ 14.3 s), so that the camera after it does not capture it again.


def observed_walker(t: float) -> TIM:
    return request(7, 26.0 + 1.5 * t, 20.0, t, scheduled=1, observed=1, camera_id=2, vx=1.5)


def observed_forwards(actions) -> list[TIM]:
    return [m for m in messages(actions, "tim") if m.target_id == 7 and m.observed]


def test_a_gone_cameras_forward_of_an_observed_target_is_sent_for_it():
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.hear(0.5, "tim", observed_walker(0.5), sender=2)
    cam.run_until(1.0)
    cam.core.neighbour_left(cam.local(1.0), 1)
    assert observed_forwards(cam.run_until(13.5)) == []
    (forward,) = observed_forwards(cam.run_until(14.5))  # a scheduling run before it leaves
    assert (forward.camera_id, forward.observed, forward.scheduled) == (2, 1, 1)


def test_a_forward_sent_later_tells_the_targets_newest_state():
    """The forward for gone camera 1 is made when it goes (from the record of 0.5 s) and sent
    13 s later; the perceiver placed target 7 meanwhile. The forward carries the newest state:
    its old one would misplace the target by its walk since."""
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.hear(0.5, "tim", observed_walker(0.5), sender=2)
    cam.run_until(1.0)
    cam.core.neighbour_left(cam.local(1.0), 1)
    out = []
    for t in range(5, 15):  # the perceiver places it once a second from 5 s
        out += cam.run_until(float(t))
        out += cam.request(float(t), request(7, 26.0 + 1.5 * t, 20.0, float(t)))
    (forward,) = observed_forwards(out + cam.run_until(14.5))
    assert (forward.camera_id, forward.observed, forward.scheduled) == (2, 1, 1)
    assert forward.t_occ_ms >= 13_000  # the latest request before it went (not 0.5 s's)
    assert abs(forward.x_mm - (26_000 + 1.5 * forward.t_occ_ms)) <= 50 and forward.vx_mm_s == 1500


def test_a_tim_stamped_past_the_last_one_sent_carries_that_ones_state():
    """A TIM not newer than the last sent about its target goes 1 ms later with the state of
    the last one sent, not its own older one."""
    from acn_mw.layer1_comm.freshness import Freshness

    fresh = Freshness(300.0)
    told = request(7, 30.0, 20.0, 4.0, vx=1.5)
    fresh.stamp(4.0, told)
    sent = fresh.stamp(5.0, request(7, 26.0, 20.0, 1.0, scheduled=1, observed=1, camera_id=2, vx=1.0))
    assert (sent.t_occ_ms, sent.x_mm, sent.vx_mm_s) == (told.t_occ_ms + 1, told.x_mm, told.vx_mm_s)
    assert (sent.camera_id, sent.observed, sent.scheduled) == (2, 1, 1)


def test_an_observed_target_heard_after_its_camera_went_is_forwarded_for_it_too():
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.core.neighbour_left(cam.local(0.3), 1)
    cam.hear(0.5, "tim", observed_walker(0.5), sender=2)
    cam.hear(0.6, "tim", observed_walker(0.5), sender=3)  # heard twice: forwarded once
    (forward,) = observed_forwards(cam.run_until(15.0))
    assert forward.camera_id == 2


def test_a_camera_heard_again_forwards_for_itself():
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.core.neighbour_left(cam.local(0.3), 1)
    cam.hear(0.4, "hb", heartbeat(1))
    cam.hear(0.5, "tim", observed_walker(0.5), sender=2)
    assert observed_forwards(cam.run_until(15.0)) == []


def test_a_replayed_claim_after_its_release_does_not_take_the_target_again():
    """Camera 1 claims target 5 and releases it from the same record (no request between: its
    release goes out 1 ms later in t_occ); the claim's bytes put again afterwards are stale, so
    camera 0 takes the target."""
    cam = camera_with_a_claim_of_camera_1(until=2.0)
    claim = request(5, -1.8, 12.5, 0.1, scheduled=1, camera_id=1, vx=1.5)
    cam.hear(2.0, "tim", request(5, -1.8, 12.5, 0.101, scheduled=0, camera_id=1, vx=1.5), sender=1)
    cam.receive(2.1, "tim", 1, claim.encode())  # the replay
    taken = feed(cam, 2.0, 4.0)
    claims = claims_of(taken)  # the robust profile says its claim again while it holds the target (repeat_claim)
    assert claims and {m.camera_id for m in claims} == {0}
    assert cam.core.stats()["dropped_by_channel"]["tim"]["stale"] == 1
    assert cam.core.stats()["takeover"]["claims"] == {}


def test_a_cameras_own_tims_about_a_target_have_increasing_times():
    """A release and a claim of the same record (the same t_occ) go out 1 ms apart."""
    cam, _ = scheduled_camera()
    cam.core.layer3.drofacn.came_back(cam.local(2.0))  # the release, of the record claimed
    cam.drain(2.0)
    times = [m.t_occ_ms for m in messages(cam.actions, "tim") if m.target_id == 5]
    assert len(times) >= 2 and all(b > a for a, b in zip(times, times[1:]))


def test_a_release_for_a_gone_camera_offers_a_target_this_camera_never_heard_of():
    """Camera 2 knew camera 1's target 6, which heads for camera 0's disc; camera 0 never heard
    of it. Camera 2's release naming camera 1, which camera 0 knows gone, makes camera 0 claim it."""
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.hear(0.06, "hb", heartbeat(2, 12_500, 37_500))
    cam.run_until(2.0)
    cam.core.neighbour_left(cam.local(2.0), 1)
    cam.run_until(2.0)
    released = request(6, 42.0, 12.5, 2.0, scheduled=0, camera_id=1, vx=-1.5)
    taken = cam.hear(2.05, "tim", released, sender=2) + cam.run_until(2.1)
    (claim,) = claims_of(taken, target=6)
    assert claim.camera_id == 0 and cam.core.layer3.drofacn.waiting


def test_a_freed_target_off_this_cameras_path_is_told_released_to_the_neighbour_it_heads_for():
    """Target 7 walks up x = 34 from camera 1's disc into camera 3's, past camera 0's: when
    camera 1 goes, camera 0 cannot take it and says it is released, naming camera 1."""
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.hear(0.06, "hb", heartbeat(3, 37_500, 37_500))
    for t in (0.1, 1.1):
        cam.request(t, request(7, 34.0, 10.0 + 1.5 * t, t))
    cam.hear(1.15, "tim", request(7, 34.0, 11.65, 1.1, scheduled=1, camera_id=1, vy=1.5), sender=1)
    cam.run_until(2.0)
    cam.core.neighbour_left(cam.local(2.0), 1)
    told = [m for m in messages(cam.run_until(2.0) + cam.drain(2.0), "tim") if m.target_id == 7]
    assert [(m.camera_id, m.scheduled, m.observed) for m in told] == [(1, 0, 0)]
    assert claims_of(cam.actions, target=7) == []


def test_a_release_for_a_camera_heard_gone_just_after_offers_the_target_too():
    """The same, with camera 2's release arriving before camera 0 hears camera 1 go."""
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    cam.hear(0.06, "hb", heartbeat(2, 12_500, 37_500))
    cam.run_until(2.0)
    released = request(6, 42.0, 12.5, 2.0, scheduled=0, camera_id=1, vx=-1.5)
    cam.hear(2.0, "tim", released, sender=2)
    cam.core.neighbour_left(cam.local(2.05), 1)
    (claim,) = claims_of(cam.drain(2.05) + cam.run_until(2.1), target=6)
    assert claim.camera_id == 0


# --- a busy camera alone on a released target's path ------------------------------------------
# Target 8, held by camera 1, loiters inside camera 0's disc (−x at 0.3 m/s along y = 5 from
# x = 20: inside until t ≈ 58 s) and never reaches another disc; camera 0 is busy with target 5.


def loiterer(t: float) -> TIM:
    return request(8, 20.0 - 0.3 * t, 5.0, t)


def busy_camera_0_hears_camera_1_go(at: float = 3.0, camera_4_beyond: bool = False):
    cam = Camera(config(0))
    cam.hear(0.05, "hb", heartbeat(1))
    if camera_4_beyond:  # its disc (center x = −10 m) is where target 8 walks after camera 0's
        cam.hear(0.06, "hb", heartbeat(4, -10_000, 5_000))
    cam.request(0.1, loiterer(0.1))
    cam.hear(0.15, "tim", request(8, 20.0, 5.0, 0.1, scheduled=1, camera_id=1, vx=-0.3), sender=1)
    out = []
    t = 0.1
    while t + 1.0 <= at:
        t += 1.0
        out += cam.run_until(t)
        out += cam.request(t, walker(t)) + cam.request(t, loiterer(t))
    out += cam.run_until(at)
    drofacn = cam.core.layer3.drofacn
    assert drofacn.current == 5 and of_type(out, MoveTo), "camera 0 is on its way to capture target 5"
    cam.core.neighbour_left(cam.local(at), 1)
    return cam, out + cam.run_until(at + 0.2)


def test_a_busy_camera_alone_on_the_path_queues_a_released_target_already_inside():
    cam, out = busy_camera_0_hears_camera_1_go()
    (claim,) = claims_of(out, target=8)  # at once, not once idle: nobody else can take it
    assert claim.camera_id == 0
    drofacn = cam.core.layer3.drofacn
    assert drofacn.current == 5 and drofacn.queued == 8


def test_a_busy_camera_leaves_a_released_target_inside_to_a_camera_further_on_its_path():
    cam, out = busy_camera_0_hears_camera_1_go(camera_4_beyond=True)
    assert claims_of(out, target=8) == []
    assert cam.core.layer3.drofacn.queued is None
