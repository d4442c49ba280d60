"""The seen-before gate: a repeat of another id's recent capture of one person is found; a
lookalike too far for a walk, a stranger near by, and an old capture are not."""

import math
from dataclasses import replace

import numpy as np
import pytest

from acn_mw.config.node import PerceiverRef
from acn_mw.config.vision import SeenBeforeSection
from acn_mw.layer1_comm.messages import CaptureReport, pack_look
from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms
from acn_mw.layer2_positioning.seen_before import (
    CARRY_S,
    SAME_MOMENT_S,
    SPAN_S,
    Following,
    Requested,
    SeenBefore,
    Sighting,
    View,
)
from acn_mw.layer2_positioning.tracker import hellinger

RED = np.r_[0.7, 0.2, 0.1, np.zeros(69)]
BLUE = np.r_[np.zeros(69), 0.1, 0.2, 0.7]
T = 5000.0


def gate(**settings) -> SeenBefore:
    g = SeenBefore(SeenBeforeSection(**settings))
    g.heard(T, Sighting(1, 7, 2.0, 3.0, T, RED))
    return g


def test_the_same_person_under_a_new_id_is_seen_before():
    m = gate().match(T + 4, 2, 2.0 + 5.0, 3.0, T + 4, RED * 0.9 + BLUE * 0.1)  # 5 m walked in 4 s
    assert m is not None and m.person == 1 and m.sighting.camera_id == 7 and m.distance_m == pytest.approx(5.0)


@pytest.mark.parametrize("x, t, look, why", [
    (2.0 + 12.0, T + 4, RED, "12 m in 4 s: farther than a walk (1.5 + 2 × 4 = 9.5 m)"),
    (2.0, T + 1, BLUE, "another look at the same spot"),
    (2.0, T + 65, RED, "older than window_s"),
])
def test_not_the_same_person(x, t, look, why):
    assert gate().match(t, 2, x, 3.0, t, look) is None, why


def test_the_same_target_is_not_its_own_repeat_and_off_means_off():
    assert gate().match(T + 1, 1, 2.0, 3.0, T + 1, RED) is None
    assert gate(enabled=False).match(T + 1, 2, 2.0, 3.0, T + 1, RED) is None


def test_a_chain_follows_the_person():
    g = gate()
    g.heard(T + 10, Sighting(2, 8, 20.0, 3.0, T + 10, RED), seen_before=1)  # id 2 was found to be person 1
    m = g.match(T + 12, 3, 22.0, 3.0, T + 12, RED)  # near the newest sighting, far from the first
    assert m is not None and m.person == 1 and m.sighting.target_id == 2
    assert g.match(T + 12, 2, 22.0, 3.0, T + 12, RED) is None  # id 2 is person 1 itself


def test_announcements_feed_the_gate_only_when_confirmed_and_complete():
    g = SeenBefore(SeenBeforeSection())
    now = 40_000.0
    base = dict(camera_id=7, target_id=1, timestamp_ms=timestamp_ms(now - 2), x_mm=0, y_mm=0, orientation_cdeg=0,
                expected_quality=0.9, success=True, target_x_mm=2000, target_y_mm=3000, look=pack_look(RED))
    assert not g.heard_report(now, CaptureReport(**{**base, "success": False}))
    assert not g.heard_report(now, CaptureReport(**{**base, "look": None}))
    assert g.heard_report(now, CaptureReport(**base))
    m = g.match(now, 2, 2.5, 3.0, now, RED)
    assert m is not None and m.sighting.t == pytest.approx(now - 2) and m.look_distance < 0.01


def tim(target, x, y, vx, vy, t):
    return TIM(target, NO_CAMERA, round(x * 1000), round(y * 1000), round(vx * 1000), round(vy * 1000),
               timestamp_ms(t), 0, 0)


