"""The perceiver process: frames → detector → tracker → TIMs on ``acn/<net>/tr/<P>`` (DESIGN.md §12).

One thread reads the source through layer 0 — a file played as live
(:class:`~acn_mw.layer0_sensing.live.LivePlayback`: frame i exposed at start + i/fps, late
frames skipped as a live camera's would be gone) or as fast as it is processed (exposure
times still i/fps apart), a URL or a capture device
(:class:`~acn_mw.layer0_sensing.frames.VideoSource`, reopened with backoff when it stops)
— runs the detector on each frame, hands the detections with the frame's exposure time on
the perceiver's local clock to :class:`~acn_mw.perceiver.core.PerceiverCore` and puts the
TIMs it returns on the perceiver's key. Everything that can be wrong with the input — the
homography, the detector's model file, the video — is found by :meth:`Perceiver.open`
before the Zenoh session is opened, and reported as one :class:`PerceiverError` line.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import cv2
import numpy as np

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.frames import Frame, FrameSource, VideoSource
from acn_mw.layer0_sensing.live import HostClock, LivePlayback, start_instant
from acn_mw.layer0_sensing.people import DetectorError, HogDetector, MotionDetector, open_detector
from acn_mw.layer0_sensing.video import VideoError, VideoReader
from acn_mw.layer1_comm import keys
from acn_mw.layer2_positioning.homography import GroundHomography, HomographyError, fit_homography
from acn_mw.perceiver.core import PerceiverCore, first_track_number

log = logging.getLogger("acn.perceiver")


class PerceiverError(Exception):
    """Input the perceiver cannot start with; the text names it."""


class ZenohUnavailable(PerceiverError):
    """The Zenoh session cannot be opened (no router at the endpoint, a bad endpoint)."""


def homography_of(cfg: PerceiverConfig) -> GroundHomography:
    """The config's matrix, or the homography fitted to its points."""
    try:
        if cfg.homography.matrix is not None:
            return GroundHomography(cfg.homography.matrix)
        pts = np.asarray(cfg.homography.points, dtype=float)
        return fit_homography(pts[:, :2], pts[:, 2:]).homography
    except HomographyError as exc:
        raise PerceiverError(f"[homography]: {exc}") from None


class _PacedFile(FrameSource):
    """A file read as fast as it is processed, frame i stamped start + i/fps on the clock."""

    def __init__(self, path: str, clock: LocalClock, fps: float | None, loop: bool):
        self._source = VideoSource(path, clock, fps=fps, loop=loop)
        self.fps = self._source.fps
        self._t0 = clock.now()

    def read(self) -> Frame | None:
        frame = self._source.read()
        if frame is None:
            return None
        return Frame(frame.index, self._t0 + frame.index / self.fps, frame.image)

    def close(self) -> None:
        self._source.close()


@dataclass
class Timing:
    detect_s: float = 0.0
    frames: int = 0


class Perceiver:
    """One perceiver: open it (:meth:`open`), :meth:`run` until the frames end or ``stop`` is set."""

    def __init__(self, cfg: PerceiverConfig, stop: threading.Event | None = None):
        self.cfg = cfg
        self.stop = stop or threading.Event()
        self.clock = LocalClock(cfg.clock.offset_s, cfg.clock.drift_ppm)
        self.core: PerceiverCore | None = None
        self.detector: MotionDetector | HogDetector | None = None
        self.source: FrameSource | None = None
        self.session = None
        self.publisher = None
        self.timing = Timing()
        self.key = keys.perceiver_key(cfg.network, cfg.id)

    def open(self) -> None:
        """Homography, detector, video, then Zenoh; any failure is one PerceiverError line."""
        cfg = self.cfg
        homography = homography_of(cfg)
        fps = cfg.source.fps
        if fps is None and cfg.source.kind == "file":
            try:
                with VideoReader(cfg.source.uri) as probe:
                    fps = probe.fps
            except VideoError as exc:
                raise PerceiverError(f"[source]: {exc}") from None
        fps = fps or 25.0
        try:
            self.detector = open_detector(cfg.detector.kind, fps=fps, **cfg.detector.model_dump(exclude={"kind"}))
        except DetectorError as exc:
            raise PerceiverError(f"[detector]: {exc}") from None
        try:
            self.source = self._open_source(fps)
        except VideoError as exc:
            raise PerceiverError(f"[source]: {exc}") from None
        self.core = PerceiverCore(cfg, homography, first_track_number(self.clock.now()))
        import zenoh

        from acn_mw.layer1_comm.zenoh_io.session import open_session

        try:
            self.session = open_session(cfg.zenoh)
        except zenoh.ZError as exc:
            raise ZenohUnavailable(f"cannot open the Zenoh session ({cfg.zenoh.mode}, connect {cfg.zenoh.connect}): "
                                 f"{exc}") from None
        self.publisher = self.session.declare_publisher(self.key)
        log.info("publishing on %s: %s at %.3g fps, %s detector, f_p %.3g Hz", self.key, cfg.source.uri, fps,
                 cfg.detector.kind, cfg.f_p_hz)
        if isinstance(self.source, LivePlayback):
            log.info("frame 0 exposed at %.3f s since midnight (host clock)", self.source.start_s)

    def _open_source(self, fps: float) -> FrameSource:
        s = self.cfg.source
        if s.kind == "file" and s.as_live:
            host = HostClock()
            return LivePlayback(s.uri, self.clock, start_instant(host.now(), s.start_at, 0.0), fps, host,
                                loop=s.loop, wait=self.stop.wait)
        if s.kind == "file":
            return _PacedFile(s.uri, self.clock, fps, s.loop)
        uri = int(s.uri) if s.kind == "device" else s.uri
        return VideoSource(uri, self.clock, fps=fps, reconnect_max_s=s.reconnect_max_s, wait=self.stop.wait)

    def run(self) -> None:
        """Process frames until the source ends or :attr:`stop` is set."""
        cv2.setNumThreads(1)
        while not self.stop.is_set():
            frame = self.source.read()
            if frame is None:
                break
            start = time.perf_counter()
            detections = self.detector.detect(frame.image)
            self.timing.detect_s += time.perf_counter() - start
            self.timing.frames += 1
            self.core.on_frame(frame.capture_time, detections)
            for tim in self.core.requests():
                self.publisher.put(tim.encode())
            if self.core.frames % 100 == 0:
                log.debug("frame %d: %d tracks, %d published", frame.index, len(self.core.tracker.tracks),
                          self.core.published)

    def stats(self) -> dict:
        core = self.core
        out = {"frames": core.frames if core else 0}
        if core is not None:
            tracker = core.tracker
            out.update(detections=core.detections, detections_off_ground=core.off_ground,
                       tracks_started=tracker.started, tracks_confirmed=tracker.confirmed_total,
                       tracks_salient=len(core.salient_ids), tracks_reassociated=core.reassociated,
                       tracks_merged=core.merged,
                       tracks_live=len(tracker.tracks),
                       periods=core.periods, published=core.published)
        if isinstance(self.source, LivePlayback):
            out["frames_skipped"] = self.source.skipped
        if self.timing.frames:
            out["detect_ms_mean"] = round(1000 * self.timing.detect_s / self.timing.frames, 3)
        return out

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
        if self.publisher is not None:
            self.publisher.undeclare()
        if self.session is not None:
            self.session.close()
