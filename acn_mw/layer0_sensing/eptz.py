"""An electronic PTZ camera: a pan/tilt/zoom head whose image is a window into a real video (DESIGN.md §12).

A real network's PTZ heads see real imagery; on one machine a recorded overview stands in
for the world. :class:`EptzDrive` is a :class:`~acn_mw.layer0_sensing.drive.Drive` (thesis
§4.2.2, the Actuators component) over a video of a fixed overview camera whose pinhole model
(:class:`~acn_mw.layer0_sensing.pinhole.PinholeCamera`) is known: the virtual head sits at
that camera's centre of projection, so whatever it looks at is a rotation and a zoom of the
overview — the homography K_v R_v R_oᵀ K_o⁻¹ of a camera turning about its centre (Hartley &
Zisserman §8.4.2), applied with ``cv2.warpPerspective``. The view is geometrically what a real
PTZ head at that spot would see, at the overview's resolution (zooming in magnifies pixels,
it adds no detail); what lies outside the overview is black.

The head:

- **pan** turns about the vertical (an upright mount: pan grows clockwise seen from above,
  :class:`~acn_mw.layer0_sensing.drive.MountCalibration` with ``pan_sign`` −1); pan 0 looks
  along the overview's heading. **tilt** is the optical axis's elevation in the world (°,
  negative looks down). **zoom** is in steps of 1/100 magnification (100 = the overview's
  focal length, scaled to the view's width; 400 = 4×). The limits are the overview's: pan
  and tilt keep the view's centre inside the overview, zoom runs from 100 to ``zoom_max``.
- every axis slews at its own rate (``pan_rate`` and ``tilt_rate`` °/s, ``zoom_rate``
  steps/s) straight to its goal, no acceleration — the same constant-rate pan as the
  mapping engine's model (:func:`~acn_mw.layer0_sensing.motion.pan_time`), so the planner's
  arrival times hold; ``continuous`` moves at speed% × rate until ``stop`` or a limit, and
  ``stop`` halts at once. A goal is reached when every axis is; then ``arrived``.
- ``move_to`` turns to the world heading α only (a head cannot translate); tilt and zoom
  are set with ``absolute`` / ``relative`` / ``continuous``.

Time is the host's clock (:class:`~acn_mw.layer0_sensing.live.HostClock`, seconds since
midnight), the clock the video is played as live on: :class:`ViewPublisher` reads the video
(:class:`~acn_mw.layer0_sensing.live.LivePlayback` — frame i exposed at start + i/fps), renders
each frame at the pose the head had at that frame's exposure, and hands it, stamped with that
exposure time, to its ``publish`` callable — the frame bus (``acn/<net>/cam/<id>/frame``) in
``acn actuator --driver eptz``. A frame nobody listens for is not rendered.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from acn_mw.layer0_sensing.drive import Drive, DriveError, DriveLimits, DriveState, MountCalibration
from acn_mw.layer0_sensing.frames import FrameSource
from acn_mw.layer0_sensing.live import HostClock
from acn_mw.layer0_sensing.pinhole import PinholeCamera, view_warp

log = logging.getLogger(__name__)

ZOOM_STEPS_PER_X = 100
"""Zoom steps per unit of magnification: 100 is 1×, the overview's own focal length."""


@dataclass
class _Axis:
    """One axis: at ``value0`` at ``t0``, moving at ``velocity`` (per s) toward ``goal`` (None:
    until a limit), within [lo, hi]."""

    value0: float
    lo: float
    hi: float
    rate: float
    t0: float = 0.0
    velocity: float = 0.0
    goal: float | None = None

    def at(self, t: float) -> float:
        value = self.value0 + self.velocity * max(0.0, t - self.t0)
        if self.goal is not None:
            value = min(value, self.goal) if self.velocity > 0 else max(value, self.goal)
        return min(max(value, self.lo), self.hi)

    def done_at(self) -> float:
        """When the goal is reached (``t0`` for an axis at rest, inf while it moves without one)."""
        if self.velocity == 0.0:
            return self.t0
        if self.goal is None:
            end = self.hi if self.velocity > 0 else self.lo
            return self.t0 + abs(end - self.value0) / abs(self.velocity)
        return self.t0 + abs(self.goal - self.value0) / abs(self.velocity)

    def moving(self, t: float) -> bool:
        return self.velocity != 0.0 and t < self.done_at()

    def go(self, t: float, goal: float) -> None:
        self.value0, self.t0 = self.at(t), t
        self.goal = min(max(goal, self.lo), self.hi)
        gap = self.goal - self.value0
        self.velocity = 0.0 if gap == 0 else math.copysign(self.rate, gap)

    def spin(self, t: float, fraction: float) -> None:
        self.value0, self.t0, self.goal = self.at(t), t, None
        self.velocity = fraction * self.rate

    def hold(self, t: float) -> None:
        self.value0, self.t0, self.velocity, self.goal = self.at(t), t, 0.0, None