def test_two_ids_tracked_at_once_apart_are_two_people_together_maybe_one():
    g = gate()
    g.requested(T, tim(1, 2.0, 3.0, 0.0, 0.0, T))
    g.requested(T + 1, tim(2, 3.0, 3.0, 0.0, 0.0, T + 1))  # id 2 begins
    g.requested(T + 3, tim(1, 6.0, 3.0, 0.0, 0.0, T + 3))  # id 1 still tracked 2 s later, 3 m off: someone else
    assert g.match(T + 3, 2, 3.0, 3.0, T + 3, RED) is None
    for k in (4, 5):  # now beside id 2, most of the time both were requested: one person in two tracks?
        g.requested(T + k, tim(1, 3.5, 3.0, 0.0, 0.0, T + k))
        g.requested(T + k, tim(2, 3.0, 3.0, 0.0, 0.0, T + k))
    assert g.match(T + 5, 2, 3.0, 3.0, T + 5, RED) is not None  # the colours say so
    assert g.match(T + 5, 2, 3.0, 3.0, T + 5, BLUE) is None
    g2 = gate()
    g2.requested(T + 1, tim(1, 2.0, 3.0, 0.0, 0.0, T + 1))
    g2.requested(T + 2, tim(2, 2.5, 3.0, 0.0, 0.0, T + 2))  # id 1 last heard 1 s before id 2 began
    assert g2.match(T + 3, 2, 2.5, 3.0, T + 3, RED) is not None


def test_the_last_request_s_velocity_says_where_he_went():
    g = gate()
    g.requested(T, tim(1, 2.0, 3.0, 2.4, 0.0, T))  # lost walking +x at 2.4 m/s
    assert g.match(T + 5, 2, 14.0, 3.0, T + 5, RED) is not None  # 12 m on along his walk: beyond 1.5 + 2 × 5 m
    assert g.match(T + 5, 2, 2.0, 15.0, T + 5, RED) is None  # 12 m aside: neither along his walk nor a walk away


def test_a_walker_who_turned_back_or_stopped_is_still_within_reach():
    """Live on vtest the gate passed over three men lost for 13-16 s: their last requests'
    velocities carried them 14-32 m from where they were seen again, having turned back or
    stood still, well within a walk of where they were last."""
    g = gate()
    g.requested(T, tim(1, 2.0, 3.0, 1.2, 0.0, T))  # lost walking +x at 1.2 m/s
    assert g.match(T + 14, 2, -4.0, 3.0, T + 14, RED) is not None  # 6 m back: 22.8 m off his line
    assert g.match(T + 14, 2, 2.5, 3.0, T + 14, RED) is not None  # stood still
    assert g.match(T + 14, 2, 2.0, 3.0 + 30.0, T + 14, RED) is None  # 30 m in 14 s: no walk (1.5 + 2 × 14 m)


def test_of_two_cameras_that_took_one_person_at_once_the_later_yields():
    g = gate()  # camera 7 exposed person 1 at T
    assert g.match(T + 1, 2, 2.0, 3.0, T + 0.2, RED, camera_id=3) is not None  # exposed after: yields
    assert g.match(T + 1, 2, 2.0, 3.0, T - 0.2, RED, camera_id=3) is None  # exposed before: it keeps its own
    assert g.match(T + 1, 2, 2.0, 3.0, T, RED, camera_id=3) is None  # the same instant: the lower id keeps
    assert g.match(T + 1, 2, 2.0, 3.0, T, RED, camera_id=9) is not None


def test_a_withdrawn_sighting_is_forgotten_but_not_a_judged_capture():
    """A camera said its close-up of person 1, then its core gave the target up: the sighting is
    withdrawn, and a close-up of him under another id, exposed later, no longer yields to it.
    A capture whose report has come (judged) stays, whatever comes after."""
    g = SeenBefore(SeenBeforeSection())
    g.heard(T, Sighting(1, 7, 2.0, 3.0, T, RED))  # a sighting: said, not judged
    assert g.match(T + 1, 2, 2.0, 3.0, T + 0.2, RED, camera_id=3) is not None
    assert g.withdrawn(1, 7) and not g.withdrawn(1, 7)
    assert g.match(T + 1, 2, 2.0, 3.0, T + 0.2, RED, camera_id=3) is None and 1 not in g.person_of
    g.heard(T, Sighting(4, 7, 2.0, 3.0, T, RED), judged=True)
    assert not g.withdrawn(4, 7) and g.match(T + 1, 2, 2.0, 3.0, T + 0.2, RED, camera_id=3).person == 4


