"""channels.decode: the simulator's cameras share what one decoding of a broadcast gives (issue 17)."""

import pytest

from acn_mw.layer1_comm import channels
from acn_mw.layer1_comm.channels import DECODERS, HEARTBEAT, TARGET_REQUEST, TIM_CAMERA, decode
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
    assert (TIM_CAMERA, bad) not in channels._MEMO
    buffer = bytearray(tim(2).encode())
    assert decode(TIM_CAMERA, buffer) == tim(2)
    buffer[0] ^= 0xFF  # a mutable buffer could change under a remembered key
    assert decode(TIM_CAMERA, buffer) != tim(2)


def test_the_memo_stays_bounded():
    for k in range(3 * channels.MEMO_SIZE):
        assert decode(TIM_CAMERA, tim(k).encode()).target_id == k
    assert len(channels._MEMO) <= channels.MEMO_SIZE
