"""Wire formats of DESIGN.md §4: golden vectors both ways, round trips, strict decoding."""

import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer1_comm.wire import (
    MS_PER_DAY,
    NO_CAMERA,
    TIM,
    DecodeError,
    EncodeError,
    Heartbeat,
    seconds_from_timestamp,
    timestamp_ms,
    to_cdeg,
    to_mm,
)

# Worked by hand from the layout table: 7 | 258 | 12:00:00.000 = 43,200,000 ms = 0x02932E00 |
# x 125 m = 0x1E848 | y −2.5 m = 0xFFFFF63C | z 1.5 m = 0x5DC | δ −90° = −9000 = 0xDCD8 |
# α 48° = 4800 = 0x12C0 | a_r 12.5 m = 0x30D4 | COM (125 m, 125 m).
HEARTBEAT_HEX = "00000007 00000102 02932e00 0001e848 fffff63c 000005dc dcd812c0 000030d4 0001e848 0001e848"
HEARTBEAT = Heartbeat(7, 258, 43_200_000, 125_000, -2_500, 1_500, -9_000, 4_800, 12_500, 125_000, 125_000)

# target 0xDEADBEEF | no camera | x −1 m, y 250 m | vx 1.5 m/s, vy −1 mm/s |
# t_occ 23:59:59.999 = 86,399,999 = 0x05265BFF | observed 1 | scheduled 0.
TIM_HEX = "deadbeef ffffffff fffffc18 0003d090 000005dc ffffffff 05265bff 0100"
TIM_VECTOR = TIM(0xDEADBEEF, NO_CAMERA, -1_000, 250_000, 1_500, -1, 86_399_999, 1, 0)