def test_a_withdrawal_takes_back_only_its_own_camera_s_sighting():
    """Cameras 9 and 7 both observed target 1; camera 9 finished first and said its sighting,
    camera 7 then yielded and withdrew its own: camera 9's sighting stands, so a close-up of the
    same person under another id still yields to it (review of gate25: the withdrawal deleted
    it, and the person was stored twice)."""
    g = SeenBefore(SeenBeforeSection())
    g.heard(T, Sighting(1, 9, 2.0, 3.0, T, RED))
    g.heard(T + 0.3, Sighting(1, 7, 2.0, 3.0, T + 0.3, RED))
    assert not g.withdrawn(1, 7)
    assert g.match(T + 1, 2, 2.0, 3.0, T + 0.5, RED, camera_id=3).person == 1 and g.seen_at[1] == T
    assert not g.withdrawn(1, 5)  # a camera that said nothing of it takes nothing back
    assert g.withdrawn(1, 9) and 1 not in g.person_of


def test_a_camera_that_judged_first_keeps_its_close_up_though_exposed_later():
    """Live (z2, loaded): camera 1 exposed the man in the red and navy jacket 0.5 s before
    camera 0 did, but judged 1.7 s after camera 0 had judged and stored its close-up, which
    by then said "came later": both were stored. A close-up only said (a sighting) still yields."""
    g = SeenBefore(SeenBeforeSection())
    report = CaptureReport(camera_id=0, target_id=1, timestamp_ms=timestamp_ms(T + 0.5), x_mm=0, y_mm=0,
                           orientation_cdeg=0, expected_quality=0.9, success=True, target_x_mm=2000,
                           target_y_mm=3000, look=pack_look(RED))
    g.heard_report(T + 1, report, judged=False)  # camera 0's sighting
    assert g.match(T + 1.2, 2, 2.0, 3.0, T, RED, camera_id=1) is None and g.passed == ["1: came later"]
    g.heard_report(T + 1.5, report)  # its capture report: camera 0 judged it a new person
    m = g.match(T + 3, 2, 2.0, 3.0, T, RED, camera_id=1)
    assert m is not None and m.person == 1


def test_the_camera_that_made_the_other_yield_does_not_yield_to_it_in_turn():
    """Camera 1 exposed target 5 at T and said it; camera 0 exposed the same man as target 7
    at T + 0.5, heard that sighting, yielded and reported 7 seen before as 5. When camera 1
    judges 5 afterwards, target 7's own sighting must not stand for another person (judged by
    now, it no longer "came later"): camera 1 keeps its close-up, and the man is stored once."""
    g = SeenBefore(SeenBeforeSection())  # camera 1's gate
    report = CaptureReport(camera_id=0, target_id=7, timestamp_ms=timestamp_ms(T + 0.5), x_mm=0, y_mm=0,
                           orientation_cdeg=0, expected_quality=0.9, success=True, target_x_mm=2000,
                           target_y_mm=3000, look=pack_look(RED))
    g.heard_report(T + 0.8, report, judged=False)  # camera 0's sighting
    g.heard_report(T + 1.6, replace(report, seen_before=5))  # camera 0 yielded to 5
    assert g.match(T + 2.0, 5, 2.0, 3.0, T, RED, camera_id=1) is None
    assert set(g.latest) == {5} and g.person_of[7] == 5
    m = g.match(T + 4.0, 9, 2.5, 3.0, T + 4.0, RED, camera_id=2)  # a third id of him later: person 5
    assert m is not None and m.person == 5


def test_a_person_found_to_be_another_brings_his_ids_along():
    g = gate()  # person 1
    g.heard(T + 2, Sighting(2, 8, 3.0, 3.0, T + 2, RED), seen_before=1)  # id 2 is person 1
    g.heard(T + 3, Sighting(1, 7, 2.0, 3.0, T, RED), seen_before=4, judged=True)  # person 1 is in fact 4
    assert g.person_of[1] == g.person_of[2] == 4 and set(g.latest) == {4} and g.latest[4].target_id == 2


def test_the_capture_report_after_a_sighting_keeps_the_exposure_s_time():
    g = gate()
    g.heard(T + 1.5, Sighting(1, 7, 2.0, 3.0, T + 1.5, RED))  # the report, at the end of the observation
    assert g.latest[1].t == T


def test_requests_alone_do_not_grow_the_gate_without_end():
    g = SeenBefore(SeenBeforeSection())  # a site where nothing is ever confirmed
    keep = g.s.window_s + g.s.overlap_s
    for k in range(2000):  # a new id every 0.5 s for 1,000 s
        now = T + 0.5 * k
        g.requested(now, tim(k, 2.0, 3.0, 1.0, 0.0, now))
    assert len(g.requests) <= 2 * (keep + 1) + 1