def overview_limits(overview: PinholeCamera, zoom_max: int) -> DriveLimits:
    """Pan and tilt that keep the view's centre inside the overview; zoom 100 … ``zoom_max``.

    Pan is measured from the overview's heading (positive to the right); tilt is the
    elevation of the overview's rays through its principal column, top to bottom row."""
    left, right = overview.rays([[-0.5, overview.cy], [overview.width - 0.5, overview.cy]])
    heading = math.radians(overview.heading_deg)

    def pan_of(ray: np.ndarray) -> float:
        angle = math.atan2(ray[1], ray[0]) - heading
        return -math.degrees(math.atan2(math.sin(angle), math.cos(angle)))

    top, bottom = overview.rays([[overview.cx, -0.5], [overview.cx, overview.height - 0.5]])
    return DriveLimits(pan_min=pan_of(left), pan_max=pan_of(right),
                       tilt_min=math.degrees(math.asin(bottom[2])), tilt_max=math.degrees(math.asin(top[2])),
                       zoom_min=ZOOM_STEPS_PER_X, zoom_max=zoom_max)


class EptzDrive(Drive):
    """A virtual PTZ head at the overview camera's centre; serve it with an ActuatorServer.

    ``view_size`` (w, h) is the size of the rendered view (default: the overview's).
    ``pan``, ``tilt`` (default: the elevation of the overview's image centre) and ``zoom``
    are where the head starts.
    """

    driver = "eptz"
    kind = "ptz"

    def __init__(self, overview: PinholeCamera, *, view_size: tuple[int, int] | None = None, pan_rate: float = 90.0,
                 tilt_rate: float = 60.0, zoom_rate: float = 400.0, zoom_max: int = 800, pan: float = 0.0,
                 tilt: float | None = None, zoom: int = ZOOM_STEPS_PER_X, clock: HostClock | None = None):
        super().__init__()
        if not (pan_rate > 0 and tilt_rate > 0 and zoom_rate > 0):
            raise ValueError(f"pan rate {pan_rate}, tilt rate {tilt_rate}, zoom rate {zoom_rate}: must be > 0")
        if zoom_max < ZOOM_STEPS_PER_X:
            raise ValueError(f"zoom_max {zoom_max} is below {ZOOM_STEPS_PER_X} (1×)")
        self.overview = overview
        self.view_size = tuple(view_size or (overview.width, overview.height))
        if min(self.view_size) < 16:
            raise ValueError(f"view size {self.view_size[0]}×{self.view_size[1]}: at least 16 px each way")
        self.clock = clock or HostClock()
        self.mount = MountCalibration(*overview.position, pan_zero_heading_deg=overview.heading_deg, pan_sign=-1)
        self.limits = overview_limits(overview, zoom_max)
        if tilt is None:
            centre = [(overview.width - 1) / 2.0, (overview.height - 1) / 2.0]
            tilt = math.degrees(math.asin(overview.rays([centre])[0, 2]))
        self.limits.check(pan, tilt, zoom)
        lim = self.limits
        self._pan = _Axis(pan, lim.pan_min, lim.pan_max, pan_rate)
        self._tilt = _Axis(tilt, lim.tilt_min, lim.tilt_max, tilt_rate)
        self._zoom = _Axis(float(zoom), lim.zoom_min, lim.zoom_max, zoom_rate)
        self._axes = (self._pan, self._tilt, self._zoom)
        self._lock = threading.Lock()  # the view thread reads the axes while the loop moves them
        self._arrived = True
        self._timer: asyncio.TimerHandle | None = None

    # --- the head and its view --------------------------------------------------------------

    def pose_at(self, t: float) -> tuple[float, float, float]:
        """(pan °, tilt °, zoom steps) at host time ``t``."""
        with self._lock:
            return self._pan.at(t), self._tilt.at(t), self._zoom.at(t)

    def view_camera(self, t: float) -> PinholeCamera:
        """The pinhole model of the view at host time ``t``."""
        pan, tilt, zoom = self.pose_at(t)
        w, h = self.view_size
        o = self.overview
        return PinholeCamera(w, h, o.focal_px * (zoom / ZOOM_STEPS_PER_X) * w / o.width, o.position,
                             self.mount.to_heading(pan), tilt)

    def render(self, image: np.ndarray, t: float) -> np.ndarray:
        """The view of an overview frame exposed at host time ``t``."""
        if image.shape[1] != self.overview.width or image.shape[0] != self.overview.height:
            raise ValueError(f"frame of {image.shape[1]}×{image.shape[0]} px, but the overview camera's model is "
                             f"{self.overview.width}×{self.overview.height}")
        warp = view_warp(self.overview, self.view_camera(t))
        return cv2.warpPerspective(image, warp, self.view_size, flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def state_at(self, t: float) -> DriveState:
        pan, tilt, zoom = self.pose_at(t)
        with self._lock:
            moving = any(axis.moving(t) for axis in self._axes)
        m = self.mount
        return DriveState(driver=self.driver, kind=self.kind, x=m.x, y=m.y, z=m.z,
                          orientation_deg=m.to_heading(pan), pan_deg=pan, tilt_deg=tilt, zoom=round(zoom),
                          moving=moving, arrived=self._arrived, limits=self.limits)

    # --- events -----------------------------------------------------------------------------

    def _cancel(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _finish(self, event: str) -> None:
        self._timer = None
        t = self.clock.now()
        if event == "arrived":
            self._arrived = True
        self.emit(event, self.state_at(t))

    def _begin(self, t: float) -> float:
        """A goal was set at ``t``: announce the motion and arm the arrival; seconds to it."""
        self._cancel()
        with self._lock:
            arrival = max(axis.done_at() for axis in self._axes)
        self._arrived = False
        if arrival <= t:
            self._finish("arrived")
            return 0.0
        self.emit("moving", self.state_at(t))
        self._timer = asyncio.get_running_loop().call_later(arrival - t, self._finish, "arrived")
        return arrival - t

    # --- Drive ------------------------------------------------------------------------------

    async def move_to(self, x, y, z, orientation_deg, zoom=None):
        pan = self.mount.to_pan(orientation_deg)
        try:
            self.limits.check(pan, None, None)
        except DriveError:
            raise DriveError("out_of_range", f"orientation {orientation_deg:g}° maps to pan {pan:g}°, outside the "
                                             f"overview's {self.limits.pan_min:.2f} … {self.limits.pan_max:.2f}°") \
                from None
        return await self.absolute(pan, None, None if zoom is None else self.limits.clamp_zoom(zoom))

    async def absolute(self, pan, tilt, zoom):
        self.limits.check(pan, tilt, zoom)
        t = self.clock.now()
        with self._lock:
            for axis, goal in zip(self._axes, (pan, tilt, zoom)):
                if goal is not None:
                    axis.go(t, float(goal))
                elif axis.goal is None:
                    axis.hold(t)  # a continuous motion ends with a goal command
        return self._begin(t)

    async def relative(self, pan, tilt, zoom):
        p, ti, z = self.pose_at(self.clock.now())
        return await self.absolute(None if pan is None else p + pan, None if tilt is None else ti + tilt,
                                   None if zoom is None else round(z) + zoom)

    async def continuous(self, pan_speed, tilt_speed, zoom_speed):
        t = self.clock.now()
        self._cancel()
        with self._lock:
            for axis, speed in zip(self._axes, (pan_speed, tilt_speed, zoom_speed)):
                axis.spin(t, speed / 100.0)
        self._arrived = False
        state = self.state_at(t)
        self.emit("moving" if state.moving else "stopped", state)
        return None

    async def stop(self):
        t = self.clock.now()
        self._cancel()
        with self._lock:
            for axis in self._axes:
                axis.hold(t)
        self.emit("stopped", self.state_at(t))
        return 0.0

    async def state(self):
        return self.state_at(self.clock.now())

    async def close(self):
        self._cancel()


@dataclass
class ViewStats:
    frames: int = 0
    rendered: int = 0
    render_s: float = 0.0
    errors: int = 0


class ViewPublisher:
    """The view thread: overview frames in, the e-PTZ's views out to ``publish(index, t, image)``.

    ``wanted()`` says whether anyone listens (a frame bus publisher's ``has_subscribers``); a
    frame nobody wants is read but not rendered. The thread ends at the video's end, on
    :meth:`stop`, or when ``publish`` raises (logged)."""

    def __init__(self, drive: EptzDrive, source: FrameSource, publish: Callable[[int, float, np.ndarray], None],
                 wanted: Callable[[], bool] = lambda: True):
        self.drive, self.source, self.publish, self.wanted = drive, source, publish, wanted
        self.stats = ViewStats()
        self.ended = threading.Event()
        self._thread = threading.Thread(target=self._run, name="eptz view", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            while (frame := self.source.read()) is not None:
                self.stats.frames += 1
                if not self.wanted():
                    continue
                start = time.perf_counter()
                view = self.drive.render(frame.image, frame.capture_time)
                self.stats.render_s += time.perf_counter() - start
                self.stats.rendered += 1
                self.publish(frame.index, frame.capture_time, view)
        except Exception as exc:  # a broken video or bus ends the views, not the drive's server
            self.stats.errors += 1
            log.error("e-PTZ view stopped: %s", exc)
        finally:
            self.ended.set()

    def stop(self, source_stop: Callable[[], None] | None = None) -> None:
        """Ask the thread to end (``source_stop`` wakes a source waiting for its next frame) and join it."""
        if source_stop is not None:
            source_stop()
        self._thread.join(5.0)
