"""The ONVIF PTZ drive: the thesis's Actuators process (§4.2.2) for cameras that speak ONVIF.

:class:`OnvifDrive` drives one media profile's PTZ node through onvif-zeep-async (the
maintained async ONVIF client; SOAP over aiohttp, the HTTP stack of the Axis driver too) with
the operations of the ONVIF PTZ Service Specification: ``GetNodes`` / ``GetConfigurations``
(what the node can do), ``GetStatus`` (position and MoveStatus), ``AbsoluteMove``,
``RelativeMove``, ``ContinuousMove``, ``Stop``, ``GetPresets`` / ``GotoPreset`` /
``SetPreset``. Authentication is WS-Security UsernameToken with PasswordDigest (ONVIF Core
§5.12), as every ONVIF device accepts.

**What the node offers decides how a goal is reached**, per axis group (pan/tilt, zoom), from
the spaces its ``SupportedPTZSpaces`` lists: ``AbsoluteMove`` where there is an absolute
position space, else ``RelativeMove`` by the difference to the current position where there
is a translation space, else a servo of ``ContinuousMove`` velocities driven by a
``GetStatus`` loop (many cheap cameras only move continuously): full speed far from the goal,
proportionally slower within ``servo_slow_deg`` (``servo_slow_zoom`` steps), that axis halted
within tolerance, the gain halved at every overshoot, and up to ``servo_corrections`` new
approaches when the head came to rest outside the tolerance. A relative command prefers
``RelativeMove``, then ``AbsoluteMove`` to the current position plus the offset.

**Units.** The drive speaks degrees and zoom steps, as the Axis drive. ONVIF's generic spaces
are normalized: pan/tilt position −1 … 1 over the full mechanical range, zoom 0 (wide) … 1
(tele), velocities −1 … 1 of the top speed (positive: right / up / tele), and a generic
translation is a difference of generic positions (PTZ spec, "Generic Pan/Tilt Translation
Space"). Nothing in ONVIF says how many degrees −1 … 1 spans, so ``pan_range`` /
``tilt_range`` (degrees, the operator's calibration) are mapped linearly onto the node's
space ranges (its ``XRange`` / ``YRange``), and ``zoom_steps`` onto the zoom space. A node that
lists the spherical spaces in degrees (``SphericalPositionSpaceDegrees``,
``SphericalTranslationSpaceDegrees``; Profile T's motorized pan/tilt) is driven in them
directly. The pan limits are the configuration's ``PanTiltLimits`` where it has them, else the
space's range, mapped the same way; goals beyond them are refused (``out_of_range``) before
anything is sent. The mount calibration is the Axis driver's
(:class:`~acn_mw.layer0_sensing.drive.MountCalibration`).

**Arrival.** ONVIF has no "arrived" notification and some cameras never update
``MoveStatus``, so after a move the drive polls ``GetStatus`` every ``poll_interval`` s and
judges by the position: ``arrived`` once every commanded axis is within tolerance and has
settled (unchanged since the last poll, or within a tenth of the tolerance); ``stopped`` when
the head came to rest elsewhere for ``settle_polls`` polls — a ``MoveStatus`` of ``MOVING``
postpones that verdict — or after ``arrive_timeout``.

**Errors** are :class:`~acn_mw.layer0_sensing.drive.DriveError` naming the camera: a refused
UsernameToken (the ``ter:NotAuthorized`` fault ONVIF documents, or HTTP 401) is ``auth``; no
PTZ service, no profile with a PTZ configuration, or an operation the node lacks is
``unsupported``; a camera that does not answer within ``timeout`` s is ``timeout``; one that
cannot be reached is ``unreachable``; the faults ``ter:InvalidArgVal`` / ``ter:NoToken`` …
are ``out_of_range``; other faults are ``device``.

onvif-zeep-async builds its HTTP sessions with TLS certificate verification off, so for an
``https://`` camera ``acn actuator`` asks for ``--insecure`` to say so out loud; the
password never crosses the wire in clear either way (PasswordDigest). Two more habits of the
library, which matter only in the process that uses this module: importing it calls
``logging.basicConfig(level=INFO)`` (a no-op once logging is set up, as ``acn actuator``
does first), and opening a camera removes ``http_proxy`` / ``https_proxy`` from the
environment (cameras are reached directly).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import aiohttp
import zeep.exceptions
from onvif import ONVIFCamera

from acn_mw.layer0_sensing.drive import (
    Drive,
    DriveError,
    DriveLimits,
    DriveState,
    MountCalibration,
    Preset,
    split_camera_url,
)

log = logging.getLogger(__name__)

_SPACES = "http://www.onvif.org/ver10/tptz/"
PT_POSITION_GENERIC = _SPACES + "PanTiltSpaces/PositionGenericSpace"
PT_POSITION_DEGREES = _SPACES + "PanTiltSpaces/SphericalPositionSpaceDegrees"
PT_TRANSLATION_GENERIC = _SPACES + "PanTiltSpaces/TranslationGenericSpace"
PT_TRANSLATION_DEGREES = _SPACES + "PanTiltSpaces/SphericalTranslationSpaceDegrees"
PT_VELOCITY_GENERIC = _SPACES + "PanTiltSpaces/VelocityGenericSpace"
ZOOM_POSITION_GENERIC = _SPACES + "ZoomSpaces/PositionGenericSpace"
ZOOM_TRANSLATION_GENERIC = _SPACES + "ZoomSpaces/TranslationGenericSpace"
ZOOM_VELOCITY_GENERIC = _SPACES + "ZoomSpaces/VelocityGenericSpace"
PTZ_NAMESPACE = "http://www.onvif.org/ver20/ptz/wsdl"
MEDIA_NAMESPACE = "http://www.onvif.org/ver10/media/wsdl"

_AUTH_FAULTS = {"NotAuthorized", "FailedAuthentication", "InvalidSecurityToken", "InvalidSecurity", "FailedCheck"}
_UNSUPPORTED_FAULTS = {"ActionNotSupported", "SpaceNotSupported", "TimeoutNotSupported", "NoPTZProfile",
                       "PTZNotSupported"}
_RANGE_FAULTS = {"InvalidArgVal", "InvalidPosition", "InvalidTranslation", "InvalidVelocity", "InvalidSpeed",
                 "NoToken", "NoProfile", "TooManyPresets"}


class Pose(NamedTuple):
    """Pan and tilt (°) and zoom (steps, fractional while moving); None: not known / not commanded."""

    pan: float | None
    tilt: float | None
    zoom: float | None


@dataclass(frozen=True)
class Scale:
    """A linear map between a device space's range [lo, hi] and the drive's units [a, b]."""

    lo: float
    hi: float
    a: float
    b: float

    def to_device(self, value: float) -> float:
        return self.lo + (value - self.a) * (self.hi - self.lo) / (self.b - self.a)

    def to_drive(self, value: float) -> float:
        return self.a + (value - self.lo) * (self.b - self.a) / (self.hi - self.lo)

    def delta_to_device(self, delta: float) -> float:
        return delta * (self.hi - self.lo) / (self.b - self.a)


@dataclass(frozen=True)
class Status:
    """One GetStatus answer: the pose and whether MoveStatus says MOVING (None: not reported)."""

    pose: Pose
    moving: bool | None


@dataclass(frozen=True)
class Capabilities:
    """How the node moves each axis group: its spaces, by mode (None where it has none)."""

    pt_absolute: str | None
    pt_relative: str | None
    pt_continuous: str | None
    zoom_absolute: str | None
    zoom_relative: str | None
    zoom_continuous: str | None

    def mode(self, group: str, order: tuple[str, ...]) -> str | None:
        """The first of ``order`` ("absolute", "relative", "continuous") the node has for ``group``."""
        return next((m for m in order if getattr(self, f"{group}_{m}") is not None), None)


def _spaces(node: Any, name: str) -> dict[str, Any]:
    supported = getattr(node, "SupportedPTZSpaces", None)
    return {s.URI: s for s in (getattr(supported, name, None) or []) if getattr(s, "URI", None)}


def _first(spaces: dict[str, Any], *uris: str) -> str | None:
    return next((uri for uri in uris if uri in spaces), None)


def _range(description: Any, axis: str, default: tuple[float, float]) -> tuple[float, float]:
    r = getattr(description, axis, None) if description is not None else None
    if r is None or r.Min is None or r.Max is None or not r.Max > r.Min:
        return default
    return float(r.Min), float(r.Max)


def parse_url(url: str) -> tuple[str, int]:
    """``http[s]://HOST[:PORT][/onvif/device_service]`` → (scheme://host, port) for ONVIFCamera."""
    parts = split_camera_url(url)
    if parts.path.rstrip("/") not in ("", "/onvif/device_service") or parts.query:
        raise ValueError(f"--url {url!r}: ONVIF's device service is at /onvif/device_service; give only "
                         "the scheme, host and port")
    port = parts.port or (443 if parts.scheme == "https" else 80)
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"{parts.scheme}://{host}", port