def test_two_tracks_side_by_side_are_judged_on_their_whole_overlap_not_one_instant():
    """Live: the man in the red jacket and the woman beside him, two ids requested together for
    21 s, came 1.9 m apart at their last requests (beyond error_m), so the gate took them for
    two people and stored the man under both ids 2.3 s apart; over their whole overlap they
    were mostly within a metre (median 1.4 m)."""
    g = gate()
    for k in range(10):
        g.requested(T + k, tim(1, 2.0 + k, 3.0, 1.0, 0.0, T + k))
        g.requested(T + k, tim(2, 2.0 + k, 3.8, 1.0, 0.0, T + k))  # 0.8 m beside him
    g.requested(T + 10, tim(1, 12.0, 3.0, 1.0, 0.0, T + 10))
    g.requested(T + 10, tim(2, 12.0, 4.9, 1.0, 0.0, T + 10))  # 1.9 m at the last instant
    assert g.match(T + 11, 2, 3.0, 3.5, T + 1, RED) is not None  # the colours decide: the same man
    far = gate()
    for k in range(10):
        far.requested(T + k, tim(1, 2.0 + k, 3.0, 1.0, 0.0, T + k))
        far.requested(T + k, tim(2, 2.0 + k, 6.0, 1.0, 0.0, T + k))  # 3 m apart all along: two people
    assert far.match(T + 11, 2, 3.0, 6.0, T + 1, RED) is None


def test_a_person_back_after_most_of_a_minute_is_still_known():
    """Live on vtest three men came back 40-50 s after their last capture and were stored again:
    a 20 s window had forgotten them. Within the default window a walk takes him anywhere, so
    the colours decide."""
    g = gate()
    assert g.match(T + 45, 2, 20.0, 3.0, T + 45, RED) is not None
    assert g.match(T + 45, 2, 20.0, 3.0, T + 45, BLUE) is None
    assert gate(window_s=20).match(T + 45, 2, 20.0, 3.0, T + 45, RED) is None


def test_of_several_alike_the_one_lately_seen_near_by_is_taken():
    g = gate()  # person 1 at (2, 3) at T
    g.heard(T + 30, Sighting(5, 7, 9.0, 3.0, T + 30, RED * 0.95 + BLUE * 0.05))  # person 5, a little less alike
    m = g.match(T + 31, 2, 9.5, 3.0, T + 31, RED)
    assert m is not None and m.person == 5


def test_a_track_taking_over_from_another_is_compared_only_while_both_were_requested():
    """Live: a walker's new track began 2 s before his old one ended; its first requests'
    velocity, carried back to before it began, put him 3 m from himself."""
    g = gate()
    for k in range(11):
        g.requested(T + k, tim(1, float(k), 3.0, 1.0, 0.0, T + k))  # walking +x at 1 m/s
    for k in (8, 9, 10):
        g.requested(T + k, tim(2, float(k), 3.0, -3.0 if k == 8 else 1.0, 0.0, T + k))  # takes over at 8 m
    assert g.match(T + 11, 2, 10.0, 3.0, T + 10, RED) is not None


def test_two_close_ups_of_one_spot_at_one_moment_are_judged_by_their_colours():
    """Live: the man in the red jacket walked beside a young man, their ids 2.0 m apart all
    along; two cameras took the man 1.1 s apart, one of them for his companion's id."""
    g = SeenBefore(SeenBeforeSection())
    for k in range(10):
        g.requested(T + k, tim(1, 2.0 + k, 3.0, 1.0, 0.0, T + k))
        g.requested(T + k, tim(2, 2.0 + k, 5.0, 1.0, 0.0, T + k))  # 2 m beside him: two people
    g.heard(T + 9, Sighting(1, 7, 11.0, 3.0, T + 9, RED))
    assert g.match(T + 10.1, 2, 11.5, 3.2, T + 10.1, RED) is not None  # the man again, as id 2
    assert g.match(T + 10.1, 2, 11.5, 4.8, T + 10.1, BLUE) is None  # his companion
    assert g.match(T + 14, 2, 15.0, 3.0, T + 14, RED) is None  # 5 s on, the tracks say two people


def seen_ground(g: SeenBefore) -> None:
    """The perceiver's requests have covered the ground 0-20 m × 0-10 m (its view)."""
    for k, (x, y) in enumerate(((0.0, 0.0), (20.0, 0.0), (20.0, 10.0), (0.0, 10.0))):
        g.requested(T - 30, tim(90 + k, x, y, 0.0, 0.0, T - 30))


