"""The one video reader of Layer 0 (thesis §4.2.2: "OpenCV is used for image acquisition").

Every part of the project that reads video — a node's frame source, a recorded view played
as live, the perceiver, ``acn sync offset`` and ``acn sync beacon-decode``, the sample video —
opens it here, so a source is named the same way everywhere and fails the same way:

- ``uri`` is a file path, an RTSP/HTTP(S) URL (``://`` in it, read through FFmpeg), or a
  capture device index (an int, or a string of digits);
- a file that does not exist, or a source OpenCV cannot open, raises :class:`VideoError`
  whose text names the source and what it is;
- :attr:`VideoReader.fps` is the container's frame rate when it reports a sane one
  (0 < fps < 1000), else ``None``; :attr:`frame_count` likewise (None when unknown).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator

import cv2
import numpy as np


class VideoError(Exception):
    """A video source that cannot be opened or read; the text names it."""


def source_kind(uri: str | int) -> str:
    """``"device"``, ``"url"`` or ``"file"``."""
    if isinstance(uri, int) or (isinstance(uri, str) and uri.isdigit()):
        return "device"
    return "url" if "://" in uri else "file"


_WHAT = {"device": "capture device", "url": "stream", "file": "video file"}


class VideoReader:
    """Frames of one video source as BGR ndarrays; :meth:`read` returns None at the end."""

    def __init__(self, uri: str | int):
        self.uri = uri
        self.kind = source_kind(uri)
        if self.kind == "file" and not os.path.isfile(uri):
            raise VideoError(f"video file {uri!r} does not exist")
        if self.kind == "device":
            self._cap = cv2.VideoCapture(int(uri))
        elif self.kind == "url":
            self._cap = cv2.VideoCapture(uri, cv2.CAP_FFMPEG)
        else:
            self._cap = cv2.VideoCapture(uri)
        if not self._cap.isOpened():
            self._cap.release()
            raise VideoError(f"OpenCV cannot open {_WHAT[self.kind]} {uri!r} (unknown format, damaged, or absent)")
        reported = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps: float | None = float(reported) if reported and math.isfinite(reported) and 0 < reported < 1000 \
            else None
        count = self._cap.get(cv2.CAP_PROP_FRAME_COUNT)
        self.frame_count: int | None = int(count) if count and math.isfinite(count) and count > 0 else None

    @property
    def what(self) -> str:
        """``video file 'a.mp4'``, ``stream 'rtsp://…'`` or ``capture device 0``."""
        return f"{_WHAT[self.kind]} {self.uri!r}"

    def read(self) -> np.ndarray | None:
        ok, image = self._cap.read()
        return image if ok else None

    def skip(self, frames: int) -> None:
        """Decode and drop ``frames`` frames (cheaper than a seek for a few, in most containers)."""
        for _ in range(frames):
            self._cap.grab()

    def seek(self, index: int) -> None:
        """Go to frame ``index`` of a file (the next :meth:`read` returns it)."""
        self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)

    def close(self) -> None:
        self._cap.release()

    def __iter__(self) -> Iterator[np.ndarray]:
        while (image := self.read()) is not None:
            yield image

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
