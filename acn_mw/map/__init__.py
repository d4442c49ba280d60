"""``acn map``: the live map of a network in a browser (DESIGN.md §12, Operations).

A driver-level package, beside ``sim/`` and ``node.py``: it reads the wire formats of layer 1
and names DRofACN's states from layer 3, and nothing imports it but its command.

- :mod:`~acn_mw.map.state` — what the map knows, built from raw samples, and the deltas
  browsers get (sans-IO: every entry point takes ``now``);
- :mod:`~acn_mw.map.feed` — the Zenoh subscriptions, as any client of the network can make;
- :mod:`~acn_mw.map.store` — the capture store's close-ups, for thumbnails;
- :mod:`~acn_mw.map.server` — the page, its websocket and the thumbnails over HTTP;
- ``static/`` — the page: plain HTML, CSS and JavaScript drawing SVG, no library, no CDN.
"""
