"""The pinhole model: projection and back-projection agree, the ground homography is the model's,
and a rotation about the centre is the warp of the view."""

import math

import cv2
import numpy as np
import pytest

from acn_mw.layer0_sensing.pinhole import PinholeCamera, rotation, view_warp
from acn_mw.layer2_positioning.homography import GroundHomography


def camera(**kw):
    args = dict(width=768, height=576, focal_px=800.0, position=(2.0, -3.0, 6.0), heading_deg=75.0, tilt_deg=-20.0)
    args.update(kw)
    return PinholeCamera(**args)


def test_the_optical_axis_lands_on_the_principal_point_and_right_is_right():
    cam = camera()
    a, t = math.radians(75.0), math.radians(-20.0)
    ahead = np.array(cam.position) + 10 * np.array([math.cos(t) * math.cos(a), math.cos(t) * math.sin(a), math.sin(t)])
    u, v = cam.project([ahead])[0]
    assert (u, v) == pytest.approx((cam.cx, cam.cy))
    # a point to the right of the heading (clockwise seen from above) has u > cx; one above has v < cy
    right = ahead + [math.sin(a), -math.cos(a), 0.0]
    up = ahead + [0.0, 0.0, 1.0]
    assert cam.project([right])[0, 0] > cam.cx
    assert cam.project([up])[0, 1] < cam.cy
    r = rotation(75.0, -20.0)
    assert r @ r.T == pytest.approx(np.eye(3))
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_points_behind_the_camera_have_no_pixel():
    cam = camera(heading_deg=90.0, tilt_deg=0.0)
    assert np.isnan(cam.project([[2.0, -10.0, 6.0]])).all()


def test_ground_points_survive_a_round_trip_and_the_homography_says_the_same():
    cam = camera(cx=380.0, cy=-40.0, tilt_deg=0.0)
    rng = np.random.default_rng(3)
    ground = np.column_stack([rng.uniform(-8, 12, 50), rng.uniform(5, 35, 50)])
    pixels = cam.project(np.column_stack([ground, np.zeros(50)]))
    assert cam.to_ground(pixels) == pytest.approx(ground, abs=1e-9)
    h = GroundHomography(cam.ground_homography())
    assert h.to_ground(pixels) == pytest.approx(ground, abs=1e-7)
    # above the horizon: no ground
    assert np.isnan(cam.to_ground([[380.0, -60.0]])).all()
    assert np.isnan(h.to_ground([[380.0, -60.0]])).all()


def test_the_view_warp_moves_a_marked_point_where_the_turned_camera_sees_it():
    """Render a dot at a ground point into an overview image, warp it into a turned and zoomed
    view with the same centre: the dot lands where the view's model projects the point."""
    overview = camera(heading_deg=90.0, tilt_deg=-15.0)
    point = np.array([[4.0, 14.0, 0.5]])
    u, v = overview.project(point)[0]
    image = np.full((576, 768), 255, np.uint8)
    cv2.circle(image, (round(u), round(v)), 3, 0, -1)
    view = overview.turned(overview.heading_deg - 12.0, -20.0).zoomed(3.0, 640, 480)
    warped = cv2.warpPerspective(image, view_warp(overview, view), (640, 480), borderValue=255)
    ys, xs = np.nonzero(warped < 128)
    assert len(xs) > 20
    expected = view.project(point)[0]
    assert (xs.mean(), ys.mean()) == pytest.approx(tuple(expected), abs=1.5)


def test_bad_cameras_are_refused():
    with pytest.raises(ValueError, match="tilt"):
        camera(tilt_deg=95.0)
    with pytest.raises(ValueError, match="positive"):
        camera(focal_px=0.0)
    with pytest.raises(ValueError, match="field of view"):
        PinholeCamera.from_fov(768, 576, 180.0, (0, 0, 1), 0.0, 0.0)
