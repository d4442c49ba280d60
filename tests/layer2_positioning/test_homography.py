"""Image ↔ ground homography: round trips, fitting, degenerate input, uncertainty mapping."""

import numpy as np
import pytest

from acn_mw.layer2_positioning.homography import (
    GroundHomography,
    HomographyError,
    check_pairs,
    fit_homography,
)
from acn_mw.sim.people_video import OverviewCamera

CAMERA = OverviewCamera(width=704, height=576, tilt_deg=25.0)


def ground_grid():
    xs, ys = np.meshgrid(np.linspace(-5, 5, 5), np.linspace(0, 12, 4))
    return np.column_stack([xs.ravel(), ys.ravel()])


def test_round_trip_both_ways():
    h = GroundHomography(CAMERA.homography)
    ground = ground_grid()
    image = h.to_image(ground)
    np.testing.assert_allclose(h.to_ground(image), ground, atol=1e-9)
    pix, _ = CAMERA.project(np.column_stack([ground, np.zeros(len(ground))]))
    np.testing.assert_allclose(image, pix, atol=1e-9)  # the pinhole and its homography agree
    np.testing.assert_allclose(h.to_image(h.to_ground(image)), image, atol=1e-6)


def test_above_the_horizon_is_not_on_the_ground():
    h = GroundHomography(CAMERA.homography)
    horizon_v = CAMERA.project(np.array([[0.0, 1e6, 0.0]]))[0][0, 1]
    out = h.to_ground([[352, horizon_v - 20], [352, horizon_v + 20]])
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()


def test_fit_recovers_the_camera():
    ground = ground_grid()
    image = GroundHomography(CAMERA.homography).to_image(ground)
    cal = fit_homography(image, ground)
    assert cal.pairs == len(ground) and cal.rms_px < 1e-3 and cal.rms_m < 1e-4
    test_points = np.array([[100.0, 500.0], [600.0, 300.0]])
    np.testing.assert_allclose(cal.homography.to_ground(test_points),
                               GroundHomography(CAMERA.homography).to_ground(test_points), atol=1e-4)


def test_fit_with_noise_reports_its_error():
    rng = np.random.default_rng(2)
    ground = ground_grid()
    image = GroundHomography(CAMERA.homography).to_image(ground) + rng.normal(0, 1.0, (len(ground), 2))
    cal = fit_homography(image, ground)
    assert 0.3 < cal.rms_px < 1.5 and cal.max_px >= cal.rms_px
    assert 0.0 < cal.rms_m < 0.3


def test_exactly_four_points_fit_exactly():
    ground = np.array([[0, 0], [4, 0], [4, 6], [0, 6]], float)
    cal = fit_homography(GroundHomography(CAMERA.homography).to_image(ground), ground)
    assert cal.rms_px < 1e-3 and cal.pairs == 4


@pytest.mark.parametrize("image, ground, message", [
    ([[0, 0], [1, 0], [0, 1]], [[0, 0], [1, 0], [0, 1]], "3 point pairs: a homography needs at least 4"),
    ([[0, 0], [10, 0], [20, 0], [30, 0], [40, 0]], [[0, 0], [1, 0], [0, 1], [1, 1], [2, 2]],
     "the image points are collinear"),
    ([[0, 0], [10, 0], [0, 10], [10, 10]], [[0, 0], [1, 1], [2, 2], [3, 3]], "the ground points are collinear"),
    ([[0, 0], [10, 0], [20, 0], [0, 10]], [[0, 0], [1, 0], [1, 1], [0, 1]], "image points 1, 2, 3 are collinear"),
    ([[0, 0], [10, 0], [10, 10], [10, 10], [0, 10]], [[0, 0], [1, 0], [1, 1], [2, 1], [0, 1]],
     "two image points are the same"),
    ([[0, 0], [10, 0], [10, np.nan], [0, 10]], [[0, 0], [1, 0], [1, 1], [0, 1]], "not a finite number"),
    ([[0, 0], [10, 0], [10, 10]], [[0, 0], [1, 0], [1, 1], [0, 1]], "3 image points but 4 ground points"),
])
def test_degenerate_pairs_are_named(image, ground, message):
    with pytest.raises(HomographyError, match=message):
        fit_homography(image, ground)


def test_singular_and_malformed_matrices_are_refused():
    with pytest.raises(HomographyError, match="singular"):
        GroundHomography([[1, 2, 3], [2, 4, 6], [0, 0, 1]])
    with pytest.raises(HomographyError, match="3×3"):
        GroundHomography([[1, 0], [0, 1]])
    with pytest.raises(HomographyError, match="finite"):
        GroundHomography([[1, 0, 0], [0, np.inf, 0], [0, 0, 1]])


def test_pairs_in_the_wrong_order_are_refused():
    image = np.array([[0, 0], [100, 0], [100, 100], [0, 100]], float)
    ground = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float)  # a bow tie: no camera sees the ground so
    with pytest.raises(HomographyError):
        fit_homography(image, ground)
    assert check_pairs(image, ground[[0, 2, 1, 3]])[0].shape == (4, 2)


def test_jacobian_and_covariance_follow_the_mapping():
    h = GroundHomography(CAMERA.homography)
    uv = np.array([[200.0, 400.0], [500.0, 250.0]])
    eps = 1e-4
    numeric = np.stack([(h.to_ground(uv + [eps, 0]) - h.to_ground(uv - [eps, 0])) / (2 * eps),
                        (h.to_ground(uv + [0, eps]) - h.to_ground(uv - [0, eps])) / (2 * eps)], axis=2)
    np.testing.assert_allclose(h.jacobian(uv), numeric, rtol=1e-5, atol=1e-9)
    cov = h.covariance_to_ground(uv, np.array([np.eye(2), np.eye(2)]))
    # one pixel reaches farther on the ground far from the camera (the smaller v)
    assert np.linalg.eigvalsh(cov[1]).max() > np.linalg.eigvalsh(cov[0]).max()
    assert np.allclose(cov, np.swapaxes(cov, 1, 2))
