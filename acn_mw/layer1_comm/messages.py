"""The camera network's variable-size messages: msgpack maps with a ``"v"`` version key (DESIGN.md §4).

Each is a :class:`~acn_mw.codec.MsgpackMessage` whose ``SCHEMA`` gives one check per field:
``encode()`` refuses a value its check rejects, ``decode()`` raises only ``DecodeError``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acn_mw.codec import I32, U32, Bool, Bytes, Check, Float, Int, MsgpackMessage, Optional, Str
from acn_mw.layer1_comm.wire import MS_PER_DAY

TIMESTAMP = Int(0, MS_PER_DAY - 1)
NODE_ID = Int(*U32)
MM = Int(*I32)
MAX_JPEG_BYTES = 900_000
"""Largest close-up a capture report carries (the message stays under the codec's 1 MB)."""
MAX_LOOK_BINS = 1024
"""Most bins of a capture report's colour histogram."""


# --- messages shared by several layers --------------------------------------------------


@dataclass(frozen=True)
class CenterOfMovementUpdate(MsgpackMessage):
    """ENRA's COM message to the neighbours (Alg. 7 l. 35): the sender's new actuation range."""

    sender_id: int
    timestamp_ms: int
    com_x_mm: int
    com_y_mm: int
    actuation_radius_mm: int

    SCHEMA: ClassVar[dict[str, Check]] = {
        "sender_id": NODE_ID,
        "timestamp_ms": TIMESTAMP,
        "com_x_mm": MM,
        "com_y_mm": MM,
        "actuation_radius_mm": Int(0, U32[1]),
    }


@dataclass(frozen=True)
class CaptureReport(MsgpackMessage):
    """What a camera captured, for evaluation and for whoever wants the close-ups
    (``acn/<net>/capture/<id>``, DESIGN.md §5, §12).

    The camera's own belief: the world judges the capture by ground truth (DESIGN.md §8).
    ``expected_quality`` is the imaging quality the camera predicted for this capture. Version
    2 adds what the daemon's vision found: ``success`` (None where nobody looked, as in the
    simulator), the detector's ``score``, the close-up's path in the capture store
    (``image``: ``<camera>/<target>-<ms>.jpg``) and, when the camera is told to, its ``jpeg``.

    Keys added within version 2, for the cameras' "seen before" gate
    (:mod:`~acn_mw.layer2_positioning.seen_before`): where the confirmed person stood
    (``target_x_mm``, ``target_y_mm``), the close-up's colour histogram (``look``: one byte
    per bin, :func:`pack_look`) and ``seen_before``, the target id of the earlier capture of
    the same person when the camera found this one to repeat it (then nothing is stored).
    They are left out of the map when None, so a report without them is the same bytes as
    before, and the decoder takes a map without them; a decoder older than these keys
    refuses a map that has them (it refuses every unknown key).
    """

    VERSION: ClassVar[int] = 2
    LATER: ClassVar[tuple[str, ...]] = ("target_x_mm", "target_y_mm", "look", "seen_before")
    """The optional keys added within the version: absent from the map when None."""

    camera_id: int
    target_id: int
    timestamp_ms: int
    x_mm: int
    y_mm: int
    orientation_cdeg: int
    expected_quality: float
    success: bool | None = None
    score: float | None = None
    image: str | None = None
    jpeg: bytes | None = None
    target_x_mm: int | None = None
    target_y_mm: int | None = None
    look: bytes | None = None
    seen_before: int | None = None

    SCHEMA: ClassVar[dict[str, Check]] = {
        "camera_id": NODE_ID,
        "target_id": NODE_ID,
        "timestamp_ms": TIMESTAMP,
        "x_mm": MM,
        "y_mm": MM,
        "orientation_cdeg": Int(-18000, 18000),
        "expected_quality": Float(0.0, 1.0),
        "success": Optional(Bool()),
        "score": Optional(Float(-1e6, 1e6)),
        "image": Optional(Str(128)),
        "jpeg": Optional(Bytes(MAX_JPEG_BYTES)),
        "target_x_mm": Optional(MM),
        "target_y_mm": Optional(MM),
        "look": Optional(Bytes(MAX_LOOK_BINS)),
        "seen_before": Optional(NODE_ID),
    }

    def to_map(self) -> dict:
        out = super().to_map()
        for key in self.LATER:
            if out[key] is None:
                del out[key]
        return out

    @classmethod
    def from_map(cls, obj):
        if type(obj) is dict:
            obj = {**dict.fromkeys(cls.LATER), **obj}
        return super().from_map(obj)


def pack_look(look) -> bytes:
    """A histogram (sums to 1) as one byte per bin, its largest bin 255 (:func:`unpack_look`)."""
    values = [float(v) for v in look]
    top = max(values, default=0.0)
    if top <= 0:
        return b""
    return bytes(round(255 * v / top) for v in values)


def unpack_look(data: bytes) -> tuple[float, ...]:
    """The histogram :func:`pack_look` packed, summing to 1 again; () for none."""
    total = sum(data)
    return () if total == 0 else tuple(b / total for b in data)


@dataclass(frozen=True)
class CaptureJudgement(MsgpackMessage):
    """The simulated plant's answer to a camera's capture: what image processing will find.

    The world judges by ground truth (DESIGN.md §8): the target in the camera's actual field of
    view and the true imaging quality above q_min.
    """

    camera_id: int
    target_id: int
    success: bool
    quality: float

    SCHEMA: ClassVar[dict[str, Check]] = {
        "camera_id": NODE_ID,
        "target_id": NODE_ID,
        "success": Bool(),
        "quality": Float(0.0, 1.0),
    }
