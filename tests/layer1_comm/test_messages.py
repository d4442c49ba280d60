"""msgpack messages: round trips, golden bytes, and nothing but DecodeError on bad input."""

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.codec import unpack
from acn_mw.layer1_comm.messages import CaptureReport, CenterOfMovementUpdate, pack_look, unpack_look
from acn_mw.layer1_comm.wire import DecodeError, EncodeError

COM = CenterOfMovementUpdate(sender_id=3, timestamp_ms=1000, com_x_mm=-5, com_y_mm=70_000, actuation_radius_mm=12_500)


def test_com_update_golden_bytes_both_ways():
    # fixmap of 6: "v":1, then the fields in declaration order.
    golden = bytes.fromhex(
        "86" "a17601"
        "a9" + b"sender_id".hex() + "03"
        "ac" + b"timestamp_ms".hex() + "cd03e8"
        "a8" + b"com_x_mm".hex() + "fb"
        "a8" + b"com_y_mm".hex() + "ce00011170"
        "b3" + b"actuation_radius_mm".hex() + "cd30d4"
    )
    assert COM.encode() == golden
    assert CenterOfMovementUpdate.decode(golden) == COM


def test_capture_report_round_trip():
    report = CaptureReport(1, 2, 3, 4, 5, -9000, 0.875)
    assert CaptureReport.decode(report.encode()) == report


V2_HEAD = (
    "a17602"
    "a9" + b"camera_id".hex() + "01"
    "a9" + b"target_id".hex() + "02"
    "ac" + b"timestamp_ms".hex() + "03"
    "a4" + b"x_mm".hex() + "04"
    "a4" + b"y_mm".hex() + "05"
    "b0" + b"orientation_cdeg".hex() + "d1dcd8"
    "b0" + b"expected_quality".hex() + "cb3fec000000000000"
)


def test_capture_report_golden_bytes_both_ways_without_the_seen_before_keys():
    # fixmap of 12: "v":2 and the eleven fields of version 2 as they were; the keys added
    # within the version are left out when None, so these bytes did not change.
    golden = bytes.fromhex("8c" + V2_HEAD + "a7" + b"success".hex() + "c0" "a5" + b"score".hex() + "c0"
                           "a5" + b"image".hex() + "c0" "a4" + b"jpeg".hex() + "c0")
    report = CaptureReport(1, 2, 3, 4, 5, -9000, 0.875)
    assert report.encode() == golden
    assert CaptureReport.decode(golden) == report


def test_capture_report_golden_bytes_both_ways_with_the_seen_before_keys():
    # map16 of 16: the same, then target_x_mm -10, target_y_mm 20, look (bin 8 of 3 bytes), seen_before 7.
    golden = bytes.fromhex("de0010" + V2_HEAD + "a7" + b"success".hex() + "c3" "a5" + b"score".hex() + "c0"
                           "a5" + b"image".hex() + "c0" "a4" + b"jpeg".hex() + "c0"
                           "ab" + b"target_x_mm".hex() + "f6" "ab" + b"target_y_mm".hex() + "14"
                           "a4" + b"look".hex() + "c403ff0080" "ab" + b"seen_before".hex() + "07")
    report = CaptureReport(1, 2, 3, 4, 5, -9000, 0.875, success=True, target_x_mm=-10, target_y_mm=20,
                           look=bytes([255, 0, 128]), seen_before=7)
    assert report.encode() == golden
    assert CaptureReport.decode(golden) == report


def test_pack_look_keeps_the_histogram():
    look = [0.5, 0.25, 0.0, 0.25]
    assert pack_look(look) == bytes([255, 128, 0, 128])
    assert unpack_look(pack_look(look)) == pytest.approx(look, abs=0.005)
    assert pack_look([]) == b"" and unpack_look(b"") == ()


def test_capture_report_seen_before_keys_checked_on_decode():
    good = CaptureReport(1, 2, 3, 4, 5, 0, 0.5, success=True, look=b"\x01").to_map()
    for key, bad in (("target_x_mm", 2**31), ("look", "red"), ("seen_before", -1)):
        with pytest.raises(DecodeError, match=key):
            CaptureReport.from_map({**good, key: bad})


def test_out_of_range_refused_on_encode():
    with pytest.raises(EncodeError, match="orientation_cdeg"):
        CaptureReport(1, 2, 3, 4, 5, 18001, 0.5)
    with pytest.raises(EncodeError, match="expected_quality"):
        CaptureReport(1, 2, 3, 4, 5, 0, float("nan"))


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda m: m.pop("com_x_mm"), "com_x_mm"),
        (lambda m: m.update(extra=1), "extra"),
        (lambda m: m.update(v=2), "v"),
        (lambda m: m.update(sender_id=-1), "sender_id"),
        (lambda m: m.update(timestamp_ms="noon"), "timestamp_ms"),
        (lambda m: m.update(com_y_mm=True), "com_y_mm"),
    ],
)
def test_decode_names_the_bad_field(mutate, field):
    data = COM.to_map()
    mutate(data)
    with pytest.raises(DecodeError, match=field):
        CenterOfMovementUpdate.decode(msgpack.packb(data))


def test_not_a_map_or_not_msgpack():
    with pytest.raises(DecodeError, match="map"):
        CenterOfMovementUpdate.decode(msgpack.packb([1, 2]))
    with pytest.raises(DecodeError, match="not msgpack"):
        unpack(b"\xc1")
    with pytest.raises(DecodeError, match="not msgpack"):
        unpack(COM.encode() + b"\x00")


@given(st.binary(max_size=200))
def test_any_bytes_decode_or_raise_decode_error(data):
    for cls in (CenterOfMovementUpdate, CaptureReport):
        try:
            cls.decode(data)
        except DecodeError:
            pass


scalars = st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text(max_size=4) | st.binary(max_size=4)
values = scalars | st.lists(scalars, max_size=3)
coms = st.builds(
    CenterOfMovementUpdate, st.integers(0, 2**32 - 1), st.integers(0, 86_399_999),
    st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1),
)


@given(coms)
def test_every_valid_com_update_round_trips(message):
    assert CenterOfMovementUpdate.decode(message.encode()) == message


@given(coms, st.sampled_from(["v", "sender_id", "timestamp_ms", "com_x_mm", "com_y_mm", "actuation_radius_mm", "x"]),
       values)
def test_one_field_replaced_by_anything_decodes_or_raises_decode_error(message, key, value):
    data = message.to_map()
    data[key] = value
    try:
        decoded = CenterOfMovementUpdate.decode(msgpack.packb(data, use_bin_type=True))
    except DecodeError as exc:
        assert key in str(exc)
        return
    if key == "v":
        assert type(value) is int and value == 1  # only the exact version decodes
    else:
        assert getattr(decoded, key) == value
