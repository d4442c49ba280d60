import pytest

from acn_mw.layer0_sensing.clock import LocalClock


class FakeHost:
    """The host's clocks, advanced by hand."""

    def __init__(self):
        self.mono, self.wall = 1000.0, 86_400.0 * 20_000 + 3600.0

    def advance(self, dt):
        self.mono += dt
        self.wall += dt


def test_local_clock_offset_and_drift():
    host = FakeHost()
    clock = LocalClock(offset_s=2.0, drift_ppm=10.0, monotonic=lambda: host.mono, wall=lambda: host.wall)
    assert clock.now() == pytest.approx(3602.0)
    host.advance(4000.0)
    # 10 ppm over 4,000 s is 40 ms: one frame at 25 fps (§3.1.3).
    assert clock.now() - (3600.0 + 4000.0 + 2.0) == pytest.approx(0.040)
    clock.adjust(-0.040)
    assert clock.now() == pytest.approx(3600.0 + 4000.0 + 2.0)


def test_set_rate_does_not_step():
    host = FakeHost()
    clock = LocalClock(drift_ppm=100.0, monotonic=lambda: host.mono, wall=lambda: host.wall)
    host.advance(100.0)
    before = clock.now()
    clock.set_rate(1.0)
    assert clock.now() == pytest.approx(before)
    host.advance(10.0)
    assert clock.now() == pytest.approx(before + 10.0)
    with pytest.raises(ValueError):
        clock.set_rate(3.0)


def test_a_simulated_clock_and_its_inverse():
    """The simulator's clocks: simulated time as the monotonic clock, midnight as the wall."""
    t = [0.0]
    clock = LocalClock(offset_s=0.5, drift_ppm=10.0, monotonic=lambda: t[0], wall=lambda: 0.0)
    t[0] = 4000.0
    assert clock.now() == pytest.approx(4000.54)
    assert clock.monotonic_at(clock.now()) == pytest.approx(4000.0, abs=1e-9)
    clock.adjust(-0.54)
    assert clock.now() == pytest.approx(4000.0)
    assert clock.monotonic_at(4010.0) == pytest.approx((4010.0 + 0.04) / 1.00001, abs=1e-9)
