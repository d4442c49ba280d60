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
