"""The motion model of a camera's drive: v_max, acceleration and pan rate (thesis §4.2.4).

"The Mapping Engine must also consider the Active Camera's dynamic motion capabilities, e.g.
the maximum velocity v_max, acceleration a" — this module is that model, used twice: the
mapping engine predicts arrival times with :func:`arrival_times` (vectorised over candidate
points), and the simulated plant moves the camera with :class:`Trajectory`, built from the
same phases, so prediction and plant agree exactly when nothing disturbs the camera.

The model (our choice; the thesis gives none): the camera moves in a straight line to its
goal with a trapezoidal speed profile, accelerating and braking at ``accel`` up to ``v_max``.
On a new goal it keeps the component of its velocity along the new direction (the sideways
component is lost); if that component points away from the goal, or the goal is closer than
its braking distance, it first brakes to rest and then drives back. The head turns toward the
goal orientation at ``pan_rate`` while it drives; the pose is reached when both are done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_deg(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [−180, 180)."""
    return (np.asarray(angle, dtype=float) + 180.0) % 360.0 - 180.0


def rest_to_rest_time(distance: ArrayLike, v_max: float, accel: float) -> NDArray[np.float64]:
    """Time to cover ``distance`` from rest to rest: triangular or trapezoidal profile."""
    d = np.asarray(distance, dtype=float)
    ramp = v_max * v_max / accel  # distance spent accelerating plus braking at full speed
    return np.where(d >= ramp, d / v_max + v_max / accel, 2.0 * np.sqrt(d / accel))


def travel_times(distance: ArrayLike, v0: ArrayLike, v_max: float, accel: float) -> NDArray[np.float64]:
    """Time to reach a goal ``distance`` ahead, starting with speed ``v0`` toward it (may be < 0).

    Vectorised form of the phases of :func:`_phases`.
    """
    d = np.asarray(distance, dtype=float)
    v0 = np.minimum(np.asarray(v0, dtype=float), v_max)
    stop_dist = v0 * np.abs(v0) / (2 * accel)  # signed: how far ahead the camera comes to rest
    must_brake = (v0 < 0) | (d < stop_dist)
    braking = must_brake.any()  # each branch is computed only if some goal takes it
    if braking:
        # Braking first: |v0|/a to stop, then rest-to-rest over what remains.
        braked = np.abs(v0) / accel + rest_to_rest_time(np.abs(d - stop_dist), v_max, accel)
        if must_brake.all():
            return braked
    # Otherwise accelerate from v0 to a peak, cruise, brake to rest on the goal.
    v0p = np.maximum(v0, 0.0)
    v_peak = np.minimum(v_max, np.sqrt(accel * d + v0p * v0p / 2))
    peak2 = v_peak**2
    d_acc = (peak2 - v0p**2) / (2 * accel)
    d_dec = peak2 / (2 * accel)
    cruise = np.maximum(d - d_acc - d_dec, 0.0)
    direct = (v_peak - v0p) / accel + v_peak / accel + cruise / np.maximum(v_peak, 1e-12)
    direct = np.where(d <= 0, 0.0, direct)
    return np.where(must_brake, braked, direct) if braking else direct


def pan_time(from_deg: ArrayLike, to_deg: ArrayLike, pan_rate: float) -> NDArray[np.float64]:
    """Time to turn the head the short way round at ``pan_rate`` °/s."""
    return np.abs(wrap_deg(np.subtract(to_deg, from_deg))) / pan_rate


@dataclass(frozen=True)
class Phase:
    """Constant acceleration along a unit direction, from (x0, y0) at speed v0."""

    t0: float
    duration: float
    x0: float
    y0: float
    ux: float
    uy: float
    v0: float
    accel: float

    def at(self, t: float) -> tuple[float, float, float, float]:
        tau = min(max(t - self.t0, 0.0), self.duration)
        s = self.v0 * tau + 0.5 * self.accel * tau * tau
        v = self.v0 + self.accel * tau
        return self.x0 + self.ux * s, self.y0 + self.uy * s, self.ux * v, self.uy * v

    @property
    def end(self) -> float:
        return self.t0 + self.duration


