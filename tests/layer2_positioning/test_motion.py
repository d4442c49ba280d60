"""The drive model: the mapping engine's arrival times equal the simulated plant's."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer0_sensing.motion import Trajectory, pan_time, rest_to_rest_time, travel_times, wrap_deg


def test_rest_to_rest_profiles():
    # 5 m/s, 2.5 m/s²: the ramp up and down takes 10 m; beyond it the camera cruises.
    assert rest_to_rest_time(10.0, 5.0, 2.5) == pytest.approx(4.0)
    assert rest_to_rest_time(20.0, 5.0, 2.5) == pytest.approx(20 / 5 + 2)
    assert rest_to_rest_time(2.5, 5.0, 2.5) == pytest.approx(2.0)  # triangular: 2·sqrt(d/a)


def test_pan_the_short_way():
    assert pan_time(170.0, -170.0, 90.0) == pytest.approx(20 / 90)
    assert wrap_deg(540.0) == -180.0


@given(
    st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30), st.floats(-30, 30), st.floats(1, 120),
)
def test_trajectory_arrives_when_the_model_says(x, y, gx, gy, dt):
    traj = Trajectory(0.0, 0.0, 0.0, v_max=5.0, accel=2.5, pan_rate=1e9)
    # Put the camera in motion first, then replan mid-way.
    traj.move_to(0.0, x, y, 0.0)
    t = min(dt, traj.goal_time) * 0.5
    px, py, pvx, pvy = traj.position(t)
    dist = np.hypot(gx - px, gy - py)
    predicted = t + float(travel_times(dist, (pvx * (gx - px) + pvy * (gy - py)) / max(dist, 1e-12), 5.0, 2.5))
    arrival = traj.move_to(t, gx, gy, 0.0)
    if dist > 1e-6:
        assert arrival == pytest.approx(predicted, rel=1e-6, abs=1e-6)
    end = traj.position(arrival)
    assert end[0] == pytest.approx(gx, abs=1e-6) and end[1] == pytest.approx(gy, abs=1e-6)
    assert end[2:] == (0.0, 0.0)
    # Never faster than v_max.
    for s in np.linspace(t, arrival, 25):
        assert np.hypot(*traj.position(float(s))[2:]) <= 5.0 + 1e-9


def test_overshoot_when_goal_is_inside_braking_distance():
    traj = Trajectory(0.0, 0.0, 0.0, v_max=5.0, accel=2.5, pan_rate=90.0)
    traj.move_to(0.0, 100.0, 0.0, 0.0)
    x, _, vx, _ = traj.position(10.0)  # cruising at 5 m/s, braking distance 5 m
    assert vx == pytest.approx(5.0)
    arrival = traj.move_to(10.0, x + 1.0, 0.0, 0.0)
    # Brake 2 s (5 m, overshooting by 4 m), then 4 m back from rest: 2·sqrt(4/2.5).
    assert arrival == pytest.approx(10.0 + 2.0 + 2 * np.sqrt(4 / 2.5))
    assert traj.position(arrival)[0] == pytest.approx(x + 1.0)


def test_ptz_only_pans():
    traj = Trajectory(3.0, 4.0, 0.0, v_max=5.0, accel=2.5, pan_rate=90.0, mobile=False)
    arrival = traj.move_to(1.0, 50.0, 50.0, 90.0)
    assert arrival == pytest.approx(2.0)
    assert traj.position(arrival)[:2] == (3.0, 4.0)
    assert traj.orientation(1.5) == pytest.approx(45.0)
    assert traj.orientation(5.0) == pytest.approx(90.0)


def test_stop_brakes_to_rest():
    traj = Trajectory(0.0, 0.0, 0.0, v_max=5.0, accel=2.5, pan_rate=90.0)
    traj.move_to(0.0, 100.0, 0.0, 0.0)
    rest = traj.stop(10.0)
    assert rest == pytest.approx(12.0)
    assert traj.position(20.0)[2:] == (0.0, 0.0)