@pytest.mark.parametrize("edge_m, first_x, vx, same", [
    (1.5, 0.8, 1.2, False),  # began 0.8 m inside the border heading in: he came into the view
    (0.0, 0.8, 1.2, True),  # without the rule, a walk from where the other was lost reaches him
    (1.5, 6.0, 1.2, True),  # began inside the view: found again
    (1.5, 0.8, -1.2, True),  # at the border heading out: not one coming in
])
def test_a_track_that_came_into_the_view_is_not_someone_lost_inside_it(edge_m, first_x, vx, same):
    """Rendered crowds (bench_reid --gate): of 5 walkers wrongly suppressed as someone else, 3
    had walked into the view at its side where a lookalike had been lost in the middle of it
    4-19 s before (once behind the panel), or was still tracked 4 m away; they were never stored."""
    g = SeenBefore(SeenBeforeSection(edge_m=edge_m))
    seen_ground(g)
    g.requested(T, tim(1, 10.0, 5.0, 1.2, 0.0, T))  # lost in the middle, walking +x
    g.heard(T, Sighting(1, 7, 10.0, 5.0, T, RED))
    g.requested(T + 6, tim(2, first_x, 5.0, vx, 0.0, T + 6))
    g.requested(T + 8, tim(2, first_x + 2.4, 5.0, 1.2, 0.0, T + 8))
    m = g.match(T + 8, 2, first_x + 2.4, 5.0, T + 8, RED)
    assert (m is not None) == same
    if not same:
        assert any("came into" in why for why in g.passed)


def test_a_person_who_left_the_view_may_come_back_into_it():
    """Live on vtest people walked out at the view's side and came back 15-39 s later (9 of
    the 16 right suppressions of the six recordings)."""
    g = SeenBefore(SeenBeforeSection())
    seen_ground(g)
    g.requested(T, tim(1, 19.5, 5.0, 1.2, 0.0, T))  # at the border, heading out
    g.heard(T, Sighting(1, 7, 19.5, 5.0, T, RED))
    g.requested(T + 20, tim(2, 19.2, 5.5, -1.2, 0.0, T + 20))  # back in where he left
    assert g.match(T + 22, 2, 16.8, 5.5, T + 22, RED) is not None


def test_the_view_is_the_hull_of_what_was_requested():
    g = SeenBefore(SeenBeforeSection())
    assert g.view().crossing(1.0, 1.0, 1.0, 0.0, 1.5) == "unknown"  # no ground seen yet
    seen_ground(g)
    g.requested(T, tim(5, 10.0, 5.0, 0.0, 0.0, T))  # inside: the border stays
    assert sorted(g.view().corners) == [(0.0, 0.0), (0.0, 10.0), (20.0, 0.0), (20.0, 10.0)]
    assert g.view().depth(10.0, 5.0) == pytest.approx(5.0) and g.view().depth(25.0, 5.0) == pytest.approx(-5.0)
    assert [g.view().crossing(x, 5.0, vx, 0.0, 1.5) for x, vx in ((1.0, 1.0), (1.0, -1.0), (1.0, 0.1), (5.0, 1.0))] \
        == ["in", "out", "standing", "inside"]
    assert g.view().crossing(21.0, 5.0, -1.0, 0.0, 1.5) == "unknown"  # beyond the ground seen so far



