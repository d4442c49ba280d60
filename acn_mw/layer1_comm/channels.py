"""The channels a camera hears and speaks on, and their messages (DESIGN.md §4–5).

A driver hands the camera core every message it receives as **bytes** with the channel it
came on and the sender's id from the key (aioquic's ``receive_datagram(data, addr, now)``);
the core decodes them itself (:data:`DECODERS`) so the daemon and the simulator exercise the
same wire formats and count malformed input the same way. What the core wants sent comes out
as :class:`Transmit` — bytes for a channel — which the daemon puts on its Zenoh publisher of
that channel and the simulator delivers through its virtual network.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.sync_messages import SyncReply, SyncRequest, decode_sync
from acn_mw.layer1_comm.wire import TIM, Heartbeat

HEARTBEAT, TIM_CAMERA, CENTER_OF_MOVEMENT, TARGET_REQUEST, SYNC = "hb", "tim", "com", "tr", "sync"
CAMERA_TO_CAMERA = (HEARTBEAT, TIM_CAMERA, CENTER_OF_MOVEMENT)
"""The one-hop broadcast channels, keyed by the sender's cell (``acn/<net>/<ch>/<cell>/<id>``)."""
CHANNELS = (*CAMERA_TO_CAMERA, TARGET_REQUEST, SYNC)

Message = Heartbeat | TIM | CenterOfMovementUpdate | SyncRequest | SyncReply

DECODERS: dict[str, Callable[[bytes], Message]] = {
    HEARTBEAT: Heartbeat.decode,
    TIM_CAMERA: TIM.decode,
    CENTER_OF_MOVEMENT: CenterOfMovementUpdate.decode,
    TARGET_REQUEST: TIM.decode,
    SYNC: decode_sync,
}
"""Bytes → message for each channel; each raises only ``DecodeError``."""

MEMO_SIZE = 512
"""Fixed-size messages a node's :func:`decode` remembers (about 150 kB): 83 % of the headline's
decodes repeat within 512."""
_MEMO_CHANNELS = (HEARTBEAT, TIM_CAMERA, TARGET_REQUEST)


class DecodeMemo:
    """:data:`DECODERS`, with the last ``size`` heartbeats and TIMs decoded remembered by their
    bytes (one table per decoder: a camera TIM and a target request of the same bytes are the same
    message). They are immutable and a pure function of the bytes, so a remembered message is the
    one decoding would give; bad bytes raise ``DecodeError`` each time. When full it starts again
    empty. In the simulator one broadcast reaches every neighbour in the same process, and the
    perceivers that sense a target at one instant send the same bytes (no localization error),
    so the cameras of one simulation share one memo, sized to what a sampling instant delivers
    (issue 17: at 32×32, 40,000 requests an instant; a memo of 512 forgot them before the same
    bytes came from the next perceiver)."""

    def __init__(self, size: int = MEMO_SIZE):
        self.size = size
        self._count = 0
        by_decoder: dict[Callable, dict[bytes, Message]] = {}
        self._tables = {ch: by_decoder.setdefault(DECODERS[ch], {}) for ch in _MEMO_CHANNELS}

    def __len__(self) -> int:
        return self._count

    def remembered(self, channel: str) -> dict[bytes, Message] | None:
        """What the memo holds for ``channel`` (bytes → message; None for a channel it does not
        remember): a receiver may look its bytes up here before calling :meth:`decode` (issue 17: a
        hit then costs no call). The table is the memo's own, emptied in place when full."""
        return self._tables.get(channel)

    def decode(self, channel: str, data: bytes) -> Message:
        """``DECODERS[channel](data)``, remembered (``bytes`` only: a mutable buffer could change)."""
        table = self._tables.get(channel)
        if table is None or type(data) is not bytes:
            return DECODERS[channel](data)
        message = table.get(data)
        if message is None:
            message = DECODERS[channel](data)
            if self._count >= self.size:
                for other in self._tables.values():
                    other.clear()
                self._count = 0
            table[data] = message
            self._count += 1
        return message


SHARED_MEMO = DecodeMemo()
"""The process's own memo, which :func:`decode` uses."""


def decode(channel: str, data: bytes) -> Message:
    """``DECODERS[channel](data)``, through the process's :class:`DecodeMemo` of :data:`MEMO_SIZE`."""
    return SHARED_MEMO.decode(channel, data)


def channel_of(message: Heartbeat | TIM | CenterOfMovementUpdate) -> str:
    """The camera-to-camera channel a message of the camera goes out on."""
    if isinstance(message, Heartbeat):
        return HEARTBEAT
    return TIM_CAMERA if isinstance(message, TIM) else CENTER_OF_MOVEMENT


@dataclass(frozen=True, slots=True)
class Transmit:
    """Send ``data`` on ``channel`` (a camera-to-camera broadcast, or the camera's sync key)."""

    channel: str
    data: bytes
