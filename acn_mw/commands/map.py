"""``acn map --router ENDPOINT``: the network's live map in a browser (DESIGN.md §10, §12).

Opens a Zenoh client session to the router, listens to the network as any client can
(:mod:`acn_mw.map.feed`), and serves one page at ``--listen`` that draws cameras, their
fields of view, centers of movement and actuation ranges, targets with their recent tracks
and captures as they happen, updated over a websocket (:mod:`acn_mw.map.server`). Prints the
page's URL once it listens; runs until SIGINT or SIGTERM, then closes and exits 0. A bad
flag, a router it cannot reach or an address it cannot listen on: one line, exit 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

FLAGS = {"listen": "--listen", "network": "--network", "zenoh": "--router", "captures": "--captures"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--router", required=True, metavar="ENDPOINT",
                        help="the Zenoh router to connect to, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--network", default="acn", help="network name, the <net> of the keys (default: acn)")
    parser.add_argument("--listen", default="127.0.0.1:8080", metavar="HOST:PORT",
                        help="where the page is served (default 127.0.0.1:8080; port 0: any free port)")
    parser.add_argument("--captures", metavar="DIR",
                        help="the capture store (<camera>/<target>-<ms>.jpg + .json): thumbnails of captures")


def _error(text: str) -> int:
    print(f"acn map: {text}", file=sys.stderr)
    return 1


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from acn_mw.config.map import MapConfig
    from acn_mw.config.node import ZenohSection

    try:
        cfg = MapConfig(network=args.network, zenoh=ZenohSection(connect=[args.router]), listen=args.listen,
                        captures=args.captures)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err["loc"][0]) if err["loc"] else "zenoh"
        value = err["input"][0] if isinstance(err["input"], list) and err["input"] else err["input"]
        why = "use letters, digits, '_' or '-'" if field == "network" else err["msg"].removeprefix("Value error, ")
        return _error(f"{FLAGS.get(field, '--router')} {value!r}: {why}")
    if cfg.captures is not None and not Path(cfg.captures).is_dir():
        return _error(f"--captures {cfg.captures!r}: no such directory")
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s map %(levelname)s %(message)s")

    import zenoh

    from acn_mw.layer1_comm.zenoh_io.session import open_session

    try:
        session = open_session(cfg.zenoh)
    except zenoh.ZError as exc:
        return _error(f"--router {args.router!r}: cannot reach it ({str(exc).split(' at /')[0].rstrip('! ')})")
    try:
        return _serve(cfg, session)
    finally:
        session.close()


def _serve(cfg, session) -> int:
    import asyncio
    import signal
    import time

    from acn_mw.map.feed import ZenohFeed
    from acn_mw.map.server import MapServer
    from acn_mw.map.state import MapState

    log = logging.getLogger("acn.map")
    started = time.monotonic()

    def clock() -> float:
        return time.monotonic() - started

    async def main() -> int:
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, stop.set)
        state = MapState(cfg)
        server = MapServer(cfg, state, clock)
        try:
            host, port = await server.start()
        except OSError as exc:
            return _error(f"--listen {cfg.listen!r}: cannot listen there ({exc.strerror or exc})")
        feed = ZenohFeed(session, state, loop, clock)
        shown = f"[{host}]" if ":" in host else host
        print(f"http://{shown}:{port}/", flush=True)
        log.info("network %s via %s; page at http://%s:%d/%s", cfg.network, ", ".join(cfg.zenoh.connect), shown,
                 port, f"; thumbnails from {cfg.captures}" if cfg.captures else "")
        await stop.wait()
        feed.close()
        await server.close()
        log.info("closed: %d messages heard, %d decode errors, %d pushed to browsers", state.stats()["messages"],
                 sum(state.errors.values()), server.sent_messages)
        return 0

    return asyncio.run(main())