def test_each_perceiver_has_its_own_view_and_one_who_walks_from_the_next_comes_in():
    """Two perceivers side by side: perceiver 2's ground does not widen perceiver 1's, and a
    person lost inside perceiver 2's ground who walks into perceiver 1's at its border is the
    real case of one walking from one perceiver's ground into the next — not refused as
    "lost inside the view"."""
    g = SeenBefore(SeenBeforeSection())
    for k, (x, y) in enumerate([(0, 0), (20, 0), (20, 10), (0, 10)]):
        g.requested(T - 10 + k, tim(90 + k, x, y, 0.0, 0.0, T - 10 + k), perceiver=1)
        g.requested(T - 10 + k, tim(80 + k, x - 20, y, 0.0, 0.0, T - 10 + k), perceiver=2)
    assert sorted(g.view(1).corners) == [(0.0, 0.0), (0.0, 10.0), (20.0, 0.0), (20.0, 10.0)]
    assert g.view(2).depth(-10.0, 5.0) == pytest.approx(5.0) and g.view(1).depth(-10.0, 5.0) < 0
    g.requested(T, tim(1, -2.5, 5.0, 1.2, 0.0, T), perceiver=2)  # inside perceiver 2's ground, walking +x
    g.heard(T, Sighting(1, 7, -2.5, 5.0, T, RED))
    g.requested(T + 3, tim(2, 0.6, 5.0, 1.2, 0.0, T + 3), perceiver=1)  # comes into perceiver 1's at its border
    assert g.requests[2].came_in
    assert g.match(T + 4, 2, 1.8, 5.0, T + 4, RED) is not None
    g.requested(T + 20, tim(3, 10.0, 5.0, 1.2, 0.0, T + 20), perceiver=1)  # lost inside perceiver 1's ground
    g.heard(T + 20, Sighting(3, 7, 10.0, 5.0, T + 20, BLUE))
    g.requested(T + 26, tim(4, 0.6, 5.0, 1.2, 0.0, T + 26), perceiver=1)
    assert g.match(T + 26, 4, 0.6, 5.0, T + 26, BLUE) is None and any("came into" in w for w in g.passed)


def ref(pid, x, y):
    return PerceiverRef(id=pid, position=(x, y), sensing_radius_m=20.0)


def following():
    """Camera 0 at cell (0, 0) of 10 m cells, perceivers at the centers of cells (0, 0), (1, 0), (2, 0)."""
    f = Following(0, [ref(1, 5.0, 5.0), ref(2, 15.0, 5.0), ref(3, 25.0, 5.0)], 10.0, ttl_s=10.0)
    f.place((0, 0), 1)
    return f


def test_the_gate_follows_its_neighbours_and_their_perceivers():
    """A camera of the next cell listens to the perceiver nearest its center: its requests say
    whether the person it captured was tracked elsewhere while this camera's target was."""
    f = following()
    assert f.cameras() == set() and f.perceivers() == {1}
    f.heartbeat(T, 9, (16.0, 4.0))  # camera 9, one cell east: perceiver 2 is its nearest
    f.heartbeat(T, 0, (5.0, 5.0))  # its own
    f.heartbeat(T, 12, (26.0, 5.0))  # two cells east: beyond the 3×3
    assert f.cameras() == {9} and f.perceivers() == {1, 2}
    assert Following(0, [], 10.0, 10.0).perceiver_of(9, (16.0, 4.0)) == 9  # no perceivers known: its own id


def test_after_a_center_move_the_followed_set_is_that_of_the_new_cells():
    f = following()
    f.heartbeat(T, 8, (-4.0, 5.0))  # cell (-1, 0)
    f.heartbeat(T, 9, (16.0, 4.0))  # cell (1, 0)
    f.place((1, 0), 2)  # ENRA moved camera 0 one cell east
    assert f.cameras() == {9} and f.perceivers() == {2}
    f.heartbeat(T + 0.1, 8, (-4.0, 5.0))  # still queued on the old cell's subscription: follows no one
    f.heartbeat(T + 0.1, 12, (26.0, 5.0))  # cell (2, 0), now next door
    assert f.cameras() == {9, 12} and f.perceivers() == {2, 3}
    f.heartbeat(T + 5, 12, (26.0, 5.0))
    f.heartbeat(T + 9, 9, (6.0, 5.0))  # camera 9's center moved west: perceiver 1's now
    assert f.perceivers() == {1, 2, 3}
    f.expire(T + 15.5)  # camera 12 not heard for 10.5 s (beyond ttl_s)
    assert f.cameras() == {9} and f.perceivers() == {1, 2}


# --- the same verdicts as the previous gate, which scanned every request per instant ------------

def reference_apart(a, b) -> float:
    """The previous ``_apart``: for each of a's requests, b's nearest request by a linear scan."""
    def at(r, t):
        path = list(zip(r.path.times, *r.path.states.T))
        if not path or not path[0][0] - SPAN_S <= t <= r.t + SPAN_S:
            return None
        rt, x, y, vx, vy = min(path, key=lambda p: abs(p[0] - t))
        return None if abs(rt - t) > CARRY_S else (x + vx * (t - rt), y + vy * (t - rt))

    if b is None:
        return math.inf
    gaps = sorted(math.hypot(x - there[0], y - there[1]) for t, (x, y, _, _) in zip(a.path.times, a.path.states)
                  if (there := at(b, t)) is not None)
    if gaps:
        return float(np.median(gaps))
    t = min(a.t, b.t)
    return math.hypot(a.x + a.vx * (t - a.t) - b.x - b.vx * (t - b.t), a.y + a.vy * (t - a.t) - b.y - b.vy * (t - b.t))


