"""The neighborhood cache (thesis §4.2.3, Alg. 1): what a camera knows of its neighbours.

Heartbeats insert or refresh a neighbour and reset its time to live; any other message from a
known neighbour refreshes its time to live too (it proves the sender is alive); ENRA's COM
messages move its actuation range; a neighbour whose time to live expires — or whose Zenoh
liveliness token is withdrawn — is deleted. Sans-IO: every entry point takes ``now``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acn_mw.layer1_comm.messages import CenterOfMovementUpdate
from acn_mw.layer1_comm.wire import Heartbeat


@dataclass(slots=True)
class Neighbour:
    """One neighbour's last known state, in metres and degrees."""

    node_id: int
    x: float
    y: float
    orientation_deg: float
    span_deg: float
    actuation_radius_m: float
    com_x: float
    com_y: float
    expires: float


class NeighborhoodCache:
    """Neighbours by id with a time to live (Alg. 1: TTL 10 s)."""

    def __init__(self, ttl_s: float):
        self.ttl_s = ttl_s
        self._neighbours: dict[int, Neighbour] = {}

    def __len__(self) -> int:
        return len(self._neighbours)

    def __contains__(self, node_id: int) -> bool:
        return node_id in self._neighbours

    def get(self, node_id: int) -> Neighbour | None:
        return self._neighbours.get(node_id)

    def neighbours(self) -> list[Neighbour]:
        return list(self._neighbours.values())

    def on_heartbeat(self, now: float, hb: Heartbeat) -> bool:
        """Alg. 1 l. 6–13; returns True when the sender is new."""
        entry = self._neighbours.get(hb.sender_id)
        if entry is not None:  # refreshed in place (issue 17: the simulator's commonest message)
            entry.x, entry.y = hb.x_mm / 1000.0, hb.y_mm / 1000.0
            entry.orientation_deg, entry.span_deg = hb.orientation_cdeg / 100.0, hb.span_cdeg / 100.0
            entry.actuation_radius_m = hb.actuation_radius_mm / 1000.0
            entry.com_x, entry.com_y = hb.com_x_mm / 1000.0, hb.com_y_mm / 1000.0
            entry.expires = now + self.ttl_s
            return False
        self._neighbours[hb.sender_id] = Neighbour(
            node_id=hb.sender_id,
            x=hb.x_mm / 1000.0,
            y=hb.y_mm / 1000.0,
            orientation_deg=hb.orientation_cdeg / 100.0,
            span_deg=hb.span_cdeg / 100.0,
            actuation_radius_m=hb.actuation_radius_mm / 1000.0,
            com_x=hb.com_x_mm / 1000.0,
            com_y=hb.com_y_mm / 1000.0,
            expires=now + self.ttl_s,
        )
        return True

    def on_center_of_movement(self, now: float, msg: CenterOfMovementUpdate) -> None:
        """ENRA's COM message (Alg. 7 l. 5–7)."""
        entry = self._neighbours.get(msg.sender_id)
        if entry is None:
            return
        entry.com_x, entry.com_y = msg.com_x_mm / 1000.0, msg.com_y_mm / 1000.0
        entry.actuation_radius_m = msg.actuation_radius_mm / 1000.0
        entry.expires = now + self.ttl_s

    def touch(self, now: float, node_id: int) -> None:
        """Any message from a known neighbour resets its time to live."""
        entry = self._neighbours.get(node_id)
        if entry is not None:
            entry.expires = now + self.ttl_s

    def remove(self, node_id: int) -> bool:
        """A departed neighbour (its liveliness token withdrawn); True if it was known."""
        return self._neighbours.pop(node_id, None) is not None

    def expire(self, now: float) -> list[int]:
        """Alg. 1 l. 17: delete neighbours whose TTL expired; returns their ids."""
        gone = [k for k, n in self._neighbours.items() if n.expires <= now]
        for k in gone:
            del self._neighbours[k]
        return gone

    def next_expiry(self) -> float | None:
        return min((n.expires for n in self._neighbours.values()), default=None)

    def centers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Neighbours' centers of movement and actuation radii, as arrays."""
        ns = self._neighbours.values()
        return (np.fromiter((n.com_x for n in ns), float, len(self._neighbours)),
                np.fromiter((n.com_y for n in ns), float, len(self._neighbours)),
                np.fromiter((n.actuation_radius_m for n in ns), float, len(self._neighbours)))
