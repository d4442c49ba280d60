"""The map's state from hand-made messages, as the wire carries them (key + payload bytes)."""

import json

import pytest

from acn_mw.config.map import MapConfig
from acn_mw.layer1_comm.messages import CaptureReport, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, Heartbeat
from acn_mw.map import state as state_module
from acn_mw.map.state import MapState


def hb(sender, x=10_000, y=20_000, heading=9000, com=(10_000, 20_000)):
    return Heartbeat(sender, 1, 0, x, y, 0, heading, 4800, 12_500, com[0], com[1]).encode()


def request(target, x, y, t_occ):
    return TIM(target, NO_CAMERA, x, y, 0, 0, t_occ, 0, 0).encode()


def tim(target, camera, observed, scheduled, x=5000, y=5000, t_occ=1000, v=(0, 0)):
    return TIM(target, camera, x, y, v[0], v[1], t_occ, observed, scheduled).encode()


def report(camera, target, ts=5000):
    return CaptureReport(camera, target, ts, 1000, 2000, 4500, 0.9).encode()


@pytest.fixture
def s():
    return MapState(MapConfig())


def cam_state(s, k):
    return s.cameras[k].state, s.cameras[k].target


def test_heartbeat_gives_the_camera_in_metres_and_degrees(s):
    s.receive(0.0, "acn/acn/hb/0_0/3", hb(3, x=1500, y=-2500, heading=-4550))
    cam = s.cameras[3].to_json()
    assert (cam["x"], cam["y"], cam["heading"], cam["span"], cam["radius"]) == (1.5, -2.5, -45.5, 48.0, 12.5)
    assert (cam["cx"], cam["cy"], cam["alive"], cam["pose"], cam["state"]) == (10.0, 20.0, True, True, "IDLE")


def test_bad_input_is_counted_never_raised(s):
    s.receive(0.0, "acn/acn/hb/0_0/3", b"\x00" * 39)  # one byte short
    s.receive(0.0, "acn/acn/hb/0_0/4", hb(3))  # payload sender differs from the key's
    s.receive(0.0, "acn/acn/capture/1", b"\xc1")  # not msgpack
    s.receive(0.0, "acn/acn/com/0_0/2", CenterOfMovementUpdate(5, 0, 0, 0, 1).encode())
    s.receive(0.0, "acn/acn/hb/0_0/x", hb(3))  # not an id
    s.receive(0.0, "acn/other/hb/0_0/3", hb(3))  # another network
    s.alive(0.0, "acn/acn/node/zz/alive", True)
    assert s.errors == {"hb": 3, "capture": 1, "com": 1, "?": 1, "alive": 1}
    assert s.cameras == {} and s.last_error.startswith("acn/acn/node/zz/alive")
    assert s.stats()["errors"]["hb"] == 3


def test_requests_of_one_instant_make_one_point_and_time_wraps_at_midnight(s):
    s.receive(0.0, "acn/acn/tr/0", request(7, 1000, 2000, 86_399_500))
    s.receive(0.1, "acn/acn/tr/1", request(7, 1100, 2100, 86_399_500))  # another perceiver, same instant
    s.receive(1.0, "acn/acn/tr/0", request(7, 2000, 2000, 500))  # after midnight: newer
    s.receive(1.1, "acn/acn/tim/0_0/2", tim(7, 2, 0, 0, x=1500, t_occ=86_399_900))  # older news
    points = [(x, y) for _, _, x, y in s.targets[7].points]
    assert points == [(1.0, 2.0), (2.0, 2.0)]
    assert s.targets[7].status == "seen"


def test_schedule_observe_release_and_the_lower_id_wins(s):
    for k in (0, 1, 2):
        s.receive(0.0, f"acn/acn/hb/0_0/{k}", hb(k))
    s.receive(1.0, "acn/acn/tim/0_0/1", tim(9, 1, 0, 1))
    assert cam_state(s, 1) == ("MOVING", 9) and s.targets[9].status == "scheduled"
    s.receive(1.1, "acn/acn/tim/0_0/2", tim(9, 2, 0, 1))  # a rival with a higher id: it yields
    assert cam_state(s, 1) == ("MOVING", 9) and cam_state(s, 2) == ("IDLE", None)
    s.receive(1.2, "acn/acn/tim/0_0/0", tim(9, 0, 0, 1))  # a lower id: camera 1 yields (Alg. 2 l. 17–21)
    assert cam_state(s, 0) == ("MOVING", 9) and cam_state(s, 1) == ("IDLE", None)
    assert s.targets[9].camera == 0
    s.receive(2.0, "acn/acn/tim/0_0/0", tim(9, 0, 1, 1))  # observed
    assert cam_state(s, 0) == ("IDLE", None) and s.targets[9].status == "observed"
    s.receive(3.0, "acn/acn/tim/0_0/1", tim(4, 1, 0, 1))
    s.receive(3.5, "acn/acn/tim/0_0/1", tim(4, 1, 0, 0))  # released
    assert cam_state(s, 1) == ("IDLE", None) and (s.targets[4].status, s.targets[4].camera) == ("seen", None)


def test_a_capture_report_shows_observation_for_one_observation_period(s):
    s.receive(0.0, "acn/acn/hb/0_0/1", hb(1))
    s.receive(1.0, "acn/acn/tim/0_0/1", tim(9, 1, 0, 1))
    s.receive(4.0, "acn/acn/capture/1", report(1, 9))
    assert cam_state(s, 1) == ("OBSERVATION", None)
    s.expire(4.9)
    assert cam_state(s, 1) == ("OBSERVATION", None)
    s.expire(5.0)
    assert cam_state(s, 1) == ("IDLE", None)
    # A new target scheduled during the flash wins over it.
    s.receive(6.0, "acn/acn/capture/1", report(1, 9, ts=6000))
    s.receive(6.2, "acn/acn/tim/0_0/1", tim(5, 1, 0, 1))
    s.expire(7.5)
    assert cam_state(s, 1) == ("MOVING", 5)