def _phases(t0: float, x: float, y: float, vx: float, vy: float, gx: float, gy: float,
            v_max: float, accel: float) -> list[Phase]:
    """The phases that take the camera from (x, y) moving at (vx, vy) to rest at (gx, gy)."""
    dx, dy = gx - x, gy - y
    dist = math.hypot(dx, dy)
    if dist < 1e-9:
        speed = math.hypot(vx, vy)
        if speed < 1e-9:
            return []
        ux, uy = vx / speed, vy / speed
        # Already on the goal but moving: brake, then come back.
        brake = Phase(t0, speed / accel, x, y, ux, uy, speed, -accel)
        bx, by, _, _ = brake.at(brake.end)
        return [brake, *_phases(brake.end, bx, by, 0.0, 0.0, gx, gy, v_max, accel)]
    ux, uy = dx / dist, dy / dist
    v0 = min(vx * ux + vy * uy, v_max)
    out: list[Phase] = []
    if v0 < 0 or dist < v0 * v0 / (2 * accel):
        speed = abs(v0)
        sign = 1.0 if v0 > 0 else -1.0
        brake = Phase(t0, speed / accel, x, y, sign * ux, sign * uy, speed, -accel)
        bx, by, _, _ = brake.at(brake.end)
        return [brake, *_phases(brake.end, bx, by, 0.0, 0.0, gx, gy, v_max, accel)]
    v_peak = min(v_max, math.sqrt(accel * dist + v0 * v0 / 2))
    t = t0
    if v_peak > v0:
        out.append(Phase(t, (v_peak - v0) / accel, x, y, ux, uy, v0, accel))
        t = out[-1].end
        x, y, _, _ = out[-1].at(t)
    d_dec = v_peak * v_peak / (2 * accel)
    cruise = dist - (v_peak * v_peak - v0 * v0) / (2 * accel) - d_dec
    if cruise > 1e-12:
        out.append(Phase(t, cruise / v_peak, x, y, ux, uy, v_peak, 0.0))
        t = out[-1].end
        x, y, _, _ = out[-1].at(t)
    out.append(Phase(t, v_peak / accel, x, y, ux, uy, v_peak, -accel))
    return out


class Trajectory:
    """A camera's actual motion: piecewise constant-acceleration phases plus a turning head.

    Used by the simulated plant. ``move_to(t, …)`` replans from the state at ``t`` and returns
    the instant the pose is reached; ``state(t)`` gives position, velocity and orientation.
    """

    def __init__(self, x: float, y: float, orientation_deg: float, v_max: float, accel: float,
                 pan_rate: float, mobile: bool = True):
        self.v_max, self.accel, self.pan_rate, self.mobile = v_max, accel, pan_rate, mobile
        self._rest = (x, y)
        self._phases: list[Phase] = []
        self._pan_t0 = 0.0
        self._pan_from = float(wrap_deg(orientation_deg))
        self._pan_to = self._pan_from
        self._pan_end = 0.0
        self.goal_time = 0.0

    def position(self, t: float) -> tuple[float, float, float, float]:
        """(x, y, vx, vy) at ``t``."""
        for phase in self._phases:
            if t < phase.end:
                return phase.at(t)
        if self._phases:
            x, y, _, _ = self._phases[-1].at(self._phases[-1].end)
            return x, y, 0.0, 0.0
        return self._rest[0], self._rest[1], 0.0, 0.0

    def orientation(self, t: float) -> float:
        if t >= self._pan_end or self._pan_end <= self._pan_t0:
            return self._pan_to
        frac = (t - self._pan_t0) / (self._pan_end - self._pan_t0)
        return float(wrap_deg(self._pan_from + frac * float(wrap_deg(self._pan_to - self._pan_from))))

    def moving(self, t: float) -> bool:
        return t < self.goal_time

    def move_to(self, t: float, gx: float, gy: float, orientation_deg: float) -> float:
        """Replan at ``t`` toward (gx, gy, orientation); returns the arrival instant."""
        x, y, vx, vy = self.position(t)
        if self.mobile:
            self._phases = _phases(t, x, y, vx, vy, gx, gy, self.v_max, self.accel)
        else:
            self._phases, self._rest = [], (x, y)
        if not self._phases:
            self._rest = (x, y)
        return self.turn(t, orientation_deg)

    def turn(self, t: float, orientation_deg: float) -> float:
        """Turn the head to ``orientation_deg`` from ``t``, the body going on as planned; returns
        the instant the whole pose is reached."""
        self._pan_from = self.orientation(t)
        self._pan_to = float(wrap_deg(orientation_deg))
        self._pan_t0 = t
        self._pan_end = t + float(pan_time(self._pan_from, self._pan_to, self.pan_rate))
        drive_end = self._phases[-1].end if self._phases else t
        self.goal_time = max(drive_end, self._pan_end)
        return self.goal_time

    def hold_heading(self, t: float, orientation_deg: float) -> None:
        """The head is at rest facing ``orientation_deg`` from ``t`` (after a continuous pan)."""
        self._pan_from = self._pan_to = float(wrap_deg(orientation_deg))
        self._pan_t0 = self._pan_end = t

    def stop(self, t: float) -> float:
        """Brake to rest along the current direction; returns the instant it is at rest."""
        x, y, vx, vy = self.position(t)
        speed = math.hypot(vx, vy)
        heading = self.orientation(t)
        self._pan_from = self._pan_to = heading
        self._pan_t0 = self._pan_end = t
        if speed < 1e-9:
            self._phases, self._rest = [], (x, y)
            self.goal_time = t
            return t
        self._phases = [Phase(t, speed / self.accel, x, y, vx / speed, vy / speed, speed, -self.accel)]
        self.goal_time = self._phases[0].end
        return self.goal_time
