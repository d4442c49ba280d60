"""The Axis PTZ drive: the thesis's Actuators process for IP position drives (§4.2.2).

"As one example, an interface for controlling the position drive of the Axis PTZ 214 camera
has been implemented. Currently, the pan and tilt angle, and the zoom setting can be
controlled." :class:`AxisDrive` does this through the VAPIX PTZ API
(:mod:`acn_mw.layer0_sensing.vapix`): ``pan`` / ``tilt`` / ``zoom``, ``rpan`` / ``rtilt`` /
``rzoom``, ``continuouspantiltmove`` / ``continuouszoommove``, ``move=stop``,
``query=position`` and ``query=limits``.

The node thinks in world orientation α (counter-clockwise from +x); the camera in pan angles
of its own. :class:`MountCalibration` maps one to the other: ``pan_zero_heading_deg`` is the
world heading the camera looks along at pan 0, and ``pan_sign`` is −1 for an upright mount
(Axis pan grows to the right, i.e. clockwise seen from above) or +1 for a ceiling mount
(image and pan direction inverted). The camera's position (x, y, z) in the world is part of
the calibration: a PTZ head cannot translate, so ``move_to`` uses only α.

VAPIX has no "arrived" notification, so after a move the drive polls ``query=position``
every ``poll_interval`` s: ``arrived`` when every commanded axis is within tolerance of its
target and has settled (unchanged since the last poll, or within a tenth of the tolerance), ``stopped`` when the head came to rest elsewhere (the camera clamps a goal beyond its
limits) or after ``arrive_timeout``. Goals outside the limits the camera reported are refused
(``out_of_range``) before anything is sent.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass

from acn_mw.layer0_sensing.drive import Drive, DriveLimits, DriveState, MountCalibration
from acn_mw.layer0_sensing.motion import wrap_deg
from acn_mw.layer0_sensing.vapix import VapixClient, VapixError, parse_kv

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Position:
    """The head's pan and tilt (°) and zoom (steps); None where a goal leaves an axis free."""

    pan: float | None
    tilt: float | None
    zoom: int | None


def parse_position(text: str) -> Position:
    """The body of ``query=position`` (``pan=51.2891\\ntilt=46.1914\\nzoom=1…``)."""
    values = parse_kv(text)
    try:
        return Position(float(values["pan"]), float(values.get("tilt", "0")), int(float(values.get("zoom", "1"))))
    except KeyError:
        raise VapixError("device", f"query=position answer has no pan: {text.strip()[:200]!r}") from None
    except ValueError:
        raise VapixError("device", f"query=position answer is not numeric: {text.strip()[:200]!r}") from None


def parse_limits(text: str) -> DriveLimits:
    """The body of ``query=limits`` (``MinPan=-170\\nMaxPan=170…``); absent keys: VAPIX's ranges."""
    values = parse_kv(text)
    try:
        return DriveLimits(
            pan_min=float(values.get("MinPan", -180)), pan_max=float(values.get("MaxPan", 180)),
            tilt_min=float(values.get("MinTilt", -180)), tilt_max=float(values.get("MaxTilt", 180)),
            zoom_min=int(float(values.get("MinZoom", 1))), zoom_max=int(float(values.get("MaxZoom", 9999))),
        )
    except ValueError:
        raise VapixError("device", f"query=limits answer is not numeric: {text.strip()[:200]!r}") from None


