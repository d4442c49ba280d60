"""ACFSync mode 2 messages on ``acn/<net>/sync/<sender id>`` (thesis Alg. 10–11; DESIGN.md §4–5).

Both are msgpack maps (:class:`~acn_mw.layer1_comm.messages.MsgpackMessage`) carrying a
saliency curve: its values and, per value, the local-clock time stamp of the frame (ms since
midnight of the sender's clock, DESIGN.md §6). ``kind`` tells them apart on the one key.

- :class:`SyncRequest` — Alg. 10 l. 10: a node saw a salient event and sends its last d values.
- :class:`SyncReply` — Alg. 11 l. 3: the neighbour answers with its own curve (3d − 2 values,
  covering the request's for every lag of ±(d−1)), or declines (``accepted`` false: it is
  Moving, or does not share the sender's view).

:func:`decode_sync` turns any bytes into one of them or raises ``DecodeError``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acn_mw.codec import U32, Bool, Check, DecodeError, EncodeError, Float, Int, List, MsgpackMessage, Str, unpack
from acn_mw.layer1_comm.messages import NODE_ID, TIMESTAMP

MAX_CURVE = 4096
SALIENCY = Float(0.0, 1e6)
BROADCAST = 0xFFFFFFFF
"""``receiver_id`` of a request meant for every neighbour sharing the sender's view."""


def _curve_lengths_match(message) -> None:
    if len(message.timestamps_ms) != len(message.saliency):
        raise EncodeError(f"{type(message).__name__}.saliency: {len(message.timestamps_ms)} time stamps for "
                         f"{len(message.saliency)} saliency values")


@dataclass(frozen=True)
class SyncRequest(MsgpackMessage):
    """A salient event: the sender's saliency curve, to be correlated by its view neighbours."""

    kind: str
    sender_id: int
    receiver_id: int
    sequence: int
    sent_ms: int
    frame_period_us: int
    reference: bool
    """The sender's clock is a reference (set by a beacon, mode 1): the receiver adopts it."""
    timestamps_ms: tuple[int, ...]
    saliency: tuple[float, ...]

    SCHEMA: ClassVar[dict[str, Check]] = {
        "kind": Str(16, ("request",)),
        "sender_id": NODE_ID,
        "receiver_id": NODE_ID,
        "sequence": Int(*U32),
        "sent_ms": TIMESTAMP,
        "frame_period_us": Int(1, 10_000_000),
        "reference": Bool(),
        "timestamps_ms": List(TIMESTAMP, MAX_CURVE, 1),
        "saliency": List(SALIENCY, MAX_CURVE, 1),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        _curve_lengths_match(self)


@dataclass(frozen=True)
class SyncReply(MsgpackMessage):
    """The answer to request ``sequence`` of ``receiver_id``: the replier's curve, or a refusal."""

    kind: str
    sender_id: int
    receiver_id: int
    sequence: int
    sent_ms: int
    accepted: bool
    reference: bool
    centre_frames: int
    """Centre of the lag search the replier used (from the request's send time), frames."""
    timestamps_ms: tuple[int, ...]
    saliency: tuple[float, ...]

    SCHEMA: ClassVar[dict[str, Check]] = {
        "kind": Str(16, ("reply",)),
        "sender_id": NODE_ID,
        "receiver_id": NODE_ID,
        "sequence": Int(*U32),
        "sent_ms": TIMESTAMP,
        "accepted": Bool(),
        "reference": Bool(),
        "centre_frames": Int(-1_000_000, 1_000_000),
        "timestamps_ms": List(TIMESTAMP, MAX_CURVE, 0),
        "saliency": List(SALIENCY, MAX_CURVE, 0),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        _curve_lengths_match(self)


KINDS: dict[str, type[MsgpackMessage]] = {"request": SyncRequest, "reply": SyncReply}


def decode_sync(data: bytes) -> SyncRequest | SyncReply:
    """One sync message from bytes; anything malformed raises ``DecodeError`` naming the field."""
    obj = unpack(data, "sync message")
    if type(obj) is not dict:
        raise DecodeError(f"sync message: expected a msgpack map, got {type(obj).__name__}")
    kind = obj.get("kind")
    cls = KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError(f"sync message.kind: {kind!r} is not one of {', '.join(KINDS)}")
    try:
        return cls.from_map(obj)
    except EncodeError as exc:  # the curve-length check of __post_init__
        raise DecodeError(str(exc)) from None
