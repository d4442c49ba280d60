"""The transport manager (thesis §4.2.3, Alg. 1), sans-IO: a message bag and its timers.

Messages for the neighbours are collected in the bag and sent together when the bag is
flushed — every ``bag_flush_s``, or at the end of every step of the cores when that is 0.
The heartbeat timer (2.5 s) sends a 40-byte heartbeat "in case the message bag was empty":
when nothing at all went out since the previous heartbeat tick, so neighbours still hear the
camera is alive. Any message refreshes the sender's time to live at the receivers, but only a
heartbeat carries the pose and actuation range, so a busy camera still sends one at least
every ``max_heartbeat_gap_s`` (half the TTL) — otherwise a new neighbour would never learn it. The I/O glue (the daemon's Zenoh publishers, or the simulator's virtual
network) drains :meth:`TransportManager.drain` and sends what it returns.
"""

from __future__ import annotations

from collections.abc import Callable

from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import TIM, Heartbeat

Outgoing = Heartbeat | TIM | CenterOfMovementUpdate


def earliest(*deadlines: float | None) -> float | None:
    """The earliest of some timers' deadlines, None for none armed (every core's ``get_timer``
    asks it after every input, so it builds no list)."""
    best = None
    for t in deadlines:
        if t is not None and (best is None or t < best):
            best = t
    return best


class TransportManager:
    def __init__(self, heartbeat_s: float, bag_flush_s: float, max_heartbeat_gap_s: float,
                 make_heartbeat: Callable[[float], Heartbeat]):
        self.heartbeat_s = heartbeat_s
        self.max_heartbeat_gap_s = max_heartbeat_gap_s
        self.bag_flush_s = bag_flush_s
        self._make_heartbeat = make_heartbeat
        self._bag: list[Outgoing] = []
        self._ready: list[Outgoing] = []
        self._sent_since_heartbeat = False
        self._heartbeat_at: float | None = None
        self._last_heartbeat = -float("inf")
        self._flush_at: float | None = None

    def start(self, now: float, first_heartbeat_in: float = 0.0) -> None:
        """Arm the heartbeat timer; the first heartbeat goes out ``first_heartbeat_in`` from now."""
        self._heartbeat_at = now + first_heartbeat_in

    def queue(self, now: float, message: Outgoing) -> None:
        self._bag.append(message)
        if self.bag_flush_s == 0:
            self._flush()
        elif self._flush_at is None:
            self._flush_at = now + self.bag_flush_s

    def _flush(self) -> None:
        if self._bag:
            self._ready.extend(self._bag)
            self._bag.clear()
            self._sent_since_heartbeat = True
        self._flush_at = None

    def get_timer(self) -> float | None:
        return earliest(self._heartbeat_at, self._flush_at)

    def has_ready(self) -> bool:
        """Whether :meth:`drain` would return any message."""
        return bool(self._ready)

    def handle_timer(self, now: float) -> None:
        if self._flush_at is not None and now >= self._flush_at:
            self._flush()
        if self._heartbeat_at is not None and now >= self._heartbeat_at:
            idle = not self._sent_since_heartbeat and not self._bag
            if idle or now - self._last_heartbeat >= self.max_heartbeat_gap_s:
                self._ready.append(self._make_heartbeat(now))
                self._last_heartbeat = now
            self._sent_since_heartbeat = False
            self._heartbeat_at = max(self._heartbeat_at + self.heartbeat_s, now)

    def drain(self) -> list[Outgoing]:
        """Messages to send now, in order."""
        out, self._ready = self._ready, []
        return out
