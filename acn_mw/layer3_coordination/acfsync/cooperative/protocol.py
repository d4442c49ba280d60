"""Cooperative frame synchronisation between view neighbours (thesis Alg. 10–11, §5.3.4).

A sans-IO core, one per camera, run by the clock task. It is fed every :class:`SaliencySample`
the saliency core returns (:meth:`CooperativeSync.on_frame`), every message heard on the view
neighbours' ``acn/<net>/sync/<id>``, decoded by the camera core (:meth:`on_message`), and its
timer (:meth:`handle_timer` at :meth:`get_timer`); each call returns actions of the layer's one
vocabulary (:mod:`acn_mw.layer3_coordination.actions`): :class:`SendSync` (published on the
camera's own sync key), :class:`AdjustClock` (mode ``"cooperative"``: the step of the local
clock, which the clock task also applies to the saliency core's time stamps) and
:class:`SyncOutcome`.

**Initiator** (Alg. 10). The Reconfiguration Manager :meth:`arm`\\ s it with a neighbour when
a resynchronisation is due. At the next salient event (S > δ_s while Listening) it waits
``send_delay_frames`` so the event sits mid-window, then sends a :class:`SyncRequest` with its
last d values, and waits ``reply_timeout_s`` for the reply.

**Responder** (Alg. 11). A request from a view neighbour, received while Listening, is
answered once ``d − 1`` further frames are in: the reply holds the last 3d − 2 values, which
cover the request's d values at every lag of ±(d−1) (full overlap, the thesis's Ψ). Moving,
or not sharing the sender's view, it declines.

**Both** then compute Δt_max = argmax Ψ (Eq. 5.9) from the very same two curves — the
request's and the reply's, as sent — over lags centred on the offset the request's send time
suggests (the responder puts that centre into the reply), so both get the same θ (the
responder's clock minus the initiator's) and step complementary halves of it (``correction =
"split"``) or let the responder step it all (``"responder"``); a node whose clock is a
reference (beacon-set) never steps. An offset below ``min_certainty`` is not applied.

The initiator's states and their transitions are the table :data:`TRANSITIONS`; an event
not in it raises :class:`SyncProtocolError` naming state and event (like h11's ``_state``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from acn_mw.layer1_comm.wire import MS_PER_DAY, timestamp_ms
from acn_mw.layer3_coordination.acfsync.cooperative.correlation import Correlation, correlate
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyCurve, SaliencySample
from acn_mw.layer1_comm.sync_messages import BROADCAST, SyncReply, SyncRequest
from acn_mw.layer3_coordination.actions import AdjustClock, SendSync, SyncOutcome


class State(str, Enum):
    IDLE = "idle"
    ARMED = "armed"
    EVENT_PENDING = "event_pending"
    AWAITING_REPLY = "awaiting_reply"


class Event(str, Enum):
    ARM = "arm"
    DISARM = "disarm"
    SALIENT_EVENT = "salient_event"
    MOVING = "moving"
    SEND_DUE = "send_due"
    REPLY = "reply"
    DECLINED = "declined"
    TIMEOUT = "timeout"
    YIELD = "yield"
    """The peer's request crossed ours and its id is lower: we answer it instead."""


S, E = State, Event
TRANSITIONS: dict[tuple[State, Event], State] = {
    (S.IDLE, E.ARM): S.ARMED,
    (S.IDLE, E.DISARM): S.IDLE,
    (S.IDLE, E.MOVING): S.IDLE,
    (S.ARMED, E.ARM): S.ARMED,
    (S.ARMED, E.DISARM): S.IDLE,
    (S.ARMED, E.MOVING): S.ARMED,
    (S.ARMED, E.SALIENT_EVENT): S.EVENT_PENDING,
    (S.EVENT_PENDING, E.ARM): S.EVENT_PENDING,
    (S.EVENT_PENDING, E.DISARM): S.IDLE,
    (S.EVENT_PENDING, E.MOVING): S.ARMED,
    (S.EVENT_PENDING, E.SEND_DUE): S.AWAITING_REPLY,
    (S.AWAITING_REPLY, E.ARM): S.AWAITING_REPLY,
    (S.AWAITING_REPLY, E.DISARM): S.IDLE,
    (S.AWAITING_REPLY, E.MOVING): S.AWAITING_REPLY,
    (S.AWAITING_REPLY, E.REPLY): S.IDLE,
    (S.AWAITING_REPLY, E.DECLINED): S.ARMED,
    (S.AWAITING_REPLY, E.TIMEOUT): S.ARMED,
    (S.AWAITING_REPLY, E.YIELD): S.ARMED,
}


class SyncProtocolError(RuntimeError):
    def __init__(self, state: State, event: Event):
        super().__init__(f"ACFSync mode 2: event {event.value!r} is not allowed in state {state.value!r}")
        self.state, self.event = state, event


Action = SendSync | AdjustClock | SyncOutcome


