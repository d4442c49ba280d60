import pytest

from acn_mw.sim.engine import DELIVERY, TIMER, EventLoop


def run_of(schedule) -> list[tuple[float, str, int]]:
    loop = EventLoop()
    seen = []
    loop.schedule(1.0, TIMER, lambda: schedule(loop, lambda j, tag: seen.append((loop.now, tag, j))))
    loop.run(10.0)
    return seen


def test_schedule_after_is_one_schedule_per_receiver_in_order():
    """A broadcast's receivers scheduled in one call (issue 17) come out at the same times, and
    at equal times in the same order, as one ``schedule`` each: the engine's ties stay those of
    the order of scheduling."""
    delays = [(4, 0.5), (2, 0.25), (7, 0.5), (1, 0.0), (3, 0.25)]

    def one_by_one(loop, callback):
        loop.schedule(1.5, DELIVERY, callback, 9, "before")
        for j, delay in delays:
            loop.schedule(loop.now + delay, DELIVERY, callback, j, "hb")
        loop.schedule(1.5, DELIVERY, callback, 8, "after")

    def at_once(loop, callback):
        loop.schedule(1.5, DELIVERY, callback, 9, "before")
        loop.schedule_after(delays, DELIVERY, callback, "hb")
        loop.schedule(1.5, DELIVERY, callback, 8, "after")

    expected = run_of(one_by_one)
    assert [j for _, _, j in expected] == [1, 2, 3, 9, 4, 7, 8]
    assert run_of(at_once) == expected


def test_schedule_after_refuses_a_negative_delay():
    loop = EventLoop()
    with pytest.raises(ValueError, match="before now"):
        loop.schedule_after([(0, -0.1)], DELIVERY, print)
