"""What the live map knows of the network, built from the wire alone (DESIGN.md §4, §5).

:class:`MapState` is fed the raw samples any Zenoh client of the network can hear — key
expression and payload bytes, and liveliness tokens — and decodes them with the project's own
decoders (:mod:`acn_mw.layer1_comm.wire`, :mod:`acn_mw.layer1_comm.messages`). Bad bytes,
unknown keys and payloads whose sender id differs from their key's id (DESIGN.md §12,
Security) are counted per channel and logged once per sender, never raised. Like the cores
it takes ``now`` at every entry point and reads no clock, so tests drive it by hand.

What it keeps:

- **cameras**, from heartbeats (position, orientation δ, span α, actuation radius, center of
  movement; thesis §4.2.3), ENRA COM updates (a new center and radius, §5.2.6) and liveliness
  (``node/<id>/alive``); a camera without a heartbeat for the TTL of Alg. 1, or whose token
  was withdrawn, is *silent*;
- **targets**, from perceivers' requests (``tr/*``) and cameras' TIMs (``tim/*/*``): the
  newest position by t_occ (compared modulo one day; the requests of several perceivers for
  one instant give one point), the velocity cameras estimated, a recent track, and whether the
  target is merely seen, scheduled by a camera, or observed. A target not heard of for
  ``target_silence_s`` leaves the map;
- **captures**, from capture reports (``capture/*``), with their outcome when the camera's
  TIMs tell it (observed → confirmed, released → failed) and a thumbnail when the capture
  store has one (set by the server, :meth:`MapState.attach_thumbnail`).

**A camera's DRofACN state is not on the wire** (Fig. 5.3; the heartbeat carries the pose, not
the state), so it is inferred from the camera's TIMs as Alg. 2–6 send them:

- a TIM with scheduled = 1, observed = 0 from camera *c* for target *t* (Alg. 3 l. 21–25):
  *c* is MOVING to *t*. If another camera was moving to *t* the lower id keeps it and the
  other goes IDLE, as Alg. 2 l. 17–21 resolves the conflict;
- a TIM with observed = 1 for *t* (Alg. 6 l. 6–9, or forwarded by a neighbour): every camera
  moving to *t* is IDLE (the observer is done, the others yield, Alg. 2 l. 16);
- a release, scheduled = 0 from *c* for its target (a failed capture, a better target, a
  target gone): *c* is IDLE;
- a capture report from *c*: *c* has just finished an OBSERVATION. The wire tells when an
  observation ends, not when it starts (arrival, Alg. 5 l. 5, sends nothing), so the map shows
  OBSERVATION for one observation period (1 s, §6.2.2) *after* the report, then IDLE.

A camera that moves to a target it never reaches without saying so (a lost TIM) stays MOVING
until its target leaves the map. A node-side status message (state, current target, on every
transition) would make all of this exact; the wire formats of DESIGN.md §4 do not have one.

Browsers are kept up to date by sequence numbers: every change stamps the changed camera,
target or capture with the next ``seq``, and :meth:`MapState.delta` gives everything stamped
after a browser's last ``seq`` — new track points only, and the ids of targets that left. A
browser too far behind (its ``seq`` older than the oldest remembered departure) gets
:meth:`MapState.snapshot` instead.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from dataclasses import dataclass, field

from acn_mw.config.map import MapConfig
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.messages import CaptureReport, CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import MS_PER_DAY, NO_CAMERA, TIM, DecodeError, Heartbeat
from acn_mw.layer3_coordination.states import State

log = logging.getLogger("acn.map")

IDLE, MOVING, OBSERVATION = State.IDLE.value, State.MOVING.value, State.OBSERVATION.value

SEEN, SCHEDULED, OBSERVED = "seen", "scheduled", "observed"
CONFIRMED, RELEASED = "confirmed", "released"

VERDICT_WINDOW_S = 3.0
"""A capture report and the TIM that tells its outcome travel on different keys, in either
order; they belong together when they arrive within this span."""

MAX_DEPARTURES = 10_000
"""Departed target ids remembered for browsers' deltas; one further behind gets a snapshot."""

CHANNELS = ("hb", "tim", "com", "tr", "capture", "alive")


def _newer(ts_ms: int, than_ms: int) -> bool:
    """Whether ``ts_ms`` is after ``than_ms``, both ms since midnight, modulo one day."""
    return 0 < (ts_ms - than_ms) % MS_PER_DAY < MS_PER_DAY // 2


def _m(mm: int) -> float:
    return round(mm / 1000.0, 3)


