"""The Cross-Layer Event Handler's frame bus: camera frames in shared memory (thesis §4.2.6).

"The task of the Cross-Layer Event Handler is to allow components of all layers to subscribe
to sensorial data … The exchange of image data between the sensor elements and other elements
is done in shared memory" (§4.2.2, §4.2.6). Here the bus is Zenoh: every frame is published
once on ``acn/<net>/cam/<id>/frame`` (DESIGN.md §5) and any component, in this process or
another, subscribes to it.

Publishing (:class:`FramePublisher`): the pixels go into a buffer of a Zenoh shared-memory
provider (``zenoh.shm.ShmProvider``, POSIX shared memory), the metadata — camera id, frame
index, local-clock capture time, shape, dtype — rides along as the sample's attachment
(:class:`FrameMeta`, a msgpack map). Zenoh hands a subscriber on the same host a reference to
that buffer instead of the bytes; a subscriber on another host gets the bytes over the
network, transparently. ``shm=False`` publishes plain bytes; note that Zenoh's default
``transport/shared_memory/transport_optimization`` then copies any payload over 3 KB into a
pool of its own, so only sessions with ``transport/shared_memory/enabled = false`` really
send the pixels over the socket (the benchmark measures all three). The publisher uses congestion control DROP and allocates without blocking: when the pool is full
(subscribers still hold every buffer) the frame goes as plain bytes, counted in
``stats.shm_fallbacks`` — the source is never blocked.

Subscribing (:class:`FrameSubscriber`): each subscriber has its own one-slot ring
(``zenoh.handlers.RingChannel(1)``), filled by Zenoh without Python, so a slow subscriber
only ever finds the newest frame and can neither block the source nor the other
subscribers; frames it was too slow for are counted from gaps in the indices. With a
``callback``, a thread of its own delivers each newest frame; without, the owner pulls with
:meth:`FrameSubscriber.recv` / :meth:`FrameSubscriber.latest`. Frames arrive as read-only
numpy arrays of the published shape and dtype.

Measured limit of zenoh-python 1.10 (the installed binding): its SHM buffers (``ZShmMut``,
``ZShm``) do not expose the Python buffer protocol, so the publisher fills a buffer by one
slice assignment from ``bytes`` and each subscriber takes one copy out of shared memory
(``bytes(ZShm)``) before numpy wraps it. The pixels never cross a socket, but the path is
not zero-copy from Python; ``benchmarks/bench_frames.py`` measures what that costs.

A bad sample (no or undecodable attachment, size not matching the shape) is counted in
``stats.bad``, logged once, and dropped.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import zenoh

from acn_mw.layer1_comm.keys import frame_key
from acn_mw.codec import Check, Float, Int, List, MsgpackMessage, Str
from acn_mw.layer1_comm.messages import NODE_ID
from acn_mw.layer1_comm.wire import DecodeError

log = logging.getLogger(__name__)

DTYPES = ("uint8", "uint16", "int16", "float32", "float64")


@dataclass(frozen=True)
class FrameMeta(MsgpackMessage):
    """The attachment of a frame sample: who captured which frame when, and its layout."""

    camera_id: int
    index: int
    capture_time_s: float
    shape: tuple[int, ...]
    dtype: str

    SCHEMA: ClassVar[dict[str, Check]] = {
        "camera_id": NODE_ID,
        "index": Int(0, 2**63 - 1),
        "capture_time_s": Float(),
        "shape": List(Int(1, 1 << 16), max_len=4, min_len=1),
        "dtype": Str(16, DTYPES),
    }

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * np.dtype(self.dtype).itemsize


@dataclass(frozen=True)
class ReceivedFrame:
    """A frame as a subscriber gets it; ``via_shm`` tells whether it came through shared memory."""

    camera_id: int
    index: int
    capture_time: float
    image: np.ndarray
    via_shm: bool


@dataclass
class PublisherStats:
    published: int = 0
    shm: int = 0
    shm_fallbacks: int = 0


@dataclass
class SubscriberStats:
    received: int = 0
    via_shm: int = 0
    skipped: int = 0
    bad: int = 0
    callback_errors: int = 0
    last_index: dict[int, int] = field(default_factory=dict)


class FramePublisher:
    """Publishes one camera's frames on ``acn/<net>/cam/<id>/frame``.

    ``pool_frames``: how many frames the shared-memory pool holds (one per subscriber that is
    reading, plus slack); the pool is sized on the first frame and re-made if frames grow.
    """

    def __init__(self, session: zenoh.Session, net: str, camera_id: int, *, shm: bool = True,
                 pool_frames: int = 8):
        self.camera_id = camera_id
        self.key = frame_key(net, camera_id)
        self.shm = shm
        self.pool_frames = pool_frames
        self.stats = PublisherStats()
        self._publisher = session.declare_publisher(self.key, congestion_control=zenoh.CongestionControl.DROP)
        self._provider: zenoh.shm.ShmProvider | None = None
        self._frame_bytes = 0
        self._policy = zenoh.shm.GarbageCollect()

    def _buffer(self, data: bytes):
        if self._provider is None or len(data) > self._frame_bytes:
            self._frame_bytes = len(data)
            self._provider = zenoh.shm.ShmProvider.default_backend((self.pool_frames + 1) * len(data))
        try:
            buffer = self._provider.alloc(len(data), policy=self._policy)
        except zenoh.ZError:
            return None
        buffer[:] = data
        return buffer

    def publish(self, index: int, capture_time: float, image: np.ndarray) -> None:
        """Publish one frame; returns at once (a congested link drops the frame, not the source)."""
        data = np.ascontiguousarray(image)
        meta = FrameMeta(self.camera_id, index, capture_time, tuple(data.shape), str(data.dtype)).encode()
        raw = data.tobytes()
        payload = self._buffer(raw) if self.shm else None
        if payload is None:
            if self.shm:
                self.stats.shm_fallbacks += 1
            payload = raw
        else:
            self.stats.shm += 1
        self._publisher.put(payload, attachment=meta)
        self.stats.published += 1

    @property
    def has_subscribers(self) -> bool:
        """Whether any subscriber, here or in another process, matches this camera's key."""
        return self._publisher.matching_status.matching

    def close(self) -> None:
        self._publisher.undeclare()
        self._provider = None  # frees the shared-memory pool once subscribers let go of it


