"""The codec toolkit every wire format of the project is built from (DESIGN.md §4).

Fixed-size messages are ``struct`` layouts (:mod:`acn_mw.layer1_comm.wire`); variable-size ones
are msgpack maps with a ``"v"`` version key, each a frozen dataclass derived from
:class:`MsgpackMessage` whose ``SCHEMA`` gives one :class:`Check` per field — the camera
network's messages (:mod:`acn_mw.layer1_comm.messages`, ``sync_messages``) and the actuator
socket protocol of layer 0 (:mod:`acn_mw.layer0_sensing.actuator_protocol`). ``encode()``
refuses a value its check rejects (:class:`EncodeError`); ``decode()`` refuses bytes that are
not msgpack, not a map, of another version, with a missing or unknown key, or with a value of
the wrong type or range (:class:`DecodeError`, naming the field). Nothing else escapes
``decode()``, so a callback can drop a bad message with a single ``except DecodeError``.
It imports no layer: it is the ground floor, with the config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Self

import msgpack

U32 = (0, 0xFFFFFFFF)
I32 = (-(2**31), 2**31 - 1)


class DecodeError(ValueError):
    """Bytes that are not a valid message; the text names the offending field."""


class EncodeError(ValueError):
    """A field value that cannot be put on the wire; the text names the field."""


MAX_MESSAGE_BYTES = 1 << 20
"""Largest msgpack message accepted; bigger buffers are refused before unpacking."""


class Check:
    """One field's type and range; ``__call__`` returns the normalised value or raises."""

    def __call__(self, value: Any, where: str, error: type[ValueError]) -> Any:
        raise NotImplementedError


@dataclass(frozen=True)
class Int(Check):
    lo: int = I32[0]
    hi: int = I32[1]

    def __call__(self, value, where, error):
        if type(value) is not int:
            raise error(f"{where}: expected int, got {type(value).__name__} {value!r}")
        if not self.lo <= value <= self.hi:
            raise error(f"{where}: {value} outside {self.lo} … {self.hi}")
        return value


@dataclass(frozen=True)
class Float(Check):
    lo: float = -math.inf
    hi: float = math.inf

    def __call__(self, value, where, error):
        if type(value) not in (int, float):
            raise error(f"{where}: expected number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value) or not self.lo <= value <= self.hi:
            raise error(f"{where}: {value!r} outside {self.lo} … {self.hi}")
        return value


@dataclass(frozen=True)
class Bool(Check):
    def __call__(self, value, where, error):
        if type(value) is not bool:
            raise error(f"{where}: expected bool, got {type(value).__name__} {value!r}")
        return value


@dataclass(frozen=True)
class Str(Check):
    max_len: int = 256
    choices: tuple[str, ...] = ()

    def __call__(self, value, where, error):
        if type(value) is not str:
            raise error(f"{where}: expected str, got {type(value).__name__}")
        if len(value) > self.max_len:
            raise error(f"{where}: string of {len(value)} characters, at most {self.max_len}")
        if self.choices and value not in self.choices:
            raise error(f"{where}: {value!r} is not one of {', '.join(self.choices)}")
        return value


@dataclass(frozen=True)
class Bytes(Check):
    max_len: int = MAX_MESSAGE_BYTES

    def __call__(self, value, where, error):
        if type(value) is not bytes:
            raise error(f"{where}: expected bytes, got {type(value).__name__}")
        if len(value) > self.max_len:
            raise error(f"{where}: {len(value)} bytes, at most {self.max_len}")
        return value


@dataclass(frozen=True)
class List(Check):
    """A list whose every item passes ``item``; encoded as a msgpack array."""

    item: Check
    max_len: int = 4096
    min_len: int = 0

    def __call__(self, value, where, error):
        if type(value) not in (list, tuple):
            raise error(f"{where}: expected list, got {type(value).__name__}")
        if not self.min_len <= len(value) <= self.max_len:
            raise error(f"{where}: {len(value)} items, expected {self.min_len} … {self.max_len}")
        return tuple(self.item(v, f"{where}[{i}]", error) for i, v in enumerate(value))


@dataclass(frozen=True)
class Optional(Check):
    inner: Check

    def __call__(self, value, where, error):
        return None if value is None else self.inner(value, where, error)


class MsgpackMessage:
    """Base of the msgpack messages: subclasses are frozen dataclasses with a ``SCHEMA``."""

    VERSION: ClassVar[int] = 1
    SCHEMA: ClassVar[dict[str, Check]]

    def __post_init__(self) -> None:
        for f in fields(self):
            checked = self.SCHEMA[f.name](getattr(self, f.name), f"{type(self).__name__}.{f.name}", EncodeError)
            object.__setattr__(self, f.name, checked)

    def to_map(self) -> dict[str, Any]:
        out: dict[str, Any] = {"v": self.VERSION}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def encode(self) -> bytes:
        return msgpack.packb(self.to_map(), use_bin_type=True)

    @classmethod
    def from_map(cls, obj: Any) -> Self:
        name = cls.__name__
        if type(obj) is not dict:
            raise DecodeError(f"{name}: expected a msgpack map, got {type(obj).__name__}")
        version = obj.get("v")
        if type(version) is not int or version != cls.VERSION:  # True == 1, but is no version
            raise DecodeError(f"{name}.v: version {version!r}, expected {cls.VERSION}")
        expected = {f.name for f in fields(cls)}
        unknown = sorted(str(k) for k in obj if k != "v" and k not in expected)
        if unknown:
            raise DecodeError(f"{name}: unknown field {unknown[0]!r}")
        values = {}
        for field_name in expected:
            if field_name not in obj:
                raise DecodeError(f"{name}.{field_name}: missing")
            values[field_name] = cls.SCHEMA[field_name](obj[field_name], f"{name}.{field_name}", DecodeError)
        return cls(**values)

    @classmethod
    def decode(cls, data: bytes) -> Self:
        return cls.from_map(unpack(data, cls.__name__))


def unpack(data: bytes, what: str = "message") -> Any:
    """Unpack one msgpack object, turning every way bytes can be bad into ``DecodeError``."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise DecodeError(f"{what}: expected bytes, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError(f"{what}: {len(data)} bytes, at most {MAX_MESSAGE_BYTES}")
    try:
        return msgpack.unpackb(bytes(data), raw=False, strict_map_key=True, timestamp=0)
    except (ValueError, TypeError, msgpack.UnpackException, RecursionError) as exc:
        raise DecodeError(f"{what}: not msgpack ({type(exc).__name__}: {exc})") from None
