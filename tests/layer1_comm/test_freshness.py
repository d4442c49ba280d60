"""Freshness of camera TIMs (issue 14): per sender and target, only a later t_occ is news."""

from acn_mw.layer1_comm.freshness import Freshness, later
from acn_mw.layer1_comm.wire import MS_PER_DAY, TIM


def tim(t_occ_ms: int, target: int = 5, scheduled: int = 1) -> TIM:
    return TIM(target, 1, 1000, 2000, 1500, 0, t_occ_ms, 0, scheduled)


def test_later_is_modulo_a_day():
    assert later(1, 0) and not later(0, 0) and not later(0, 1)
    assert later(5, MS_PER_DAY - 5)  # just after midnight is after just before it
    assert not later(MS_PER_DAY // 2 + 10, 0)  # more than half a day ahead: behind


def test_a_tim_not_newer_than_the_last_from_its_sender_is_stale():
    f = Freshness(300.0)
    assert f.fresh(0.0, 1, tim(1000))
    assert not f.fresh(1.0, 1, tim(1000, scheduled=0))  # the same instant again
    assert not f.fresh(1.0, 1, tim(999))
    assert f.fresh(1.0, 1, tim(1001, scheduled=0))
    assert f.fresh(1.0, 2, tim(1000))  # another sender
    assert f.fresh(1.0, 1, tim(1000, target=6))  # another target


def test_what_is_sent_about_one_target_is_strictly_increasing():
    f = Freshness(300.0)
    sent = [f.stamp(0.0, tim(t)).t_occ_ms for t in (1000, 1000, 999, 1500, 1500)]
    assert sent == [1000, 1001, 1002, 1500, 1501]
    assert f.stamp(0.0, tim(MS_PER_DAY - 1, target=7)).t_occ_ms == MS_PER_DAY - 1
    assert f.stamp(0.0, tim(MS_PER_DAY - 1, target=7)).t_occ_ms == 0  # wraps at midnight


def test_pairs_not_heard_of_for_the_memory_are_forgotten():
    f = Freshness(10.0)
    assert f.fresh(0.0, 1, tim(1000))
    assert f.fresh(20.0, 2, tim(1000))  # a later input forgets what is older than 10 s
    assert f.fresh(20.5, 1, tim(1000))  # so an old replay passes then: the documented limit
