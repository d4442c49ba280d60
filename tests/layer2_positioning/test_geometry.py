"""Geometry with the thesis's worked numbers (Eq. 3.1–3.3, 4.1, 5.4)."""

import math

import numpy as np
import pytest

from acn_mw.layer2_positioning.geometry import in_field_of_view, max_distance, view_angle_deg
from acn_mw.layer2_positioning.prediction import extrapolate, fit_track, two_request_velocity
from acn_mw.layer2_positioning.quality import coefficient, distance_quality, imaging_quality, quality_of_view


def test_max_distance_eq_4_1():
    # Axis PTZ 214: 48°, 4CIF 704 px, 1 cm/px → "the maximum distance d is 7.9 meters".
    assert max_distance(48.0, 704, 0.01) == pytest.approx(7.906, abs=0.001)
    # CIF (352 px) halves it.
    assert max_distance(48.0, 352, 0.01) == pytest.approx(7.906 / 2, abs=0.001)


def test_field_of_view_triangle():
    # Camera at the origin looking along +x, 48° span, 7.9 m deep.
    px = np.array([5.0, 5.0, 5.0, 8.0, -1.0, 5.0])
    py = np.array([0.0, 2.2, 2.3, 0.0, 0.0, -2.2])
    seen = in_field_of_view(px, py, 0.0, 0.0, 0.0, 48.0, 7.9)
    # tan 24° · 5 m = 2.226 m half width at 5 m.
    assert seen.tolist() == [True, True, False, False, False, True]


def test_field_of_view_rotated_and_broadcast():
    # Looking along +y from (10, 10): a point 3 m north is seen, 3 m east is not.
    seen = in_field_of_view(np.array([10.0, 13.0]), np.array([13.0, 10.0]), 10.0, 10.0, 90.0, 48.0, 7.9)
    assert seen.tolist() == [True, False]
    # Many cameras against one point.
    orientations = np.array([0.0, 90.0, 180.0, -90.0])
    assert in_field_of_view(1.0, 0.0, 0.0, 0.0, orientations, 48.0, 7.9).tolist() == [True, False, False, False]


def test_view_angle():
    # Target at origin walking +x; camera straight ahead → 0°, to the side → 90°, behind → 180°.
    cams_x = np.array([5.0, 0.0, -5.0, 5.0])
    cams_y = np.array([0.0, 5.0, 0.0, 5.0])
    beta = view_angle_deg(0.0, 0.0, 1.5, 0.0, cams_x, cams_y)
    assert beta == pytest.approx([0.0, 90.0, 180.0, 45.0])


def test_imaging_quality_eq_5_4():
    c1, c2 = coefficient(7.9), coefficient(15.0)
    assert imaging_quality(0.0, 0.0, c1, c2) == 1.0
    assert imaging_quality(7.9, 0.0, c1, c2) == pytest.approx(0.75)
    assert imaging_quality(0.0, 15.0, c1, c2) == pytest.approx(0.75)
    assert imaging_quality(7.9, 15.0, c1, c2) == pytest.approx(0.75**2)
    # Inside the ellipse (d/7.9)² + (β/15)² < 1 the capture exceeds q_min = 0.75.
    assert imaging_quality(7.9 * math.sqrt(0.5), 15 * math.sqrt(0.49), c1, c2) > 0.75
    assert distance_quality(7.9, c1) == pytest.approx(0.75)
    # Camera 5 m ahead of a target walking at it: only the distance counts.
    assert quality_of_view(5.0, 0.0, 0.0, 0.0, 1.5, 0.0, c1, c2) == pytest.approx(math.exp(c1 * 25))


def test_linear_prediction_alg_3():
    # Requests at t = 10 s (0, 0) and t = 11 s (1.5, 0): at t = 13 s the target is at (4.5, 0).
    vx, vy = two_request_velocity(0.0, 0.0, 10.0, 1.5, 0.0, 11.0)
    assert (vx, vy) == (1.5, 0.0)
    assert extrapolate(1.5, 0.0, vx, vy, 11.0, 13.0) == pytest.approx((4.5, 0.0))
    # Arrays alike: two targets at once.
    x, y = extrapolate(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([1.5, 0.0]), np.array([2.0, 0.0]),
                       np.array([0.0, 5.0]), 2.0)
    assert x.tolist() == [3.0, 1.0] and y.tolist() == [4.0, 1.0]


def test_least_squares_track_averages_out_noise():
    # A target at 1.5 m/s along x, requests ±0.2 m off: the fit is nearer the truth than two requests.
    track = [(float(k), 1.5 * k + (0.2 if k % 2 else -0.2), 3.0) for k in range(6)]
    x, y, vx, vy = fit_track(track, 5.0)
    assert abs(vx - 1.5) < abs(two_request_velocity(*track[-2][1:], track[-2][0], *track[-1][1:], track[-1][0])[0] - 1.5)
    assert (x, y, vy) == pytest.approx((7.5, 3.0, 0.0), abs=0.2)


