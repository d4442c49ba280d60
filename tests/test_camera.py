"""The camera core: one input door for bytes, layer 1's checks and counters, the actions out."""

import pytest

from acn_mw.camera import CameraCore, NeighbourFound, NeighbourLost
from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer3_coordination.actions import Capture, MoveTo

from .harness import Camera, advance, config, messages, of_type, request


def heartbeat(sender, com_x_mm=37_500, com_y_mm=12_500):
    return Heartbeat(sender, 1, 0, com_x_mm, com_y_mm, 0, 0, 4800, 12_500, com_x_mm, com_y_mm)


def test_the_first_heartbeat_is_40_bytes_with_the_pose_and_range():
    cam = Camera(config(0))
    (beat,) = messages(cam.step(0.0), "hb")
    assert (beat.sender_id, beat.com_x_mm, beat.actuation_radius_mm, beat.span_cdeg) == (0, 12_500, 12_500, 4800)
    cam.pose(1.0, 13.0, 12.0, orientation_deg=45.0)
    (later,) = messages(advance(cam.core, 2.5, cam.drain), "hb")
    assert (later.x_mm, later.y_mm, later.orientation_cdeg) == (13_000, 12_000, 4500)


def test_heartbeats_fill_the_neighbourhood_in_range_only():
    cam = Camera(config(0))
    found = cam.hear(0.1, "hb", heartbeat(1))
    assert 1 in cam.core.neighbours and found == [NeighbourFound(1)]
    cam.hear(0.1, "hb", heartbeat(9, 500_000, 500_000))  # beyond 3·a_r
    assert 9 not in cam.core.neighbours
    cam.core.neighbour_left(0.2, 1)
    assert 1 not in cam.core.neighbours and cam.drain(0.2) == [NeighbourLost(1, "left")]
    cam.hear(0.3, "hb", heartbeat(1))
    lost = cam.run_until(0.3 + 10.0 + 2.5)  # the TTL runs out at the next expiry check
    assert 1 not in cam.core.neighbours and NeighbourLost(1, "ttl") in lost


def test_bad_bytes_are_counted_per_channel_never_raised():
    cam = Camera(config(0))
    for channel in ("hb", "tim", "com", "tr", "sync"):
        cam.receive(0.0, channel, 3, b"\x00\x01garbage")
    cam.receive(0.0, "tim", 3, request(1, 0.0, 0.0, 0.0).encode()[:29])  # one byte short
    assert cam.core.decode_errors == {"hb": 1, "tim": 2, "com": 1, "tr": 1, "sync": 1}
    assert cam.core.received["tim"] == 2
    with pytest.raises(ValueError, match="channel 'video'"):
        cam.core.receive(0.0, "video", 3, b"")


def test_a_payload_naming_another_sender_than_its_key_is_dropped():
    cam = Camera(config(0, enra={"enabled": True}))
    cam.receive(0.0, "hb", 3, heartbeat(1).encode())  # camera 3's key, camera 1's heartbeat
    assert 1 not in cam.core.neighbours and cam.core.dropped["sender_mismatch"] == 1
    forged = CenterOfMovementUpdate(sender_id=1, timestamp_ms=0, com_x_mm=0, com_y_mm=0, actuation_radius_mm=1)
    cam.hear(0.0, "hb", heartbeat(1))
    cam.receive(0.1, "com", 3, forged.encode())
    assert cam.core.dropped["sender_mismatch"] == 2 and cam.core.neighbours.get(1).com_x == 37.5


def test_enra_updates_are_ignored_where_enra_is_off():
    cam = Camera(config(0))
    cam.hear(0.0, "hb", heartbeat(1))
    cam.hear(0.1, "com", CenterOfMovementUpdate(sender_id=1, timestamp_ms=0, com_x_mm=0, com_y_mm=0,
                                                actuation_radius_mm=1))
    assert cam.core.dropped["disabled"] == 1 and cam.core.neighbours.get(1).com_x == 37.5


def test_messages_from_known_senders_out_of_range_are_dropped():
    cam = Camera(config(0))
    cam.hear(0.0, "hb", heartbeat(1))
    cam.core.neighbours.get(1).com_x = 500.0  # it moved away
    cam.hear(0.5, "tim", request(3, 0.0, 0.0, 0.5, scheduled=1, camera_id=1), sender=1)
    assert 3 not in cam.core.layer3.drofacn.cache and cam.core.dropped["out_of_range"] == 1


def test_perceiver_is_the_one_nearest_the_center():
    core = CameraCore(config(3, grid=2, area=50.0))
    assert core.perceiver_id == 3
    core.layer3.drofacn.set_center((13.0, 12.0))
    assert core.perceiver_id == 0
    assert core.center == pytest.approx((13.0, 12.0))


def test_an_arrival_of_a_replaced_motion_is_ignored():
    """A target walking +x toward camera 0 at (12.5, 12.5): scheduled, then its pose re-planned
    (drofacn.replan) — the first motion's late arrival must not start the capture."""
    cam = Camera(config(0, drofacn={"profile": "thesis", "replan": True}))
    for k in range(3):
        cam.request(float(k), request(1, -2.0 + 1.5 * k + (0.6 if k == 2 else 0.0), 12.5, float(k)))
        cam.run_until(float(k))
    moves = of_type(cam.actions, MoveTo)
    assert len(moves) >= 2 and moves[-1].move_id > moves[0].move_id
    assert of_type(cam.arrived(2.1, moves[0].move_id), Capture) == []
    (capture,) = of_type(cam.arrived(2.2, moves[-1].move_id), Capture)
    assert capture.target_id == 1


def test_has_actions_says_whether_a_drain_gives_any():
    """The simulator drains a core only when ``has_actions()`` (issue 17): for a camera without
    frames it is exact, after every kind of input — a first heartbeat, requests that make it
    schedule and move, a known neighbour's heartbeat, timers."""
    cam = Camera(config(0))
    core = cam.core
    assert not core.has_actions() and core.drain_actions(cam.local(0.0)) == []
    seen = {True: 0, False: 0}

    def check(t):
        pending = core.has_actions()
        actions = core.drain_actions(cam.local(t))
        assert pending == bool(actions)
        assert not core.has_actions()
        seen[pending] += 1

    for k in range(12):
        t = 0.25 * k
        deadline = core.get_timer()
        if deadline is not None and deadline <= cam.local(t):
            core.handle_timer(cam.local(t))
        check(t)
        core.receive(cam.local(t), "hb", 1, heartbeat(1).encode())
        check(t)
        core.receive(cam.local(t), "tr", 0, request(7, 14.0 - 0.5 * k, 12.0, t, vx=-2.0).encode())
        check(t)
    assert seen[True] and seen[False]
