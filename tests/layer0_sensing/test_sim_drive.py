"""The simulated plant's drive: the motion model's arrival times, events, PTZ heads, continuous pan."""

import asyncio
import time

import pytest

from acn_mw.layer0_sensing.drive import DriveError
from acn_mw.layer0_sensing.sim_drive import SimulatedDrive
from acn_mw.layer0_sensing.motion import pan_time, rest_to_rest_time


def run(coroutine):
    """Run a coroutine that never awaits, outside any event loop (so the drive arms no timer)."""
    try:
        coroutine.send(None)
    except StopIteration as done:
        return done.value
    raise AssertionError("coroutine awaited")


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def make(kind="mobile", **kw):
    clock = Clock()
    drive = SimulatedDrive(clock, kind=kind, x=0.0, y=0.0, z=3.0, orientation_deg=0.0, **kw)
    events = []
    drive.set_listener(lambda event, state: events.append((event, clock.t, state)))
    return drive, clock, events


def test_move_to_arrives_when_the_motion_model_says():
    drive, clock, events = make()
    eta = run(drive.move_to(10.0, 0.0, 0.0, 90.0))
    expected = max(float(rest_to_rest_time(10.0, 5.0, 2.5)), float(pan_time(0.0, 90.0, 90.0)))
    assert eta == pytest.approx(expected) and expected == pytest.approx(4.0)
    assert [e[0] for e in events] == ["moving"]
    assert drive.next_deadline == pytest.approx(104.0)
    clock.t = 102.0
    drive.tick()
    mid = run(drive.state())
    assert mid.moving and not mid.arrived and 0.0 < mid.x < 10.0 and mid.orientation_deg == 90.0
    clock.t = 104.0
    drive.tick()
    assert [e[0] for e in events] == ["moving", "arrived"]
    final = events[-1][2]
    assert final.x == pytest.approx(10.0) and final.y == pytest.approx(0.0) and final.z == 3.0
    assert final.arrived and not final.moving and drive.next_deadline is None


def test_ptz_head_pans_only():
    drive, clock, events = make(kind="ptz")
    eta = run(drive.move_to(50.0, 50.0, 0.0, -45.0))
    assert eta == pytest.approx(0.5)
    clock.t += 1.0
    drive.tick()
    state = run(drive.state())
    assert (state.x, state.y, state.orientation_deg, state.pan_deg) == (0.0, 0.0, -45.0, -45.0)
    assert events[-1][0] == "arrived"


def test_continuous_pan_then_absolute_starts_where_the_head_is():
    drive, clock, events = make(kind="ptz")
    run(drive.continuous(50, 0, 0))
    clock.t += 2.0
    assert run(drive.state()).orientation_deg == pytest.approx(90.0)
    assert run(drive.state()).moving
    assert run(drive.stop()) == 0.0
    assert events[-1][0] == "stopped" and events[-1][2].orientation_deg == pytest.approx(90.0)
    eta = run(drive.absolute(0.0, None, None))
    assert eta == pytest.approx(1.0)


def test_stop_brakes_along_the_way():
    drive, clock, events = make()
    run(drive.move_to(100.0, 0.0, 0.0, 0.0))
    clock.t += 2.0  # at 5 m/s after 2 s at 2.5 m/s²
    rest = run(drive.stop())
    assert rest == pytest.approx(2.0)
    clock.t += 2.0
    drive.tick()
    assert events[-1][0] == "stopped"
    assert events[-1][2].x == pytest.approx(10.0) and not events[-1][2].arrived


def test_tilt_and_zoom_are_state_with_limits():
    drive, clock, _ = make()
    run(drive.absolute(None, -10.0, 500))
    state = run(drive.state())
    assert (state.tilt_deg, state.zoom) == (-10.0, 500)
    run(drive.relative(None, 5.0, 100))
    assert (run(drive.state()).tilt_deg, run(drive.state()).zoom) == (-5.0, 600)
    with pytest.raises(DriveError, match="tilt 95") as err:
        run(drive.absolute(None, 95.0, None))
    assert err.value.code == "out_of_range"
    with pytest.raises(DriveError, match="zoom 0"):
        run(drive.absolute(None, None, 0))
    run(drive.continuous(0, 100, 0))
    clock.t += 1.0
    assert run(drive.state()).tilt_deg == pytest.approx(40.0)


def test_arrival_fires_from_the_event_loop_timer_with_a_time_scale():
    async def scenario():
        start = time.monotonic()
        drive = SimulatedDrive(lambda: (time.monotonic() - start) * 40.0, kind="mobile", time_scale=40.0)
        got = asyncio.get_running_loop().create_future()
        drive.set_listener(lambda event, state: event == "arrived" and not got.done() and got.set_result(state))
        eta = await drive.move_to(10.0, 0.0, 0.0, 0.0)
        state = await asyncio.wait_for(got, 5.0)
        await drive.close()
        return eta, state

    eta, state = asyncio.run(scenario())
    assert eta == pytest.approx(4.0, abs=0.1)
    assert state.x == pytest.approx(10.0) and state.arrived


def test_continuous_supersedes_a_goal_and_all_zero_speeds_report_stopped():
    drive, clock, events = make(kind="ptz")
    run(drive.move_to(0.0, 0.0, 0.0, 90.0))
    clock.t += 0.5
    run(drive.continuous(0, 0, 0))
    assert events[-1][0] == "stopped" and events[-1][2].orientation_deg == pytest.approx(45.0)
    assert drive.next_deadline is None  # the superseded goal never reports arrival
    mobile, mclock, mevents = make()
    run(mobile.move_to(100.0, 0.0, 0.0, 0.0))
    mclock.t += 2.0
    run(mobile.continuous(10, 0, 0))
    assert mevents[-1][0] == "moving"
    mclock.t += 2.0  # braked from 5 m/s at 2.5 m/s²
    assert run(mobile.state()).x == pytest.approx(10.0)
