"""The simulated plant's position drive for one camera (DESIGN.md §2: ``acn world`` and ``acn sim``).

:class:`SimulatedDrive` moves a camera with the motion model of
:mod:`acn_mw.layer0_sensing.motion` (thesis §4.2.4: v_max, acceleration, and a pan rate for
the head), so the mapping engine's predicted arrival times and the plant agree. It is the one
simulated plant of the project: ``acn world`` serves it over the actuator socket protocol
(its ``async`` :class:`~acn_mw.layer0_sensing.drive.Drive` methods, on the world's clock
``now()``), and the discrete-event simulator calls :meth:`SimulatedDrive.go` /
:meth:`SimulatedDrive.halt` with its own time and schedules the arrival itself. It never
reads a clock of its own.

Kinematics are one :class:`~acn_mw.layer0_sensing.motion.Trajectory`: the body
(straight-line trapezoidal drive; fixed for a ``ptz`` head, which "pans only") and the head
(turns at ``pan_rate`` the short way round). A pose is reached when both are done — the same
max(drive, pan) as the mapping engine's prediction. Beyond that model:

- ``continuous`` pan turns the head at speed% × pan_rate until another command;
- tilt and zoom are state only: ``absolute`` sets them at once, ``continuous`` ramps them at
  speed% × ``tilt_rate`` °/s and speed% × ``zoom_rate`` steps/s, within the limits;
- z is the camera's fixed mounting height: the plant is planar, ``move_to`` ignores its z
  (and a ``ptz`` head ignores x and y); ``state()`` reports where the camera really is and
  how fast it moves.

Events: ``moving`` when a command starts a motion, ``arrived`` when the goal pose is reached,
``stopped`` when the camera is at rest after ``stop``. They fire from a timer on the running
asyncio loop, scaled by ``time_scale`` (world seconds per wall second); a world that advances
its own time instead calls :meth:`SimulatedDrive.tick` after each step (and reads
:attr:`SimulatedDrive.next_deadline`).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass

from acn_mw.layer0_sensing.drive import Drive, DriveError, DriveLimits, DriveState
from acn_mw.layer0_sensing.motion import Trajectory, wrap_deg

log = logging.getLogger(__name__)


@dataclass
class _Ramp:
    """A state-only axis: a value moving linearly at ``rate`` from ``t0``, clamped to [lo, hi]."""

    value: float
    lo: float
    hi: float
    t0: float = 0.0
    rate: float = 0.0

    def at(self, t: float) -> float:
        return min(max(self.value + self.rate * (t - self.t0), self.lo), self.hi)

    def moving(self, t: float) -> bool:
        return self.rate != 0.0 and self.lo < self.at(t) < self.hi

    def set(self, t: float, value: float, rate: float = 0.0) -> None:
        self.value, self.t0, self.rate = value, t, rate


class SimulatedDrive(Drive):
    """One simulated camera; ``now`` gives world seconds (served by an ActuatorServer).

    ``kind`` is "mobile" (drives in the plane) or "ptz" (fixed at (x, y), pans only).
    ``limits`` bounds tilt and zoom; pan is all round. Use :meth:`state_at` for ground
    truth at any instant (the world judges captures by the camera's actual pose).
    """

    driver = "sim"

    def __init__(self, now: Callable[[], float], *, kind: str = "mobile", x: float = 0.0, y: float = 0.0,
                 z: float = 0.0, orientation_deg: float = 0.0, v_max: float = 5.0, accel: float = 2.5,
                 pan_rate: float = 90.0, tilt_rate: float = 45.0, zoom_rate: float = 2000.0,
                 limits: DriveLimits | None = None, time_scale: float = 1.0):
        super().__init__()
        if kind not in ("mobile", "ptz"):
            raise ValueError(f"kind {kind!r} is not mobile or ptz")
        if not (v_max > 0 and accel > 0 and pan_rate > 0 and tilt_rate > 0 and zoom_rate > 0 and time_scale > 0):
            raise ValueError("v_max, accel, pan_rate, tilt_rate, zoom_rate and time_scale must be > 0")
        self.kind = kind
        self._now = now
        self.z = z
        self.pan_rate, self.tilt_rate, self.zoom_rate = pan_rate, tilt_rate, zoom_rate
        self.limits = limits or DriveLimits(pan_min=-180.0, pan_max=180.0)
        self.time_scale = time_scale
        self._motion = Trajectory(x, y, orientation_deg, v_max, accel, pan_rate, mobile=kind == "mobile")
        self._spin: tuple[float, float, float] | None = None  # (t0, angle0, °/s) of a continuous pan
        self._tilt = _Ramp(0.0, self.limits.tilt_min, self.limits.tilt_max)
        self._zoom = _Ramp(float(self.limits.zoom_min), self.limits.zoom_min, self.limits.zoom_max)
        self._arrived = True
        self._pending: tuple[float, str] | None = None
        self._timer: asyncio.TimerHandle | None = None

    # --- kinematics ---------------------------------------------------------------------

    def _orientation(self, t: float) -> float:
        if self._spin is not None:
            t0, angle0, rate = self._spin
            return float(wrap_deg(angle0 + rate * (t - t0)))
        return self._motion.orientation(t)

    def _end_spin(self, t: float) -> None:
        """A continuous pan ends where the head is now."""
        if self._spin is not None:
            self._motion.hold_heading(t, self._orientation(t))
            self._spin = None

    def state_at(self, t: float) -> DriveState:
        """The camera's true state at world time ``t``."""
        x, y, vx, vy = self._motion.position(t)
        orientation = self._orientation(t)
        moving = (self._motion.moving(t) or self._spin is not None
                  or self._tilt.moving(t) or self._zoom.moving(t))
        return DriveState(
            driver=self.driver, kind=self.kind, x=x, y=y, z=self.z, orientation_deg=orientation,
            pan_deg=orientation, tilt_deg=self._tilt.at(t), zoom=round(self._zoom.at(t)),
            moving=moving, arrived=self._arrived, limits=self.limits, vx=vx, vy=vy,
        )

    def motion_at(self, t: float) -> tuple[float, float, float, float, float]:
        """(x, y, vx, vy, orientation_deg) at world time ``t`` — :meth:`state_at`'s pose alone,
        for the simulator, which asks it at every timer of every camera."""
        x, y, vx, vy = self._motion.position(t)
        return x, y, vx, vy, self._orientation(t)

    def go(self, t: float, x: float, y: float, orientation_deg: float) -> float:
        """Head for pose (x, y, orientation) from ``t``; returns the instant it is reached."""
        self._end_spin(t)
        self._arrived = False
        return self._motion.move_to(t, x, y, orientation_deg)

    def halt(self, t: float) -> float:
        """Stop every motion from ``t`` (the body brakes); returns the instant it is at rest."""
        self._end_spin(t)
        self._tilt.set(t, self._tilt.at(t))
        self._zoom.set(t, self._zoom.at(t))
        return self._motion.stop(t)

    # --- events ---------------------------------------------------------------------------

    @property
    def next_deadline(self) -> float | None:
        """World time of the next pending event (``arrived`` / ``stopped``), or None."""
        return self._pending[0] if self._pending else None

    def tick(self) -> None:
        """Fire the pending event if its time has come (else re-arm the timer)."""
        if self._pending is None:
            return
        deadline, event = self._pending
        t = self._now()
        if t + 1e-9 < deadline:
            self._arm(deadline - t)
            return
        self._pending = None
        if event == "arrived":
            self._arrived = True
        self.emit(event, self.state_at(t))

    def _schedule(self, t: float, deadline: float, event: str) -> None:
        self._pending = (deadline, event)
        self._arm(deadline - t)

    def _cancel(self) -> None:
        self._pending = None
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _arm(self, world_delay: float) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return  # driven by tick() from a world loop
        self._timer = loop.call_later(max(world_delay, 0.0) / self.time_scale, self.tick)

    def _begin(self, t: float, arrival: float) -> float:
        """A goal command was accepted: announce the motion and arm the arrival."""
        self._arrived = False
        if arrival > t:
            self.emit("moving", self.state_at(t))
        self._schedule(t, arrival, "arrived")
        if arrival <= t:
            self.tick()
        return arrival - t

    # --- Drive ----------------------------------------------------------------------------

    def _check_tilt_zoom(self, tilt: float | None, zoom: int | None) -> None:
        lim = self.limits
        if tilt is not None and not lim.tilt_min <= tilt <= lim.tilt_max:
            raise DriveError("out_of_range", f"tilt {tilt:g}° outside {lim.tilt_min:g} … {lim.tilt_max:g}°")
        if zoom is not None and not lim.zoom_min <= zoom <= lim.zoom_max:
            raise DriveError("out_of_range", f"zoom {zoom} outside {lim.zoom_min} … {lim.zoom_max}")

    async def move_to(self, x, y, z, orientation_deg, zoom=None):
        t = self._now()
        if zoom is not None:
            self._zoom.set(t, self.limits.clamp_zoom(zoom))
        return self._begin(t, self.go(t, x, y, orientation_deg))

    async def absolute(self, pan, tilt, zoom):
        self._check_tilt_zoom(tilt, zoom)
        t = self._now()
        if tilt is not None:
            self._tilt.set(t, tilt)
        if zoom is not None:
            self._zoom.set(t, zoom)
        self._end_spin(t)
        arrival = self._motion.turn(t, pan) if pan is not None else max(self._motion.goal_time, t)
        return self._begin(t, arrival)

    async def relative(self, pan, tilt, zoom):
        t = self._now()
        now = self.state_at(t)
        return await self.absolute(
            None if pan is None else now.pan_deg + pan,
            None if tilt is None else now.tilt_deg + tilt,
            None if zoom is None else now.zoom + zoom,
        )

    async def continuous(self, pan_speed, tilt_speed, zoom_speed):
        """Supersedes the last goal: the body brakes, the head turns at speed% × pan_rate."""
        t = self._now()
        self._end_spin(t)
        heading = self._orientation(t)
        self._motion.stop(t)
        if pan_speed:
            self._spin = (t, heading, pan_speed / 100.0 * self.pan_rate)
        self._tilt.set(t, self._tilt.at(t), tilt_speed / 100.0 * self.tilt_rate)
        self._zoom.set(t, self._zoom.at(t), zoom_speed / 100.0 * self.zoom_rate)
        self._arrived = False
        self._cancel()
        state = self.state_at(t)
        self.emit("moving" if state.moving else "stopped", state)
        return None

    async def stop(self):
        t = self._now()
        rest = self.halt(t)
        self._schedule(t, rest, "stopped")
        if rest <= t:
            self.tick()
        return rest - t

    async def state(self):
        return self.state_at(self._now())

    async def close(self):
        self._cancel()