def reference_match(g: SeenBefore, now, target_id, x, y, t, look, camera_id):
    """The previous ``match``: "tracked elsewhere" asked first, of every earlier person."""
    g._expire(now)
    mine = g.person_of.get(target_id, target_id)
    own = g.requests.get(target_id)
    mine_first = own.first_t if own is not None else t
    came_in = own is not None and own.came_in
    ids: dict[int, list[int]] = {}
    for tid, person in g.person_of.items():
        ids.setdefault(person, []).append(tid)
    best, best_score = None, math.inf
    for person, seen in g.latest.items():
        if person == mine or (seen.t, seen.camera_id) > (t, camera_id) and seen.target_id not in g.judged:
            continue
        tracked = [r for tid in ids.get(person, ()) if (r := g.requests.get(tid)) is not None]
        moment = abs(t - seen.t)
        same_spot = moment <= SAME_MOMENT_S and \
            math.hypot(x - seen.x, y - seen.y) <= g.s.error_m + g.s.turn_m_s * moment
        if not same_spot and any(r.t > mine_first + g.s.overlap_s and reference_apart(r, own) > g.s.error_m
                                 for r in tracked):
            continue
        last = max(tracked, key=lambda r: r.t, default=None)
        if last is not None and last.t >= seen.t:
            elapsed, (lx, ly, vx, vy) = t - last.t, (last.x, last.y, last.vx, last.vy)
        else:
            elapsed, (lx, ly, vx, vy) = t - seen.t, (seen.x, seen.y, 0.0, 0.0)
        if abs(elapsed) > g.s.window_s or came_in and last is not None and last.perceiver == own.perceiver and \
                g.view(own.perceiver).crossing(last.x, last.y, last.vx, last.vy, g.s.edge_m) in ("inside", "in"):
            continue
        on = math.hypot(x - lx - vx * elapsed, y - ly - vy * elapsed)
        walked = math.hypot(x - lx, y - ly)
        h = float(hellinger(look, seen.look))
        if on <= (reach := g.s.error_m + g.s.turn_m_s * abs(elapsed)):
            distance = on
        elif walked <= (reach := g.s.error_m + g.s.walk_m_s * abs(elapsed)):
            distance = walked
        else:
            continue
        if h <= g.s.limit and (score := h / g.s.limit + distance / reach + abs(elapsed) / g.s.window_s) < best_score:
            best, best_score = (person, seen.target_id, distance, h), score
    return best


def test_apart_by_binary_search_is_the_linear_scan_s_distance():
    rng = np.random.default_rng(5)
    for _ in range(300):
        tracks = []
        for _ in range(2):
            r = Requested(0, 0, 0, 0, 0, 0)
            t = rng.uniform(0, 20)
            for _ in range(rng.integers(1, 40)):
                t += rng.choice([0.0, 0.1, 0.1, 0.5, 4.0])  # the same instant twice, a perceiver's period, gaps
                r.path.add(round(t, 3), *rng.uniform(-5, 5, 2), *rng.uniform(-1, 1, 2))
            r.x, r.y, r.vx, r.vy = r.path.states[-1]
            r.t = r.path.times[-1]
            tracks.append(r)
        a, b = tracks
        assert SeenBefore._apart(a, b) == pytest.approx(reference_apart(a, b), abs=1e-9)


