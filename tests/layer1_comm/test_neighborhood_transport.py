from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.neighborhood import NeighborhoodCache
from acn_mw.layer1_comm.transport import TransportManager
from acn_mw.layer1_comm.wire import TIM, Heartbeat


def hb(sender, t_ms=0):
    return Heartbeat(sender, 1, t_ms, 1000, 2000, 0, 9000, 4800, 12_500, 12_500, 12_500)


def test_alg_1_ttl():
    nc = NeighborhoodCache(ttl_s=10.0)
    assert nc.on_heartbeat(0.0, hb(3)) is True
    assert nc.on_heartbeat(2.5, hb(3)) is False
    n = nc.get(3)
    assert (n.x, n.y, n.orientation_deg, n.actuation_radius_m) == (1.0, 2.0, 90.0, 12.5)
    nc.touch(8.0, 3)
    assert nc.expire(17.9) == []
    assert nc.expire(18.0) == [3]
    nc.on_heartbeat(20.0, hb(4))
    nc.on_center_of_movement(21.0, CenterOfMovementUpdate(4, 0, 30_000, 40_000, 12_500))
    assert (nc.get(4).com_x, nc.get(4).com_y) == (30.0, 40.0)
    assert nc.remove(4) and len(nc) == 0


def test_heartbeat_only_when_the_bag_was_empty():
    beats = []

    def make(now):
        beats.append(now)
        return hb(1)

    tm = TransportManager(heartbeat_s=2.5, bag_flush_s=0.0, max_heartbeat_gap_s=5.0, make_heartbeat=make)
    tm.start(0.0)
    tm.handle_timer(0.0)
    assert tm.drain() == [hb(1)]
    tim = TIM(1, 2, 0, 0, 0, 0, 0, 0, 1)
    tm.queue(1.0, tim)  # flushed at once (bag_flush_s = 0)
    assert tm.drain() == [tim]
    tm.handle_timer(2.5)
    assert tm.drain() == []  # something went out since the last tick: no heartbeat
    tm.handle_timer(5.0)
    assert tm.drain() == [hb(1)]
    assert beats == [0.0, 5.0]


def test_busy_sender_still_beats_every_gap():
    tm = TransportManager(heartbeat_s=2.5, bag_flush_s=0.0, max_heartbeat_gap_s=5.0, make_heartbeat=lambda now: hb(1))
    tm.start(0.0)
    out = []
    t = 0.0
    while t <= 20.0:
        tm.queue(t, TIM(1, 2, 0, 0, 0, 0, 0, 0, 1))
        if t >= tm.get_timer():
            tm.handle_timer(t)
        out += [(t, m) for m in tm.drain() if isinstance(m, Heartbeat)]
        t += 0.5
    times = [t for t, _ in out]
    assert times[0] == 0.0 and all(b - a <= 5.0 for a, b in zip(times, times[1:])) and len(times) >= 4


def test_bag_flush_timer():
    tm = TransportManager(heartbeat_s=2.5, bag_flush_s=0.01, max_heartbeat_gap_s=5.0, make_heartbeat=lambda now: hb(1))
    tim = TIM(1, 2, 0, 0, 0, 0, 0, 0, 1)
    tm.queue(1.0, tim)
    tm.queue(1.005, tim)
    assert tm.drain() == [] and tm.get_timer() == 1.01
    tm.handle_timer(1.01)
    assert tm.drain() == [tim, tim]
