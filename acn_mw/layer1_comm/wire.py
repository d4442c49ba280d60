"""Fixed-size wire formats: the 40-byte heartbeat and the 30-byte TIM.

Thesis §4.2.3 (heartbeat: "the total length of a heartbeat message is 40 Byte, since all
parameters contain integer values") and §4.2.5 / Fig. 4.5 (TIM: "seven fields contain integer
values and the last two ones booleans", 30 bytes). Layouts, units and ranges are fixed by
DESIGN.md §4: big-endian, integers only, positions in mm, speeds in mm/s, angles in
centidegrees, timestamps in ms since 00:00 UTC of the sender's clock. The message type is
given by the Zenoh key expression, so neither message carries a type byte.

Every value is range-checked both ways: constructing (hence encoding) a message with an
out-of-range field raises :class:`EncodeError`; decoding bytes that are not a valid message
raises :class:`DecodeError`. Both are ``ValueError`` subclasses and name the field.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, fields
from operator import attrgetter, le
from typing import ClassVar, Self

from acn_mw.codec import I32, U32, DecodeError, EncodeError

MS_PER_DAY = 86_400_000
"""Timestamps are ms since midnight: 0 … MS_PER_DAY − 1, compared modulo one day."""

NO_CAMERA = 0xFFFFFFFF
"""TIM camera id meaning "no camera scheduled or observed it" (a perceiver's request)."""



def _check_ranges(cls: type, values: tuple, error: type[ValueError]) -> None:
    """Raise ``error`` naming the first field that is not an int within its bounds."""
    for (name, (lo, hi)), value in zip(cls.RANGES.items(), values):
        if type(value) is not int:
            raise error(f"{cls.__name__}.{name}: expected int, got {type(value).__name__} {value!r}")
        if not lo <= value <= hi:
            raise error(f"{cls.__name__}.{name}: {value} outside {lo} … {hi}")


class _FixedMessage:
    """Shared behaviour; ``RANGES`` lists every field, in wire order, with its bounds.

    Checking is on every message's path (issue 17: a quarter of the simulator's time went to it),
    so :func:`_fixed` turns ``RANGES`` into tuples the check runs over in C (``map``); only a
    message that fails it goes through :func:`_check_ranges` for the error naming the field."""

    STRUCT: ClassVar[struct.Struct]
    RANGES: ClassVar[dict[str, tuple[int, int]]]
    _VALUES: ClassVar[Callable[[object], tuple[int, ...]]]
    _INTS: ClassVar[tuple[type, ...]]
    _LOWS: ClassVar[tuple[int, ...]]
    _HIGHS: ClassVar[tuple[int, ...]]
    _NARROW: ClassVar[tuple[tuple[int, int, int], ...]]
    _SETTERS: ClassVar[tuple[Callable[[object, int], None], ...]]

    def __post_init__(self) -> None:
        values = self._VALUES(self)
        if not (tuple(map(type, values)) == self._INTS and all(map(le, self._LOWS, values))
                and all(map(le, values, self._HIGHS))):
            _check_ranges(type(self), values, EncodeError)

    def values(self) -> tuple[int, ...]:
        return self._VALUES(self)

    def encode(self) -> bytes:
        return self.STRUCT.pack(*self._VALUES(self))

    @classmethod
    def decode(cls, data: bytes) -> Self:
        """The message in ``data``. Unpacking already bounds every field by its struct type, so
        only the fields with narrower bounds (``_NARROW``) are checked, and the message is built
        without a second check (issue 17: decoding is on every message's path)."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise DecodeError(f"{cls.__name__}: expected bytes, got {type(data).__name__}")
        if len(data) != cls.STRUCT.size:
            raise DecodeError(f"{cls.__name__}: length {len(data)} bytes, expected {cls.STRUCT.size}")
        values = cls.STRUCT.unpack(data)
        for k, lo, hi in cls._NARROW:
            if not lo <= values[k] <= hi:
                _check_ranges(cls, values, DecodeError)
        message = object.__new__(cls)
        for setter, value in zip(cls._SETTERS, values):
            setter(message, value)
        return message


_STRUCT_RANGE = {"I": U32, "i": I32, "H": (0, 2**16 - 1), "h": (-(2**15), 2**15 - 1), "B": (0, 255)}
"""What unpacking can give for each struct format code of the messages here."""


def _fixed(cls: type[_FixedMessage]) -> type[_FixedMessage]:
    """The per-class tuples of :class:`_FixedMessage`'s check, from ``RANGES`` (applied after
    ``@dataclass``, which makes a new class for ``slots``)."""
    cls._VALUES = attrgetter(*cls.RANGES)
    cls._INTS = (int,) * len(cls.RANGES)
    cls._LOWS = tuple(lo for lo, _ in cls.RANGES.values())
    cls._HIGHS = tuple(hi for _, hi in cls.RANGES.values())
    codes = cls.STRUCT.format.lstrip("<>!=@")
    assert len(codes) == len(cls.RANGES), cls.__name__
    cls._NARROW = tuple((k, lo, hi) for k, ((lo, hi), code) in enumerate(zip(cls.RANGES.values(), codes))
                        if lo > _STRUCT_RANGE[code][0] or hi < _STRUCT_RANGE[code][1])
    cls._SETTERS = tuple(getattr(cls, name).__set__ for name in cls.RANGES)  # the slots' own setters
    return cls


# Heartbeat, 40 bytes (thesis §4.2.3, Alg. 1):
#   sender id u32 | message id u32 | timestamp ms u32 | x, y, z mm i32×3 |
#   orientation δ cdeg i16 | span angle α cdeg u16 | actuation radius mm u32 |
#   center of movement x, y mm i32×2
HEARTBEAT_STRUCT = struct.Struct(">IIIiiihHIii")


@_fixed
@dataclass(frozen=True, slots=True)
class Heartbeat(_FixedMessage):
    """A camera's liveness and pose, broadcast by the transport manager (Alg. 1)."""

    sender_id: int
    message_id: int
    timestamp_ms: int
    x_mm: int
    y_mm: int
    z_mm: int
    orientation_cdeg: int
    span_cdeg: int
    actuation_radius_mm: int
    com_x_mm: int
    com_y_mm: int

    STRUCT: ClassVar[struct.Struct] = HEARTBEAT_STRUCT
    RANGES: ClassVar[dict[str, tuple[int, int]]] = {
        "sender_id": U32,
        "message_id": U32,
        "timestamp_ms": (0, MS_PER_DAY - 1),
        "x_mm": I32,
        "y_mm": I32,
        "z_mm": I32,
        "orientation_cdeg": (-18000, 18000),
        "span_cdeg": (0, 36000),
        "actuation_radius_mm": U32,
        "com_x_mm": I32,
        "com_y_mm": I32,
    }


