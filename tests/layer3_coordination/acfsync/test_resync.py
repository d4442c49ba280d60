"""The resynchronisation scheduler (§3.1.3, §4.2.5) and the SyncSection config."""

import pytest
from pydantic import ValidationError

from acn_mw.layer3_coordination.acfsync.resync import (
    Mode, ResyncScheduler, SetRate, StartBeaconSync, StartCooperativeSync, StopSync, SyncSection)


def test_period_is_delta_over_rho():
    assert SyncSection().resync_period_s == pytest.approx(4000.0)
    assert SyncSection(max_deviation_s=0.02, max_drift_ppm=1.0).resync_period_s == pytest.approx(20_000.0)


def test_config_is_strict():
    with pytest.raises(ValidationError, match="extra"):
        SyncSection(horizon=50)
    with pytest.raises(ValidationError, match="loss_threshold"):
        SyncSection(loss_threshold=1.5)
    with pytest.raises(ValidationError, match="send_delay_frames"):
        SyncSection(horizon_frames=20, send_delay_frames=25)
    assert SyncSection().history_frames == 148


def test_beacon_in_view_chooses_mode_1_else_mode_2():
    s = ResyncScheduler(SyncSection(), now=0.0)
    assert s.handle_timer(0.0) == []  # Moving, no beacon, no neighbour: nothing yet
    assert s.set_beacon_in_view(1.0, True) == [StartBeaconSync()]
    assert s.mode is Mode.BEACON
    assert s.on_synchronised(5.0, Mode.BEACON, -0.002) == []
    assert s.get_timer() == pytest.approx(4005.0)
    assert s.clock_is_reference(100.0) and not s.clock_is_reference(4006.0)
    s.set_beacon_in_view(6.0, False)
    s.set_view_neighbours(7.0, [4, 9])
    assert s.handle_timer(4004.0) == []
    assert s.set_moving(4006.0, False) == [StartCooperativeSync(4)]


def test_moving_camera_does_not_start_mode_2():
    s = ResyncScheduler(SyncSection(), now=0.0)
    s.set_view_neighbours(0.0, [3])
    assert s.handle_timer(10.0) == []
    assert s.set_moving(11.0, False) == [StartCooperativeSync(3)]


def test_failed_attempt_retries_soon_with_the_next_neighbour():
    config = SyncSection(retry_s=30.0)
    s = ResyncScheduler(config, now=0.0)
    s.set_view_neighbours(0.0, [3, 8])
    s.set_moving(0.0, False)
    assert s.mode is Mode.COOPERATIVE
    s.on_failed(2.0, Mode.COOPERATIVE)
    assert s.get_timer() == pytest.approx(32.0)
    assert s.handle_timer(32.0) == [StartCooperativeSync(8)]
    # An attempt with no outcome at all ends by itself.
    assert s.handle_timer(s.get_timer()) == [StopSync(Mode.COOPERATIVE)]


def test_beacon_timeout_falls_back():
    s = ResyncScheduler(SyncSection(beacon_timeout_s=10.0, retry_s=5.0), now=0.0)
    s.set_beacon_in_view(0.0, True)
    assert s.handle_timer(10.0) == [StopSync(Mode.BEACON)]
    s.set_beacon_in_view(11.0, False)
    s.set_view_neighbours(12.0, [2])
    assert s.set_moving(15.0, False) == [StartCooperativeSync(2)]


def test_drift_is_fitted_from_the_steps_applied():
    # A clock 12 ppm fast: every 4,000 s the sync steps it back by 48 ms.
    s = ResyncScheduler(SyncSection(), now=0.0)
    actions = []
    for k in range(1, 5):
        s.mode = Mode.COOPERATIVE
        actions += s.on_synchronised(k * 4000.0, Mode.COOPERATIVE, -12e-6 * 4000.0)
    (rate,) = [a for a in actions if isinstance(a, SetRate)]
    assert rate.drift_ppm == pytest.approx(12.0, abs=0.01)
    assert rate.factor == pytest.approx(1 - 12e-6)