def decode_sample(sample: zenoh.Sample) -> ReceivedFrame:
    """A Zenoh frame sample → ReceivedFrame; DecodeError if it is not a valid frame."""
    if sample.attachment is None:
        raise DecodeError("frame sample: no metadata attachment")
    meta = FrameMeta.decode(sample.attachment.to_bytes())
    shm = sample.payload.as_shm()
    data = bytes(shm) if shm is not None else sample.payload.to_bytes()
    if len(data) != meta.nbytes:
        raise DecodeError(f"frame sample: {len(data)} bytes, shape {meta.shape} {meta.dtype} needs {meta.nbytes}")
    image = np.frombuffer(data, dtype=meta.dtype).reshape(meta.shape)
    return ReceivedFrame(meta.camera_id, meta.index, meta.capture_time_s, image, shm is not None)


class FrameSubscriber:
    """The newest frames of one camera, for any component of any layer.

    With ``callback``, a daemon thread calls ``callback(frame)`` with each newest frame (an
    exception out of it is logged and counted, never raised); otherwise pull with
    :meth:`recv` (blocking) or :meth:`latest` (None when nothing new).
    """

    def __init__(self, session: zenoh.Session, net: str, camera_id: int,
                 callback: Callable[[ReceivedFrame], None] | None = None):
        self.key = frame_key(net, camera_id)
        self.stats = SubscriberStats()
        self._warned = False
        self._closed = False
        self._subscriber = session.declare_subscriber(self.key, zenoh.handlers.RingChannel(1))
        self._callback = callback
        self._thread: threading.Thread | None = None
        if callback is not None:
            self._thread = threading.Thread(target=self._deliver, name=f"frames {self.key}", daemon=True)
            self._thread.start()

    def _accept(self, sample: zenoh.Sample) -> ReceivedFrame | None:
        try:
            frame = decode_sample(sample)
        except DecodeError as exc:
            self.stats.bad += 1
            if not self._warned:
                self._warned = True
                log.warning("dropping a bad frame on %s: %s (further ones are only counted)", self.key, exc)
            return None
        stats = self.stats
        last = stats.last_index.get(frame.camera_id)
        if last is not None and frame.index > last + 1:
            stats.skipped += frame.index - last - 1
        stats.last_index[frame.camera_id] = frame.index
        stats.received += 1
        stats.via_shm += frame.via_shm
        return frame

    def recv(self) -> ReceivedFrame | None:
        """Block until a frame arrives; None once the subscriber is closed."""
        while not self._closed:
            try:
                sample = self._subscriber.handler.recv()
            except zenoh.ZError:
                return None
            frame = self._accept(sample)
            if frame is not None:
                return frame
        return None

    def latest(self) -> ReceivedFrame | None:
        """The newest frame not yet taken, or None."""
        try:
            sample = self._subscriber.handler.try_recv()
        except zenoh.ZError:
            return None
        return None if sample is None else self._accept(sample)

    def _deliver(self) -> None:
        while (frame := self.recv()) is not None:
            try:
                self._callback(frame)
            except Exception:
                self.stats.callback_errors += 1
                log.exception("frame callback on %s failed", self.key)

    def close(self) -> None:
        self._closed = True
        self._subscriber.undeclare()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(5)
