"""The daemon's vision: the observation step's image, detector and close-up (thesis Alg. 6; DESIGN.md §12).

When the camera core asks for a capture (``Capture``, Alg. 6 l. 2) of a node whose drive is a
real one, :meth:`Vision.observe` — a coroutine of the node's event loop, its CPU work in the
loop's executor — does the I/O of the observation:

1. it reads the drive's pose and, with ``[vision] aim``, tilts (and zooms: to ``aim_fill`` of
   the image, or with ``aim_zoom = "planned"`` to the pose manager's planned zoom) the
   head onto the target's predicted position (:func:`~acn_mw.layer2_positioning.confirmation.framing`:
   the planner pans only), waiting the drive's time to the goal;
2. it takes one image exposed after that: the newest frame on the camera's frame bus key
   ``acn/<net>/cam/<id>/frame`` (an e-PTZ drive's view, or the node's own ``[frames]``), or an
   HTTP snapshot of the camera (Axis ``image.cgi``);
3. it runs the HOG people detector (:class:`~acn_mw.layer0_sensing.people.HogDetector`) on the
   region where the target is expected (:func:`~acn_mw.layer2_positioning.confirmation.expect_person`).

The :class:`Seen` comes back to the node as an input; :meth:`Vision.decide` hands it to the
sans-IO decision (:func:`~acn_mw.layer2_positioning.confirmation.judge`) and keeps a confirmed
close-up until the core's ``CaptureDone`` says the capture counted; :meth:`Vision.deliver`
then writes it to the capture store (:mod:`acn_mw.capture_store`, off the loop) and completes
the capture report the node announces on ``acn/<net>/capture/<id>``: with where the person
stood and his look, ``[seen_before] appearance``: by default the colour histograms of his upper
and of his lower body (:func:`~acn_mw.layer0_sensing.people.stripes_look`).

"Seen before" (``[seen_before]``, :mod:`~acn_mw.layer2_positioning.seen_before`): the vision
hears, where the link listens (:meth:`Vision.place`), the capture reports and sightings
(``acn/<net>/capture/<id>``, ``acn/<net>/capture/<id>/seen``) of the cameras whose heartbeats
come from the 3×3 cells around its center, and the requests (``acn/<net>/tr/<P>``) of its
perceiver and of those cameras' perceivers, and says its own confirmed close-ups at once on
``capture/<id>/seen`` (withdrawn there, as a failed capture, if the core then gives the
target up). At the end of the observation, a close-up that repeats another id's
recent capture of the same person (where his walk would have taken him, alike in colour,
and not tracked elsewhere meanwhile) still counts for the
core — the target is observed, nobody tries it again — but is not stored among the close-ups
(it goes to the store's ``seen_before/``), and is announced with ``seen_before`` (counted as
``suppressed_seen_before``).

Clocks: an e-PTZ drive stamps its frames with the host's clock (it plays the video as live on
it); the node's own frames carry its local clock. Either way the exposure is turned into the
node's local time to predict the target at that instant. A failure anywhere — no frame in
``timeout_s``, a snapshot refused, the drive not answering — is counted by what failed,
logged (the first of a run of failures, and when it ends), and the capture fails: the
target is released, the node goes on.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import threading
import time
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from acn_mw.capture_store import CaptureStore, StoreError, encode_jpeg
from acn_mw.config.node import NodeConfig
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.drive import DriveState
from acn_mw.layer0_sensing.live import HostClock
from acn_mw.layer0_sensing.people import LOOKS, DetectorError, HogDetector
from acn_mw.layer0_sensing.pinhole import PinholeCamera
from acn_mw.layer0_sensing.snapshot import AxisSnapshots, SnapshotError, Snapshots, decode_jpeg, read_password
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.channels import HEARTBEAT
from acn_mw.layer1_comm.messages import CaptureReport, pack_look
from acn_mw.layer1_comm.wire import TIM, DecodeError, Heartbeat, timestamp_ms, to_cdeg
from acn_mw.layer1_comm.zenoh_io.link import on_zenoh_thread
from acn_mw.layer2_positioning.confirmation import (
    Expectation,
    Prediction,
    Verdict,
    expect_person,
    framing,
    judge,
    view_camera,
)
from acn_mw.layer2_positioning.quality import magnification, zoom_steps
from acn_mw.layer2_positioning.seen_before import EXPIRE_EVERY_S, Following, Match, SeenBefore, Sighting
from acn_mw.layer3_coordination.actions import Capture

log = logging.getLogger("acn.vision")


class VisionError(Exception):
    """The node's vision cannot start (a missing detector model, an unreadable password file,
    a capture store it cannot write in); the text names it."""


def image_source(cfg: NodeConfig) -> str:
    """``bus``, ``snapshot`` or ``none``: where this node's capture images come from."""
    choice = cfg.vision.source
    if choice != "auto":
        return choice
    if cfg.actuator.driver == "eptz" or cfg.frames.source != "none":
        return "bus"
    if cfg.actuator.driver in ("axis", "onvif") and cfg.vision.snapshot_url:
        return "snapshot"
    return "none"


