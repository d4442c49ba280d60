"""Target prediction from target requests (thesis §5.2.1, Alg. 3 l. 12).

"These positions are predicted based on linear extrapolation, i.e. the most recent two
target requests are utilized for calculating the moving direction and velocity of the
target." Vectorised over many targets.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def velocity_from_requests(
    x1: ArrayLike, y1: ArrayLike, t1: ArrayLike, x2: ArrayLike, y2: ArrayLike, t2: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Velocity (m/s) from two requests; zero where they share a time stamp (no direction)."""
    dt = np.subtract(t2, t1, dtype=float)
    ok = dt > 0
    safe = np.where(ok, dt, 1.0)
    vx = np.where(ok, np.subtract(x2, x1) / safe, 0.0)
    vy = np.where(ok, np.subtract(y2, y1) / safe, 0.0)
    return vx, vy


def predict_position(
    x: ArrayLike, y: ArrayLike, vx: ArrayLike, vy: ArrayLike, t_occ: ArrayLike, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Linear extrapolation p(t) = p(t_occ) + v·(t − t_occ)."""
    dt = np.subtract(t, t_occ, dtype=float)
    return np.add(x, np.multiply(vx, dt)), np.add(y, np.multiply(vy, dt))


def predict_from_requests(
    x1: ArrayLike, y1: ArrayLike, t1: ArrayLike, x2: ArrayLike, y2: ArrayLike, t2: ArrayLike, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Alg. 3 l. 12: where a target will be at ``t``, from its last two requests."""
    vx, vy = velocity_from_requests(x1, y1, t1, x2, y2, t2)
    return predict_position(x2, y2, vx, vy, t2, t)
