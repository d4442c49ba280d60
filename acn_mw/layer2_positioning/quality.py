"""The imaging quality function Q^img (thesis §5.2.1, Eq. 5.3 and 5.4).

Q = q_dist · q_angle with q_dist = exp(c1·d²) (Fig. 5.4) and q_angle = exp(c2·β²) (Fig. 5.5).
With the defaults of DESIGN.md §7, c1 = ln 0.75 / 7.9² and c2 = ln 0.75 / 15², each factor is
0.75 at the thesis's limits (7.9 m from Eq. 4.1, 15° for frontal face detection), and a
capture exceeds q_min = 0.75 only inside the ellipse (d/7.9)² + (β/15)² < 1.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acn_mw.layer2_positioning.geometry import view_angle_deg


def coefficient(limit: float, quality_at_limit: float = 0.75) -> float:
    """The c of exp(c·x²) that equals ``quality_at_limit`` at x = ``limit``."""
    return math.log(quality_at_limit) / limit**2


def distance_quality(d: ArrayLike, c1: float) -> NDArray[np.float64]:
    """q_dist = exp(c1·d²), the quick distance filter of Alg. 3 l. 8."""
    d = np.asarray(d, dtype=float)
    return np.exp(c1 * d * d)


def imaging_quality(d: ArrayLike, beta_deg: ArrayLike, c1: float, c2: float) -> NDArray[np.float64]:
    """Eq. 5.4: Q = exp(c1·d²)·exp(c2·β²), d in m, β in degrees."""
    d = np.asarray(d, dtype=float)
    beta = np.asarray(beta_deg, dtype=float)
    return np.exp(c1 * d * d + c2 * beta * beta)


def quality_of_view(
    cx: ArrayLike,
    cy: ArrayLike,
    tx: ArrayLike,
    ty: ArrayLike,
    vx: ArrayLike,
    vy: ArrayLike,
    c1: float,
    c2: float,
) -> NDArray[np.float64]:
    """Q of a camera at (cx, cy) viewing a target at (tx, ty) heading along (vx, vy)."""
    d = np.hypot(np.subtract(tx, cx), np.subtract(ty, cy))
    return imaging_quality(d, view_angle_deg(tx, ty, vx, vy, cx, cy), c1, c2)