@dataclass(slots=True)
class CameraView:
    id: int
    seq: int = 0
    alive: bool = True
    has_pose: bool = False
    x: float = 0.0
    y: float = 0.0
    orientation_deg: float = 0.0
    span_deg: float = 0.0
    radius_m: float = 0.0
    com_x: float = 0.0
    com_y: float = 0.0
    heard: float | None = None  # last heartbeat
    state: str = IDLE
    target: int | None = None  # the target it is MOVING to
    observing_until: float = 0.0
    verdict: tuple[int, str, float] | None = None  # (target, confirmed/released, when) from its TIMs

    def to_json(self) -> dict:
        return {"id": self.id, "alive": self.alive, "pose": self.has_pose, "x": self.x, "y": self.y,
                "heading": self.orientation_deg, "span": self.span_deg, "radius": self.radius_m,
                "cx": self.com_x, "cy": self.com_y, "state": self.state, "target": self.target}


@dataclass(slots=True)
class TargetView:
    id: int
    seq: int = 0
    status: str = SEEN
    camera: int | None = None  # the camera that scheduled or observed it
    vx: float = 0.0
    vy: float = 0.0
    heard: float = 0.0
    t_occ_ms: int | None = None  # of the newest point
    points: deque = field(default_factory=deque)  # (seq, now, x, y)

    def to_json(self, since: int) -> dict:
        return {"id": self.id, "status": self.status, "camera": self.camera, "vx": self.vx, "vy": self.vy,
                "points": [[t, x, y] for seq, t, x, y in self.points if seq > since]}


@dataclass(slots=True)
class CaptureView:
    number: int
    camera: int
    target: int
    at: float  # when the report arrived
    timestamp_ms: int
    x: float
    y: float
    orientation_deg: float
    expected_quality: float
    seq: int = 0
    outcome: str | None = None
    thumbnail: str | None = None
    quality: float | None = None  # from the capture store's sidecar
    score: float | None = None

    def to_json(self) -> dict:
        return {"n": self.number, "camera": self.camera, "target": self.target, "t": self.at,
                "ms": self.timestamp_ms, "x": self.x, "y": self.y, "heading": self.orientation_deg,
                "expected_quality": round(self.expected_quality, 3), "outcome": self.outcome,
                "thumbnail": self.thumbnail, "quality": self.quality, "score": self.score}


