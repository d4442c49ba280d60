"""Target prediction from target requests (thesis §5.2.1, Alg. 3 l. 12): the one home of it.

"These positions are predicted based on linear extrapolation, i.e. the most recent two
target requests are utilized for calculating the moving direction and velocity of the
target." The target cache keeps each target's latest position, stamp and velocity and predicts
with :func:`extrapolate`; its velocity comes from the last two requests
(:func:`two_request_velocity`, the thesis's rule) or, beyond the thesis, from a least-squares
line through the last few (:func:`fit_track`). The functions take floats or numpy arrays alike.
"""

from __future__ import annotations

from collections.abc import Sequence


def extrapolate(x, y, vx, vy, t0, t):
    """Alg. 3 l. 12: p(t) = p(t₀) + v·(t − t₀)."""
    dt = t - t0
    return x + vx * dt, y + vy * dt


def two_request_velocity(x1: float, y1: float, t1: float, x2: float, y2: float, t2: float) -> tuple[float, float]:
    """The velocity from two requests at distinct times t1 < t2."""
    dt = t2 - t1
    return (x2 - x1) / dt, (y2 - y1) / dt


def fit_track(track: Sequence[tuple[float, float, float]], t_ref: float) -> tuple[float, float, float, float]:
    """Least-squares line through requests ``(t, x, y)`` (at least two distinct times): its slope
    is the velocity, its value at ``t_ref`` the position. Returns (x, y, vx, vy)."""
    n = len(track)
    t_mean = sum(p[0] for p in track) / n
    x_mean = sum(p[1] for p in track) / n
    y_mean = sum(p[2] for p in track) / n
    stt = sum((p[0] - t_mean) ** 2 for p in track)
    vx = sum((p[0] - t_mean) * (p[1] - x_mean) for p in track) / stt
    vy = sum((p[0] - t_mean) * (p[2] - y_mean) for p in track) / stt
    return x_mean + vx * (t_ref - t_mean), y_mean + vy * (t_ref - t_mean), vx, vy


# --- the cameras' Kalman filter ------------------------------------------------------------
#
# Beyond the thesis (DESIGN.md §12 "Tracking"): the model of :mod:`~acn_mw.layer2_positioning.tracker`
# (nearly constant velocity, continuous white-noise acceleration of power spectral density q,
# Bar-Shalom et al. 2001 §6.2.2) for the case a camera meets: position measurements whose error
# is the same in every direction (a perceiver's disc of radius h, DESIGN.md §7; the TIM carries
# no covariance) and a first velocity unknown alike in x and y. The covariance then stays the
# same 2×2 block for both axes, [[p00, p01], [p01, p11]] (position, position–velocity, velocity),
# so a filter step is a dozen float operations: ~2 µs, against ~0.5 ms for the general 4×4
# :class:`~acn_mw.layer2_positioning.tracker.TargetFilter` (measured), which the cameras' caches
# would run some 4,000 times per simulated second on the headline. The tests check that both
# give the same estimate.


def kalman_predict(p00: float, p01: float, p11: float, dt: float, q: float) -> tuple[float, float, float]:
    """The covariance block carried forward by ``dt`` ≥ 0: F P Fᵀ + Q(dt)."""
    return (p00 + dt * (2.0 * p01 + dt * p11) + q * dt**3 / 3.0, p01 + dt * p11 + q * dt * dt / 2.0, p11 + q * dt)


def kalman_update(x: float, y: float, vx: float, vy: float, p00: float, p01: float, p11: float,
                  zx: float, zy: float, r: float) -> tuple[float, float, float, float, float, float, float]:
    """Fuse a position measured at the state's time with variance ``r`` per axis; returns the
    new (x, y, vx, vy, p00, p01, p11)."""
    s = p00 + r
    k0, k1 = p00 / s, p01 / s
    nx, ny = zx - x, zy - y
    return (x + k0 * nx, y + k0 * ny, vx + k1 * nx, vy + k1 * ny,
            p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01)


def covariance_at(p00, p01, p11, tau, q):
    """The covariance block ``tau`` seconds after the state's time, as (position, position–velocity,
    velocity) variances per axis; arrays broadcast."""
    return (p00 + tau * (2.0 * p01 + tau * p11) + q * tau**3 / 3.0, p01 + tau * p11 + q * tau * tau / 2.0,
            p11 + q * tau)