class AxisDrive(Drive):
    """A PTZ head behind VAPIX; serve it with an ActuatorServer (``acn actuator --driver axis``)."""

    driver = "axis"
    kind = "ptz"

    def __init__(self, client: VapixClient, mount: MountCalibration | None = None, *, poll_interval: float = 0.2,
                 pan_tolerance: float = 0.5, zoom_tolerance: int = 20, settle_polls: int = 3,
                 arrive_timeout: float = 30.0):
        super().__init__()
        self.client = client
        self.mount = mount or MountCalibration()
        self.poll_interval, self.settle_polls, self.arrive_timeout = poll_interval, settle_polls, arrive_timeout
        self.pan_tolerance, self.zoom_tolerance = pan_tolerance, zoom_tolerance
        self.limits = DriveLimits(-180.0, 180.0, -180.0, 180.0, 1, 9999)
        self._moving = False
        self._arrived = True
        self._watch: asyncio.Task | None = None
        self._lock = asyncio.Lock()

    async def _call(self, params: dict[str, object], idempotent: bool = True) -> str:
        async with self._lock:  # one request at a time: Digest's nonce count stays in order
            return await self.client.request(params, idempotent=idempotent)

    async def _position(self) -> Position:
        return parse_position(await self._call({"query": "position"}))

    async def open(self) -> None:
        """Authenticate and read the limits; raises VapixError (auth, unreachable …)."""
        self.limits = parse_limits(await self._call({"query": "limits"}))
        position = await self._position()
        log.info("Axis camera at %s: pan %.2f°, tilt %.2f°, zoom %d; limits pan %g … %g°, tilt %g … %g°, zoom %d … %d",
                 self.client.url, position.pan, position.tilt, position.zoom, self.limits.pan_min,
                 self.limits.pan_max, self.limits.tilt_min, self.limits.tilt_max, self.limits.zoom_min,
                 self.limits.zoom_max)

    async def close(self) -> None:
        await self._cancel_watch()
        await self.client.close()

    # --- state ------------------------------------------------------------------------------

    def _state(self, position: Position) -> DriveState:
        m = self.mount
        return DriveState(driver=self.driver, kind=self.kind, x=m.x, y=m.y, z=m.z,
                          orientation_deg=m.to_heading(position.pan), pan_deg=position.pan,
                          tilt_deg=position.tilt, zoom=position.zoom, moving=self._moving,
                          arrived=self._arrived, limits=self.limits)

    async def state(self) -> DriveState:
        return self._state(await self._position())

    # --- commands ---------------------------------------------------------------------------

    async def move_to(self, x, y, z, orientation_deg, zoom=None):
        """One VAPIX ``ptz.cgi`` request: ``pan=`` and, with a planned zoom, ``zoom=``."""
        zoom = None if zoom is None else self.limits.clamp_zoom(zoom)
        return await self.absolute(self.mount.pan_within(orientation_deg, self.limits), None, zoom)

    async def absolute(self, pan, tilt, zoom):
        self.limits.check(pan, tilt, zoom)
        params = {k: v for k, v in (("pan", _num(pan)), ("tilt", _num(tilt)), ("zoom", zoom)) if v is not None}
        if not params:
            return 0.0
        await self._cancel_watch()
        await self._call(params)
        self._start_watch(Position(pan, tilt, zoom))
        return None

    async def relative(self, pan, tilt, zoom):
        now = await self._position()
        target = Position(None if pan is None else now.pan + pan, None if tilt is None else now.tilt + tilt,
                          None if zoom is None else now.zoom + zoom)
        self.limits.check(target.pan, target.tilt, target.zoom)
        params = {k: v for k, v in (("rpan", _num(pan)), ("rtilt", _num(tilt)), ("rzoom", zoom)) if v is not None}
        if not params:
            return 0.0
        await self._cancel_watch()
        await self._call(params, idempotent=False)
        self._start_watch(target)
        return None

    async def continuous(self, pan_speed, tilt_speed, zoom_speed):
        await self._cancel_watch()
        await self._call({"continuouspantiltmove": f"{pan_speed},{tilt_speed}", "continuouszoommove": zoom_speed})
        moving = bool(pan_speed or tilt_speed or zoom_speed)
        self._moving, self._arrived = moving, False
        self.emit("moving" if moving else "stopped", await self.state())
        return None

    async def stop(self):
        await self._cancel_watch()
        await self._call({"move": "stop"})
        self._moving = False
        self.emit("stopped", await self.state())
        return 0.0

    # --- arrival ----------------------------------------------------------------------------

    def _start_watch(self, target: Position) -> None:
        self._moving, self._arrived = True, False
        self._watch = asyncio.create_task(self._watch_arrival(target))

    async def _cancel_watch(self) -> None:
        if self._watch is not None and not self._watch.done():
            self._watch.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._watch
        self._watch = None

    def _reached(self, target: Position, at: Position, settled: bool = False) -> bool:
        """Within tolerance of the target; ``settled``: within a tenth of it (no need to wait for rest)."""
        angle = self.pan_tolerance / (10.0 if settled else 1.0)
        zoom = self.zoom_tolerance / (10.0 if settled else 1.0)
        return ((target.pan is None or abs(float(wrap_deg(at.pan - target.pan))) <= angle)
                and (target.tilt is None or abs(at.tilt - target.tilt) <= angle)
                and (target.zoom is None or abs(at.zoom - target.zoom) <= zoom))

    async def _watch_arrival(self, target: Position) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.arrive_timeout
        last, still = None, 0
        try:
            self.emit("moving", self._state(await self._position()))
            while True:
                await asyncio.sleep(self.poll_interval)
                at = await self._position()
                if self._reached(target, at) and (at == last or self._reached(target, at, settled=True)):
                    self._moving, self._arrived = False, True
                    self.emit("arrived", self._state(at))
                    return
                still = still + 1 if last is not None and at == last else 0
                last = at
                if still >= self.settle_polls or loop.time() > deadline:
                    log.warning("Axis camera at %s came to rest at pan %.2f° tilt %.2f° zoom %d, short of the goal",
                                self.client.url, at.pan, at.tilt, at.zoom)
                    self._moving = False
                    self.emit("stopped", self._state(at))
                    return
        except VapixError as exc:
            self._moving = False
            log.warning("lost track of the Axis camera's motion: %s", exc.message)


def _num(value: float | None) -> str | None:
    """A VAPIX number: up to 4 decimals, no exponent."""
    return None if value is None else f"{value:.4f}".rstrip("0").rstrip(".")
