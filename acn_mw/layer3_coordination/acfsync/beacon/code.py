"""The optical beacon's channel code (thesis §5.3.3, Alg. 8/9; the frame is fixed in DESIGN.md §9).

Every even second the beacon starts one frame of 50 cycles (one cycle = 1/25 s):

1. ``ts`` = seconds since midnight ÷ 2 (0 … 43,199), 16 bits, high byte first;
2. CRC-8 of those two bytes, generator 0x97 in Koopman's notation = 0x2F in normal form
   (x⁸+x⁵+x³+x²+x+1), initial value 0, no reflection, no final xor (check value of
   ``b"123456789"``: 0x3E);
3. the 24 data bits, (1,7)-RLL encoded with Table 5.1 (four-bit words tried first) → 36 bits;
4. the frame is the marker ``01 0000 0000 10`` + ``00`` followed by those 36 channel bits;
5. NRZI: a channel 1 toggles the LED, a 0 keeps its level.

In the level stream the marker is the only run of 9 equal cycles; every other run is 2 … 8
cycles long. Decoding goes the other way and refuses a frame whose RLL words are not in the
table, whose CRC does not match or whose ``ts`` exceeds 43,199 (Alg. 9 line 2, §5.3.3).
Everything here is pure: no I/O, no clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CYCLES_PER_FRAME = 50
BEACON_HZ = 25.0
FRAME_SECONDS = 2
TS_MAX = 43_199  # 86,400 s / 2 − 1
MARKER = "01000000001000"  # 01 0000 0000 10 + 00 (DESIGN.md §9 item 4)
MARKER_RUN = 9  # the marker's run of equal cycles: its two ones are 9 cycles apart
DATA_CHANNEL_BITS = 36

CRC8_POLY = 0x2F  # Koopman 0x97 = (0x97 << 1 | 1) & 0xFF
CRC8_INIT = 0x00

# Table 5.1: two data bits → three channel bits; four → six where the two-bit words would
# put two ones side by side (e.g. 1001 → 001 100).
RLL_TWO = {"00": "101", "01": "100", "10": "001", "11": "010"}
RLL_FOUR = {"0000": "101000", "0001": "100000", "1000": "001000", "1001": "010000"}
_RLL_TWO_BACK = {v: k for k, v in RLL_TWO.items()}
_RLL_FOUR_BACK = {v: k for k, v in RLL_FOUR.items()}


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8_TABLE = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8 with generator 0x2F (Koopman 0x97), MSB first, init 0, no final xor [72]."""
    crc = CRC8_INIT
    for byte in data:
        crc = _CRC8_TABLE[crc ^ byte]
    return crc


# --- time stamps -----------------------------------------------------------------------


def timestamp_of_seconds(seconds: int) -> int:
    """``ts`` of Alg. 8 line 7: seconds since midnight ÷ 2 (the frame starting at or before)."""
    if not 0 <= seconds < 86_400:
        raise ValueError(f"seconds since midnight must be 0 … 86399, got {seconds}")
    return seconds // 2


def parse_hhmmss(text: str) -> int:
    """``HH:MM:SS`` → seconds since midnight; a ValueError names the bad text."""
    parts = text.strip().split(":")
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        raise ValueError(f"{text!r} is not a time HH:MM:SS")
    h, m, s = (int(p) for p in parts)
    if not (0 <= h < 24 and 0 <= m < 60 and 0 <= s < 60):
        raise ValueError(f"{text!r} is not a time of day (00:00:00 … 23:59:59)")
    return h * 3600 + m * 60 + s


def format_hhmmss(seconds: int) -> str:
    seconds = int(seconds) % 86_400
    return f"{seconds // 3600:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


# --- (1,7)-RLL -------------------------------------------------------------------------


def rll_encode(bits: str) -> str:
    """Table 5.1, left to right, the four-bit substitutions tried first (§5.3.3)."""
    if len(bits) % 2:
        raise ValueError("RLL input must have an even number of bits")
    out, i = [], 0
    while i < len(bits):
        four = bits[i:i + 4]
        if len(four) == 4 and four in RLL_FOUR:
            out.append(RLL_FOUR[four])
            i += 4
        else:
            out.append(RLL_TWO[bits[i:i + 2]])
            i += 2
    return "".join(out)


def rll_decode(channel: str) -> str | None:
    """The inverse of :func:`rll_encode`; None if the channel bits are not a valid word sequence.

    A six-bit word ends in ``000``, which no three-bit word does, so the decoder takes six
    bits whenever they form a four-bit word of the table and three otherwise.
    """
    out, i = [], 0
    while i < len(channel):
        six = channel[i:i + 6]
        if len(six) == 6 and six in _RLL_FOUR_BACK:
            out.append(_RLL_FOUR_BACK[six])
            i += 6
            continue
        three = channel[i:i + 3]
        if three not in _RLL_TWO_BACK:
            return None
        out.append(_RLL_TWO_BACK[three])
        i += 3
    data = "".join(out)
    # A word sequence the encoder would never emit (e.g. 101 101 for 0000) is a channel error.
    return data if rll_encode(data) == channel else None


# --- the frame -------------------------------------------------------------------------


def data_bits(ts: int) -> str:
    """The 24 data bits: ts (16 bits, high byte first) and its CRC-8."""
    if not 0 <= ts <= TS_MAX:
        raise ValueError(f"time stamp must be 0 … {TS_MAX}, got {ts}")
    payload = ts.to_bytes(2, "big")
    return "".join(f"{b:08b}" for b in payload + bytes([crc8(payload)]))


def channel_bits(ts: int) -> str:
    """The frame's 50 channel bits before NRZI: marker + RLL(ts, CRC) (DESIGN.md §9)."""
    return MARKER + rll_encode(data_bits(ts))


def nrzi(bits: str, level: int = 0) -> list[int]:
    """LED level per cycle: a 1 toggles, a 0 keeps; ``level`` is the level before the first cycle."""
    levels = []
    for bit in bits:
        if bit == "1":
            level ^= 1
        levels.append(level)
    return levels


def cycle_levels(first_ts: int, frames: int, level: int = 0) -> np.ndarray:
    """The LED level of every cycle of ``frames`` consecutive frames from ``first_ts`` on.

    Time stamps wrap at midnight. ``level`` is the LED level before the first cycle.
    """
    bits = "".join(channel_bits((first_ts + k) % (TS_MAX + 1)) for k in range(frames))
    return np.asarray(nrzi(bits, level), dtype=np.uint8)


@dataclass(frozen=True)
class FrameDecode:
    """The result of decoding a frame's 36 data channel bits: ``ts`` or why it was refused."""

    ts: int | None
    reason: str  # "ok", "rll", "crc" or "range"


def decode_channel_bits(channel: str) -> FrameDecode:
    """36 channel bits → ts, checked by RLL validity, CRC (Alg. 9 line 2) and range (§5.3.3)."""
    if len(channel) != DATA_CHANNEL_BITS:
        return FrameDecode(None, "rll")
    data = rll_decode(channel)
    if data is None or len(data) != 24:
        return FrameDecode(None, "rll")
    raw = int(data, 2).to_bytes(3, "big")
    if crc8(raw[:2]) != raw[2]:
        return FrameDecode(None, "crc")
    ts = int.from_bytes(raw[:2], "big")
    if ts > TS_MAX:
        return FrameDecode(None, "range")
    return FrameDecode(ts, "ok")


def runs_to_bits(runs: Sequence[int]) -> str:
    """Run lengths in cycles (each run starts with a toggle) → channel bits (NRZI decoding)."""
    return "".join("1" + "0" * (r - 1) for r in runs)
