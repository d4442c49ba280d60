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


def _disc_layout(radius: float, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The grid offsets (multiples of ``step``) and which (row, column) pairs lie in the disc."""
    k = int(np.floor(radius / step))
    offsets = np.arange(-k, k + 1) * step
    gx, gy = np.meshgrid(offsets, offsets)
    return offsets, gx, gy, gx * gx + gy * gy <= radius * radius + 1e-9


def disc_grid(cx: float, cy: float, radius: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid points within ``radius`` of (cx, cy), spaced ``step``, the center among them."""
    _, gx, gy, inside = _disc_layout(radius, step)
    return cx + gx[inside], cy + gy[inside]


class GridRows:
    """How :func:`disc_grid`'s points lie: row by row (y ascending), each row a run of columns
    (x ascending), so the points of a row between two x values are found by arithmetic. Row
    ``i`` is at y offset ``offsets[i]``; its points are the columns ``lo[i] … hi[i]`` (in steps
    from the center, x offset ``column·step``), at point indices ``start[i] …`` (an empty
    row has ``hi < lo``)."""

    def __init__(self, radius: float, step: float, mobile: bool):
        if mobile:
            offsets, _, _, inside = _disc_layout(radius, step)
        else:  # a ptz head's one point, the center
            offsets, inside = np.zeros(1), np.ones((1, 1), dtype=bool)
        k = (offsets.size - 1) // 2
        count = inside.sum(axis=1)
        self.offsets, self.step = offsets, step
        self.lo = np.argmax(inside, axis=1) - k
        self.hi = self.lo + count - 1
        self.start = np.concatenate(([0], np.cumsum(count)[:-1]))


class MappingEngine:
    def __init__(self, center: tuple[float, float], actuation_radius: float, step: float,
                 v_max: float, accel: float, mobile: bool):
        self.actuation_radius = actuation_radius
        self.step = step
        self.v_max, self.accel, self.mobile = v_max, accel, mobile
        self.rows = GridRows(actuation_radius, step, mobile)  # the same around every center
        self.set_center(center)

    def set_center(self, center: tuple[float, float]) -> None:
        """Move the actuation range (ENRA) and resample its points."""
        self.center = (float(center[0]), float(center[1]))
        if self.mobile:
            self.px, self.py = disc_grid(*self.center, self.actuation_radius, self.step)
        else:
            self.px, self.py = np.array([self.center[0]]), np.array([self.center[1]])
        self._at_rest: tuple[float, float, np.ndarray] | None = None  # (x, y, drive times) of a camera at rest

    def contains(self, x, y) -> np.ndarray:
        """Whether points lie in the actuation range A_r."""
        return np.hypot(np.subtract(x, self.center[0]), np.subtract(y, self.center[1])) <= self.actuation_radius

    def drive_times(self, x: float, y: float, vx: float, vy: float, index: np.ndarray | None = None) -> np.ndarray:
        """Seconds until the camera, now at (x, y) moving at (vx, vy), rests on each point
        (or on the points ``index`` selects)."""
        if self.mobile and vx == 0.0 and vy == 0.0:  # at rest: no speed toward any point
            if self._at_rest is None or self._at_rest[:2] != (x, y):
                # every point's, kept while the camera stays here (a waiting camera asks each run)
                dist = np.hypot(self.px - x, self.py - y)
                self._at_rest = (x, y, travel_times(dist, np.zeros(dist.shape), self.v_max, self.accel))
            return self._at_rest[2].copy() if index is None else self._at_rest[2][index]
        px, py = (self.px, self.py) if index is None else (self.px[index], self.py[index])
        if not self.mobile:
            return np.zeros(px.size)
        dx, dy = px - x, py - y
        dist = np.hypot(dx, dy)
        away = dist > 0
        v_along = (vx * dx + vy * dy) / np.where(away, dist, 1.0)
        return travel_times(dist, np.where(away, v_along, 0.0), self.v_max, self.accel)
