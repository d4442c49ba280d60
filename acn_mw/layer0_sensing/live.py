"""A recorded view played as if live: frame i exposed at host time start + i/fps (DESIGN.md §6).

Replaying the videos of several cameras of one scene on several nodes — a test, or a user
trying ACFSync on recordings — needs each node to see frame i at the same true instant,
whatever its local clock says: :class:`LivePlayback` exposes frame i of a file at host-clock
time ``start + i/fps`` and stamps it with the clock it is given (the node's local clock, with
its offset and drift) as read at that instant — like a live camera's capture time stamp, so a
reader that is a little late (a busy host) still gets the exposure's time. The start is shared
by the nodes through the config (:func:`start_instant`: ``[frames] start_at``, or the next
whole multiple of ``start_align_s``). Frames whose exposure is more than ``late_limit_s``
past are skipped, as a live camera's would be gone (a node joining late starts with the frame
being exposed); :attr:`LivePlayback.skipped` counts them.

:class:`HostClock` is the host's clock in seconds since midnight UTC, anchored like
:class:`~acn_mw.layer0_sensing.clock.LocalClock` (monotonic clock, wall clock read once), so
processes on one host agree on it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from acn_mw.layer0_sensing.clock import SECONDS_PER_DAY
from acn_mw.layer0_sensing.frames import Clock, Frame, FrameSource, sleep
from acn_mw.layer0_sensing.video import VideoError, VideoReader


class HostClock:
    """``now()``: the host's clock, seconds since midnight UTC (it passes 86,400 after midnight)."""

    def __init__(self, monotonic: Callable[[], float] = time.monotonic, wall: Callable[[], float] = time.time):
        self._monotonic = monotonic
        self._base = wall() % SECONDS_PER_DAY - monotonic()

    def now(self) -> float:
        return self._base + self._monotonic()


def start_instant(host_now: float, start_at: float | None, align_s: float) -> float:
    """Host-clock time of frame 0: ``start_at`` (seconds since midnight; its occurrence nearest
    ``host_now``, within ±12 h), else the next whole multiple of ``align_s``, else ``host_now``."""
    if start_at is not None:
        return host_now + (start_at - host_now + SECONDS_PER_DAY / 2) % SECONDS_PER_DAY - SECONDS_PER_DAY / 2
    if align_s > 0:
        return math.ceil(host_now / align_s) * align_s
    return host_now


class LivePlayback(FrameSource):
    """A video file whose frame i is exposed at host time ``start_s + i/fps`` and stamped by ``clock``.

    ``wait(seconds)`` sleeps and returns True to abort (e.g. ``threading.Event.wait``: the
    node stops). ``loop`` plays the file again at its end, the timeline going on (frame i is
    file frame i mod n); without it :meth:`read` returns None after the last frame.
    """

    SEEK_BEYOND = 50
    """Skip this many frames or fewer by decoding them (a seek may cost more in some containers)."""

    def __init__(self, path: str, clock: Clock, start_s: float, fps: float, host: HostClock | None = None, *,
                 loop: bool = False, wait: Callable[[float], bool] = sleep, late_limit_s: float = 1.0):
        if fps <= 0:
            raise VideoError(f"frame rate {fps} is not positive")
        self._video = VideoReader(path)
        self.path, self.clock, self.start_s, self.fps = path, clock, start_s, fps
        self.host = host or HostClock()
        self.loop, self._wait, self.late_limit_s = loop, wait, late_limit_s
        self.count: int | None = self._video.frame_count
        self.skipped = 0
        self._next = 0
        self._position = 0

    def exposure(self, index: int) -> float:
        """Host-clock time at which frame ``index`` of the timeline is exposed."""
        return self.start_s + index / self.fps

    def read(self) -> Frame | None:
        index = self._next
        behind = self.host.now() - self.exposure(index)
        if behind > self.late_limit_s:  # those exposures are long past: go to the one under way
            late = math.floor(behind * self.fps)
            index += late
            self.skipped += late
        image = self._image(index)
        if image is None:
            return None
        delay = self.exposure(index) - self.host.now()
        if delay > 0 and self._wait(delay):
            return None
        self._next = index + 1
        age = max(0.0, self.host.now() - self.exposure(index))
        return Frame(index, self.clock.now() - age, image)

    def _image(self, index: int):
        if self.loop and self.count:
            index %= self.count
        elif self.count is not None and index >= self.count:
            return None
        if self._position < index <= self._position + self.SEEK_BEYOND:
            self._video.skip(index - self._position)
        elif index != self._position:
            self._video.seek(index)
        image = self._video.read()
        if image is None and self.loop and index > 0:  # the container did not say how many frames it has
            self.count = index
            self._video.seek(0)
            index = 0
            image = self._video.read()
        if image is None:
            return None
        self._position = index + 1
        return image

    def close(self) -> None:
        self._video.close()
