"""channels.decode: the simulator's cameras share what one decoding of a broadcast gives (issue 17)."""

import pytest

from acn_mw.layer1_comm import channels
from acn_mw.layer1_comm.channels import DECODERS, HEARTBEAT, TARGET_REQUEST, TIM_CAMERA, DecodeMemo, decode
from acn_mw.layer1_comm.wire import TIM, DecodeError, Heartbeat


def tim(k: int) -> TIM:
    return TIM(target_id=k, camera_id=3, x_mm=1000 + k, y_mm=-2000, vx_mm_s=1200, vy_mm_s=0, t_occ_ms=5000 + k,
               observed=0, scheduled=1)


def test_a_remembered_message_is_what_decoding_gives():
    data = tim(1).encode()
    first = decode(TIM_CAMERA, data)
    assert first == DECODERS[TIM_CAMERA](data) == tim(1)
    assert decode(TIM_CAMERA, bytes(data)) is first  # equal bytes: the same (immutable) message
    assert decode(TARGET_REQUEST, data) == first  # the channel is part of the key
    hb = Heartbeat(sender_id=2, message_id=7, timestamp_ms=1, x_mm=0, y_mm=0, z_mm=3000, orientation_cdeg=0,
                   span_cdeg=4800, actuation_radius_mm=12500, com_x_mm=0, com_y_mm=0)
    assert decode(HEARTBEAT, hb.encode()) == hb


def test_bad_bytes_raise_every_time_and_other_buffers_are_not_kept():
    bad = b"\x00" * 29
    for _ in range(2):
        with pytest.raises(DecodeError, match="length 29"):
            decode(TIM_CAMERA, bad)
    assert bad not in channels.SHARED_MEMO._tables[TIM_CAMERA]
    buffer = bytearray(tim(2).encode())
    assert decode(TIM_CAMERA, buffer) == tim(2)
    buffer[0] ^= 0xFF  # a mutable buffer could change under a remembered key
    assert decode(TIM_CAMERA, buffer) != tim(2)


def test_the_memo_stays_bounded():
    for k in range(3 * channels.MEMO_SIZE):
        assert decode(TIM_CAMERA, tim(k).encode()).target_id == k
    assert len(channels.SHARED_MEMO) <= channels.MEMO_SIZE


def test_a_memo_of_its_own_size_remembers_across_channels_of_one_decoder_and_forgets_when_full():
    """The simulator's cameras share one memo sized to a sampling instant: a request heard from a
    second perceiver, or the same bytes as a camera TIM, is the message decoded the first time."""
    memo = DecodeMemo(100)
    data = [tim(k).encode() for k in range(100)]
    first = [memo.decode(TARGET_REQUEST, d) for d in data]
    assert len(memo) == 100
    assert all(memo.decode(TARGET_REQUEST, d) is m for d, m in zip(data, first))
    assert memo.decode(TIM_CAMERA, data[5]) is first[5]
    hb = Heartbeat(sender_id=2, message_id=7, timestamp_ms=1, x_mm=0, y_mm=0, z_mm=3000, orientation_cdeg=0,
                   span_cdeg=4800, actuation_radius_mm=12500, com_x_mm=0, com_y_mm=0)
    assert memo.decode(HEARTBEAT, hb.encode()) == hb  # the 101st: the memo starts again
    assert len(memo) == 1
    again = memo.decode(TARGET_REQUEST, data[0])
    assert again == first[0] and again is not first[0]
    with pytest.raises(DecodeError, match="length 40"):
        memo.decode(TIM_CAMERA, hb.encode())  # a heartbeat's bytes are not a TIM, whatever is remembered
