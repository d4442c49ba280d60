"""Target prediction: the thesis's two-request rule and the cameras' isotropic Kalman filter."""

import numpy as np
import pytest

from acn_mw.layer2_positioning.prediction import (
    covariance_at,
    extrapolate,
    kalman_predict,
    kalman_update,
    two_request_velocity,
)
from acn_mw.layer2_positioning.tracker import TargetFilter, predict


def test_two_requests_give_the_velocity_and_extrapolation_follows_it():
    vx, vy = two_request_velocity(0.0, 0.0, 10.0, 1.5, -0.5, 11.0)
    assert (vx, vy) == pytest.approx((1.5, -0.5))
    assert extrapolate(1.5, -0.5, vx, vy, 11.0, 13.0) == pytest.approx((4.5, -1.5))


@pytest.mark.parametrize("seed", range(5))
def test_the_cameras_filter_is_the_general_filter_for_isotropic_noise(seed):
    """Same model, same measurements: the 2×2-block filter equals the tracker's 4×4 TargetFilter
    step for step (irregular intervals, as lost requests make them)."""
    rng = np.random.default_rng(seed)
    sigma, q, speed_std = float(rng.uniform(0.02, 0.5)), float(rng.uniform(0.0, 0.3)), 1.5
    r = sigma**2
    full = TargetFilter(0.0, [3.0, -1.0], np.eye(2) * r, q=q, speed_std=speed_std)
    x, y, vx, vy, p00, p01, p11, t = 3.0, -1.0, 0.0, 0.0, r, 0.0, speed_std**2, 0.0
    for _ in range(12):
        dt = float(rng.uniform(0.2, 3.0))
        t += dt
        z = np.array([3.0 + 1.4 * t, -1.0 - 0.6 * t]) + rng.normal(0.0, sigma, 2)
        full.update(t, z, np.eye(2) * r)
        p00, p01, p11 = kalman_predict(p00, p01, p11, dt, q)
        x, y, vx, vy, p00, p01, p11 = kalman_update(x + vx * dt, y + vy * dt, vx, vy, p00, p01, p11, z[0], z[1], r)
        assert (x, y, vx, vy) == pytest.approx(tuple(full.x), rel=1e-9, abs=1e-12)
        p = full.covariance
        assert (p00, p01, p11) == pytest.approx((p[0, 0], p[0, 2], p[2, 2]), rel=1e-9)
        assert (p[1, 1], p[1, 3], p[3, 3]) == pytest.approx((p00, p01, p11), rel=1e-9)  # the same for y
        assert abs(p[0, 1]) < 1e-12 and abs(p[0, 3]) < 1e-12  # and nothing between the axes


def test_covariance_ahead_is_the_prediction_of_the_general_filter():
    p00, p01, p11, q = 0.04, 0.01, 0.02, 0.05
    tau = np.array([0.0, 0.5, 2.0, 7.0])
    pp, pv, vv = covariance_at(p00, p01, p11, tau, q)
    block = np.zeros((4, 4))
    block[np.ix_([0, 2], [0, 2])] = [[p00, p01], [p01, p11]]
    block[np.ix_([1, 3], [1, 3])] = [[p00, p01], [p01, p11]]
    for k, dt in enumerate(tau):
        _, p = predict(np.zeros(4), block, dt, q)
        assert (pp[k], pv[k], vv[k]) == pytest.approx((p[0, 0], p[0, 2], p[2, 2]))