def _bytes(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


def test_sizes_are_the_thesis_sizes():
    assert len(HEARTBEAT.encode()) == 40
    assert len(TIM_VECTOR.encode()) == 30


def test_heartbeat_golden_vector_both_ways():
    assert HEARTBEAT.encode() == _bytes(HEARTBEAT_HEX)
    assert Heartbeat.decode(_bytes(HEARTBEAT_HEX)) == HEARTBEAT


def test_tim_golden_vector_both_ways():
    assert TIM_VECTOR.encode() == _bytes(TIM_HEX)
    assert TIM.decode(_bytes(TIM_HEX)) == TIM_VECTOR


@pytest.mark.parametrize(
    "field, value",
    [("timestamp_ms", MS_PER_DAY), ("orientation_cdeg", 18001), ("orientation_cdeg", -18001),
     ("span_cdeg", 36001), ("sender_id", -1), ("x_mm", 2**31)],
)
def test_heartbeat_out_of_range_refused_on_encode(field, value):
    args = {f: getattr(HEARTBEAT, f) for f in Heartbeat.RANGES}
    args[field] = value
    with pytest.raises(EncodeError, match=field):
        Heartbeat(**args)


@pytest.mark.parametrize("field, value", [("observed", 2), ("scheduled", 255), ("t_occ_ms", MS_PER_DAY), ("x_mm", 1.5)])
def test_tim_out_of_range_refused_on_encode(field, value):
    args = {f: getattr(TIM_VECTOR, f) for f in TIM.RANGES}
    args[field] = value
    with pytest.raises(EncodeError, match=field):
        TIM(**args)


def test_decode_names_the_bad_field():
    bad = bytearray(_bytes(TIM_HEX))
    bad[28] = 2  # observed
    with pytest.raises(DecodeError, match="observed"):
        TIM.decode(bytes(bad))
    bad = bytearray(_bytes(HEARTBEAT_HEX))
    bad[8:12] = struct.pack(">I", MS_PER_DAY)
    with pytest.raises(DecodeError, match="timestamp_ms"):
        Heartbeat.decode(bytes(bad))
    with pytest.raises(DecodeError, match="length 29"):
        TIM.decode(_bytes(TIM_HEX)[:29])


u32 = st.integers(0, 2**32 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
heartbeats = st.builds(
    Heartbeat, u32, u32, st.integers(0, MS_PER_DAY - 1), i32, i32, i32,
    st.integers(-18000, 18000), st.integers(0, 36000), u32, i32, i32,
)
tims = st.builds(TIM, u32, u32, i32, i32, i32, i32, st.integers(0, MS_PER_DAY - 1), st.integers(0, 1), st.integers(0, 1))


@given(heartbeats)
def test_every_valid_heartbeat_round_trips(message):
    data = message.encode()
    assert len(data) == 40
    assert Heartbeat.decode(data) == message


@given(tims)
def test_every_valid_tim_round_trips(message):
    data = message.encode()
    assert len(data) == 30
    assert TIM.decode(data) == message


@given(st.binary(min_size=0, max_size=64))
def test_any_bytes_decode_or_raise_decode_error(data):
    for cls in (Heartbeat, TIM):
        try:
            message = cls.decode(data)
        except DecodeError:
            continue
        assert message.encode() == data


@given(st.binary(min_size=30, max_size=30))
def test_thirty_arbitrary_bytes(data):
    try:
        assert TIM.decode(data).encode() == data
    except DecodeError as exc:
        assert any(name in str(exc) for name in ("t_occ_ms", "observed", "scheduled"))


def test_unit_conversions():
    assert to_mm(12.5) == 12_500
    assert to_cdeg(-90.0) == -9000
    assert to_cdeg(270.0) == -9000
    assert to_cdeg(180.0) == 18000
    assert to_cdeg(-180.0) == 18000
    with pytest.raises(EncodeError):
        to_mm(float("nan"))
    with pytest.raises(EncodeError):
        to_mm(3e6)


def test_timestamps_compare_modulo_one_day():
    assert timestamp_ms(12 * 3600.0) == 43_200_000
    assert timestamp_ms(86_400.0 + 1.5) == 1_500
    # Just after midnight, a stamp from just before it is 2 s in the past, not 23 h ahead.
    now = 86_400.0 + 1.0
    assert seconds_from_timestamp(MS_PER_DAY - 1_000, now) == pytest.approx(now - 2.0)
    assert seconds_from_timestamp(timestamp_ms(50_000.25), 50_000.0) == pytest.approx(50_000.25)


@pytest.mark.parametrize("value", [True, np.int64(1), 1.0])
def test_the_fast_check_is_as_strict_as_the_field_by_field_one(value):
    """Only a plain int passes (a bool or a numpy integer is refused, naming the field), and the
    message names the first bad field even when a later one is also bad."""
    args = {f: getattr(TIM_VECTOR, f) for f in TIM.RANGES}
    args["camera_id"], args["scheduled"] = value, 7
    with pytest.raises(EncodeError, match=r"TIM\.camera_id: expected int"):
        TIM(**args)


def test_decode_takes_any_bytes_like_and_says_decode_error():
    raw = _bytes(TIM_HEX)
    assert TIM.decode(bytearray(raw)) == TIM.decode(memoryview(raw)) == TIM_VECTOR
    bad = bytearray(raw)
    bad[29] = 9  # scheduled
    with pytest.raises(DecodeError, match=r"TIM\.scheduled: 9 outside 0 … 1") as caught:
        TIM.decode(memoryview(bad))
    assert not isinstance(caught.value, EncodeError)


@given(st.binary(min_size=40, max_size=40))
def test_forty_arbitrary_bytes(data):
    """Decoding checks only the fields narrower than their struct type (issue 17), and that is enough:
    any 40 bytes decode to the heartbeat that encodes back to them, or fail naming such a field."""
    try:
        message = Heartbeat.decode(data)
    except DecodeError as exc:
        assert any(name in str(exc) for name in ("timestamp_ms", "orientation_cdeg", "span_cdeg"))
    else:
        assert message.encode() == data
        assert message == Heartbeat(*message.values())


def test_a_decoded_message_is_as_frozen_as_a_constructed_one():
    message = TIM.decode(_bytes(TIM_HEX))
    with pytest.raises(AttributeError):
        message.observed = 0
    assert hash(message) == hash(TIM_VECTOR)
