"""Field-of-view geometry of an Active Camera (thesis §3.1.1, §4.2.4).

All functions take numpy arrays (or scalars) and broadcast, so one call tests many targets
against many camera poses. Angles are in degrees, lengths in metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def in_field_of_view(
    px: ArrayLike,
    py: ArrayLike,
    cx: ArrayLike,
    cy: ArrayLike,
    orientation_deg: ArrayLike,
    span_deg: ArrayLike,
    depth_m: ArrayLike,
) -> NDArray[np.bool_]:
    """Whether points (px, py) lie in the triangular ground-plane view (Eq. 3.1–3.3).

    The camera at (cx, cy) looks along ``orientation_deg`` (δ) with span angle α and sees up
    to ``depth_m`` (d) along its optical axis. With u the coordinate along the axis and w the
    one across it, Eq. 3.1 is u ≤ d and Eq. 3.2 / 3.3 are −(a/2d)·u ≤ w ≤ (a/2d)·u, where a is
    the width of the view at distance d, so a/(2d) = tan(α/2). Together 3.2 and 3.3 imply
    u ≥ 0: nothing behind the camera is seen.
    """
    delta = np.radians(orientation_deg)
    dx = np.asarray(px, dtype=float) - cx
    dy = np.asarray(py, dtype=float) - cy
    cos_d, sin_d = np.cos(delta), np.sin(delta)
    along = cos_d * dx + sin_d * dy
    across = -sin_d * dx + cos_d * dy
    half_width = np.tan(np.radians(span_deg) / 2.0) * along
    return (along <= depth_m) & (across <= half_width) & (across >= -half_width)


def max_distance(span_deg: ArrayLike, image_width_px: ArrayLike, resolution_m: ArrayLike) -> NDArray[np.float64]:
    """Largest target distance that still maps ``resolution_m`` of the target to one pixel.

    Eq. 4.1: tan(α/2) = (a/2)/d = (w_px·l_res/2)/d, so d = w_px·l_res / (2·tan(α/2)).
    The thesis's Axis PTZ 214 numbers (α = 48°, w_px = 704, l_res = 1 cm) give 7.9 m.
    """
    return np.asarray(image_width_px, dtype=float) * resolution_m / (2.0 * np.tan(np.radians(span_deg) / 2.0))


def bearing_deg(from_x: ArrayLike, from_y: ArrayLike, to_x: ArrayLike, to_y: ArrayLike) -> NDArray[np.float64]:
    """Direction from one point to another, degrees in (−180, 180] (0 = +x, 90 = +y)."""
    return np.degrees(np.arctan2(np.subtract(to_y, from_y), np.subtract(to_x, from_x)))


def view_angle_deg(
    tx: ArrayLike, ty: ArrayLike, vx: ArrayLike, vy: ArrayLike, cx: ArrayLike, cy: ArrayLike
) -> NDArray[np.float64]:
    """View angle β between a target's heading and the direction target → camera, 0 … 180°.

    β = 0 when the target walks straight at the camera (a frontal view, thesis §4.2.4 and
    Fig. 5.5). A target with zero velocity has no heading; its β is taken as 0.
    """
    to_cam_x = np.subtract(cx, tx)
    to_cam_y = np.subtract(cy, ty)
    cross = np.multiply(vx, to_cam_y) - np.multiply(vy, to_cam_x)
    dot = np.multiply(vx, to_cam_x) + np.multiply(vy, to_cam_y)
    return np.abs(np.degrees(np.arctan2(cross, dot)))
