"""The beacon's channel code (DESIGN.md §9): CRC, (1,7)-RLL, marker, NRZI, time stamps."""

import crcmod
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer3_coordination.acfsync.beacon.code import (
    MARKER,
    TS_MAX,
    channel_bits,
    crc8,
    cycle_levels,
    data_bits,
    decode_channel_bits,
    format_hhmmss,
    nrzi,
    parse_hhmmss,
    rll_decode,
    rll_encode,
    runs_to_bits,
    timestamp_of_seconds,
)

# DESIGN.md §9: Koopman 0x97 = x^8+x^5+x^3+x^2+x+1; crcmod wants the full polynomial with x^8.
REFERENCE_CRC = crcmod.mkCrcFun(0x12F, initCrc=0x00, rev=False, xorOut=0x00)


def test_crc_check_value():
    assert crc8(b"123456789") == 0x3E
    assert REFERENCE_CRC(b"123456789") == 0x3E


def test_crc_matches_independent_library_for_every_time_stamp():
    for ts in range(TS_MAX + 1):
        payload = ts.to_bytes(2, "big")
        assert crc8(payload) == REFERENCE_CRC(payload), ts


@given(st.binary(max_size=64))
def test_crc_matches_independent_library_on_any_bytes(data):
    assert crc8(data) == REFERENCE_CRC(data)


def test_golden_frame_of_noon():
    # 12:00:00 → ts 21600 = 0x5460, CRC 0xF1; RLL of 0101 0100 0110 0000 1111 0001 by Table 5.1.
    assert data_bits(21600) == "010101000110000011110001"
    assert channel_bits(21600) == "01000000001000100100100100000001000101010010100000"
    assert nrzi(channel_bits(21600)) == [int(c) for c in "01111111110000111000111000000001111001100011000000"]


def test_table_5_1_four_bit_words_come_first():
    assert rll_encode("1001") == "010000"  # not 001 100, which breaks d = 1
    assert rll_encode("0000") == "101000"
    assert rll_encode("0001") == "100000"
    assert rll_encode("1000") == "001000"
    assert rll_encode("11") == "010"
    assert rll_encode("0011") == "101010"


@given(st.lists(st.sampled_from("01"), min_size=0, max_size=40).map("".join).filter(lambda b: len(b) % 2 == 0))
def test_rll_round_trip(bits):
    assert rll_decode(rll_encode(bits)) == bits


def test_rll_refuses_words_the_encoder_never_emits():
    assert rll_decode("101101") is None  # 00 00 must be 101000
    assert rll_decode("111") is None
    assert rll_decode("10") is None


def test_every_time_stamp_keeps_d1_k7_and_the_marker_is_the_only_run_of_9():
    stream = "".join(channel_bits(ts) for ts in range(TS_MAX + 1))
    assert len(stream) == 50 * (TS_MAX + 1)
    ones = np.flatnonzero(np.frombuffer(stream.encode(), np.uint8) == ord("1"))
    gaps = np.diff(ones)  # a run of the NRZI level stream = distance between two ones
    assert gaps.min() >= 2  # d = 1: at least one zero between ones
    nines = ones[:-1][gaps == 9]
    assert gaps.max() == 9
    assert np.array_equal(nines, np.arange(TS_MAX + 1) * 50 + 1)  # the marker's first one, once per frame
    assert np.all(gaps[gaps != 9] <= 8)  # k = 7 everywhere else, across frame boundaries too
    # Across midnight too: the last frame followed by the first.
    wrap = channel_bits(TS_MAX) + channel_bits(0)
    wrap_gaps = np.diff([i for i, c in enumerate(wrap) if c == "1"])
    assert wrap_gaps.min() >= 2 and wrap_gaps[wrap_gaps != 9].max() <= 8 and (wrap_gaps == 9).sum() == 2


def test_decode_accepts_a_frame_and_names_what_is_wrong():
    good = channel_bits(12345)[len(MARKER):]
    assert decode_channel_bits(good).ts == 12345
    bad_crc = rll_encode(data_bits(12345)[:16] + f"{crc8((12345).to_bytes(2, 'big')) ^ 1:08b}")
    assert decode_channel_bits(bad_crc).reason == "crc"
    big = 50_000  # above 43,199 but with a correct CRC
    out_of_range = rll_encode(f"{big:016b}" + f"{crc8(big.to_bytes(2, 'big')):08b}")
    assert decode_channel_bits(out_of_range) == type(decode_channel_bits(good))(None, "range")
    assert decode_channel_bits("1" * 36).reason == "rll"
    assert decode_channel_bits(good[:-3]).reason == "rll"


def test_runs_to_bits_is_nrzi_decoding():
    bits = channel_bits(777)
    levels = nrzi(bits)
    runs, count = [], 1
    for a, b in zip(levels[1:], levels[2:] + [levels[-1] ^ 1]):
        if a == b:
            count += 1
        else:
            runs.append(count)
            count = 1
    assert runs_to_bits(runs) == bits[1:]


def test_cycle_levels_are_continuous_across_frames():
    levels = cycle_levels(100, 3)
    assert levels.size == 150
    assert levels.tolist() == nrzi(channel_bits(100) + channel_bits(101) + channel_bits(102))


def test_time_of_day_parsing():
    assert parse_hhmmss("12:00:00") == 43_200
    assert format_hhmmss(86_399) == "23:59:59"
    assert timestamp_of_seconds(86_399) == TS_MAX
    for bad in ("12:00", "24:00:00", "12:60:00", "aa:bb:cc", "-1:00:00"):
        with pytest.raises(ValueError, match="not a time"):
            parse_hhmmss(bad)
    with pytest.raises(ValueError):
        data_bits(TS_MAX + 1)
