"""The actuator socket protocol: one interface to every position drive (thesis §4.2.2).

"A socket-based communication scheme is used as unified interface" between a node's Layer 0
and the standalone process that controls its position drive — the Axis VAPIX bridge
(``acn actuator --driver axis``), the ONVIF bridge (``--driver onvif``) or the simulated
plant (``acn world``, ``acn actuator --driver sim``). The same bytes flow over TCP (``HOST:PORT``) or a Unix socket (a path).

Framing: every message is a 4-byte big-endian unsigned length N, 1 ≤ N ≤
:data:`MAX_FRAME_BYTES`, then N bytes holding one msgpack map with ``"v"`` (version, 2) and
``"op"`` (the message type), then the message's fields (DESIGN.md §4: variable-size messages
are msgpack maps with a ``"v"`` key). Units are those of the wire (DESIGN.md §4): positions mm,
angles centidegrees; zoom is in the device's own steps (Axis: 1 … 9999); continuous speeds
are percent of the drive's maximum, −100 … 100 (as Axis's ``continuouspantiltmove``).

Client → server, each with a request ``id`` (1 … 2³²−1) echoed by its reply:

=============== ==========================================================================
``move_to``     go to (x, y, z) and turn to orientation α, and zoom to ``zoom`` when given;
                a PTZ head ignores x, y, z
``absolute``    absolute pan / tilt / zoom (each optional)
``relative``    pan / tilt / zoom by an offset (each optional)
``continuous``  pan / tilt / zoom at a speed until ``stop`` or another command
``stop``        stop every motion
``query``       the drive's state: pose, moving / arrived, limits
``presets``     the camera's stored presets (answered by ``preset_list``)
``goto_preset`` go to a preset by its ``token``
``set_preset``  store the current position as preset ``name`` (over ``token`` if given;
                answered by ``preset_set`` with the preset's token)
=============== ==========================================================================

``move_to`` may carry a ``goal`` (u32, the node's own id of that motion, or nil): every event
the server pushes carries the ``goal`` of the last ``move_to`` it accepted, nil once another
command replaced it — so a node tells the arrival of its current motion from a late one of a
motion it has since replaced (version 2; version 1 had no ``goal`` and no velocity).
A drive without presets (Axis, sim) answers the preset ops with ``error`` code
``unsupported``.

Server → client: ``ok`` (with ``eta_ms``, the expected time to the goal, when known),
``status`` (the reply to ``query``), ``preset_list``, ``preset_set``, ``error`` (``code`` and a ``message`` naming the bad
value; ``id`` 0 when the request's id could not be read), and ``event`` — pushed to every
connected client without a request: ``moving`` (a motion started), ``arrived`` (the goal pose
was reached), ``stopped`` (at rest short of the goal, after ``stop``), with the drive's state
(pose, the velocity ``vx_mm_s``/``vy_mm_s`` of a node that translates, head, flags, limits).

Decoding is strict (:class:`~acn_mw.codec.MsgpackMessage`): a bad frame raises
:class:`~acn_mw.codec.DecodeError` naming the field, and nothing else.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import msgpack

from acn_mw.codec import I32, U32, Bool, Check, DecodeError, Int, List, MsgpackMessage, Optional, Str, unpack

MAX_FRAME_BYTES = 64 * 1024
"""Largest frame payload accepted; a bigger length prefix loses the framing and closes the link."""

LENGTH = struct.Struct(">I")

MM = Int(*I32)
REQUEST_ID = Int(1, U32[1])
ANGLE = Int(-18000, 18000)
PAN = Int(-36000, 36000)
ZOOM = Int(0, 99_999)
SPEED = Int(-100, 100)
ETA_MS = Int(0, U32[1])
GOAL = Optional(Int(*U32))
TOKEN = Str(64)  # ONVIF's ReferenceToken and Name are at most 64 characters
NAME = Str(64)
MAX_PRESETS = 128
"""Presets one ``preset_list`` carries: 128 of the longest entries still fit in a frame."""

DRIVERS = ("sim", "axis", "onvif", "eptz")
KINDS = ("mobile", "ptz")
EVENTS = ("moving", "arrived", "stopped")
ERROR_CODES = ("bad_request", "unsupported", "out_of_range", "device", "auth", "timeout", "unreachable", "internal",
               "busy")


class FrameError(ValueError):
    """A length prefix outside 1 … MAX_FRAME_BYTES: the stream cannot be resynchronised."""


# --- addresses ----------------------------------------------------------------------------

_TCP = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})$")


class Address(NamedTuple):
    """A parsed socket address: ``kind`` is "tcp" (host, port) or "unix" (path)."""

    kind: str
    host: str = ""
    port: int = 0
    path: str = ""

    def __str__(self) -> str:
        if self.kind == "unix":
            return self.path
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{self.port}"


def parse_address(text: str) -> Address:
    """``HOST:PORT`` (``[::1]:7600`` for IPv6) is TCP; anything with a ``/`` is a Unix socket path.

    Raises ``ValueError`` naming the text otherwise (write ``./name.sock`` for a relative path).
    """
    if "/" in text:
        return Address("unix", path=text)
    match = _TCP.match(text)
    if not match:
        raise ValueError(f"{text!r} is neither HOST:PORT nor a Unix socket path (a path contains '/')")
    port = int(match.group(2))
    if not 0 <= port <= 65535:
        raise ValueError(f"{text!r}: port {port} outside 0 … 65535")
    return Address("tcp", host=match.group(1).strip("[]"), port=port)


# --- messages -----------------------------------------------------------------------------


class ActuatorMessage(MsgpackMessage):
    """A protocol message: a msgpack map ``{"v", "op", fields…}``."""

    VERSION: ClassVar[int] = 2

    OP: ClassVar[str]

    def to_map(self) -> dict[str, Any]:
        fields_map = super().to_map()
        version = fields_map.pop("v")
        return {"v": version, "op": self.OP, **fields_map}

    @classmethod
    def from_map(cls, obj: Any):
        if type(obj) is dict:
            obj = {k: v for k, v in obj.items() if k != "op"}
        return super().from_map(obj)


STATE_SCHEMA: dict[str, Check] = {
    "driver": Str(16, DRIVERS),
    "kind": Str(16, KINDS),
    "x_mm": MM,
    "y_mm": MM,
    "z_mm": MM,
    "orientation_cdeg": ANGLE,
    "pan_cdeg": PAN,
    "tilt_cdeg": ANGLE,
    "zoom": ZOOM,
    "moving": Bool(),
    "arrived": Bool(),
    "vx_mm_s": MM,
    "vy_mm_s": MM,
    "pan_min_cdeg": PAN,
    "pan_max_cdeg": PAN,
    "tilt_min_cdeg": ANGLE,
    "tilt_max_cdeg": ANGLE,
    "zoom_min": ZOOM,
    "zoom_max": ZOOM,
}
"""The drive's state, carried by ``status`` replies and ``event`` pushes."""