class OnvifDrive(Drive):
    """A PTZ head behind ONVIF; serve it with an ActuatorServer (``acn actuator --driver onvif``)."""

    driver = "onvif"
    kind = "ptz"

    def __init__(self, url: str, user: str, password: str, mount: MountCalibration | None = None, *,
                 profile: str | None = None, timeout: float = 3.0, poll_interval: float = 0.2,
                 pan_range: tuple[float, float] = (-180.0, 180.0), tilt_range: tuple[float, float] = (-90.0, 90.0),
                 zoom_steps: tuple[int, int] = (1, 9999), pan_tolerance: float = 0.5, zoom_tolerance: int = 20,
                 settle_polls: int = 3, arrive_timeout: float = 30.0, servo_slow_deg: float = 20.0,
                 servo_slow_zoom: float = 2000.0, servo_min_speed: float = 0.05, servo_corrections: int = 3,
                 adjust_time: bool = False):
        self.host, self.port = parse_url(url)
        for name, (lo, hi) in (("pan range", pan_range), ("tilt range", tilt_range), ("zoom steps", zoom_steps)):
            if not hi > lo:
                raise ValueError(f"{name} {lo:g},{hi:g}: the maximum must be above the minimum")
        if timeout <= 0 or poll_interval <= 0 or arrive_timeout <= 0:
            raise ValueError("timeout, poll interval and arrival timeout must be > 0")
        super().__init__()
        self.url = url.rstrip("/")
        self.user, self._password = user, password
        self.mount = mount or MountCalibration()
        self.profile_token = profile
        self.timeout, self.poll_interval, self.adjust_time = timeout, poll_interval, adjust_time
        self.pan_range, self.tilt_range, self.zoom_steps = pan_range, tilt_range, zoom_steps
        self.pan_tolerance, self.zoom_tolerance = pan_tolerance, zoom_tolerance
        self.settle_polls, self.arrive_timeout = settle_polls, arrive_timeout
        self.servo_slow_deg, self.servo_slow_zoom = servo_slow_deg, servo_slow_zoom
        self.servo_min_speed, self.servo_corrections = servo_min_speed, servo_corrections
        self.limits = DriveLimits(pan_range[0], pan_range[1], tilt_range[0], tilt_range[1], *zoom_steps)
        self.capabilities = Capabilities(None, None, None, None, None, None)
        self._pan = Scale(-1.0, 1.0, *pan_range)
        self._tilt = Scale(-1.0, 1.0, *tilt_range)
        self._zoom = Scale(0.0, 1.0, *zoom_steps)
        self._velocity_max = (1.0, 1.0, 1.0)
        self._camera: ONVIFCamera | None = None
        self._ptz: Any = None
        self._last = Pose(0.0, 0.0, float(zoom_steps[0]))
        self._moving = False
        self._arrived = True
        self._servoing = False
        self._watch: asyncio.Task | None = None

    # --- talking to the camera --------------------------------------------------------------

    async def _call(self, what: str, awaitable, timeout: float | None = None):
        """Await one exchange with the camera, its failures as DriveError naming the camera."""
        limit = timeout or self.timeout
        try:
            async with asyncio.timeout(limit):
                return await awaitable
        except TimeoutError:
            raise DriveError("timeout", f"camera at {self.url} did not answer {what} within {limit:g} s") from None
        except zeep.exceptions.Fault as fault:
            raise self._fault(what, fault) from None
        except zeep.exceptions.TransportError as exc:
            if exc.status_code == 401:
                raise DriveError("auth", f"camera at {self.url} refused {what} with HTTP 401: it refused user "
                                         f"{self.user!r}, or wants HTTP Digest besides WS-Security") from None
            raise DriveError("device", f"camera at {self.url} answered {what} with HTTP {exc.status_code}: "
                                       f"{exc.message}"[:500]) from None
        except aiohttp.ClientConnectorError as exc:
            raise DriveError("unreachable", f"cannot reach camera at {self.url}: "
                                            f"{exc.os_error.strerror or exc.os_error}") from None
        except aiohttp.ClientError as exc:
            raise DriveError("unreachable", f"camera at {self.url}: {what} failed: {exc}") from None
        except zeep.exceptions.Error as exc:
            raise DriveError("device", f"camera at {self.url} answered {what} with something that is not "
                                       f"ONVIF: {exc}"[:500]) from None

    def _fault(self, what: str, fault: zeep.exceptions.Fault) -> DriveError:
        names = [getattr(q, "localname", str(q)) for q in (getattr(fault, "subcodes", None) or [])]
        if fault.code:
            names.append(str(fault.code).rpartition(":")[2])
        reason = (fault.message or "no reason given").strip()
        chain = " / ".join(n for n in names if n not in ("Sender", "Receiver"))
        if _AUTH_FAULTS.intersection(names):
            return DriveError("auth", f"camera at {self.url} refused user {self.user!r} ({what}: {reason}): wrong "
                                      "user name or password, or the camera's clock is far from this host's "
                                      "(try --adjust-time)")
        code = ("unsupported" if _UNSUPPORTED_FAULTS.intersection(names)
                else "out_of_range" if _RANGE_FAULTS.intersection(names) else "device")
        return DriveError(code, f"camera at {self.url} refused {what}: {reason}" + (f" ({chain})" if chain else ""))

    async def _soap(self, operation: str, params: dict[str, Any] | None = None):
        return await self._call(operation, getattr(self._ptz, operation)(params))

    # --- opening ----------------------------------------------------------------------------

    async def open(self) -> None:
        """Find the PTZ profile and node, read its spaces, limits and position; raises DriveError."""
        self._camera = ONVIFCamera(self.host, self.port, self.user, self._password, no_cache=True,
                                   adjust_time=self.adjust_time)
        await self._camera.create_devicemgmt_service()  # loads the WSDL: local work, not timed
        await self._call("GetServices", self._camera.update_xaddrs(), timeout=3 * self.timeout)
        missing = [name for name, ns in (("PTZ", PTZ_NAMESPACE), ("media", MEDIA_NAMESPACE))
                   if ns not in self._camera.xaddrs]
        if missing:
            offered = ", ".join(sorted(ns.split("/")[-2] for ns in self._camera.xaddrs)) or "none"
            raise DriveError("unsupported", f"camera at {self.url} has no {' and no '.join(missing)} service "
                                            f"(it offers: {offered})")
        media = await self._camera.create_media_service()
        self._ptz = await self._camera.create_ptz_service()
        profiles = await self._call("GetProfiles", media.GetProfiles())
        with_ptz = [p for p in profiles or [] if getattr(p, "PTZConfiguration", None) is not None]
        if self.profile_token is not None:
            chosen = [p for p in profiles or [] if p.token == self.profile_token]
            if not chosen or chosen[0] not in with_ptz:
                names = ", ".join(p.token for p in with_ptz) or "none"
                raise DriveError("unsupported", f"camera at {self.url} has no media profile {self.profile_token!r} "
                                                f"with a PTZ configuration (profiles with one: {names})")
        elif not with_ptz:
            raise DriveError("unsupported", f"camera at {self.url} has no media profile with a PTZ configuration")
        profile = (chosen if self.profile_token is not None else with_ptz)[0]
        self.profile_token = profile.token
        config = profile.PTZConfiguration
        for full in await self._soap("GetConfigurations") or []:
            if full.token == config.token:
                config = full
        node = next((n for n in await self._soap("GetNodes") or [] if n.token == config.NodeToken), None)
        if node is None:
            raise DriveError("unsupported", f"camera at {self.url}: the PTZ configuration {config.token!r} of "
                                            f"profile {self.profile_token!r} names node {config.NodeToken!r}, "
                                            "which GetNodes does not list")
        self._read_node(node, config)
        status = await self._status()
        log.info("ONVIF camera at %s, profile %r, node %r: moves pan/tilt %s, zoom %s; pan %s°, tilt %s°, zoom %s; "
                 "limits pan %g … %g°, tilt %g … %g°, zoom %d … %d", self.url, self.profile_token, node.token,
                 self.capabilities.mode("pt", ("absolute", "relative", "continuous")),
                 self.capabilities.mode("zoom", ("absolute", "relative", "continuous")),
                 _fmt(status.pose.pan), _fmt(status.pose.tilt), _fmt(status.pose.zoom), self.limits.pan_min,
                 self.limits.pan_max, self.limits.tilt_min, self.limits.tilt_max, self.limits.zoom_min,
                 self.limits.zoom_max)

    def _read_node(self, node: Any, config: Any) -> None:
        """Spaces, scales and limits from the node's SupportedPTZSpaces and the configuration."""
        pt_abs = _spaces(node, "AbsolutePanTiltPositionSpace")
        pt_rel = _spaces(node, "RelativePanTiltTranslationSpace")
        pt_vel = _spaces(node, "ContinuousPanTiltVelocitySpace")
        z_abs = _spaces(node, "AbsoluteZoomPositionSpace")
        z_rel = _spaces(node, "RelativeZoomTranslationSpace")
        z_vel = _spaces(node, "ContinuousZoomVelocitySpace")
        self.capabilities = Capabilities(
            pt_absolute=_first(pt_abs, PT_POSITION_DEGREES, PT_POSITION_GENERIC),
            pt_relative=_first(pt_rel, PT_TRANSLATION_DEGREES, PT_TRANSLATION_GENERIC),
            pt_continuous=_first(pt_vel, PT_VELOCITY_GENERIC),
            zoom_absolute=_first(z_abs, ZOOM_POSITION_GENERIC),
            zoom_relative=_first(z_rel, ZOOM_TRANSLATION_GENERIC),
            zoom_continuous=_first(z_vel, ZOOM_VELOCITY_GENERIC),
        )
        generic = pt_abs.get(PT_POSITION_GENERIC)
        self._pan = Scale(*_range(generic, "XRange", (-1.0, 1.0)), *self.pan_range)
        self._tilt = Scale(*_range(generic, "YRange", (-1.0, 1.0)), *self.tilt_range)
        self._zoom = Scale(*_range(z_abs.get(ZOOM_POSITION_GENERIC), "XRange", (0.0, 1.0)), *self.zoom_steps)
        velocity = pt_vel.get(PT_VELOCITY_GENERIC)
        self._velocity_max = (_range(velocity, "XRange", (-1.0, 1.0))[1], _range(velocity, "YRange", (-1.0, 1.0))[1],
                              _range(z_vel.get(ZOOM_VELOCITY_GENERIC), "XRange", (-1.0, 1.0))[1])
        degrees = pt_abs.get(PT_POSITION_DEGREES)
        pan_lim = _range(degrees, "XRange", self.pan_range) if degrees is not None else self.pan_range
        tilt_lim = _range(degrees, "YRange", self.tilt_range) if degrees is not None else self.tilt_range
        limit = getattr(getattr(config, "PanTiltLimits", None), "Range", None)
        if limit is not None and limit.URI == PT_POSITION_DEGREES:
            pan_lim, tilt_lim = _range(limit, "XRange", pan_lim), _range(limit, "YRange", tilt_lim)
        elif limit is not None and limit.URI == PT_POSITION_GENERIC:
            pan_lim = tuple(self._pan.to_drive(v) for v in _range(limit, "XRange", (self._pan.lo, self._pan.hi)))
            tilt_lim = tuple(self._tilt.to_drive(v) for v in _range(limit, "YRange", (self._tilt.lo, self._tilt.hi)))
        zoom_lim = self.zoom_steps
        zlimit = getattr(getattr(config, "ZoomLimits", None), "Range", None)
        if zlimit is not None and zlimit.URI == ZOOM_POSITION_GENERIC:
            zoom_lim = tuple(round(self._zoom.to_drive(v)) for v in _range(zlimit, "XRange", (0.0, 1.0)))
        self.limits = DriveLimits(pan_lim[0], pan_lim[1], tilt_lim[0], tilt_lim[1], zoom_lim[0], zoom_lim[1])

    async def close(self) -> None:
        await self._cancel_watch()
        if self._camera is not None:
            if self._servoing:
                with contextlib.suppress(DriveError):
                    await self._soap("Stop", {"ProfileToken": self.profile_token, "PanTilt": True, "Zoom": True})
            await self._camera.close()
            self._camera = None

    # --- state ------------------------------------------------------------------------------

    def _pose_of(self, position: Any) -> Pose:
        pan = tilt = zoom = None
        pt = getattr(position, "PanTilt", None) if position is not None else None
        if pt is not None and pt.x is not None and pt.y is not None:
            if pt.space == PT_POSITION_DEGREES:
                pan, tilt = float(pt.x), float(pt.y)
            else:
                pan, tilt = self._pan.to_drive(float(pt.x)), self._tilt.to_drive(float(pt.y))
        z = getattr(position, "Zoom", None) if position is not None else None
        if z is not None and z.x is not None:
            zoom = self._zoom.to_drive(float(z.x))
        return Pose(pan, tilt, zoom)

    async def _status(self) -> Status:
        status = await self._soap("GetStatus", {"ProfileToken": self.profile_token})
        pose = self._pose_of(getattr(status, "Position", None))
        move = getattr(status, "MoveStatus", None)
        reported = [str(v).upper() for v in (getattr(move, "PanTilt", None), getattr(move, "Zoom", None))
                    if v is not None] if move is not None else []
        moving = "MOVING" in reported if reported and "UNKNOWN" not in reported else None
        self._last = Pose(*(new if new is not None else old for new, old in zip(pose, self._last)))
        return Status(pose, moving)

    def _state(self) -> DriveState:
        m, at = self.mount, self._last
        return DriveState(driver=self.driver, kind=self.kind, x=m.x, y=m.y, z=m.z,
                          orientation_deg=m.to_heading(at.pan), pan_deg=at.pan, tilt_deg=at.tilt,
                          zoom=round(at.zoom), moving=self._moving, arrived=self._arrived, limits=self.limits)

    async def state(self) -> DriveState:
        await self._status()
        return self._state()

    # --- commands ---------------------------------------------------------------------------

    async def move_to(self, x, y, z, orientation_deg, zoom=None):
        zoom = None if zoom is None else self.limits.clamp_zoom(zoom)
        return await self.absolute(self.mount.pan_within(orientation_deg, self.limits), None, zoom)

    async def absolute(self, pan, tilt, zoom):
        self.limits.check(pan, tilt, zoom)
        if pan is None and tilt is None and zoom is None:
            return 0.0
        await self._cancel_watch()
        at = (await self._status()).pose
        await self._go(at, Pose(pan, tilt, None if zoom is None else float(zoom)), ("absolute", "relative", "continuous"))
        return None

    async def relative(self, pan, tilt, zoom):
        if pan is None and tilt is None and zoom is None:
            return 0.0
        await self._cancel_watch()
        at = (await self._status()).pose
        if (pan is not None or tilt is not None) and at.pan is None or zoom is not None and at.zoom is None:
            raise DriveError("unsupported", f"camera at {self.url} reports no position, so it cannot be moved by an "
                                            "offset; use continuous moves")
        target = Pose(None if pan is None else at.pan + pan, None if tilt is None else at.tilt + tilt,
                      None if zoom is None else at.zoom + zoom)
        self.limits.check(target.pan, target.tilt, None if target.zoom is None else round(target.zoom))
        await self._go(at, target, ("relative", "absolute", "continuous"))
        return None

    async def _go(self, at: Pose, target: Pose, order: tuple[str, ...]) -> None:
        """Send the moves that take ``at`` to ``target`` (None axes stay) and watch the arrival."""
        caps = self.capabilities
        groups = {}
        if target.pan is not None or target.tilt is not None:
            groups["pt"] = caps.mode("pt", order)
        if target.zoom is not None:
            groups["zoom"] = caps.mode("zoom", order)
        for group, mode in groups.items():
            if mode is None:
                what = "pan or tilt" if group == "pt" else "zoom"
                raise DriveError("unsupported", f"camera at {self.url} cannot {what}: its PTZ node lists no space "
                                                f"to {what} in")
        servo: set[str] = set()
        moves: dict[str, dict[str, Any]] = {"absolute": {}, "relative": {}}
        if "pt" in groups:
            pan = target.pan if target.pan is not None else at.pan
            tilt = target.tilt if target.tilt is not None else at.tilt
            mode = groups["pt"]
            if mode == "continuous":
                if at.pan is None:
                    raise DriveError("unsupported", f"camera at {self.url} reports no pan/tilt position, so it "
                                                    "cannot be steered to a goal with continuous moves")
                servo |= {axis for axis, v in (("pan", target.pan), ("tilt", target.tilt)) if v is not None}
            elif mode == "absolute":
                if pan is None or tilt is None:
                    raise DriveError("unsupported", f"camera at {self.url} reports no pan/tilt position; give both "
                                                    "pan and tilt")
                degrees = caps.pt_absolute == PT_POSITION_DEGREES
                moves["absolute"]["PanTilt"] = {
                    "x": pan if degrees else self._pan.to_device(pan),
                    "y": tilt if degrees else self._tilt.to_device(tilt), "space": caps.pt_absolute}
            else:
                if at.pan is None or at.tilt is None:
                    raise DriveError("unsupported", f"camera at {self.url} reports no pan/tilt position to move "
                                                    "from by RelativeMove")
                degrees = caps.pt_relative == PT_TRANSLATION_DEGREES
                dpan, dtilt = pan - at.pan, tilt - at.tilt
                moves["relative"]["PanTilt"] = {
                    "x": dpan if degrees else self._pan.delta_to_device(dpan),
                    "y": dtilt if degrees else self._tilt.delta_to_device(dtilt), "space": caps.pt_relative}
        if "zoom" in groups:
            mode = groups["zoom"]
            if mode == "continuous":
                if at.zoom is None:
                    raise DriveError("unsupported", f"camera at {self.url} reports no zoom position, so it cannot "
                                                    "be steered to a goal with continuous moves")
                servo.add("zoom")
            elif mode == "absolute":
                moves["absolute"]["Zoom"] = {"x": self._zoom.to_device(target.zoom), "space": caps.zoom_absolute}
            else:
                if at.zoom is None:
                    raise DriveError("unsupported", f"camera at {self.url} reports no zoom position to move from "
                                                    "by RelativeMove")
                moves["relative"]["Zoom"] = {"x": self._zoom.delta_to_device(target.zoom - at.zoom),
                                             "space": caps.zoom_relative}
        if moves["absolute"]:
            await self._soap("AbsoluteMove", {"ProfileToken": self.profile_token, "Position": moves["absolute"]})
        if moves["relative"]:
            await self._soap("RelativeMove", {"ProfileToken": self.profile_token, "Translation": moves["relative"]})
        self._start_watch(target, servo)

    async def continuous(self, pan_speed, tilt_speed, zoom_speed):
        caps = self.capabilities
        if (pan_speed or tilt_speed) and caps.pt_continuous is None or zoom_speed and caps.zoom_continuous is None:
            raise DriveError("unsupported", f"camera at {self.url} has no continuous "
                                            f"{'pan/tilt' if pan_speed or tilt_speed else 'zoom'} velocity space")
        await self._cancel_watch()
        moving = bool(pan_speed or tilt_speed or zoom_speed)
        if moving:
            await self._velocity({"pan": pan_speed / 100.0, "tilt": tilt_speed / 100.0, "zoom": zoom_speed / 100.0})
        else:
            await self._soap("Stop", {"ProfileToken": self.profile_token, "PanTilt": True, "Zoom": True})
        self._moving, self._arrived = moving, False
        await self._status()
        self.emit("moving" if moving else "stopped", self._state())
        return None

    async def _velocity(self, fractions: dict[str, float]) -> None:
        """ContinuousMove at fractions (−1 … 1) of the top speed; a missing group is left as it is."""
        velocity: dict[str, Any] = {}
        vx, vy, vz = self._velocity_max
        if ("pan" in fractions or "tilt" in fractions) and self.capabilities.pt_continuous is not None:
            velocity["PanTilt"] = {"x": fractions.get("pan", 0.0) * vx, "y": fractions.get("tilt", 0.0) * vy,
                                   "space": self.capabilities.pt_continuous}
        if "zoom" in fractions and self.capabilities.zoom_continuous is not None:
            velocity["Zoom"] = {"x": fractions["zoom"] * vz, "space": self.capabilities.zoom_continuous}
        await self._soap("ContinuousMove", {"ProfileToken": self.profile_token, "Velocity": velocity})

    async def stop(self):
        await self._cancel_watch()
        await self._soap("Stop", {"ProfileToken": self.profile_token, "PanTilt": True, "Zoom": True})
        self._moving = self._servoing = False
        await self._status()
        self.emit("stopped", self._state())
        return 0.0

    # --- presets ----------------------------------------------------------------------------

    async def presets(self) -> list[Preset]:
        out = []
        for p in await self._soap("GetPresets", {"ProfileToken": self.profile_token}) or []:
            pose = self._pose_of(getattr(p, "PTZPosition", None))
            out.append(Preset(token=str(p.token), name=str(p.Name or ""), pan_deg=pose.pan, tilt_deg=pose.tilt,
                              zoom=None if pose.zoom is None else round(pose.zoom)))
        return out

    async def goto_preset(self, token: str) -> float | None:
        presets = await self.presets()
        preset = next((p for p in presets if p.token == token), None)
        if preset is None:
            listed = ", ".join(f"{p.token} ({p.name})" if p.name else p.token for p in presets) or "none"
            raise DriveError("out_of_range", f"camera at {self.url} has no preset {token!r} (its presets: {listed})")
        await self._cancel_watch()
        await self._soap("GotoPreset", {"ProfileToken": self.profile_token, "PresetToken": token})
        self._start_watch(Pose(preset.pan_deg, preset.tilt_deg, None if preset.zoom is None else float(preset.zoom)),
                          set())
        return None

    async def set_preset(self, name: str, token: str | None = None) -> str:
        params = {"ProfileToken": self.profile_token, "PresetName": name}
        if token is not None:
            params["PresetToken"] = token
        return str(await self._soap("SetPreset", params))

    # --- arrival and the continuous-move servo ----------------------------------------------

    def _start_watch(self, target: Pose, servo: set[str]) -> None:
        self._moving, self._arrived = True, False
        self._watch = asyncio.create_task(self._watch_arrival(target, servo))

    async def _cancel_watch(self) -> None:
        if self._watch is not None and not self._watch.done():
            self._watch.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._watch
        self._watch = None

    def _tolerance(self, axis: str, settled: bool = False) -> float:
        return (self.zoom_tolerance if axis == "zoom" else self.pan_tolerance) / (10.0 if settled else 1.0)

    def _off(self, target: Pose, at: Pose, settled: bool = False) -> list[str]:
        """The axes of ``target`` that ``at`` is not within tolerance of."""
        return [axis for axis, goal, now in zip(Pose._fields, target, at)
                if goal is not None and (now is None or abs(now - goal) > self._tolerance(axis, settled))]

    async def _watch_arrival(self, target: Pose, servo: set[str]) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.arrive_timeout
        last, still, corrections = None, 0, 0
        gain = {axis: 1.0 for axis in Pose._fields}
        sign: dict[str, float] = {}
        sent: dict[str, float] = {}
        try:
            status = await self._status()
            self.emit("moving", self._state())
            while True:
                at = status.pose
                if servo:
                    servo = await self._servo(target, at, servo, gain, sign, sent)
                elif target == Pose(None, None, None):  # a preset that does not say where: wait for rest
                    if last is not None and at == last and status.moving is not True:
                        self._moving, self._arrived = False, True
                        self.emit("arrived", self._state())
                        return
                elif not self._off(target, at) and (at == last or not self._off(target, at, settled=True)):
                    self._moving, self._arrived = False, True
                    self.emit("arrived", self._state())
                    return
                still = still + 1 if last is not None and at == last and status.moving is not True else 0
                if not servo and still and self._off(target, at) and corrections < self.servo_corrections and (
                        self._servoing_axes(target)):
                    corrections += 1
                    servo = set(self._off(target, at)) & self._servoing_axes(target)
                    still = 0
                last = at
                if still >= self.settle_polls or loop.time() > deadline:
                    if self._servoing:
                        await self._stop_servo(sent)
                    log.warning("ONVIF camera at %s came to rest at pan %s° tilt %s° zoom %s, short of the goal",
                                self.url, _fmt(at.pan), _fmt(at.tilt), _fmt(at.zoom))
                    self._moving = False
                    self.emit("stopped", self._state())
                    return
                await asyncio.sleep(self.poll_interval)
                status = await self._status()
        except DriveError as exc:
            self._moving = False
            log.warning("lost track of the ONVIF camera's motion: %s", exc.message)

    async def _stop_servo(self, sent: dict[str, float]) -> None:
        """Stop the groups the servo moved (not a zoom an AbsoluteMove is driving meanwhile)."""
        await self._soap("Stop", {"ProfileToken": self.profile_token, "PanTilt": bool({"pan", "tilt"} & set(sent)),
                                  "Zoom": "zoom" in sent})
        self._servoing = False
        sent.clear()

    def _servoing_axes(self, target: Pose) -> set[str]:
        """The axes of ``target`` that only continuous moves can reach on this node."""
        caps = self.capabilities
        out = set()
        if caps.pt_absolute is None and caps.pt_relative is None:
            out |= {a for a, v in (("pan", target.pan), ("tilt", target.tilt)) if v is not None}
        if caps.zoom_absolute is None and caps.zoom_relative is None and target.zoom is not None:
            out.add("zoom")
        return out

    async def _servo(self, target: Pose, at: Pose, axes: set[str], gain: dict[str, float],
                     sign: dict[str, float], sent: dict[str, float]) -> set[str]:
        """One step of the continuous-move servo; returns the axes still being steered."""
        fractions = {}
        for axis in list(axes):
            error = getattr(target, axis) - getattr(at, axis)
            if abs(error) <= self._tolerance(axis):
                axes.discard(axis)
                fractions[axis] = 0.0
                continue
            direction = math.copysign(1.0, error)
            if sign.get(axis, direction) != direction:
                gain[axis] /= 2.0  # overshot: approach slower
            sign[axis] = direction
            slow = self.servo_slow_zoom if axis == "zoom" else self.servo_slow_deg
            speed = min(1.0, max(self.servo_min_speed, abs(error) / slow) * gain[axis])
            fractions[axis] = direction * speed
        if not axes:
            await self._stop_servo(sent)
            return axes
        changed = {a for a, v in fractions.items() if sent.get(a) != v}
        send = {a: fractions.get(a, sent.get(a, 0.0)) for a in ("pan", "tilt") if changed & {"pan", "tilt"}}
        if "zoom" in changed:
            send["zoom"] = fractions["zoom"]
        if send:
            await self._velocity(send)
            sent.update(send)
            self._servoing = True
        return axes


def _fmt(value: float | None) -> str:
    return "?" if value is None else f"{value:.2f}"
