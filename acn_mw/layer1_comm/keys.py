"""Zenoh key expressions of DESIGN.md §5, and the spatial cells that keep traffic local.

Camera-to-camera channels carry the sender's cell ``gx_gy``: the cell of its center of
movement on a square grid whose side is at least the transmission range. A node subscribes to
the 3×3 cells around its own, so it hears every sender in range (and a few beyond, which it
drops by distance) and none of the rest of the network — the Zenoh form of the thesis's
one-hop broadcast (§3.1).
"""

from __future__ import annotations

import math

CAMERA_CHANNELS = ("hb", "tim", "com")


def cell_of(x: float, y: float, cell_size_m: float) -> tuple[int, int]:
    """The cell (gx, gy) holding the point (x, y), m."""
    return math.floor(x / cell_size_m), math.floor(y / cell_size_m)


def cell_chunk(cell: tuple[int, int]) -> str:
    return f"{cell[0]}_{cell[1]}"


def neighbour_cells(cell: tuple[int, int]) -> list[tuple[int, int]]:
    """The 3×3 block of cells centred on ``cell``."""
    gx, gy = cell
    return [(gx + dx, gy + dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)]


def camera_key(net: str, channel: str, cell: tuple[int, int], sender_id: int) -> str:
    """``acn/<net>/<hb|tim|com>/<cell>/<id>``."""
    if channel not in CAMERA_CHANNELS:
        raise ValueError(f"channel {channel!r} is not one of {CAMERA_CHANNELS}")
    return f"acn/{net}/{channel}/{cell_chunk(cell)}/{sender_id}"


def camera_subscriptions(net: str, channel: str, cell: tuple[int, int]) -> list[str]:
    """The nine key expressions a node at ``cell`` subscribes to on ``channel``."""
    return [f"acn/{net}/{channel}/{cell_chunk(c)}/*" for c in neighbour_cells(cell)]


def perceiver_key(net: str, perceiver_id: int) -> str:
    """``acn/<net>/tr/<perceiver>``: target requests, the perceiver's own channel."""
    return f"acn/{net}/tr/{perceiver_id}"


def sync_key(net: str, node_id: int) -> str:
    """``acn/<net>/sync/<id>``: camera ``id``'s ACFSync mode-2 requests and replies (Alg. 10–11).

    Not by cell: a camera subscribes to its view neighbours' keys one by one."""
    return f"acn/{net}/sync/{node_id}"


def capture_key(net: str, node_id: int) -> str:
    return f"acn/{net}/capture/{node_id}"


def sighting_key(net: str, node_id: int | str) -> str:
    """``acn/<net>/capture/<id>/seen``: a camera's close-up confirmed, said at once (before its
    capture report, at the end of the observation) for the other cameras' seen-before gate."""
    return f"acn/{net}/capture/{node_id}/seen"


def alive_key(net: str, node_id: int) -> str:
    return f"acn/{net}/node/{node_id}/alive"


def world_time_key(net: str) -> str:
    """``acn/<net>/world/time``: the simulated plant's scenario clock (fault schedules)."""
    return f"acn/{net}/world/time"


def frame_key(net: str, node_id: int) -> str:
    return f"acn/{net}/cam/{node_id}/frame"


def parse_sender(key: str) -> int | None:
    """The trailing ``<id>`` of a key, or None when it is not a decimal u32."""
    last = key.rsplit("/", 1)[-1]
    if not last.isdigit() or len(last) > 10:
        return None
    value = int(last)
    return value if value <= 0xFFFFFFFF else None
