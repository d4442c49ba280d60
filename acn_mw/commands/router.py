"""``acn router``: a Zenoh router (the Python binding in ``mode: "router"``, DESIGN.md §2).

One per site; nodes and the world connect to it as clients. Several sites: give each router
``--connect`` endpoints of the others. Runs until SIGINT or SIGTERM, then closes and exits 0.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from acn_mw.config.node import ENDPOINT


log = logging.getLogger("acn.router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", action="append", metavar="ENDPOINT",
                        help="endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                        help="another site's router to connect to (repeatable)")
    parser.add_argument("--multicast-scouting", action="store_true", help="answer UDP multicast scouting")


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s router %(levelname)s %(message)s")
    listen = args.listen or ["tcp/127.0.0.1:7447"]
    for endpoint in listen + args.connect:
        if not ENDPOINT.match(endpoint):
            print(f"acn router: {endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447", file=sys.stderr)
            return 2
    import zenoh

    from acn_mw.layer1_comm.zenoh_io.session import zenoh_config

    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = zenoh.open(zenoh_config("router", listen, args.connect, args.multicast_scouting))
    except zenoh.ZError as exc:
        print(f"acn router: cannot open a router on {', '.join(listen)}: {exc}", file=sys.stderr)
        return 1
    log.info("listening on %s (zid %s)", ", ".join(listen), session.info.zid())
    while not stop.wait(0.5):
        pass
    session.close()
    log.info("closed")
    return 0
