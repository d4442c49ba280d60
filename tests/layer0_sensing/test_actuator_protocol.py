"""Actuator protocol: golden frames both ways, strict decoding, the framing, addresses."""

import msgpack
import pytest

from acn_mw.layer0_sensing import actuator_protocol as proto
from acn_mw.layer1_comm.wire import DecodeError, EncodeError


def s(text: str) -> str:
    """msgpack fixstr of ASCII ``text`` as hex."""
    return f"{0xA0 + len(text):02x}" + text.encode().hex()


MOVE_TO = proto.MoveTo(id=1, x_mm=1500, y_mm=-2, z_mm=0, orientation_cdeg=9000)
MOVE_TO_PAYLOAD = bytes.fromhex(
    "88" + s("v") + "02" + s("op") + s("move_to") + s("id") + "01"
    + s("x_mm") + "cd05dc" + s("y_mm") + "fe" + s("z_mm") + "00" + s("orientation_cdeg") + "cd2328"
    + s("goal") + "c0"
)
STOP_FRAME = bytes.fromhex("00000010" "83" + s("v") + "02" + s("op") + s("stop") + s("id") + "07")


def test_move_to_golden_bytes_both_ways():
    frame = proto.encode_frame(MOVE_TO)
    assert frame == len(MOVE_TO_PAYLOAD).to_bytes(4, "big") + MOVE_TO_PAYLOAD
    assert proto.decode_message(MOVE_TO_PAYLOAD) == MOVE_TO


def test_move_to_with_a_zoom_golden_bytes_both_ways():
    """``zoom`` was added within version 2: present only when given (the frame above, without
    it, is unchanged)."""
    payload = bytes.fromhex(
        "89" + s("v") + "02" + s("op") + s("move_to") + s("id") + "01"
        + s("x_mm") + "cd05dc" + s("y_mm") + "fe" + s("z_mm") + "00" + s("orientation_cdeg") + "cd2328"
        + s("goal") + "11" + s("zoom") + "cd01f4"
    )
    message = proto.MoveTo(id=1, x_mm=1500, y_mm=-2, z_mm=0, orientation_cdeg=9000, goal=17, zoom=500)
    assert message.encode() == payload
    assert proto.decode_message(payload) == message
    with pytest.raises(DecodeError, match="zoom"):
        proto.decode_message(payload[:-3] + bytes.fromhex("a3") + b"far")


def test_stop_golden_frame_both_ways():
    assert proto.encode_frame(proto.Stop(7)) == STOP_FRAME
    assert proto.FrameDecoder().feed(STOP_FRAME) == [STOP_FRAME[4:]]
    assert proto.decode_message(STOP_FRAME[4:]) == proto.Stop(7)


def test_optional_fields_are_nil_and_golden():
    payload = bytes.fromhex(
        "86" + s("v") + "02" + s("op") + s("absolute") + s("id") + "02"
        + s("pan_cdeg") + "cd03e8" + s("tilt_cdeg") + "d1fe0c" + s("zoom") + "c0"
    )
    message = proto.Absolute(2, pan_cdeg=1000, tilt_cdeg=-500)
    assert message.encode() == payload
    assert proto.decode_message(payload) == message


STATE = dict(driver="axis", kind="ptz", x_mm=1, y_mm=2, z_mm=3000, orientation_cdeg=-4500, pan_cdeg=1000,
             tilt_cdeg=-500, zoom=100, moving=False, arrived=True, vx_mm_s=0, vy_mm_s=-1500, pan_min_cdeg=-17000, pan_max_cdeg=17000,
             tilt_min_cdeg=-2000, tilt_max_cdeg=9000, zoom_min=1, zoom_max=9999)


@pytest.mark.parametrize("message", [
    proto.Relative(3, pan_cdeg=-100), proto.Continuous(4, 50, -50, 0), proto.Query(5),
    proto.Ok(6, eta_ms=1234), proto.Ok(6), proto.Error(0, "bad_request", "x_mm: missing"),
    proto.Status(id=9, **STATE), proto.Event(event="arrived", seq=1, goal=17, **STATE),
])
def test_round_trips(message):
    frames = proto.FrameDecoder().feed(proto.encode_frame(message))
    assert proto.decode_message(frames[0]) == message


@pytest.mark.parametrize("mutate, field", [
    (lambda m: m.pop("x_mm"), "x_mm"),
    (lambda m: m.update(extra=1), "extra"),
    (lambda m: m.update(v=1), "v"),
    (lambda m: m.update(op="fly"), "op"),
    (lambda m: m.update(id=0), "id"),
    (lambda m: m.update(orientation_cdeg=18001), "orientation_cdeg"),
    (lambda m: m.update(z_mm=1.5), "z_mm"),
])
def test_decode_names_the_bad_field(mutate, field):
    data = MOVE_TO.to_map()
    mutate(data)
    with pytest.raises(DecodeError, match=field):
        proto.decode_message(msgpack.packb(data))


def test_only_commands_when_asked_and_garbage_is_decode_error():
    with pytest.raises(DecodeError, match="op"):
        proto.decode_message(proto.Ok(1).encode(), proto.COMMANDS)
    for garbage in (b"\xc1", b"", msgpack.packb([1]), msgpack.packb({"op": 3})):
        with pytest.raises(DecodeError):
            proto.decode_message(garbage)


def test_request_id_of_bad_requests():
    assert proto.request_id_of(msgpack.packb({"op": "move_to", "id": 42})) == 42
    assert proto.request_id_of(b"\xc1") == 0
    assert proto.request_id_of(msgpack.packb({"id": -1})) == 0


