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
    """

    VERSION: ClassVar[int] = 2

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
    }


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
