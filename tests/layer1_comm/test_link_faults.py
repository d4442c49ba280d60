"""LinkFaults: the delay, loss and partition of a schedule, per message, from a seeded generator."""

import numpy as np
import pytest

from acn_mw.codec import DecodeError
from acn_mw.config.faults import Fault
from acn_mw.layer1_comm.faults import LinkFaults, ScenarioClock

SCHEDULE = [
    Fault(at_s=0, kind="kill", nodes=[9]),
    Fault(at_s=10, kind="delay", nodes=[1], duration_s=10, delay_ms=200, jitter_ms=50),
    Fault(at_s=15, kind="loss", nodes=[2], duration_s=10, p=0.25),
    Fault(at_s=30, kind="partition", groups=[[0, 1], [2, 3]], duration_s=5),
]


def test_outside_every_window_nothing_happens():
    faults = LinkFaults(SCHEDULE, np.random.default_rng(0))
    assert [faults.effect(t, 1, 0) for t in (0.0, 9.99, 20.0, 40.0)] == [0.0] * 4


def test_delay_is_uniform_within_the_jitter():
    faults = LinkFaults(SCHEDULE, np.random.default_rng(0))
    delays = np.array([faults.effect(12.0, 1, 0) for _ in range(4000)])
    assert 0.150 <= delays.min() and delays.max() <= 0.250
    assert delays.mean() == pytest.approx(0.200, abs=0.003)
    assert faults.effect(12.0, 0, 3) == 0.0  # neither end is camera 1
    assert faults.counts()["delayed"] == {"1": 4000}


def test_loss_has_its_probability_and_the_partition_cuts_both_ways_only_across():
    faults = LinkFaults(SCHEDULE, np.random.default_rng(1))
    lost = sum(faults.effect(16.0, 2, k % 5) is None for k in range(8000) if k % 5 != 2)
    assert lost / 6400 == pytest.approx(0.25, abs=0.02)
    assert faults.effect(31.0, 0, 2) is None and faults.effect(31.0, 3, 1) is None
    assert faults.effect(31.0, 0, 1) == 0.0 and faults.effect(31.0, 2, 3) == 0.0 and faults.effect(31.0, 4, 0) == 0.0
    assert set(faults.counts()["dropped"]) == {"2", "3"}


def test_same_seed_same_draws():
    a, b = (LinkFaults(SCHEDULE, np.random.default_rng(7)) for _ in range(2))
    assert [a.effect(16.0, 2, 0) for _ in range(50)] == [b.effect(16.0, 2, 0) for _ in range(50)]
    assert not LinkFaults(SCHEDULE[:1], np.random.default_rng(0))


def test_the_scenario_clock_message_round_trips_and_refuses_nonsense():
    assert ScenarioClock.decode(ScenarioClock(12.5).encode()) == ScenarioClock(12.5)
    with pytest.raises(DecodeError, match="t_s"):
        ScenarioClock.decode(b"\x82\xa1v\x01\xa3t_s\xcb\x7f\xf8\x00\x00\x00\x00\x00\x00")  # NaN
