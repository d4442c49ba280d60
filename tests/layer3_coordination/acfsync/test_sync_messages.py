"""SyncRequest / SyncReply: golden bytes both ways, strict decoding."""

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acn_mw.layer1_comm.wire import DecodeError, EncodeError
from acn_mw.layer1_comm.sync_messages import BROADCAST, SyncReply, SyncRequest, decode_sync

REQUEST = SyncRequest("request", 1, BROADCAST, 5, 1000, 40000, False, (1000, 1040), (0.5, 0.25))
REPLY = SyncReply("reply", 2, 1, 5, 1100, True, False, -3, (1001,), (0.125,))


def key(name):
    return bytes([0xA0 + len(name)]).hex() + name.encode().hex()


def test_request_golden_bytes_both_ways():
    golden = bytes.fromhex(
        "8a" + key("v") + "01" + key("kind") + "a7" + b"request".hex()
        + key("sender_id") + "01" + key("receiver_id") + "ceffffffff" + key("sequence") + "05"
        + key("sent_ms") + "cd03e8" + key("frame_period_us") + "cd9c40" + key("reference") + "c2"
        + key("timestamps_ms") + "92cd03e8cd0410"
        + key("saliency") + "92cb3fe0000000000000cb3fd0000000000000"
    )
    assert REQUEST.encode() == golden
    assert decode_sync(golden) == REQUEST


def test_reply_golden_bytes_both_ways():
    golden = bytes.fromhex(
        "8b" + key("v") + "01" + key("kind") + "a5" + b"reply".hex()
        + key("sender_id") + "02" + key("receiver_id") + "01" + key("sequence") + "05"
        + key("sent_ms") + "cd044c" + key("accepted") + "c3" + key("reference") + "c2"
        + key("centre_frames") + "fd" + key("timestamps_ms") + "91cd03e9"
        + key("saliency") + "91cb3fc0000000000000"
    )
    assert REPLY.encode() == golden
    assert decode_sync(golden) == REPLY


@pytest.mark.parametrize("mutate, field", [
    (lambda m: m.update(kind="hello"), "kind"),
    (lambda m: m.pop("kind"), "kind"),
    (lambda m: m.update(saliency=[0.5]), "saliency"),           # one value for two time stamps
    (lambda m: m.update(saliency=[0.5, -1.0]), "saliency"),     # KL is never negative
    (lambda m: m.update(timestamps_ms=[1000, 86_400_000]), "timestamps_ms"),
    (lambda m: m.update(timestamps_ms=[]), "timestamps_ms"),
    (lambda m: m.update(frame_period_us=0), "frame_period_us"),
    (lambda m: m.update(reference=1), "reference"),
    (lambda m: m.update(extra=1), "extra"),
    (lambda m: m.update(v=2), "v"),
])
def test_decode_names_the_bad_field(mutate, field):
    data = REQUEST.to_map()
    mutate(data)
    with pytest.raises(DecodeError, match=field):
        decode_sync(msgpack.packb(data))


def test_encode_refuses_a_mismatched_curve():
    with pytest.raises(EncodeError, match="saliency"):
        SyncRequest("request", 1, 2, 1, 0, 40000, False, (1, 2), (0.1,))


@given(st.binary(max_size=300))
def test_any_bytes_decode_or_raise_decode_error(data):
    try:
        decode_sync(data)
    except DecodeError:
        pass