def test_a_crowd_gets_the_previous_gate_s_verdicts():
    """Walkers whose tracks break into new ids, in three colours, captured at random: every
    close-up gets the previous gate's verdict (the person, the sighting, the distances)."""
    rng = np.random.default_rng(7)
    dress = [RED, BLUE, (RED + BLUE) / 2]
    g = SeenBefore(SeenBeforeSection())
    events, next_id, found = [], 0, 0
    for walker in range(40):  # on 12 x 12 m, so lookalikes walk near each other at once
        x, y, vx, vy = *rng.uniform(0, 12, 2), *rng.uniform(-1.2, 1.2, 2)
        t = T + rng.uniform(0, 40)
        for _ in range(rng.integers(1, 4)):  # an id, lost, found again under a new one
            tid, next_id = next_id, next_id + 1
            n = rng.integers(5, 120)
            for j in range(n):
                events.append((t + 0.1 * j, "request", tid, x + vx * 0.1 * j, y + vy * 0.1 * j, vx, vy))
            events.append((t + 0.1 * rng.integers(0, n), "capture", tid, walker % 3, 1 + walker % 4))
            x, y, t = x + vx * 0.1 * n, y + vy * 0.1 * n, t + 0.1 * n + rng.uniform(0, 15)
    for e in sorted(events, key=lambda e: (e[0], e[1] != "request")):
        now = e[0]
        if e[1] == "request":
            g.requested(now, tim(e[2], *e[3:], now))
            continue
        tid, r = e[2], g.requests[e[2]]
        x, y = r.x + r.vx * (now - r.t), r.y + r.vy * (now - r.t)
        look = 0.9 * dress[e[3]] + 0.1 * rng.dirichlet(np.ones(len(RED)))
        expected = reference_match(g, now, tid, x, y, now, look, e[4])
        m = g.match(now, tid, x, y, now, look, e[4])
        got = None if m is None else (m.person, m.sighting.target_id, m.distance_m, m.look_distance)
        assert got == pytest.approx(expected) if expected else got is None
        found += m is not None
        g.heard(now, Sighting(tid, e[4], x, y, now, look), None if m is None else m.person, judged=True)
    assert 10 <= found <= next_id - 10  # both verdicts, and "tracked elsewhere" decides some (it fails without)


@pytest.mark.multiprocess
def test_the_crowd_bench_prints_the_lock_per_match_and_refuses_a_bad_size():
    import pathlib
    import subprocess
    import sys

    bench = pathlib.Path(__file__).parents[2] / "benchmarks" / "bench_gate_crowd.py"
    out = subprocess.run([sys.executable, str(bench), "--persons", "2", "4", "--extra", "2", "--requests", "20",
                          "--matches", "2"], capture_output=True, text=True, timeout=120, check=True).stdout
    rows = [line.split() for line in out.splitlines()[2:]]
    assert [r[:3] for r in rows] == [["2", "4", "20"], ["4", "6", "20"]] and all(r[-2:] == ["of", "2"] for r in rows)
    bad = subprocess.run([sys.executable, str(bench), "--persons", "0"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--persons" in bad.stderr.strip().splitlines()[-1]


def test_the_view_grows_only_with_requests_beyond_it_as_its_depth_says():
    """``View.add``'s quick test (inside, border included) is the sign of ``depth``."""
    rng = np.random.default_rng(3)
    view = View()
    for x, y in rng.uniform(-10, 10, (60, 2)):
        view.add(x, y)
    for x, y in [*rng.uniform(-14, 14, (2000, 2)), *view.corners]:
        assert view.contains(x, y) == (view.depth(x, y) >= 0)


def test_looks_of_another_kind_are_never_compared():
    """A node of an older version (the 72-bin body look) and one of this (the 144-bin stripes look,
    both halves of one colour histogram each): their close-ups are never taken for each other, in
    either order, and the longer look crosses the wire whole."""
    stripes = np.r_[RED, RED] / 2
    g = gate()  # heard a 72-bin sighting of person 1
    assert g.match(T + 1, 2, 2.0, 3.0, T + 1, stripes) is None
    g.heard(T + 1, Sighting(2, 8, 2.0, 3.0, T + 1, stripes))
    assert g.match(T + 2, 3, 2.0, 3.0, T + 2, stripes).person == 2
    assert g.match(T + 2, 3, 2.0, 3.0, T + 2, RED).person == 1
    now = 40_000.0
    report = CaptureReport(camera_id=7, target_id=9, timestamp_ms=timestamp_ms(now - 2), x_mm=0, y_mm=0,
                           orientation_cdeg=0, expected_quality=0.9, success=True, target_x_mm=2000,
                           target_y_mm=3000, look=pack_look(stripes))
    heard = SeenBefore(SeenBeforeSection())
    assert heard.heard_report(now, CaptureReport.decode(report.encode()))
    m = heard.match(now, 10, 2.0, 3.0, now, stripes)
    assert m is not None and m.person == 9 and m.look_distance < 0.01
    assert heard.match(now, 10, 2.0, 3.0, now, RED) is None
