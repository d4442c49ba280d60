"""The position drive behind an actuator server (thesis §4.2.2: the Actuators component).

A :class:`Drive` is what :class:`~acn_mw.layer0_sensing.actuator_server.ActuatorServer`
serves over the actuator socket protocol. Three exist: the Axis VAPIX bridge
(:class:`~acn_mw.layer0_sensing.axis.AxisDrive`), the ONVIF PTZ bridge
(:class:`~acn_mw.layer0_sensing.onvif.OnvifDrive`) and the simulated plant's camera
(:class:`~acn_mw.layer0_sensing.sim_drive.SimulatedDrive`). Its methods take and return SI
units and degrees (m, °, device zoom steps, speed in percent); the server converts to the
wire's mm and centidegrees.

A drive pushes state events (``moving``, ``arrived``, ``stopped``) to the listener set with
:meth:`Drive.set_listener`; the server forwards them to every connected client.
"""

from __future__ import annotations

import abc
import urllib.parse
import logging
from collections.abc import Callable
from dataclasses import dataclass

from acn_mw.layer0_sensing.motion import wrap_deg

log = logging.getLogger(__name__)


class DriveError(Exception):
    """A command the drive refused or could not carry out.

    ``code`` is one of the protocol's error codes (``unsupported``, ``out_of_range``,
    ``device``, ``auth``, ``timeout``, ``unreachable``); the text names the bad value.
    """

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class DriveLimits:
    """What the drive can reach: pan and tilt in degrees, zoom in device steps."""

    pan_min: float = -180.0
    pan_max: float = 180.0
    tilt_min: float = -90.0
    tilt_max: float = 90.0
    zoom_min: int = 1
    zoom_max: int = 9999

    def check(self, pan: float | None, tilt: float | None, zoom: int | None) -> None:
        """Refuse a goal outside the limits (``out_of_range``, naming the value); None is no goal."""
        if pan is not None and not self.pan_min <= pan <= self.pan_max:
            raise DriveError("out_of_range", f"pan {pan:g}° outside the camera's {self.pan_min:g} … {self.pan_max:g}°")
        if tilt is not None and not self.tilt_min <= tilt <= self.tilt_max:
            raise DriveError("out_of_range",
                             f"tilt {tilt:g}° outside the camera's {self.tilt_min:g} … {self.tilt_max:g}°")
        if zoom is not None and not self.zoom_min <= zoom <= self.zoom_max:
            raise DriveError("out_of_range", f"zoom {zoom} outside the camera's {self.zoom_min} … {self.zoom_max}")

    def clamp_zoom(self, zoom: int) -> int:
        """The nearest zoom the head has (a planned zoom beyond its optics is its end stop)."""
        return int(min(max(zoom, self.zoom_min), self.zoom_max))


@dataclass(frozen=True)
class MountCalibration:
    """Where a PTZ camera is in the world and how its pan relates to the world heading α.

    ``pan_zero_heading_deg`` is the world heading the camera looks along at pan 0;
    ``pan_sign`` is −1 for an upright mount (pan grows to the right, i.e. clockwise seen from
    above, as Axis and ONVIF's generic spaces have it) or +1 for a ceiling mount. A PTZ head
    cannot translate, so (x, y, z) is fixed.
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    pan_zero_heading_deg: float = 0.0
    pan_sign: int = -1

    def __post_init__(self) -> None:
        if self.pan_sign not in (-1, 1):
            raise ValueError(f"pan_sign {self.pan_sign} is not -1 or +1")

    def to_pan(self, heading_deg: float) -> float:
        """World heading α (°) → camera pan (°, in [−180, 180))."""
        return float(wrap_deg(self.pan_sign * (heading_deg - self.pan_zero_heading_deg)))

    def to_heading(self, pan_deg: float) -> float:
        """Camera pan (°) → world heading α (°, in [−180, 180))."""
        return float(wrap_deg(self.pan_zero_heading_deg + self.pan_sign * pan_deg))

    def pan_within(self, heading_deg: float, limits: DriveLimits) -> float:
        """The pan that faces world heading α, refused (``out_of_range``) beyond the head's limits:
        a PTZ head's ``move_to`` (it cannot translate)."""
        pan = self.to_pan(heading_deg)
        try:
            limits.check(pan, None, None)
        except DriveError:
            raise DriveError("out_of_range", f"orientation {heading_deg:g}° maps to pan {pan:g}°, outside the "
                                             f"camera's {limits.pan_min:g} … {limits.pan_max:g}°") from None
        return pan