@dataclass
class Seen:
    """What the observation found, for :meth:`Vision.decide` on the loop."""

    target_id: int
    expected_quality: float
    exposure: float  # local-clock s
    image: np.ndarray | None = None
    camera: PinholeCamera | None = None
    expected: Expectation | None = None
    detections: list = None
    pose: DriveState | None = None
    detect_s: float = 0.0
    frame_index: int | None = None
    failure: str | None = None  # the stage that failed: drive, frame, snapshot
    observation: int = 0  # which of the vision's observations it is


class Vision:
    """One node's observation I/O: the detector and the capture store are made at once (a
    VisionError names what is wrong), the image source by :meth:`attach` once the Zenoh
    session is up."""

    def __init__(self, cfg: NodeConfig, clock: LocalClock):
        self.cfg = cfg
        self.v = cfg.vision
        self.clock = clock
        self.source = image_source(cfg)
        self.host = HostClock()
        self.uncorrected = LocalClock(cfg.clock.offset_s, cfg.clock.drift_ppm)  # before ACFSync's corrections
        self.bus_on_host_clock = cfg.actuator.driver == "eptz"
        self.counts: Counter[str] = Counter()
        self.detect_s = 0.0
        self.stage_s: Counter[str] = Counter()  # wall time (local clock) of the observations' stages, summed
        self.detector: HogDetector | None = None
        self.subscriber = None
        self.snapshots: Snapshots | None = None
        self.store: CaptureStore | None = None
        self.repeats: CaptureStore | None = None  # the seen-before close-ups, kept apart
        self._size = (cfg.camera.image_width_px, round(cfg.camera.image_width_px * 3 / 4))
        self._pending: dict[int, tuple[Seen, Verdict]] = {}
        self._said: Seen | None = None  # the close-up whose sighting was said, until its observation ends
        self._observation = 0  # the observations begun …
        self._ended = 0  # … and the last one the core has left (its capture done, or the target given up)
        self._begun_at = 0.0  # when the last one began (local clock)
        self.observing_s = 0.0
        """The core's time in OBSERVATION (Alg. 6), summed over the observations ended: what a
        capture costs the camera, ``[timers] observation_s`` or less when it ends at the verdict."""
        self.seen_before = SeenBefore(cfg.seen_before)
        self._gate_lock = threading.Lock()  # the gate hears from Zenoh's threads, decides on the loop
        self.following = Following(cfg.id, cfg.perceivers, cfg.network_reach.cell_size_m, cfg.timers.ttl_s)
        self._heartbeat_subs: list = []  # the 3×3 cells' heartbeats
        self._followed_expired_at = float("-inf")  # the requests' thread: when it last had the followed expired
        self._camera_subs: dict[int, list] = {}  # camera followed → its capture and sighting subscribers
        self._perceiver_subs: dict[int, object] = {}  # perceiver → its requests' subscriber
        self._session = self._loop = None
        self._sighting_pub = None
        self._failing: set[str] = set()
        try:
            self.detector = HogDetector(model=self.v.detector_model, hit_threshold=self.v.hit_threshold)
        except DetectorError as exc:
            raise VisionError(f"[vision] detector: {exc}") from None
        if cfg.captures.dir:
            self.store = CaptureStore(cfg.captures.dir)
            if cfg.seen_before.enabled and cfg.seen_before.keep:
                self.repeats = CaptureStore(os.path.join(cfg.captures.dir, "seen_before"))
            try:
                for store in (self.store, self.repeats):
                    if store is not None:
                        store.open(cfg.id)
            except StoreError as exc:
                raise VisionError(f"[captures] {exc.message}") from None

    def attach(self, session) -> None:
        """The image source; VisionError naming what is wrong."""
        v = self.v
        if self.source == "bus":
            from acn_mw.cross_layer.frame_bus import FrameSubscriber

            self.subscriber = FrameSubscriber(session, self.cfg.network, self.cfg.id)
        elif self.source == "snapshot":
            kind = v.snapshot_kind or self.cfg.actuator.driver
            if kind != "axis":
                raise VisionError(f"[vision] snapshot_kind {kind!r}: only Axis image.cgi snapshots are implemented")
            try:
                password = read_password(v.password_file)
                self.snapshots = AxisSnapshots(v.snapshot_url, v.user, password, resolution=v.snapshot_resolution,
                                               timeout=v.timeout_s)
            except SnapshotError as exc:
                raise VisionError(f"[vision] {exc.message}") from None
            except ValueError as exc:
                raise VisionError(f"[vision] snapshot_url: {exc}") from None
        if self.cfg.seen_before.enabled:
            self._session, self._loop = session, asyncio.get_running_loop()  # attached on the node's loop
            self._sighting_pub = session.declare_publisher(keys.sighting_key(self.cfg.network, self.cfg.id))
        log.info("vision: images from %s, HOG people detector%s; close-ups %s", {
            "bus": f"the frame bus ({self.subscriber.key if self.subscriber else ''})",
            "snapshot": f"snapshots of {v.snapshot_url}", "none": "nowhere (every capture fails)"}[self.source],
            f" ({v.detector_model})" if v.detector_model else "",
            f"to {self.cfg.captures.dir}" if self.store else "not kept")

    def place(self, center: tuple[float, float], perceiver: int) -> None:
        """The gate listens where the link does (DESIGN.md §5): to the capture reports and
        sightings of the cameras heard in the 3×3 cells around ``center`` (followed from their
        heartbeats there), and to the requests of its perceiver and of theirs, not the whole
        network's (:class:`~acn_mw.layer2_positioning.seen_before.Following`). Called again
        after a center move."""
        if self._session is None:
            return
        cell = keys.cell_of(center[0], center[1], self.cfg.network_reach.cell_size_m)
        if (cell, perceiver) == (self.following.cell, self.following.perceiver):
            return
        if cell != self.following.cell:
            for sub in self._heartbeat_subs:
                sub.undeclare()
            # Every callback of the gate runs on Zenoh's own thread (issue 17: a Python thread per
            # subscription otherwise): the heartbeats' only hand over to the loop; the requests' and
            # the announcements' take the gate's lock, which the loop holds through a match for
            # milliseconds (benchmarks/bench_gate_crowd.py), not the seconds that made them keep a
            # thread each.
            self._heartbeat_subs = [self._subscribe(key, on_zenoh_thread(self._heartbeat))
                                    for key in keys.camera_subscriptions(self.cfg.network, HEARTBEAT, cell)]
        self.following.place(cell, perceiver)
        self._listen()

    def _subscribe(self, key: str, callback):
        return self._session.declare_subscriber(key, callback)

    def _listen(self) -> None:
        """The subscriptions of the cameras and perceivers the gate follows, no more, no fewer."""
        net, cameras, perceivers = self.cfg.network, self.following.cameras(), self.following.perceivers()
        for camera in set(self._camera_subs) - cameras:
            for sub in self._camera_subs.pop(camera):
                sub.undeclare()
        for camera in sorted(cameras - set(self._camera_subs)):
            self._camera_subs[camera] = [self._subscribe(key, on_zenoh_thread(self._announced))
                                         for key in (keys.capture_key(net, camera), keys.sighting_key(net, camera))]
            self.counts["cameras_followed"] += 1
        for perceiver in set(self._perceiver_subs) - perceivers:
            self._perceiver_subs.pop(perceiver).undeclare()
        for perceiver in sorted(perceivers - set(self._perceiver_subs)):
            self._perceiver_subs[perceiver] = self._subscribe(keys.perceiver_key(net, perceiver),
                                                              on_zenoh_thread(self._requests_of(perceiver)))

    def _heartbeat(self, sample) -> None:
        """Zenoh's thread: a camera heard near by — its captures, sightings and perceiver are followed."""
        try:
            beat = Heartbeat.decode(sample.payload.to_bytes())
        except DecodeError as exc:
            self._bad("heartbeats", exc)
            return
        if beat.sender_id != self.cfg.id:
            self._to_loop(self._heard, beat.sender_id, beat.com_x_mm / 1000, beat.com_y_mm / 1000)

    def _to_loop(self, callback, *args) -> None:
        """From Zenoh's threads: ``callback`` run on the node's loop — unless the loop is closed
        (a sample still on its way after :meth:`close`: the node has stopped)."""
        try:
            self._loop.call_soon_threadsafe(callback, *args)
        except RuntimeError:
            pass

    def _heard(self, camera: int, x: float, y: float) -> None:
        if self.following.cell is None:
            return  # closed
        now = self.clock.now()
        self.following.heartbeat(now, camera, (x, y))
        self.following.expire(now)
        self._listen()

    def _expire_followed(self) -> None:
        """On the loop, every :data:`EXPIRE_EVERY_S` of requests: a camera not heard for
        ``ttl_s`` is dropped though no heartbeat comes any more (the last camera near by gone)."""
        if self.following.cell is None:
            return  # closed
        followed = self.following.cameras()
        self.following.expire(self.clock.now())
        if self.following.cameras() != followed:
            self._listen()

    def _bad(self, what: str, exc: DecodeError) -> None:
        self.counts[f"bad_{what}"] += 1
        if self.counts[f"bad_{what}"] == 1:
            log.warning("bad %s heard: %s (further ones are counted)", what.replace("_", " "), exc)

    def _announced(self, sample) -> None:
        """Zenoh's thread: another camera's capture announcement or sighting, for the
        seen-before gate."""
        key = str(sample.key_expr)
        if keys.parse_sender(key.removesuffix("/seen")) == self.cfg.id:
            return  # this camera's own captures went in when they were made
        try:
            report = CaptureReport.decode(sample.payload.to_bytes())
        except DecodeError as exc:
            self._bad("capture_reports", exc)
            return
        with self._gate_lock:
            if key.endswith("/seen") and not report.success:
                self.counts["withdrawals_heard"] += self.seen_before.withdrawn(report.target_id,
                                                                                        report.camera_id)
                return
            self.counts["captures_heard"] += self.seen_before.heard_report(self.clock.now(), report,
                                                                           judged=not key.endswith("/seen"))

    def _requests_of(self, perceiver: int):
        def requested(sample) -> None:
            """Zenoh's thread: a perceiver's target request — until when, where each id was tracked."""
            try:
                tim = TIM.decode(sample.payload.to_bytes())
            except DecodeError as exc:
                self._bad("requests", exc)
                return
            now = self.clock.now()
            with self._gate_lock:
                self.seen_before.requested(now, tim, perceiver)
                self.counts["requests_heard"] += 1
                due = now - self._followed_expired_at >= EXPIRE_EVERY_S
                if due:
                    self._followed_expired_at = now
            if due:
                self._to_loop(self._expire_followed)
        return requested

    async def close(self) -> None:
        subs = self._heartbeat_subs + list(self._perceiver_subs.values())
        for sub in subs + [s for pair in self._camera_subs.values() for s in pair]:
            sub.undeclare()
        self._heartbeat_subs, self._camera_subs, self._perceiver_subs = [], {}, {}
        self.following.cell = None  # a heartbeat still queued follows no one
        if self._sighting_pub is not None:
            self._sighting_pub.undeclare()
        if self.subscriber is not None:
            self.subscriber.close()
        if self.snapshots is not None:
            await self.snapshots.close()

    # --- the observation (I/O) ------------------------------------------------------------

    def _failed(self, stage: str, text: str) -> None:
        self.counts[f"{stage}_failures"] += 1
        if stage not in self._failing:
            self._failing.add(stage)
            log.warning("capture image: %s (the capture fails; further %s failures are counted until one "
                        "succeeds)", text, stage)

    def _recovered(self, stage: str) -> None:
        if stage in self._failing:
            self._failing.discard(stage)
            log.info("capture image: %s works again", stage)

    def begin(self) -> int:
        """The core asked for a capture (``Capture``, Alg. 6 l. 2): the number of this
        observation, for :meth:`observe`. Called at once, before anything else the node handles."""
        self._observation += 1
        self._begun_at = self.clock.now()
        return self._observation

    def end(self, captured: bool) -> None:
        """The core is no longer in OBSERVATION: its capture is done (``captured``: a successful
        ``CaptureDone``), or it gave the target up mid-observation (another camera observed it,
        or won the conflict: §5.2.5 case 2(b), no ``CaptureDone``). A verdict on the
        observation still in flight is late: not said, not kept. A close-up said already of a
        target given up is withdrawn: its sighting said again as a failed capture, so the
        other cameras' gates forget it — left, it was a ghost: a close-up of the same person
        under another id, exposed later, yielded to it and was stored by no one. Called at once,
        before the node handles its next input."""
        if self._observation > self._ended:
            self.observing_s += self.clock.now() - self._begun_at
            self.counts["observations_ended"] += 1
        said, self._said = self._said, None
        if said is not None and said.observation == self._observation > self._ended and not captured:
            self._pending.pop(said.target_id, None)
            self.counts["sightings_withdrawn"] += 1
            log.info("target %d given up after its close-up was said: the sighting is withdrawn", said.target_id)
            self._say_sighting(said, None)
        self._ended = self._observation

    def _live(self, observation: int) -> bool:
        """Whether the core still waits for ``observation``'s verdict."""
        return observation == self._observation and observation > self._ended

    async def observe(self, action: Capture, actuator, observation: int) -> Seen:
        """Aim, take the image, detect (``observation``: :meth:`begin`'s number); never raises
        for a failure of the camera."""
        self._pending.clear()
        self.counts["observations"] += 1
        prediction = Prediction(action.x, action.y, action.vx, action.vy, action.t)
        begun = self.clock.now()
        seen = Seen(action.target_id, action.expected_quality, begun, detections=[], observation=observation)
        if self.source == "none":
            seen.failure = "image"
            self._failed("image", "this camera has no images ([vision] source none, or no frames or snapshot_url)")
            return seen
        try:
            pose = await actuator.query()
            if self.v.aim:
                pose = await self._aim(actuator, pose, prediction)
            self._recovered("drive")
        except Exception as exc:  # the drive's errors: ActuatorError, a lost connection, a timeout
            seen.failure = "drive"
            self._failed("drive", f"the drive did not answer ({exc})")
            return seen
        seen.pose = pose
        aimed = self.clock.now()
        loop = asyncio.get_running_loop()
        if self.source == "bus":
            grabbed = await loop.run_in_executor(None, self._grab_bus, self._bus_now(), self.v.timeout_s)
            if grabbed is None:
                seen.failure = "frame"
                self._failed("frame", f"no frame on {self.subscriber.key} within {self.v.timeout_s:g} s")
                return seen
            self._recovered("frame")
            seen.image, seen.frame_index = grabbed.image, grabbed.index
            seen.exposure = self._to_local(grabbed.capture_time, self.bus_on_host_clock)
        else:
            asked = self.host.now()
            try:
                jpeg = await asyncio.wait_for(self.snapshots.fetch(), self.v.timeout_s)
                answered = self.host.now()
                seen.image = await loop.run_in_executor(None, decode_jpeg, jpeg, self.snapshots.url)
            except (SnapshotError, TimeoutError) as exc:
                seen.failure = "snapshot"
                self._failed("snapshot", getattr(exc, "message", None) or
                             f"no snapshot from {self.snapshots.url} within {self.v.timeout_s:g} s")
                return seen
            self._recovered("snapshot")
            seen.exposure = self._to_local((asked + answered) / 2, True)  # mid-request: the best guess
        imaged = self.clock.now()
        h, w = seen.image.shape[:2]
        self._size = (w, h)
        seen.camera = view_camera(self.v, w, h, (pose.x, pose.y, pose.z), pose.orientation_deg, pose.tilt_deg,
                                  pose.zoom)
        x, y = prediction.at(seen.exposure)
        seen.expected = expect_person(seen.camera, x, y, self.v)
        if seen.expected.visible and self._live(observation):  # ended: the verdict would be late
            seen.detections, seen.detect_s = await loop.run_in_executor(None, self._detect, seen.image,
                                                                        seen.expected)
            self.detect_s += seen.detect_s
            self.counts["detections_run"] += 1
        done = self.clock.now()
        self.stage_s.update({"aim": aimed - begun, "image": imaged - aimed, "detection": done - imaged,
                             "observe": done - begun})
        self.counts["observations_timed"] += 1
        return seen

    async def _aim(self, actuator, pose: DriveState, prediction: Prediction) -> DriveState:
        """Tilt (and zoom) onto where the target will be once the head is there."""
        w, h = self._size
        unit = PinholeCamera.from_fov(w, h, self.v.hfov_deg, (pose.x, pose.y, pose.z), pose.orientation_deg,
                                      pose.tilt_deg)
        lo, hi = (magnification(self.v.zoom_table, z) for z in (pose.limits.zoom_min, pose.limits.zoom_max))
        x, y = prediction.at(self.clock.now() + self.v.settle_s)
        _, tilt, m = framing((pose.x, pose.y, pose.z), x, y, unit, self.v, lo, hi, self.cfg.quality.zoom())
        lim = pose.limits
        tilt = min(max(tilt, lim.tilt_min), lim.tilt_max)
        zoom = None
        if self.v.aim_fill is not None or self.v.aim_zoom == "planned":
            zoom = min(max(zoom_steps(self.v.zoom_table, m), lim.zoom_min), lim.zoom_max)
        eta = await actuator.absolute(None, tilt, zoom)
        await asyncio.sleep(self.v.settle_s if eta is None else eta)
        return await actuator.query()

    def _bus_now(self) -> float:
        return self.host.now() if self.bus_on_host_clock else self.clock.now()

    def _to_local(self, stamp: float, on_host_clock: bool) -> float:
        if not on_host_clock:
            return stamp
        return self.clock.now() - (self.host.now() - stamp) * self.clock.rate

    def _grab_bus(self, not_before: float, timeout: float):
        """The first frame exposed at or after ``not_before`` (the bus's clock), or None."""
        deadline = time.monotonic() + timeout
        while True:
            frame = self.subscriber.latest()
            if frame is not None and frame.capture_time >= not_before - 1e-3:
                return frame
            if time.monotonic() > deadline:
                return None
            time.sleep(0.005)

    def _detect(self, image: np.ndarray, expected: Expectation) -> tuple[list, float]:
        start = time.thread_time()
        found = self.detector.detect_region(image, expected.region, expected.box[3])
        look_of = LOOKS[self.cfg.seen_before.appearance]
        found = [replace(d, look=look_of(image, d.box)) for d in found]
        return found, time.thread_time() - start

    # --- the decision and the close-up -------------------------------------------------------

    def decide(self, now: float, seen: Seen) -> bool:
        """The layer-2 decision on what :meth:`observe` found; keeps a confirmed close-up."""
        if not self._live(seen.observation):
            # the core's observation time (``[timers] observation_s``, Alg. 6) ran out first, or it
            # gave the target up meanwhile: no capture, so no sighting — said, it made two loaded
            # cameras each take the other's ghost for the man both then took, and neither stored
            # him (live, z4); kept, a retry of the target would take this old verdict for its own
            self.counts["late"] += 1
            log.info("target %d: the observation ended before its image was judged (%.2f s after the capture)",
                     seen.target_id, now - seen.exposure)
            return False
        if seen.failure is not None:
            self.counts["failed_" + seen.failure] += 1
            return False
        verdict = judge(seen.camera, seen.expected, seen.detections, self.v)
        self.counts[verdict.reason] += 1
        if verdict.success:
            self._pending[seen.target_id] = (seen, verdict)
            log.info("target %d confirmed: a person %.2f m from the prediction, %d px tall, score %.2f",
                     seen.target_id, verdict.distance_m, round(verdict.detection.h), verdict.detection.score)
            self._say_sighting(seen, verdict)
        else:
            log.info("target %d not confirmed: %s (%d detections)", seen.target_id, verdict.reason.replace("_", " "),
                     len(seen.detections))
        return verdict.success

    def _close_up(self, seen: Seen, verdict: Verdict) -> np.ndarray:
        d = verdict.detection
        pad = self.v.margin * d.h
        h, w = seen.image.shape[:2]
        x0, y0 = max(0, math.floor(d.x - pad)), max(0, math.floor(d.y - pad))
        x1, y1 = min(w, math.ceil(d.x + d.w + pad)), min(h, math.ceil(d.y + d.h + pad))
        return seen.image[y0:y1, x0:x1]

    def _sidecar(self, seen: Seen, verdict: Verdict, report: CaptureReport) -> dict:
        p, d, e = seen.pose, verdict.detection, seen.expected
        age = self.clock.now() - seen.exposure
        return {
            "quality": round(seen.expected_quality, 4), "score": round(d.score, 4),
            "local_time_ms": timestamp_ms(self.uncorrected.now() - age * self.uncorrected.rate),
            "report_time_ms": report.timestamp_ms,
            "pose": {"x": p.x, "y": p.y, "z": p.z, "orientation_deg": round(p.orientation_deg, 3),
                     "pan_deg": round(p.pan_deg, 3), "tilt_deg": round(p.tilt_deg, 3), "zoom": p.zoom},
            "box": [round(v, 1) for v in d.box], "expected_box": [round(v, 1) for v in e.box],
            "predicted": [round(e.x, 3), round(e.y, 3)], "distance_m": round(verdict.distance_m, 3),
            "image_size": [int(seen.image.shape[1]), int(seen.image.shape[0])],
            "source": self.source, "frame_index": seen.frame_index, "detector": "hog",
        }

    def _store(self, seen: Seen, verdict: Verdict, report: CaptureReport,
               store: CaptureStore | None = None, extra: dict | None = None) -> tuple[bytes, str | None]:
        store = store or self.store
        jpeg = encode_jpeg(self._close_up(seen, verdict), self.cfg.captures.jpeg_quality)
        if store is None:
            return jpeg, None
        return jpeg, store.write(self.cfg.id, seen.target_id, timestamp_ms(seen.exposure), jpeg,
                                 {**self._sidecar(seen, verdict, report), **(extra or {})})

    async def deliver(self, report: CaptureReport, success: bool) -> CaptureReport:
        """The capture report to announce: with the close-up, stored, when the capture counted."""
        pending = self._pending.pop(report.target_id, None)
        if not success or pending is None:
            return replace(report, success=success)
        seen, verdict = pending
        # The gate judges no sooner than observation_s after the exposure: a close-up exposed
        # before this one, by a camera whose verdict came in time, has been said by then. When
        # the core ends the observation at the verdict (live, 0.5 s), judged at once, camera 0
        # stored the man 30 ms before camera 2's sighting of him, 0.1 s earlier, came: both stored.
        hold = seen.exposure + self.cfg.timers.observation_s - self.clock.now()
        if hold > 0:
            await asyncio.sleep(hold)
        d, (gx, gy) = verdict.detection, verdict.ground
        where = {"target_x_mm": round(gx * 1000), "target_y_mm": round(gy * 1000),
                 "look": pack_look(d.look) if d.look else None}
        match = self._seen_before(seen, d, gx, gy)
        loop = asyncio.get_running_loop()
        if match is not None:
            if self.repeats is not None:
                try:
                    extra = {"seen_before": match.person, "seen_by": match.sighting.camera_id,
                             "look_distance": round(match.look_distance, 3)}
                    await loop.run_in_executor(None, self._store, seen, verdict, report, self.repeats, extra)
                except StoreError as exc:
                    self._failed("store", exc.message)
            return replace(report, success=True, score=float(d.score), seen_before=match.person, **where)
        image = None
        try:
            jpeg, image = await loop.run_in_executor(None, self._store, seen, verdict, report)
            self.counts["stored"] += image is not None
            self._recovered("store")
        except StoreError as exc:
            jpeg = None
            self.counts["store_full"] += exc.full
            self._failed("store", exc.message)
        announce = jpeg if self.cfg.captures.announce_image and jpeg and \
            len(jpeg) <= self.cfg.captures.max_image_bytes else None
        return replace(report, success=True, score=float(d.score), image=image, jpeg=announce, **where)

    def _say_sighting(self, seen: Seen, verdict: Verdict | None) -> None:
        """The confirmed close-up said at once to the other cameras' gates (its capture report
        follows when the observation ends); with no ``verdict``, withdrawn: the same capture
        said failed (an older gate ignores a failed capture, as before)."""
        if self._sighting_pub is None:
            return
        p, where = seen.pose, {}
        if verdict is not None:
            d, (gx, gy) = verdict.detection, verdict.ground
            if not d.look:
                return
            where = {"score": float(d.score), "target_x_mm": round(gx * 1000), "target_y_mm": round(gy * 1000),
                     "look": pack_look(d.look)}
            self._said = seen
        self._sighting_pub.put(CaptureReport(
            camera_id=self.cfg.id, target_id=seen.target_id, timestamp_ms=timestamp_ms(seen.exposure),
            x_mm=round(p.x * 1000), y_mm=round(p.y * 1000),
            orientation_cdeg=to_cdeg(p.orientation_deg),
            expected_quality=min(max(seen.expected_quality, 0.0), 1.0), success=verdict is not None,
            **where).encode())

    def _seen_before(self, seen: Seen, d, gx: float, gy: float) -> Match | None:
        """The gate, ``observation_s`` after the exposure (see :meth:`deliver`) — a neighbour that
        captured the same person a moment before has said its sighting by then — and the
        sighting kept for the next close-ups."""
        if not d.look:
            return None
        now = self.clock.now()
        with self._gate_lock:
            match = self.seen_before.match(now, seen.target_id, gx, gy, seen.exposure, d.look, self.cfg.id)
            mine = Sighting(seen.target_id, self.cfg.id, gx, gy, seen.exposure, np.asarray(d.look))
            self.seen_before.heard(now, mine, None if match is None else match.person, judged=True)
        if match is None and self.seen_before.passed:
            log.info("target %d is no one seen before: %s", seen.target_id, "; ".join(self.seen_before.passed))
        if match is not None:
            self.counts["suppressed_seen_before"] += 1
            log.info("target %d is person %d seen before (by camera %d, %.1f s before, %.1f m from where he would "
                     "be, look %.2f): observed, not stored again", seen.target_id, match.person,
                     match.sighting.camera_id, seen.exposure - match.sighting.t, match.distance_m,
                     match.look_distance)
        return match

    def stats(self) -> dict:
        out = {"source": self.source, **dict(self.counts)}
        if self.counts["detections_run"]:
            out["detect_ms_mean"] = round(1000 * self.detect_s / self.counts["detections_run"], 2)
        if self.counts["observations_timed"]:  # where an observation's time goes: aim, image, detection (wall)
            out.update({f"{stage}_ms_mean": round(1000 * total / self.counts["observations_timed"], 1)
                        for stage, total in self.stage_s.items()})
        if self.counts["observations_ended"]:
            out["observing_ms_mean"] = round(1000 * self.observing_s / self.counts["observations_ended"], 1)
        if self.store is not None:
            out["store"] = vars(self.store.stats)
        if self.subscriber is not None:
            out["frames_received"] = self.subscriber.stats.received
        return out
