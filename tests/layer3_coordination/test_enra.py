import math

import pytest

from acn_mw.layer1_comm.wire import Heartbeat
from acn_mw.layer3_coordination.enra import Enra

from ..harness import Camera, config, request


ALG7 = {"enra_min_gain": 0.0, "enra_gain_z": 0.0}  # Alg. 7 as written, without the robust profile's gain rule


def enra_cfg():
    return config(0, grid=2, area=50.0, enra={"enabled": True}, drofacn=ALG7)


def test_center_is_the_mean_of_row_and_column_means():
    enra = Enra(enra_cfg())
    hx, hy = enra.home
    enra.start(0.0)
    for _ in range(10):
        enra.observe(hx + 5, hy, in_neighbour_range=False)  # U = 10 × 0.1
        enra.observe(hx, hy + 10, in_neighbour_range=True)  # U = 10 × 0.9
    assert enra.handle_timer(9.9) is None  # TTU not yet expired
    # Rows y0 and y0+10 have means x0+5 and x0; columns x0+5 and x0 have means y0 and y0+10.
    assert enra.handle_timer(10.0) == pytest.approx((hx + 2.5, hy + 5.0))
    assert enra.get_timer() == 20.0


def test_weights_count_within_a_row():
    enra = Enra(enra_cfg())
    hx, hy = enra.home
    enra.start(0.0)
    enra.observe(hx - 4, hy, in_neighbour_range=True)  # 0.9
    enra.observe(hx + 5, hy, in_neighbour_range=False)  # 0.1
    x, y = enra.handle_timer(10.0)
    assert x == pytest.approx(hx + (0.9 * -4 + 0.1 * 5) / 1.0)
    assert y == pytest.approx(hy)


def test_events_outside_the_potential_range_are_ignored_and_u_accumulates():
    enra = Enra(enra_cfg())
    hx, hy = enra.home
    enra.start(0.0)
    enra.observe(hx + 30, hy, True)  # beyond n_d·a_r = 24.4 m
    assert enra.handle_timer(10.0) is None
    enra.observe(hx + 10, hy, True)
    assert enra.handle_timer(20.0) == pytest.approx((hx + 10, hy))
    # No new events: U keeps the past, so the center stays.
    assert enra.handle_timer(30.0) == pytest.approx((hx + 10, hy))


@pytest.mark.parametrize("separation, expected_dx", [(0.0, 5.0), (1.0, 10.0 - 12.5)])
def test_separation_keeps_the_new_center_off_a_neighbours(separation, expected_dx):
    """Alg. 7 would move the center 5 m east, 5 m from a neighbour's center 10 m east of home;
    with ``enra_separation`` = 1 a_r (12.5 m) it stops 12.5 m short of that neighbour instead."""
    enra = Enra(config(0, grid=2, area=50.0, enra={"enabled": True}, drofacn={**ALG7, "enra_separation": separation}))
    hx, hy = enra.home
    enra.start(0.0)
    enra.observe(hx + 5, hy, in_neighbour_range=False)
    x, y = enra.handle_timer(10.0, [(hx + 10.0, hy), (hx + 200.0, hy)])
    assert (x - hx, y - hy) == pytest.approx((expected_dx, 0.0))


def test_a_center_pushed_past_the_potential_range_stays_inside_it():
    enra = Enra(config(0, grid=2, area=50.0, enra={"enabled": True}, drofacn={**ALG7, "enra_separation": 3.0}))
    hx, hy = enra.home
    enra.start(0.0)
    enra.observe(hx + 1, hy, in_neighbour_range=False)
    x, y = enra.handle_timer(10.0, [(hx + 2.0, hy)])
    assert math.hypot(x - hx, y - hy) == pytest.approx(enra.radius)
    assert x < hx  # away from the neighbour


def test_with_a_least_gain_the_center_moves_only_for_more_events_of_its_own():
    """``enra_min_gain``: events in the overlap with a neighbour 20 m east pull Alg. 7's center
    toward it, but the camera's own events (in no neighbour's range) would not grow: it stays.
    Events out in the open, which its current range misses, make the move pay."""
    cfg = config(0, grid=2, area=50.0, enra={"enabled": True}, drofacn={"enra_min_gain": 0.1, "enra_gain_z": 0.0, "enra_separation": 0.0, "enra_gain_on": "events"})
    enra = Enra(cfg)
    hx, hy = enra.home
    neighbour = [(hx + 20.0, hy)]
    enra.start(0.0)
    for _ in range(5):
        enra.observe(hx - 3.0, hy, in_neighbour_range=False)
        enra.observe(hx + 10.0, hy, in_neighbour_range=True)  # within both ranges (a_r = 12.5)
    assert enra.handle_timer(10.0, neighbour) is None and enra.center == enra.home
    plain = Enra(config(0, grid=2, area=50.0, enra={"enabled": True}, drofacn={"enra_min_gain": 0.0, "enra_gain_z": 0.0, "enra_separation": 0.0}))
    plain.start(0.0)
    for _ in range(5):
        plain.observe(hx - 3.0, hy, in_neighbour_range=False)
        plain.observe(hx + 10.0, hy, in_neighbour_range=True)
    assert plain.handle_timer(10.0, neighbour) is not None  # Alg. 7 as written moves
    for _ in range(20):
        enra.observe(hx - 14.0, hy + 3.0, in_neighbour_range=False)  # outside the current range, west
    moved = enra.handle_timer(20.0, neighbour)
    assert moved is not None and moved[0] < hx