@dataclass(frozen=True)
class MoveTo(ActuatorMessage):
    """``move_to``; ``zoom`` (steps, optional, added within version 2): also zoom there — a
    PTZ head's planned zoom. Left out of the map when None, so a ``move_to`` without it is the
    same bytes as before and the decoder takes a map without it (a decoder older than the key
    refuses a map that has it)."""

    OP: ClassVar[str] = "move_to"
    id: int
    x_mm: int
    y_mm: int
    z_mm: int
    orientation_cdeg: int
    goal: int | None = None
    zoom: int | None = None
    SCHEMA: ClassVar[dict[str, Check]] = {
        "id": REQUEST_ID, "x_mm": MM, "y_mm": MM, "z_mm": MM, "orientation_cdeg": ANGLE, "goal": GOAL,
        "zoom": Optional(ZOOM),
    }

    def to_map(self) -> dict[str, Any]:
        out = super().to_map()
        if out["zoom"] is None:
            del out["zoom"]
        return out

    @classmethod
    def from_map(cls, obj: Any):
        if type(obj) is dict and "zoom" not in obj:
            obj = {**obj, "zoom": None}
        return super().from_map(obj)


@dataclass(frozen=True)
class Absolute(ActuatorMessage):
    OP: ClassVar[str] = "absolute"
    id: int
    pan_cdeg: int | None = None
    tilt_cdeg: int | None = None
    zoom: int | None = None
    SCHEMA: ClassVar[dict[str, Check]] = {
        "id": REQUEST_ID, "pan_cdeg": Optional(PAN), "tilt_cdeg": Optional(ANGLE), "zoom": Optional(ZOOM),
    }