class MapState:
    def __init__(self, cfg: MapConfig):
        self.cfg = cfg
        self.prefix = f"acn/{cfg.network}/"
        self.seq = 0
        self.cameras: dict[int, CameraView] = {}
        self.targets: dict[int, TargetView] = {}
        self.captures: deque[CaptureView] = deque(maxlen=cfg.max_captures)
        self.captures_total = 0
        self.outcomes: Counter[str] = Counter()  # captures confirmed / released, as their TIMs told
        self.departures: deque[tuple[int, int]] = deque()  # (seq, target id)
        self.departures_floor = 0
        self.received: Counter[str] = Counter()
        self.errors: Counter[str] = Counter()
        self.last_error: str | None = None
        self._warned: set[tuple[str, str]] = set()

    # --- input: samples as heard on the network ---------------------------------------------

    def receive(self, now: float, key: str, payload: bytes) -> None:
        """One sample of ``acn/<net>/{hb,tim,com}/<cell>/<id>``, ``tr/<p>`` or ``capture/<id>``."""
        parts = key.removeprefix(self.prefix).split("/") if key.startswith(self.prefix) else []
        channel = parts[0] if parts else "?"
        shape_ok = (channel in keys.CAMERA_CHANNELS and len(parts) == 3) or (
            channel in ("tr", "capture") and len(parts) == 2)
        sender = keys.parse_sender(key) if shape_ok else None
        if sender is None:
            self._bad(channel if channel in CHANNELS else "?", key, f"{key}: not a key of network "
                      f"{self.cfg.network!r} this map reads")
            return
        self.received[channel] += 1
        try:
            if channel == "hb":
                self._heartbeat(now, sender, Heartbeat.decode(payload))
            elif channel == "com":
                self._com(sender, CenterOfMovementUpdate.decode(payload))
            elif channel == "tim":
                self._tim(now, sender, TIM.decode(payload), from_perceiver=False)
            elif channel == "tr":
                self._tim(now, sender, TIM.decode(payload), from_perceiver=True)
            else:
                self._capture(now, sender, CaptureReport.decode(payload))
        except DecodeError as exc:
            self._bad(channel, key, f"{key}: {exc}")

    def alive(self, now: float, key: str, present: bool) -> None:
        """A liveliness token ``acn/<net>/node/<id>/alive`` appeared (PUT) or went (DELETE)."""
        parts = key.removeprefix(self.prefix).split("/") if key.startswith(self.prefix) else []
        node = keys.parse_sender(parts[1]) if len(parts) == 3 and parts[0] == "node" and parts[2] == "alive" else None
        if node is None:
            self._bad("alive", key, f"{key}: not a liveliness token of network {self.cfg.network!r}")
            return
        self.received["alive"] += 1
        cam = self._camera(node)
        alive = present and (cam.heard is None or now - cam.heard <= self.cfg.camera_ttl_s)
        if alive != cam.alive:
            cam.alive = alive
            if not alive:
                cam.state, cam.target = IDLE, None
            self._stamp(cam)

    def _bad(self, channel: str, key: str, text: str) -> None:
        self.errors[channel] += 1
        self.last_error = text
        sender = key.removesuffix("/alive").rsplit("/", 1)[-1]
        if (channel, sender) not in self._warned:
            self._warned.add((channel, sender))
            log.warning("dropping %s (further ones from %s are counted only)", text, sender)

    # --- the messages -------------------------------------------------------------------

    def _heartbeat(self, now: float, sender: int, hb: Heartbeat) -> None:
        if hb.sender_id != sender:
            raise DecodeError(f"Heartbeat.sender_id: {hb.sender_id} differs from the key's id {sender}")
        cam = self._camera(sender)
        pose = (_m(hb.x_mm), _m(hb.y_mm), hb.orientation_cdeg / 100.0, hb.span_cdeg / 100.0,
                _m(hb.actuation_radius_mm), _m(hb.com_x_mm), _m(hb.com_y_mm))
        cam.heard = now
        if not cam.has_pose or not cam.alive or pose != (cam.x, cam.y, cam.orientation_deg, cam.span_deg,
                                                          cam.radius_m, cam.com_x, cam.com_y):
            (cam.x, cam.y, cam.orientation_deg, cam.span_deg, cam.radius_m, cam.com_x, cam.com_y) = pose
            cam.has_pose = cam.alive = True
            self._stamp(cam)

    def _com(self, sender: int, com: CenterOfMovementUpdate) -> None:
        if com.sender_id != sender:
            raise DecodeError(f"CenterOfMovementUpdate.sender_id: {com.sender_id} differs from the key's id {sender}")
        cam = self._camera(sender)
        cam.com_x, cam.com_y, cam.radius_m = _m(com.com_x_mm), _m(com.com_y_mm), _m(com.actuation_radius_mm)
        self._stamp(cam)

    def _tim(self, now: float, sender: int, tim: TIM, from_perceiver: bool) -> None:
        target = self.targets.get(tim.target_id)
        if target is None:
            target = self.targets[tim.target_id] = TargetView(tim.target_id)
        target.heard = now
        if target.t_occ_ms is None or _newer(tim.t_occ_ms, target.t_occ_ms):
            self.seq += 1
            target.points.append((self.seq, now, _m(tim.x_mm), _m(tim.y_mm)))
            target.t_occ_ms = tim.t_occ_ms
            target.seq = self.seq
        if from_perceiver:
            return
        velocity = (_m(tim.vx_mm_s), _m(tim.vy_mm_s))
        if velocity != (0.0, 0.0) and velocity != (target.vx, target.vy):  # 0: unknown (DESIGN.md §4)
            target.vx, target.vy = velocity
            self._stamp(target)
        actor = tim.camera_id if tim.camera_id != NO_CAMERA else sender
        if tim.observed:
            self._observed(now, target, actor)
        elif tim.scheduled:
            self._scheduled(target, actor)
        else:
            self._released(now, target, actor)

    def _scheduled(self, target: TargetView, actor: int) -> None:
        """Alg. 3 l. 21–25 at ``actor``; Alg. 2 l. 17–21 between it and any rival."""
        winner = actor
        for cam in self.cameras.values():
            if cam.target == target.id and cam.id != actor:
                if cam.id < actor:
                    winner = cam.id
                else:
                    cam.state, cam.target = IDLE, None
                    self._stamp(cam)
        if winner == actor:
            cam = self._camera(actor)
            if cam.state != MOVING or cam.target != target.id:
                cam.state, cam.target = MOVING, target.id
                self._stamp(cam)
        if target.status != OBSERVED and (target.status != SCHEDULED or target.camera != winner):
            target.status, target.camera = SCHEDULED, winner
            self._stamp(target)

    def _observed(self, now: float, target: TargetView, actor: int) -> None:
        """Alg. 6 l. 6–9 (or a neighbour forwarding it): the target is done; whoever chased it stops."""
        for cam in self.cameras.values():
            if cam.target == target.id:
                cam.state, cam.target = IDLE, None
                self._stamp(cam)
        if target.status != OBSERVED or target.camera != actor:
            target.status, target.camera = OBSERVED, actor
            self._stamp(target)
        self._verdict(now, actor, target.id, CONFIRMED)

    def _released(self, now: float, target: TargetView, actor: int) -> None:
        cam = self.cameras.get(actor)
        if cam is not None and cam.target == target.id:
            cam.state, cam.target = IDLE, None
            self._stamp(cam)
        if target.status == SCHEDULED and target.camera == actor:
            target.status, target.camera = SEEN, None
            self._stamp(target)
        self._verdict(now, actor, target.id, RELEASED)

    def _verdict(self, now: float, camera: int, target: int, outcome: str) -> None:
        """The outcome of ``camera``'s capture of ``target``, reported before or after this."""
        for capture in reversed(self.captures):
            if now - capture.at > VERDICT_WINDOW_S:
                break
            if capture.camera == camera and capture.target == target and capture.outcome is None:
                capture.outcome = outcome
                self.outcomes[outcome] += 1
                self._stamp(capture)
                return
        self._camera(camera).verdict = (target, outcome, now)

    def _capture(self, now: float, sender: int, report: CaptureReport) -> None:
        if report.camera_id != sender:
            raise DecodeError(f"CaptureReport.camera_id: {report.camera_id} differs from the key's id {sender}")
        cam = self._camera(sender)
        self.captures_total += 1
        capture = CaptureView(self.captures_total, sender, report.target_id, now, report.timestamp_ms,
                              _m(report.x_mm), _m(report.y_mm), report.orientation_cdeg / 100.0,
                              report.expected_quality)
        if cam.verdict is not None and cam.verdict[0] == report.target_id and now - cam.verdict[2] <= VERDICT_WINDOW_S:
            capture.outcome = cam.verdict[1]
            self.outcomes[capture.outcome] += 1
            cam.verdict = None
        self.captures.append(capture)
        self._stamp(capture)
        if cam.target == report.target_id or cam.target is None:
            cam.state, cam.target, cam.observing_until = OBSERVATION, None, now + self.cfg.observation_s
            self._stamp(cam)

    def attach_thumbnail(self, capture: CaptureView, url: str, quality: float | None, score: float | None) -> None:
        capture.thumbnail, capture.quality, capture.score = url, quality, score
        self._stamp(capture)

    # --- time ---------------------------------------------------------------------------

    def expire(self, now: float) -> None:
        """Targets fall silent and leave, tracks shorten, cameras fall silent, OBSERVATION ends."""
        for target in [t for t in self.targets.values() if now - t.heard > self.cfg.target_silence_s]:
            del self.targets[target.id]
            self.seq += 1
            self.departures.append((self.seq, target.id))
            for cam in self.cameras.values():
                if cam.target == target.id:
                    cam.state, cam.target = IDLE, None
                    self._stamp(cam)
        while len(self.departures) > MAX_DEPARTURES:
            self.departures_floor = self.departures.popleft()[0]
        horizon = now - self.cfg.track_s
        for target in self.targets.values():
            while len(target.points) > 1 and target.points[0][1] < horizon:
                target.points.popleft()
        for cam in self.cameras.values():
            if cam.state == OBSERVATION and now >= cam.observing_until:
                cam.state = IDLE
                self._stamp(cam)
            if cam.alive and cam.heard is not None and now - cam.heard > self.cfg.camera_ttl_s:
                cam.alive, cam.state, cam.target = False, IDLE, None
                self._stamp(cam)

    # --- output -------------------------------------------------------------------------

    def snapshot(self, now: float) -> dict:
        """Everything, for a browser that has nothing yet."""
        out = self.delta(0, now)
        out["type"] = "snapshot"
        out["config"] = {"network": self.cfg.network, "track_s": self.cfg.track_s,
                         "view_depth_m": self.cfg.view_depth_m, "observation_s": self.cfg.observation_s,
                         "capture_store": self.cfg.captures is not None}
        del out["departed"]
        return out

    def delta(self, since: int, now: float) -> dict:
        """What changed after ``since``: the browser's last ``seq`` (see :meth:`needs_snapshot`)."""
        return {
            "type": "update",
            "seq": self.seq,
            "now": round(now, 3),
            "cameras": [c.to_json() for c in self.cameras.values() if c.seq > since],
            "targets": [t.to_json(since) for t in self.targets.values() if t.seq > since],
            "departed": [tid for seq, tid in self.departures if seq > since],
            "captures": [c.to_json() for c in self.captures if c.seq > since],
            "stats": self.stats(),
        }

    def needs_snapshot(self, since: int) -> bool:
        return since < self.departures_floor

    def stats(self) -> dict:
        return {"received": dict(self.received), "messages": sum(self.received.values()),
                "errors": dict(self.errors), "last_error": self.last_error, "captures": self.captures_total,
                "confirmed": self.outcomes[CONFIRMED], "failed": self.outcomes[RELEASED]}

    # --- helpers ------------------------------------------------------------------------

    def _camera(self, node_id: int) -> CameraView:
        cam = self.cameras.get(node_id)
        if cam is None:
            cam = self.cameras[node_id] = CameraView(node_id)
            self._stamp(cam)
        return cam

    def _stamp(self, entity: CameraView | TargetView | CaptureView) -> None:
        self.seq += 1
        entity.seq = self.seq
