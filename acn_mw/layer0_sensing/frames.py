"""Frame sources of Layer 0's Sensors component: OpenCV capture and a synthetic camera (§4.2.2).

"For the Sensors component, an extensive software library for computer vision (OpenCV) is
used for image acquisition." A source yields :class:`Frame` (index from 0, capture time on
the node's local clock, an ndarray): :class:`VideoSource` reads a video file, an RTSP/HTTP
URL or a capture device index through the layer's one video reader
(:class:`~acn_mw.layer0_sensing.video.VideoReader`); :class:`SyntheticSource` renders
frames (a disc circling over a gradient, with the frame index written on it) for tests,
benchmarks and nodes without a camera. :func:`open_source` builds one from the node config's
``[frames]`` section.

Capture time is read from the clock right after OpenCV hands over the frame — the node's
local clock (:class:`~acn_mw.layer0_sensing.clock.LocalClock`, DESIGN.md §6), so ACFSync
compares frames of different nodes on their own clocks. A file is read as fast as asked
unless ``realtime`` paces it at its frame rate; a live stream is paced by the camera. A live
stream or device that stops delivering (the camera rebooted, the network dropped) is
reopened with backoff when ``reconnect_max_s`` is set — the node's frames resume by
themselves; the frame index goes on counting.
"""

from __future__ import annotations

import abc
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from acn_mw.layer0_sensing.video import VideoError, VideoReader, source_kind

log = logging.getLogger(__name__)


def sleep(seconds: float) -> bool:
    """The default abortable wait: sleeps, never aborts (returns False)."""
    time.sleep(seconds)
    return False


class Clock(Protocol):
    def now(self) -> float: ...


@dataclass(frozen=True)
class Frame:
    """One captured frame: its index, the local-clock capture time (s) and the pixels."""

    index: int
    capture_time: float
    image: np.ndarray


class FrameSource(abc.ABC):
    """An iterator of frames; ``read()`` returns None at the end. Close it (or use ``with``)."""

    fps: float

    @abc.abstractmethod
    def read(self) -> Frame | None:
        """The next frame, or None when the source is exhausted."""

    def close(self) -> None:
        """Release the source."""

    def __iter__(self) -> Iterator[Frame]:
        while (frame := self.read()) is not None:
            yield frame

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Pacer:
    """Sleeps so that frame k is handed out no earlier than start + k / fps (wall time)."""

    def __init__(self, fps: float):
        self.period = 1.0 / fps
        self.start: float | None = None

    def wait(self, index: int) -> None:
        now = time.monotonic()
        if self.start is None:
            self.start = now
        delay = self.start + index * self.period - now
        if delay > 0:
            time.sleep(delay)


class VideoSource(FrameSource):
    """A video file, an RTSP/HTTP(S) URL or a device index, through the layer's video reader.

    ``uri``: a path, a URL, or an int / decimal string for a device. ``fps`` overrides the
    rate the container reports (used for pacing; 25 fps if neither is known). ``realtime``
    paces a file at that rate; ``loop`` restarts a file at its end. ``max_frames`` stops
    after that many frames. ``reconnect_max_s`` (a URL or device): when the stream stops,
    reopen it after 1 s, 2 s, … up to that many seconds between tries, until it delivers again
    or ``wait(seconds)`` returns True (the owner stops: ``threading.Event.wait``); 0 ends the
    frames at the first failure. :attr:`reconnects` counts the streams reopened.
    """

    def __init__(self, uri: str | int, clock: Clock, *, fps: float | None = None, realtime: bool = False,
                 loop: bool = False, max_frames: int | None = None, reconnect_max_s: float = 0.0,
                 wait: Callable[[float], bool] = sleep):
        self.clock = clock
        self.uri = uri
        self.kind = source_kind(uri)
        self.is_file = self.kind == "file"
        self._video = VideoReader(uri)
        self.fps = fps or self._video.fps or 25.0
        self.loop = loop and self.is_file
        self.max_frames = max_frames
        self._pacer = _Pacer(self.fps) if realtime and self.is_file else None
        self._index = 0
        self.reconnect_max_s = 0.0 if self.is_file else reconnect_max_s
        self._wait = wait
        self.reconnects = 0

    def read(self) -> Frame | None:
        if self.max_frames is not None and self._index >= self.max_frames:
            return None
        if self._pacer is not None:
            self._pacer.wait(self._index)
        image = self._video.read()
        if image is None and self.loop and self._index > 0:
            self._video.seek(0)
            image = self._video.read()
        while image is None and self.reconnect_max_s > 0:
            if not self._reopen():
                return None
            image = self._video.read()
        if image is None:
            return None
        frame = Frame(self._index, self.clock.now(), image)
        self._index += 1
        return frame

    def _reopen(self) -> bool:
        """The stream stopped: reopen it with backoff; False if the owner stopped meanwhile."""
        self._video.close()
        log.warning("frames from %s stopped after frame %d: reopening", self.uri, self._index - 1)
        backoff, waited = 1.0, 0.0
        while True:
            if self._wait(backoff):
                return False
            waited += backoff
            try:
                self._video = VideoReader(self.uri)
            except VideoError as exc:
                backoff = min(2 * backoff, self.reconnect_max_s)
                log.warning("%s; next try in %.0f s", exc, backoff)
                continue
            self.reconnects += 1
            log.info("frames from %s again after %.0f s", self.uri, waited)
            return True

    def close(self) -> None:
        self._video.close()


