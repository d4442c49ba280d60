"""The mapping engine (thesis §4.2.4): the points of the actuation range and when the camera
can be at each of them.

"Based on this model, the Mapping Engine determines the possible points in its actuation
range where the Active Camera can travel to before the target leaves." The actuation range is
sampled on a square grid of ``step`` metres clipped to the disc of radius a_r around the
center of movement; a ptz head has the single point where it stands. Arrival times come from
the drive model of :mod:`acn_mw.layer0_sensing.motion`, from the camera's current
position and velocity. Sans-IO.
"""

from __future__ import annotations

import numpy as np

from acn_mw.layer0_sensing.motion import travel_times


def disc_grid(cx: float, cy: float, radius: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid points within ``radius`` of (cx, cy), spaced ``step``, the center among them."""
    k = int(np.floor(radius / step))
    offsets = np.arange(-k, k + 1) * step
    gx, gy = np.meshgrid(offsets, offsets)
    inside = gx * gx + gy * gy <= radius * radius + 1e-9
    return cx + gx[inside], cy + gy[inside]


class MappingEngine:
    def __init__(self, center: tuple[float, float], actuation_radius: float, step: float,
                 v_max: float, accel: float, mobile: bool):
        self.actuation_radius = actuation_radius
        self.step = step
        self.v_max, self.accel, self.mobile = v_max, accel, mobile
        self.set_center(center)

    def set_center(self, center: tuple[float, float]) -> None:
        """Move the actuation range (ENRA) and resample its points."""
        self.center = (float(center[0]), float(center[1]))
        if self.mobile:
            self.px, self.py = disc_grid(*self.center, self.actuation_radius, self.step)
        else:
            self.px, self.py = np.array([self.center[0]]), np.array([self.center[1]])

    def contains(self, x, y) -> np.ndarray:
        """Whether points lie in the actuation range A_r."""
        return np.hypot(np.subtract(x, self.center[0]), np.subtract(y, self.center[1])) <= self.actuation_radius

    def drive_times(self, x: float, y: float, vx: float, vy: float, index: np.ndarray | None = None) -> np.ndarray:
        """Seconds until the camera, now at (x, y) moving at (vx, vy), rests on each point
        (or on the points ``index`` selects)."""
        px, py = (self.px, self.py) if index is None else (self.px[index], self.py[index])
        if not self.mobile:
            return np.zeros(px.size)
        dx, dy = px - x, py - y
        dist = np.hypot(dx, dy)
        if vx == 0.0 and vy == 0.0:  # at rest: no speed toward any point
            return travel_times(dist, np.zeros(dist.shape), self.v_max, self.accel)
        away = dist > 0
        v_along = (vx * dx + vy * dy) / np.where(away, dist, 1.0)
        return travel_times(dist, np.where(away, v_along, 0.0), self.v_max, self.accel)
