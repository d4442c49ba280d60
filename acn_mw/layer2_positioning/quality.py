"""The imaging quality function Q^img (thesis §5.2.1, Eq. 5.3 and 5.4).

Q = q_dist · q_angle with q_dist = exp(c1·d²) (Fig. 5.4) and q_angle = exp(c2·β²) (Fig. 5.5).
With the defaults of DESIGN.md §7, c1 = ln 0.75 / 7.9² and c2 = ln 0.75 / 15², each factor is
0.75 at the thesis's limits (7.9 m from Eq. 4.1, 15° for frontal face detection), and a
capture exceeds q_min = 0.75 only inside the ellipse (d/7.9)² + (β/15)² < 1.

**Zoom** (a ``kind = "ptz"`` head with a zoom lens; beyond the thesis, whose cameras keep one
focal length). Eq. 4.1, tan(α/2) = (w_px·l_res/2)/d: a focal length z times longer narrows
tan(α/2) z times, so the reach d at the wanted resolution l_res grows z-fold. A head that
zooms therefore images a target at distance d as a fixed-optics camera would at d/z. It plans
the zoom :func:`planned_zoom` — the least magnification (≥ 1, ≤ its range ``zoom_max``) that
brings the target to the *effective distance* ``hold_m``, the distance at which the
fixed-optics image already gives the wanted face size (a margin above the least one: by
default half the fixed-optics reach, a face twice the 20 px the detector needs). Zooming
further would enlarge the face beyond what the quality asks and narrow the view around an
uncertain prediction. The imaging quality then uses the effective distance
(:func:`zoomed_distance`): Q stays exp(c1·hold²) from hold to zoom_max·hold and falls
beyond as the fixed-optics Q at d/zoom_max, so Q = q_min is reached at zoom_max times
Eq. 4.1's reach. ``zoom = None`` (or a range of 1) is the thesis's fixed optics.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from collections.abc import Sequence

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


def planned_zoom(d: ArrayLike, zoom: tuple[float, float] | None) -> NDArray[np.float64]:
    """The magnification a head with ``zoom`` = (hold_m, zoom_max) plans for a target d m away:
    d/hold_m clipped to 1 … zoom_max (1 everywhere without a zoom)."""
    d = np.asarray(d, dtype=float)
    if zoom is None:
        return np.ones_like(d)
    hold, zoom_max = zoom
    return np.clip(d / hold, 1.0, zoom_max)


def zoomed_distance(d: ArrayLike, zoom: tuple[float, float] | None) -> NDArray[np.float64]:
    """The effective distance d / :func:`planned_zoom` — what Eq. 5.4's d is for a zoom head."""
    d = np.asarray(d, dtype=float)
    return d if zoom is None else d / planned_zoom(d, zoom)


def zoomed_distance2(d2: ArrayLike, zoom: tuple[float, float] | None) -> NDArray[np.float64]:
    """The effective squared distance of squared distances ``d2`` (the pose manager's form)."""
    d2 = np.asarray(d2, dtype=float)
    if zoom is None:
        return d2
    return zoomed_distance(np.sqrt(np.maximum(d2, 0.0)), zoom) ** 2


def zoomed_reach2(effective2: float, zoom: tuple[float, float] | None) -> float:
    """The largest squared true distance whose effective squared distance is ≤ ``effective2``
    (the inverse of :func:`zoomed_distance2`, for Alg. 3 l. 8's quick filter)."""
    if zoom is None or effective2 == math.inf:
        return effective2
    hold, zoom_max = zoom
    return effective2 * zoom_max**2 if effective2 >= hold**2 else effective2


def quality_of_view(
    cx: ArrayLike,
    cy: ArrayLike,
    tx: ArrayLike,
    ty: ArrayLike,
    vx: ArrayLike,
    vy: ArrayLike,
    c1: float,
    c2: float,
    zoom: tuple[float, float] | None = None,
) -> NDArray[np.float64]:
    """Q of a camera at (cx, cy) viewing a target at (tx, ty) heading along (vx, vy); a head
    with ``zoom`` = (hold_m, zoom_max) at its planned zoom."""
    d = zoomed_distance(np.hypot(np.subtract(tx, cx), np.subtract(ty, cy)), zoom)
    return imaging_quality(d, view_angle_deg(tx, ty, vx, vy, cx, cy), c1, c2)


def magnification(table: Sequence[tuple[float, float]], zoom: float) -> float:
    """The magnification of zoom ``zoom`` (device steps), piecewise linear in the config's
    ``zoom_table`` of (steps, magnification), constant beyond its ends."""
    steps, values = zip(*sorted(table))
    return float(np.interp(zoom, steps, values))


def zoom_steps(table: Sequence[tuple[float, float]], m: float) -> int:
    """The zoom steps that give magnification ``m`` (the inverse of :func:`magnification`)."""
    steps, values = zip(*sorted(table))
    return int(round(float(np.interp(m, values, steps))))