# --- the shared measurement ---------------------------------------------------------------


def _seconds(ts_ms: tuple[int, ...], anchor_ms: int) -> np.ndarray:
    """Time stamps relative to ``anchor_ms``, unwrapped across midnight, seconds."""
    ts = np.asarray(ts_ms, np.int64)
    return ((ts - anchor_ms + MS_PER_DAY // 2) % MS_PER_DAY - MS_PER_DAY // 2) / 1000.0


def measure(request: SyncRequest, reply: SyncReply, horizon: int, zero_mean: bool,
            centre_frames: int) -> Correlation:
    """Ψ of the request's curve (A, the initiator) against the reply's (B): θ = B − A clocks.

    A pure function of the two messages, so initiator and responder get the same result."""
    period = request.frame_period_us / 1e6
    anchor = request.timestamps_ms[0]
    return correlate(_seconds(request.timestamps_ms, anchor), np.asarray(request.saliency),
                     _seconds(reply.timestamps_ms, anchor), np.asarray(reply.saliency),
                     period, horizon - 1, centre_s=centre_frames * period, zero_mean=zero_mean)


def _curve_ms(curve: SaliencyCurve, n: int) -> tuple[tuple[int, ...], tuple[float, ...]]:
    ts, vs = curve.last(n)
    return tuple(timestamp_ms(t) for t in ts), tuple(float(max(v, 0.0)) for v in vs)


# --- the core -------------------------------------------------------------------------------


@dataclass
class _Pending:
    """A request we answer once ``frames_left`` more frames are in."""

    request: SyncRequest
    centre_frames: int
    frames_left: int


@dataclass
class CooperativeSync:
    node_id: int
    config: SyncSection
    curve: SaliencyCurve
    """The saliency core's FIFO (read only)."""
    state: State = State.IDLE
    reference: bool = False
    """This node's clock is a reference (just set by a beacon): it never steps."""
    view_neighbours: set[int] = field(default_factory=set)
    peer: int = BROADCAST
    _sequence: int = 0
    _frames_to_send: int = 0
    _sent: SyncRequest | None = None
    _deadline: float | None = None
    _pending: list[_Pending] = field(default_factory=list)
    _listening: bool = False

    # --- the table -------------------------------------------------------------------------

    def _fire(self, event: Event) -> None:
        try:
            self.state = TRANSITIONS[(self.state, event)]
        except KeyError:
            raise SyncProtocolError(self.state, event) from None

    # --- inputs from the Reconfiguration Manager -------------------------------------------

    def arm(self, now: float, peer: int = BROADCAST) -> list[Action]:
        """A resynchronisation is due: sync with ``peer`` (a view neighbour) at the next event."""
        self.peer = peer
        self._fire(Event.ARM)
        return []

    def disarm(self, now: float) -> list[Action]:
        self._fire(Event.DISARM)
        self._sent, self._deadline = None, None
        return []

    def set_view_neighbours(self, ids: set[int]) -> None:
        """Neighbours whose field of view overlaps ours (Alg. 11 l. 2, isNeighbor)."""
        self.view_neighbours = set(ids)

    def on_clock_step(self, delta_s: float) -> None:
        if self._deadline is not None:
            self._deadline += delta_s

    # --- frames -----------------------------------------------------------------------------

    def on_frame(self, now: float, sample: SaliencySample) -> list[Action]:
        """After every frame the saliency core processed (Alg. 10 l. 6)."""
        if sample.duplicate:
            return []
        actions: list[Action] = []
        self._listening = sample.state is MotionState.LISTENING
        if not self._listening and self.state in (State.ARMED, State.EVENT_PENDING):
            self._fire(Event.MOVING)
        if self.state is State.ARMED and sample.event:
            self._fire(Event.SALIENT_EVENT)
            self._frames_to_send = self.config.send_delay_frames
        elif self.state is State.EVENT_PENDING:
            self._frames_to_send -= 1
        if self.state is State.EVENT_PENDING and self._frames_to_send <= 0:
            actions += self._send_request(now)
        for pending in list(self._pending):
            if not self._listening:
                self._pending.remove(pending)
                actions.append(SendSync(self._reply(now, pending.request, False, 0)))
                actions.append(SyncOutcome(False, pending.request.sender_id, "responder", reason="moving"))
                continue
            pending.frames_left -= 1
            if pending.frames_left <= 0:
                self._pending.remove(pending)
                actions += self._answer(now, pending)
        return actions

    def _send_request(self, now: float) -> list[Action]:
        self._fire(Event.SEND_DUE)
        self._sequence = (self._sequence + 1) & 0xFFFFFFFF
        ts, vs = _curve_ms(self.curve, self.config.horizon_frames)
        self._sent = SyncRequest("request", self.node_id, self.peer, self._sequence, timestamp_ms(now),
                                 round(self.config.frame_period_s * 1e6), self.reference, ts, vs)
        self._deadline = now + self.config.reply_timeout_s
        return [SendSync(self._sent)]

    def _reply(self, now: float, request: SyncRequest, accepted: bool, centre: int) -> SyncReply:
        ts, vs = _curve_ms(self.curve, self.config.history_frames) if accepted else ((), ())
        return SyncReply("reply", self.node_id, request.sender_id, request.sequence, timestamp_ms(now), accepted,
                         self.reference, centre, ts, vs)

    # --- messages ---------------------------------------------------------------------------

    def on_message(self, now: float, message: SyncRequest | SyncReply) -> list[Action]:
        if message.sender_id == self.node_id or message.receiver_id not in (self.node_id, BROADCAST):
            return []
        if isinstance(message, SyncRequest):
            return self._on_request(now, message)
        return self._on_reply(now, message)

    def _on_request(self, now: float, request: SyncRequest) -> list[Action]:
        addressed = request.receiver_id == self.node_id
        if request.sender_id not in self.view_neighbours:
            return [SendSync(self._reply(now, request, False, 0))] if addressed else []
        actions: list[Action] = []
        if self.state is State.AWAITING_REPLY and self._sent is not None and request.sender_id < self.node_id \
                and self._sent.receiver_id in (request.sender_id, BROADCAST):
            self._fire(Event.YIELD)
            self._sent, self._deadline = None, None
        elif self.state is State.AWAITING_REPLY and request.sender_id > self.node_id:
            return [SendSync(self._reply(now, request, False, 0))]
        if not self._listening:
            return actions + [SendSync(self._reply(now, request, False, 0)),
                              SyncOutcome(False, request.sender_id, "responder", reason="moving")]
        centre = 0
        if self.config.coarse_from_message_time:
            sent = (request.sent_ms - timestamp_ms(now) + MS_PER_DAY // 2) % MS_PER_DAY - MS_PER_DAY // 2
            centre = round(-sent / 1000.0 / self.config.frame_period_s)
        self._pending.append(_Pending(request, centre, self.config.horizon_frames - 1))
        return actions

    def _answer(self, now: float, pending: _Pending) -> list[Action]:
        reply = self._reply(now, pending.request, True, pending.centre_frames)
        actions: list[Action] = [SendSync(reply)]
        return actions + self._conclude(pending.request, reply, "responder")

    def _on_reply(self, now: float, reply: SyncReply) -> list[Action]:
        sent = self._sent
        if self.state is not State.AWAITING_REPLY or sent is None or reply.sequence != sent.sequence:
            return []
        if sent.receiver_id not in (reply.sender_id, BROADCAST):
            return []
        if not reply.accepted or not reply.timestamps_ms:
            self._fire(Event.DECLINED)
            self._sent, self._deadline = None, None
            return [SyncOutcome(False, reply.sender_id, "initiator", reason="declined")]
        self._sent, self._deadline = None, None
        actions = self._conclude(sent, reply, "initiator")
        ok = any(isinstance(a, SyncOutcome) and a.ok for a in actions)
        self._fire(Event.REPLY if ok else Event.DECLINED)
        return actions

    def _conclude(self, request: SyncRequest, reply: SyncReply, role: str) -> list[Action]:
        """Both sides: Ψ, then the share of θ this node steps."""
        peer = reply.sender_id if role == "initiator" else request.sender_id
        try:
            corr = measure(request, reply, self.config.horizon_frames, self.config.zero_mean, reply.centre_frames)
        except ValueError as exc:
            return [SyncOutcome(False, peer, role, reason=f"curves unusable: {exc}")]
        theta, cert = corr.offset_s, corr.certainty
        if cert < self.config.min_certainty:
            return [SyncOutcome(False, peer, role, theta, cert, reason="low certainty")]
        initiator_ref, responder_ref = request.reference, reply.reference
        if initiator_ref == responder_ref:
            share = 0.5 if self.config.correction == "split" else (1.0 if role == "responder" else 0.0)
        else:
            share = 1.0 if (role == "responder") == initiator_ref else 0.0
        # θ is responder − initiator: the responder steps back, the initiator forward.
        delta = -share * theta if role == "responder" else share * theta
        actions: list[Action] = []
        if share > 0:
            actions.append(AdjustClock(delta, "cooperative", theta, peer))
        actions.append(SyncOutcome(True, peer, role, theta, cert))
        if role == "responder" and self.state is not State.IDLE:
            self.disarm(0.0)  # synchronised: our own pending request is moot
        return actions

    # --- timer ------------------------------------------------------------------------------

    def get_timer(self) -> float | None:
        return self._deadline

    def handle_timer(self, now: float) -> list[Action]:
        if self._deadline is None or now < self._deadline:
            return []
        peer = self._sent.receiver_id if self._sent else self.peer
        self._fire(Event.TIMEOUT)
        self._sent, self._deadline = None, None
        return [SyncOutcome(False, peer, "initiator", reason="no reply")]
