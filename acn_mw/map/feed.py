"""The map's ears: the subscriptions any Zenoh client of the network can declare (DESIGN.md §5).

Unlike a node, which hears only the 3×3 cells around its own, the map subscribes to every
cell: ``acn/<net>/hb/*/*``, ``tim/*/*``, ``com/*/*``, every perceiver's ``tr/*``, every
``capture/*``, and the liveliness tokens ``node/*/alive`` (with history, so cameras that were
up before the map started are known at once). It needs no key, id or code of the project's
beyond the documented formats. Zenoh calls back on its own threads; each sample is handed,
with its arrival time, to the asyncio loop that owns the :class:`~acn_mw.map.state.MapState`,
so the state is only ever touched on that loop.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import zenoh

from acn_mw.map.state import MapState

DATA_KEYS = ("hb/*/*", "tim/*/*", "com/*/*", "tr/*", "capture/*")


class ZenohFeed:
    def __init__(self, session: zenoh.Session, state: MapState, loop: asyncio.AbstractEventLoop,
                 clock: Callable[[], float]):
        self.state, self.loop, self.clock = state, loop, clock
        net = state.cfg.network
        self._subscribers = [session.declare_subscriber(f"acn/{net}/{suffix}", self._on_sample)
                             for suffix in DATA_KEYS]
        self._subscribers.append(session.liveliness().declare_subscriber(
            f"acn/{net}/node/*/alive", self._on_token, history=True))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._hand_over(self.state.receive, self.clock(), str(sample.key_expr), sample.payload.to_bytes())

    def _on_token(self, sample: zenoh.Sample) -> None:
        self._hand_over(self.state.alive, self.clock(), str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    def _hand_over(self, method: Callable, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(method, *args)
        except RuntimeError:
            pass  # the loop closed while Zenoh still delivered: the map is shutting down

    def close(self) -> None:
        for sub in self._subscribers:
            sub.undeclare()
        self._subscribers = []