def test_with_a_noise_test_a_handful_of_events_moves_nothing_and_a_crowd_does():
    """``enra_gain_z``: one event out in the open is an infinite share of gain over none, but
    not 3 standard deviations of its count; a hundred are."""
    cfg = config(0, grid=2, area=50.0, enra={"enabled": True},
                 drofacn={"enra_min_gain": 0.05, "enra_gain_z": 3.0, "enra_separation": 0.0, "enra_gain_on": "events"})
    enra = Enra(cfg)
    hx, hy = enra.home
    enra.start(0.0)
    enra.observe(hx - 14.0, hy, in_neighbour_range=False)  # outside the current range
    assert enra.handle_timer(10.0) is None and enra.center == enra.home
    share_only = Enra(config(0, grid=2, area=50.0, enra={"enabled": True},
                             drofacn={"enra_min_gain": 0.05, "enra_gain_z": 0.0, "enra_separation": 0.0,
                                      "enra_gain_on": "events"}))
    share_only.start(0.0)
    share_only.observe(hx - 14.0, hy, in_neighbour_range=False)
    assert share_only.handle_timer(10.0) is not None  # the share alone moves on one event
    for _ in range(100):
        enra.observe(hx - 14.0, hy, in_neighbour_range=False)
    moved = enra.handle_timer(20.0)
    assert moved is not None and moved[0] < hx - 5.0


def _traffic_enra(gain_on):
    return Enra(config(0, grid=2, area=50.0, enra={"enabled": True},
                       drofacn={"enra_min_gain": 0.05, "enra_gain_z": 5.0, "enra_separation": 0.0, "enra_gain_on": gain_on}))


@pytest.mark.parametrize("gain_on, moves", [("events", True), ("targets", False)])
def test_uniform_traffic_moves_nothing_when_the_gain_counts_targets(gain_on, moves):
    """``enra_gain_on``: targets walk east along every metre of the potential range (uniform
    traffic), each with a request a metre; the requests of those not yet observed (Alg. 7's
    events) pile up in the west, where no camera has captured them yet. Counting events, the
    center follows them; counting targets, a range anywhere is crossed by as many as the
    current one: it stays."""
    enra = _traffic_enra(gain_on)
    hx, hy = enra.home
    enra.start(0.0)
    for walk in range(3):
        for dy in range(-24, 25):
            tid = 100 * walk + dy + 24
            for dx in range(-24, 25):
                if dx * dx + dy * dy <= 24 * 24:
                    enra.traffic(hx + dx, hy + dy, tid)
                    if dx <= -13:  # not observed yet there
                        enra.observe(hx + dx, hy + dy, in_neighbour_range=False)
    assert (enra.handle_timer(10.0) is not None) is moves


def test_a_band_of_targets_still_moves_the_center():
    """Forty targets along a band 18 m north of home, outside the current range: the move pays
    counted in targets too; four do not stand out of the noise (z = 5)."""
    few, many = _traffic_enra("targets"), _traffic_enra("targets")
    hx, hy = few.home
    for enra, targets in ((few, 4), (many, 40)):
        enra.start(0.0)
        for tid in range(targets):
            for dx in range(-20, 21):
                enra.traffic(hx + dx, hy + 18.0, tid)
                enra.observe(hx + dx, hy + 18.0, in_neighbour_range=False)
    assert few.handle_timer(10.0) is None
    moved = many.handle_timer(10.0)
    assert moved is not None and moved[1] > hy + 10.0


def test_a_camera_counts_every_perceiver_request_as_traffic_and_only_unobserved_ones_as_events():
    """The wiring (reconfiguration): a request of a target this camera already observed (its
    tombstone answers) is traffic but no event; a neighbour's TIM is an event but no traffic."""

    def heartbeat(sender):
        return Heartbeat(sender, 1, 0, 37_500, 12_500, 0, 0, 4800, 12_500, 37_500, 12_500)

    cam = Camera(config(0, enra={"enabled": True}))
    enra = cam.core.layer3.enra
    hx, hy = enra.home
    counts = lambda: (enra.own_count(enra.home, []), float(enra.N.sum()))  # noqa: E731
    cam.request(0.0, request(7, hx, hy, 0.0))
    cam.request(1.0, request(7, hx + 1.5, hy, 1.0))
    cam.request(1.0, request(9, hx - 1.5, hy, 1.0))
    assert counts() == (2.0, 3.0)  # two targets, three requests
    cam.core.layer3.drofacn.cache.delete(1.0, 7)  # as after its capture (Alg. 6 l. 9)
    cam.request(2.0, request(7, hx + 3.0, hy, 2.0))
    cam.request(2.0, request(11, hx + 3.0, hy + 1.0, 2.0))
    assert counts() == (3.0, 4.0)  # target 11 is new; 7's request is traffic, not an event
    cam.hear(2.5, "hb", heartbeat(1))
    cam.hear(2.6, "tim", request(8, hx + 2.0, hy + 2.0, 2.6, scheduled=1, camera_id=1), sender=1)
    assert counts() == (3.0, 5.0)


def test_the_traffic_memory_keeps_the_newest_requests():
    """The gain rule's traffic is bounded: past ``TRAFFIC_MEMORY`` requests the oldest go."""
    from acn_mw.layer3_coordination import enra as module

    enra = _traffic_enra("targets")
    hx, hy = enra.home
    for tid in range(module.TRAFFIC_MEMORY):
        enra.traffic(hx, hy, tid)
    assert enra.own_count(enra.home, []) == module.TRAFFIC_MEMORY
    for _ in range(10):
        enra.traffic(hx, hy, -1)
    assert enra.own_count(enra.home, []) == module.TRAFFIC_MEMORY - 10 + 1