def test_a_capture_gets_its_outcome_whichever_arrives_first(s):
    s.receive(0.0, "acn/acn/tim/0_0/1", tim(9, 1, 1, 1))  # observed, then the report
    s.receive(0.1, "acn/acn/capture/1", report(1, 9))
    s.receive(1.0, "acn/acn/capture/2", report(2, 8))  # the report, then the release
    s.receive(1.1, "acn/acn/tim/0_0/2", tim(8, 2, 0, 0))
    s.receive(2.0, "acn/acn/capture/2", report(2, 7))
    s.receive(2.0 + state_module.VERDICT_WINDOW_S + 1, "acn/acn/tim/0_0/2", tim(7, 2, 1, 1))  # too late to tell
    assert [(c.camera, c.target, c.outcome) for c in s.captures] == [(1, 9, "confirmed"), (2, 8, "released"),
                                                                    (2, 7, None)]
    assert (s.stats()["captures"], s.stats()["confirmed"], s.stats()["failed"]) == (3, 1, 1)
    first = s.captures[0].to_json()
    assert (first["x"], first["y"], first["heading"], first["expected_quality"]) == (1.0, 2.0, 45.0, 0.9)


def test_a_forwarded_observation_stops_whoever_chased_the_target(s):
    s.receive(0.0, "acn/acn/tim/0_0/4", tim(9, 4, 0, 1))
    s.receive(0.5, "acn/acn/tim/0_0/5", tim(9, 3, 1, 1))  # camera 5 forwards: camera 3 observed it
    assert cam_state(s, 4) == ("IDLE", None)
    assert (s.targets[9].status, s.targets[9].camera) == ("observed", 3)


def test_center_of_movement_update_moves_the_range(s):
    s.receive(0.0, "acn/acn/hb/0_0/2", hb(2))
    s.receive(1.0, "acn/acn/com/0_0/2", CenterOfMovementUpdate(2, 0, 30_000, 40_000, 15_000).encode())
    cam = s.cameras[2]
    assert (cam.com_x, cam.com_y, cam.radius_m) == (30.0, 40.0, 15.0)


def test_liveliness_and_silence(s):
    s.alive(0.0, "acn/acn/node/6/alive", True)
    assert s.cameras[6].alive and not s.cameras[6].has_pose
    s.receive(1.0, "acn/acn/hb/0_0/6", hb(6))
    s.receive(2.0, "acn/acn/tim/0_0/6", tim(3, 6, 0, 1))
    s.alive(3.0, "acn/acn/node/6/alive", False)
    assert cam_state(s, 6) == ("IDLE", None) and not s.cameras[6].alive
    s.receive(4.0, "acn/acn/hb/0_0/6", hb(6))
    assert s.cameras[6].alive
    s.expire(4.0 + 10.0)
    assert s.cameras[6].alive
    s.expire(4.0 + 10.1)  # the TTL of Alg. 1 without a heartbeat
    assert not s.cameras[6].alive


def test_deltas_carry_only_what_changed(s):
    s.receive(0.0, "acn/acn/hb/0_0/1", hb(1))
    s.receive(0.0, "acn/acn/tr/0", request(7, 1000, 1000, 100))
    first = s.snapshot(0.0)
    assert first["type"] == "snapshot" and [c["id"] for c in first["cameras"]] == [1]
    assert first["targets"][0]["points"] == [[0.0, 1.0, 1.0]]
    json.dumps(first)
    since = first["seq"]
    s.receive(1.0, "acn/acn/hb/0_0/1", hb(1))  # the same pose: nothing new
    s.receive(1.0, "acn/acn/tr/0", request(7, 2000, 1000, 1100))
    delta = s.delta(since, 1.0)
    assert delta["cameras"] == [] and delta["departed"] == []
    assert delta["targets"] == [{"id": 7, "status": "seen", "camera": None, "vx": 0.0, "vy": 0.0,
                                 "points": [[1.0, 2.0, 1.0]]}]
    assert delta["stats"]["messages"] == 4
    s.receive(2.0, "acn/acn/hb/0_0/1", hb(1, x=11_000))  # moved
    s.expire(1.0 + 5.1)  # target 7 silent past target_silence_s
    delta = s.delta(delta["seq"], 6.1)
    assert [c["x"] for c in delta["cameras"]] == [11.0] and delta["departed"] == [7] and delta["targets"] == []
    assert 7 not in s.targets


def test_tracks_shorten_and_velocity_comes_from_cameras(s):
    for k in range(40):
        s.receive(float(k), "acn/acn/tr/0", request(7, 1000 * k, 0, 1000 * k))
    s.receive(39.5, "acn/acn/tim/0_0/2", tim(7, 2, 0, 1, x=39_000, t_occ=39_000, v=(1500, -200)))
    s.expire(39.5)
    t = s.targets[7]
    assert [p[1] for p in t.points][0] == 10.0 and len(t.points) == 30  # 30 s of track
    assert (t.vx, t.vy) == (1.5, -0.2)


def test_a_browser_too_far_behind_gets_a_snapshot(s, monkeypatch):
    monkeypatch.setattr(state_module, "MAX_DEPARTURES", 3)
    since = s.seq
    for k in range(5):
        s.receive(float(k), "acn/acn/tr/0", request(k, 0, 0, 1000 * k))
    s.expire(100.0)
    assert s.needs_snapshot(since) and not s.needs_snapshot(s.seq)
    assert sorted(s.delta(s.departures_floor, 100.0)["departed"]) == [2, 3, 4]