class SyntheticSource(FrameSource):
    """Rendered frames of ``width``×``height`` BGR at ``fps``, paced in real time unless told not.

    Frame k is a function of k only (deterministic), so a receiver can check what it got
    with :meth:`render`.
    """

    def __init__(self, clock: Clock, *, width: int = 704, height: int = 576, fps: float = 25.0,
                 count: int | None = None, realtime: bool = True):
        if width < 16 or height < 16 or fps <= 0:
            raise VideoError(f"synthetic source {width}×{height} at {fps} fps: need ≥ 16×16 and fps > 0")
        self.clock, self.width, self.height, self.fps, self.count = clock, width, height, fps, count
        self._pacer = _Pacer(fps) if realtime else None
        self._index = 0
        ramp = np.linspace(40, 200, width, dtype=np.float32)
        self._background = np.repeat(np.repeat(ramp[None, :, None], height, axis=0), 3, axis=2).astype(np.uint8)

    def render(self, index: int) -> np.ndarray:
        image = self._background.copy()
        angle = 2 * math.pi * index / (4 * self.fps)
        r = min(self.width, self.height) // 3
        center = (int(self.width / 2 + r * math.cos(angle)), int(self.height / 2 + r * math.sin(angle)))
        cv2.circle(image, center, max(r // 4, 2), (255, 255, 255), -1, cv2.LINE_AA)
        cv2.putText(image, str(index), (8, self.height - 8), cv2.FONT_HERSHEY_SIMPLEX,
                    max(self.height / 300, 0.4), (0, 0, 255), 2, cv2.LINE_AA)
        return image

    def read(self) -> Frame | None:
        if self.count is not None and self._index >= self.count:
            return None
        if self._pacer is not None:
            self._pacer.wait(self._index)
        image = self.render(self._index)
        frame = Frame(self._index, self.clock.now(), image)
        self._index += 1
        return frame


def open_source(kind: str, uri: str, clock: Clock, fps: float = 25.0, *, reconnect_max_s: float = 0.0,
                wait: Callable[[float], bool] = sleep) -> FrameSource:
    """A source from the node config's ``[frames]`` (source = synthetic | file | url | device).

    A file plays at its own frame rate, in real time, looping; ``fps`` sets the synthetic
    source's rate and the pacing rate of a stream whose container reports none; a stream or
    device is reopened as :class:`VideoSource` says.
    """
    if kind == "synthetic":
        return SyntheticSource(clock, fps=fps)
    if kind == "file":
        return VideoSource(uri, clock, realtime=True, loop=True)
    if kind == "url":
        if "://" not in uri:
            raise VideoError(f"frames.uri {uri!r} is not a URL (rtsp://…, http://…)")
        return VideoSource(uri, clock, fps=fps, reconnect_max_s=reconnect_max_s, wait=wait)
    if kind == "device":
        if not uri.isdigit():
            raise VideoError(f"frames.uri {uri!r} is not a device index")
        return VideoSource(int(uri), clock, fps=fps, reconnect_max_s=reconnect_max_s, wait=wait)
    raise VideoError(f"frames.source {kind!r} is not synthetic, file, url or device")