def split_camera_url(url: str) -> urllib.parse.SplitResult:
    """An IP camera's ``http[s]://HOST[:PORT]…`` URL, checked: the user and password are given
    apart (``--user``, ``--password-file``), never in the URL; ``ValueError`` names the problem."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(f"--url {url!r}: expected http://HOST[:PORT] or https://HOST[:PORT]")
    if parts.username or parts.password:
        raise ValueError(f"--url {url!r}: give the user with --user and the password with --password-file, "
                         "not in the URL")
    try:
        parts.port
    except ValueError:
        raise ValueError(f"--url {url!r}: bad port") from None
    return parts


@dataclass(frozen=True)
class Preset:
    """A stored camera position: the device's token, its name, and where it points (None: unknown)."""

    token: str
    name: str
    pan_deg: float | None = None
    tilt_deg: float | None = None
    zoom: int | None = None


@dataclass(frozen=True)
class DriveState:
    """A snapshot of the drive: pose (m, °), head (°, zoom steps), motion flags, limits.

    ``orientation_deg`` is the node's orientation α in the world (counter-clockwise from +x,
    the convention of :mod:`acn_mw.layer2_positioning.geometry`); ``pan_deg`` is the head's
    own pan, equal to α for the simulated plant and mapped by the mount calibration for Axis.
    ``moving`` is true while any axis moves; ``arrived`` is true once the last goal was
    reached and stays true until the next command. ``vx``, ``vy`` is the node's velocity in
    the plane, m/s (0 for a head that does not translate).
    """

    driver: str
    kind: str
    x: float
    y: float
    z: float
    orientation_deg: float
    pan_deg: float
    tilt_deg: float
    zoom: int
    moving: bool
    arrived: bool
    limits: DriveLimits
    vx: float = 0.0
    vy: float = 0.0


Listener = Callable[[str, DriveState], None]


class Drive(abc.ABC):
    """A position drive. Every command returns the expected seconds to the goal, or None.

    Implementations raise :class:`DriveError` for a refused command; anything else they
    raise is a bug, reported by the server as an ``internal`` error.
    """

    driver: str = ""
    kind: str = "ptz"

    def __init__(self) -> None:
        self._listener: Listener | None = None

    def set_listener(self, listener: Listener | None) -> None:
        """Receive ``(event, state)`` for every pushed event; None to stop."""
        self._listener = listener

    def emit(self, event: str, state: DriveState) -> None:
        if self._listener is not None:
            self._listener(event, state)

    async def open(self) -> None:
        """Reach the device (check credentials, read limits); raises DriveError."""

    async def close(self) -> None:
        """Release the device; the drive is not used afterwards."""

    @abc.abstractmethod
    async def move_to(self, x: float, y: float, z: float, orientation_deg: float,
                      zoom: int | None = None) -> float | None:
        """Go to (x, y, z) m facing α = ``orientation_deg``; a PTZ head ignores the position.
        ``zoom`` (steps): also zoom there, as near as the head's limits allow; None leaves it."""

    @abc.abstractmethod
    async def absolute(self, pan: float | None, tilt: float | None, zoom: int | None) -> float | None:
        """Absolute pan/tilt (°) and zoom (steps); None leaves an axis as it is."""

    @abc.abstractmethod
    async def relative(self, pan: float | None, tilt: float | None, zoom: int | None) -> float | None:
        """Pan/tilt by an offset (°) and zoom by steps; None leaves an axis as it is."""

    @abc.abstractmethod
    async def continuous(self, pan_speed: int, tilt_speed: int, zoom_speed: int) -> None:
        """Move at speeds in percent of the maximum (−100 … 100) until stopped; 0 stops an axis."""

    @abc.abstractmethod
    async def stop(self) -> float | None:
        """Stop every motion; returns the seconds until at rest."""

    @abc.abstractmethod
    async def state(self) -> DriveState:
        """The current state (a query of the device for Axis)."""

    async def presets(self) -> list[Preset]:
        """The camera's stored presets; a drive without presets refuses (``unsupported``)."""
        raise DriveError("unsupported", f"the {self.driver} drive has no presets")

    async def goto_preset(self, token: str) -> float | None:
        """Go to the preset ``token``; ``arrived`` / ``stopped`` follow as for a move."""
        raise DriveError("unsupported", f"the {self.driver} drive has no presets")

    async def set_preset(self, name: str, token: str | None = None) -> str:
        """Store the current position as preset ``name`` (overwriting ``token`` if given); its token."""
        raise DriveError("unsupported", f"the {self.driver} drive has no presets")