@dataclass(frozen=True)
class Relative(ActuatorMessage):
    OP: ClassVar[str] = "relative"
    id: int
    pan_cdeg: int | None = None
    tilt_cdeg: int | None = None
    zoom: int | None = None
    SCHEMA: ClassVar[dict[str, Check]] = {
        "id": REQUEST_ID, "pan_cdeg": Optional(PAN), "tilt_cdeg": Optional(Int(-36000, 36000)),
        "zoom": Optional(Int(-99_999, 99_999)),
    }


@dataclass(frozen=True)
class Continuous(ActuatorMessage):
    OP: ClassVar[str] = "continuous"
    id: int
    pan_speed: int = 0
    tilt_speed: int = 0
    zoom_speed: int = 0
    SCHEMA: ClassVar[dict[str, Check]] = {
        "id": REQUEST_ID, "pan_speed": SPEED, "tilt_speed": SPEED, "zoom_speed": SPEED,
    }


@dataclass(frozen=True)
class Stop(ActuatorMessage):
    OP: ClassVar[str] = "stop"
    id: int
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID}


@dataclass(frozen=True)
class Query(ActuatorMessage):
    OP: ClassVar[str] = "query"
    id: int
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID}


@dataclass(frozen=True)
class Presets(ActuatorMessage):
    OP: ClassVar[str] = "presets"
    id: int
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID}


@dataclass(frozen=True)
class Auth(ActuatorMessage):
    """The shared secret of a TCP server started with a token: the first request on a
    connection, answered ``ok`` or ``error`` ``auth`` (and the connection closed)."""

    OP: ClassVar[str] = "auth"
    id: int
    token: str
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "token": Str(256)}


@dataclass(frozen=True)
class GotoPreset(ActuatorMessage):
    OP: ClassVar[str] = "goto_preset"
    id: int
    token: str
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "token": TOKEN}


@dataclass(frozen=True)
class SetPreset(ActuatorMessage):
    OP: ClassVar[str] = "set_preset"
    id: int
    name: str
    token: str | None = None
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "name": NAME, "token": Optional(TOKEN)}


@dataclass(frozen=True)
class PresetEntry(Check):
    """One preset of a ``preset_list``: a map ``{token, name, pan_cdeg, tilt_cdeg, zoom}``
    (the last three nil where the camera does not say where the preset points)."""

    FIELDS: ClassVar[dict[str, Check]] = {
        "token": TOKEN, "name": NAME, "pan_cdeg": Optional(PAN), "tilt_cdeg": Optional(ANGLE), "zoom": Optional(ZOOM),
    }

    def __call__(self, value, where, error):
        if type(value) is not dict:
            raise error(f"{where}: expected a map, got {type(value).__name__}")
        unknown = sorted(str(k) for k in value if k not in self.FIELDS)
        if unknown:
            raise error(f"{where}: unknown field {unknown[0]!r}")
        missing = [k for k in self.FIELDS if k not in value]
        if missing:
            raise error(f"{where}.{missing[0]}: missing")
        return {k: check(value[k], f"{where}.{k}", error) for k, check in self.FIELDS.items()}


@dataclass(frozen=True)
class PresetList(ActuatorMessage):
    OP: ClassVar[str] = "preset_list"
    id: int
    presets: tuple[dict, ...]
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "presets": List(PresetEntry(), max_len=MAX_PRESETS)}


@dataclass(frozen=True)
class PresetSet(ActuatorMessage):
    OP: ClassVar[str] = "preset_set"
    id: int
    token: str
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "token": TOKEN}


@dataclass(frozen=True)
class Ok(ActuatorMessage):
    OP: ClassVar[str] = "ok"
    id: int
    eta_ms: int | None = None
    SCHEMA: ClassVar[dict[str, Check]] = {"id": REQUEST_ID, "eta_ms": Optional(ETA_MS)}


@dataclass(frozen=True)
class Error(ActuatorMessage):
    OP: ClassVar[str] = "error"
    id: int
    code: str
    message: str
    SCHEMA: ClassVar[dict[str, Check]] = {
        "id": Int(*U32), "code": Str(32, ERROR_CODES), "message": Str(1024),
    }