# TIM, 30 bytes (thesis §4.2.5, Fig. 4.5): a target request from a perceiver or a target
# update from a camera:
#   target id u32 | camera id u32 (0xFFFFFFFF = none) | x, y mm i32×2 | vx, vy mm/s i32×2 |
#   t_occ ms u32 | observed u8 (0/1) | scheduled u8 (0/1)
TIM_STRUCT = struct.Struct(">IIiiiiIBB")


@_fixed
@dataclass(frozen=True, slots=True)
class TIM(_FixedMessage):
    """Target Information Message: what one sender knows of one target at ``t_occ``."""

    target_id: int
    camera_id: int
    x_mm: int
    y_mm: int
    vx_mm_s: int
    vy_mm_s: int
    t_occ_ms: int
    observed: int
    scheduled: int

    STRUCT: ClassVar[struct.Struct] = TIM_STRUCT
    RANGES: ClassVar[dict[str, tuple[int, int]]] = {
        "target_id": U32,
        "camera_id": U32,
        "x_mm": I32,
        "y_mm": I32,
        "vx_mm_s": I32,
        "vy_mm_s": I32,
        "t_occ_ms": (0, MS_PER_DAY - 1),
        "observed": (0, 1),
        "scheduled": (0, 1),
    }


assert HEARTBEAT_STRUCT.size == 40 and TIM_STRUCT.size == 30
assert all(list(cls.RANGES) == [f.name for f in fields(cls)] for cls in (Heartbeat, TIM))


# --- unit conversions shared by every sender and receiver -------------------------------


def to_mm(metres: float, name: str = "value") -> int:
    """Metres (or m/s) to the wire's integer mm (mm/s), refusing what an i32 cannot hold."""
    if not math.isfinite(metres):
        raise EncodeError(f"{name}: {metres!r} is not a finite number")
    mm = round(metres * 1000.0)
    if not I32[0] <= mm <= I32[1]:
        raise EncodeError(f"{name}: {metres} m does not fit in a 32-bit mm field")
    return mm


def to_cdeg(degrees: float) -> int:
    """An angle in degrees to centidegrees in −18000 … 18000 (wrapped to (−180°, 180°])."""
    if not math.isfinite(degrees):
        raise EncodeError(f"orientation: {degrees!r} is not a finite number")
    wrapped = -((-degrees + 180.0) % 360.0 - 180.0)
    return round(wrapped * 100.0)


def timestamp_ms(local_seconds: float) -> int:
    """Local-clock seconds (counted from a midnight) to ms since midnight, 0 … 86,399,999."""
    return round(local_seconds * 1000.0) % MS_PER_DAY


def seconds_from_timestamp(ts_ms: int, now: float) -> float:
    """The local-clock instant, nearest to ``now``, whose ms-since-midnight is ``ts_ms``.

    Wire timestamps wrap at midnight, so they are compared modulo one day: the result lies
    within half a day of ``now``.
    """
    now_ms = now * 1000.0
    delta = (ts_ms - now_ms + MS_PER_DAY / 2) % MS_PER_DAY - MS_PER_DAY / 2
    return (now_ms + delta) / 1000.0
