"""Still images from a network camera, for the observation step (thesis §4.2.2 Sensors; DESIGN.md §12).

A camera whose frames are not on the frame bus — an Axis or ONVIF PTZ camera driven by
``acn actuator`` — gives the node one image per capture: a JPEG snapshot over HTTP with the
camera's viewer account. :class:`AxisSnapshots` asks VAPIX's ``/axis-cgi/jpg/image.cgi``
through the same client as the PTZ commands (:class:`~acn_mw.layer0_sensing.vapix.VapixClient`:
Digest, retries, errors naming the camera). A failure is a :class:`SnapshotError` with the
protocol's error codes (``auth``, ``device``, ``timeout``, ``unreachable``); the node counts
it, logs it, and the capture fails — the camera is not taken down. The VAPIX client (and
aiohttp) is imported only when an :class:`AxisSnapshots` is made: a node taking its images
from the frame bus starts without it.
"""

from __future__ import annotations

import abc

import cv2
import numpy as np

from acn_mw.layer0_sensing.drive import DriveError


class SnapshotError(DriveError):
    """A snapshot that could not be had; ``code`` as the actuator protocol's, the text names the camera."""


def read_password(path: str) -> str:
    """The first line of ``path``; SnapshotError naming the file when it cannot be had."""
    try:
        with open(path, encoding="utf-8") as f:
            password = f.readline().rstrip("\r\n")
    except OSError as exc:
        raise SnapshotError("auth", f"password file {path}: cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise SnapshotError("auth", f"password file {path}: not UTF-8 text") from None
    if not password:
        raise SnapshotError("auth", f"password file {path}: the first line is empty")
    return password


def decode_jpeg(data: bytes, where: str) -> np.ndarray:
    """A JPEG's BGR pixels; SnapshotError (``device``) when it does not decode."""
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise SnapshotError("device", f"{where}: the snapshot ({len(data)} bytes) is not a JPEG OpenCV can decode")
    return image


class Snapshots(abc.ABC):
    """One camera's snapshots; ``fetch()`` returns JPEG bytes or raises SnapshotError."""

    url: str

    @abc.abstractmethod
    async def fetch(self) -> bytes: ...

    async def close(self) -> None:
        """Release the HTTP session."""


class AxisSnapshots(Snapshots):
    """VAPIX ``image.cgi``; ``resolution`` ``WxH`` or None for the camera's own."""

    def __init__(self, url: str, user: str, password: str, *, resolution: str | None = None, timeout: float = 2.0,
                 retries: int = 0):
        from acn_mw.layer0_sensing.vapix import VapixClient  # here: aiohttp costs ~0.5 s CPU at start

        self.client = VapixClient(url, user, password, timeout=timeout, retries=retries)
        self.url = self.client.url
        self.resolution = resolution

    async def fetch(self) -> bytes:
        try:
            return await self.client.snapshot(self.resolution)
        except DriveError as exc:
            raise SnapshotError(exc.code, exc.message) from None

    async def close(self) -> None:
        await self.client.close()