@dataclass(frozen=True)
class _State(ActuatorMessage):
    """The state fields shared by ``status`` and ``event`` (STATE_SCHEMA)."""

    driver: str
    kind: str
    x_mm: int
    y_mm: int
    z_mm: int
    orientation_cdeg: int
    pan_cdeg: int
    tilt_cdeg: int
    zoom: int
    moving: bool
    arrived: bool
    vx_mm_s: int
    vy_mm_s: int
    pan_min_cdeg: int
    pan_max_cdeg: int
    tilt_min_cdeg: int
    tilt_max_cdeg: int
    zoom_min: int
    zoom_max: int


@dataclass(frozen=True)
class Status(_State):
    OP: ClassVar[str] = "status"
    id: int
    SCHEMA: ClassVar[dict[str, Check]] = {**STATE_SCHEMA, "id": REQUEST_ID}


@dataclass(frozen=True)
class Event(_State):
    OP: ClassVar[str] = "event"
    event: str
    seq: int
    goal: int | None
    SCHEMA: ClassVar[dict[str, Check]] = {**STATE_SCHEMA, "event": Str(16, EVENTS), "seq": Int(*U32), "goal": GOAL}


COMMANDS: dict[str, type[ActuatorMessage]] = {
    cls.OP: cls for cls in (MoveTo, Absolute, Relative, Continuous, Stop, Query, Presets, GotoPreset, SetPreset, Auth)
}
REPLIES: dict[str, type[ActuatorMessage]] = {
    cls.OP: cls for cls in (Ok, Error, Status, Event, PresetList, PresetSet)
}
MESSAGES: dict[str, type[ActuatorMessage]] = {**COMMANDS, **REPLIES}


def decode_message(payload: bytes, allowed: dict[str, type[ActuatorMessage]] = MESSAGES) -> ActuatorMessage:
    """The message in one frame's payload; ``DecodeError`` naming the field if it is bad."""
    obj = unpack(payload, "actuator message")
    if type(obj) is not dict:
        raise DecodeError(f"actuator message: expected a msgpack map, got {type(obj).__name__}")
    op = obj.get("op")
    if type(op) is not str or op not in allowed:
        raise DecodeError(f"actuator message.op: {op!r} is not one of {', '.join(allowed)}")
    return allowed[op].from_map(obj)


def request_id_of(payload: bytes) -> int:
    """Best effort: the ``id`` of a request that failed to decode, or 0 (for the error reply)."""
    try:
        obj = msgpack.unpackb(bytes(payload), raw=False)
    except (ValueError, TypeError, msgpack.UnpackException, RecursionError):
        return 0
    value = obj.get("id") if type(obj) is dict else None
    return value if type(value) is int and 1 <= value <= U32[1] else 0


# --- framing ------------------------------------------------------------------------------


def encode_frame(message: ActuatorMessage) -> bytes:
    """Length prefix + msgpack payload."""
    payload = message.encode()
    if len(payload) > MAX_FRAME_BYTES:
        raise ValueError(f"{type(message).__name__}: {len(payload)} bytes, frames hold at most {MAX_FRAME_BYTES}")
    return LENGTH.pack(len(payload)) + payload


class FrameDecoder:
    """Sans-IO splitter of a byte stream into frame payloads.

    ``feed(data)`` returns the payloads completed by ``data``; it raises :class:`FrameError`
    on a length prefix of 0 or above :data:`MAX_FRAME_BYTES`, after which the stream is lost.
    """

    def __init__(self, max_frame: int = MAX_FRAME_BYTES):
        self.max_frame = max_frame
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        self._buffer += data
        out = []
        while len(self._buffer) >= LENGTH.size:
            (length,) = LENGTH.unpack_from(self._buffer)
            if not 1 <= length <= self.max_frame:
                raise FrameError(f"frame length {length} outside 1 … {self.max_frame}")
            end = LENGTH.size + length
            if len(self._buffer) < end:
                break
            out.append(bytes(self._buffer[LENGTH.size:end]))
            del self._buffer[:end]
        return out

    @property
    def pending(self) -> int:
        """Bytes received that do not yet form a whole frame."""
        return len(self._buffer)