def test_out_of_range_refused_on_encode():
    with pytest.raises(EncodeError, match="pan_speed"):
        proto.Continuous(1, pan_speed=101)


def test_frame_decoder_splits_and_joins_and_refuses_bad_lengths():
    decoder = proto.FrameDecoder()
    stream = STOP_FRAME * 3
    got = []
    for i in range(0, len(stream), 5):
        got += decoder.feed(stream[i:i + 5])
    assert got == [STOP_FRAME[4:]] * 3 and decoder.pending == 0
    with pytest.raises(proto.FrameError, match="65537"):
        proto.FrameDecoder().feed((proto.MAX_FRAME_BYTES + 1).to_bytes(4, "big"))
    with pytest.raises(proto.FrameError, match="length 0"):
        proto.FrameDecoder().feed(bytes(4))


@pytest.mark.parametrize("text, expected", [
    ("127.0.0.1:7600", proto.Address("tcp", "127.0.0.1", 7600)),
    ("localhost:0", proto.Address("tcp", "localhost", 0)),
    ("[::1]:7600", proto.Address("tcp", "::1", 7600)),
    ("/tmp/cam0.sock", proto.Address("unix", path="/tmp/cam0.sock")),
    ("./cam0.sock", proto.Address("unix", path="./cam0.sock")),
])
def test_addresses(text, expected):
    assert proto.parse_address(text) == expected
    assert str(proto.parse_address(text)) == text


@pytest.mark.parametrize("text", ["cam0.sock", "host:port", "host:99999", ""])
def test_bad_addresses_name_the_text(text):
    with pytest.raises(ValueError, match=repr(text).strip("'") or "neither"):
        proto.parse_address(text)


def test_reply_golden_bytes_both_ways():
    ok = bytes.fromhex("84" + s("v") + "02" + s("op") + s("ok") + s("id") + "05" + s("eta_ms") + "cd04d2")
    assert proto.Ok(5, 1234).encode() == ok and proto.decode_message(ok) == proto.Ok(5, 1234)
    error = bytes.fromhex("85" + s("v") + "02" + s("op") + s("error") + s("id") + "00" + s("code")
                          + s("auth") + s("message") + s("401"))
    assert proto.Error(0, "auth", "401").encode() == error
    assert proto.decode_message(error) == proto.Error(0, "auth", "401")


# --- presets ------------------------------------------------------------------------------

GATE = {"token": "1", "name": "gate", "pan_cdeg": 4500, "tilt_cdeg": None, "zoom": 2000}
PRESET_LIST_PAYLOAD = bytes.fromhex(
    "84" + s("v") + "02" + s("op") + s("preset_list") + s("id") + "03" + s("presets") + "91"
    + "85" + s("token") + s("1") + s("name") + s("gate") + s("pan_cdeg") + "cd1194" + s("tilt_cdeg") + "c0"
    + s("zoom") + "cd07d0"
)


def test_preset_ops_golden_bytes_both_ways():
    goto = bytes.fromhex("84" + s("v") + "02" + s("op") + s("goto_preset") + s("id") + "05" + s("token") + s("1"))
    assert proto.GotoPreset(5, "1").encode() == goto and proto.decode_message(goto) == proto.GotoPreset(5, "1")
    store = bytes.fromhex("85" + s("v") + "02" + s("op") + s("set_preset") + s("id") + "06" + s("name") + s("gate")
                          + s("token") + "c0")
    assert proto.SetPreset(6, "gate").encode() == store and proto.decode_message(store) == proto.SetPreset(6, "gate")
    listing = proto.PresetList(3, [GATE])
    assert listing.encode() == PRESET_LIST_PAYLOAD and proto.decode_message(PRESET_LIST_PAYLOAD) == listing
    assert proto.decode_message(proto.Presets(4).encode(), proto.COMMANDS) == proto.Presets(4)
    assert proto.decode_message(proto.PresetSet(6, "7").encode(), proto.REPLIES) == proto.PresetSet(6, "7")


@pytest.mark.parametrize("entry, field", [
    ({**GATE, "pan_cdeg": 36001}, r"presets\[0\].pan_cdeg"),
    ({k: v for k, v in GATE.items() if k != "zoom"}, r"presets\[0\].zoom: missing"),
    ({**GATE, "colour": 1}, "unknown field 'colour'"),
    ({**GATE, "token": "x" * 65}, r"presets\[0\].token"),
    ("gate", r"presets\[0\]: expected a map"),
])
def test_a_bad_preset_entry_names_its_field(entry, field):
    payload = msgpack.packb({"v": 2, "op": "preset_list", "id": 3, "presets": [entry]})
    with pytest.raises(DecodeError, match=field):
        proto.decode_message(payload)


def test_too_many_presets_are_refused_on_encode_and_the_longest_list_fits_a_frame():
    longest = {"token": "t" * 64, "name": "é" * 64, "pan_cdeg": -36000, "tilt_cdeg": -18000, "zoom": 99_999}
    assert len(proto.encode_frame(proto.PresetList(1, [longest] * proto.MAX_PRESETS))) <= proto.MAX_FRAME_BYTES
    with pytest.raises(EncodeError, match="presets"):
        proto.PresetList(1, [GATE] * (proto.MAX_PRESETS + 1))
    assert proto.decode_message(proto.Status(id=9, **{**STATE, "driver": "onvif"}).encode()).driver == "onvif"
