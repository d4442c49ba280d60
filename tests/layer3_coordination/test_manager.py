"""The Reconfiguration Manager: one object both drivers run; its entry points agree."""

import pytest

from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer3_coordination.actions import Send
from acn_mw.layer3_coordination.manager import ReconfigurationManager

from .helpers import config, request


def test_batch_requests_equal_single_tims():
    a, b = ReconfigurationManager(config(0, enra={"enabled": True})), ReconfigurationManager(config(0, enra={"enabled": True}))
    for m in (a, b):
        m.start(0.0)
    for t in (0.0, 1.0, 2.0):
        tims = [request(i, -2.0 + 1.5 * t + i, 12.5, t) for i in range(1, 4)]
        for tim in tims:
            a.handle_tim(t, tim, None)
        b.handle_requests(t, [m.target_id for m in tims], [m.x_mm for m in tims], [m.y_mm for m in tims],
                          tims[0].t_occ_ms)
    for tid in (1, 2, 3):
        assert a.drofacn.cache.get(tid) == b.drofacn.cache.get(tid)
    assert (a.enra.E == b.enra.E).all()
    a.handle_timer(2.5)
    b.handle_timer(2.5)
    assert a.drain_actions(2.5) == b.drain_actions(2.5)


def test_heartbeats_fill_the_neighbourhood_and_carry_the_pose():
    m = ReconfigurationManager(config(0))
    m.start(0.0)
    m.handle_timer(0.0)
    (beat,) = [a.message for a in m.drain_actions(0.0) if isinstance(a, Send)]
    assert isinstance(beat, Heartbeat) and len(beat.encode()) == 40
    assert (beat.sender_id, beat.com_x_mm, beat.actuation_radius_mm, beat.span_cdeg) == (0, 12_500, 12_500, 4800)
    other = Heartbeat(1, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500)
    m.handle_heartbeat(0.1, other)
    assert 1 in m.neighbours
    far = Heartbeat(9, 1, 0, 0, 0, 0, 0, 4800, 12_500, 500_000, 500_000)  # beyond 3·a_r
    m.handle_heartbeat(0.1, far)
    assert 9 not in m.neighbours
    m.handle_neighbour_left(0.2, 1)
    assert 1 not in m.neighbours


def test_messages_from_known_senders_out_of_range_are_dropped():
    m = ReconfigurationManager(config(0))
    m.handle_heartbeat(0.0, Heartbeat(1, 1, 0, 0, 0, 0, 0, 4800, 12_500, 37_500, 12_500))
    m.neighbours.get(1).com_x = 500.0  # it moved away
    m.handle_tim(0.5, request(3, 0.0, 0.0, 0.5, scheduled=1, camera_id=1), 1)
    assert 3 not in m.drofacn.cache and m.dropped_out_of_range == 1


def test_perceiver_is_the_one_nearest_the_center():
    m = ReconfigurationManager(config(3, grid=2, area=50.0))
    assert m.perceiver_id == 3
    m.drofacn.set_center((13.0, 12.0))
    assert m.perceiver_id == 0
    assert m.center == pytest.approx((13.0, 12.0))
