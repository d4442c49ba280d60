"""``acn-node --id N --config camN.toml``: one camera's daemon (:class:`acn_mw.node.Node`).

SIGTERM / SIGINT: withdraw the liveliness token, stop the drive, flush the bag, close, exit 0 —
at any time: while the node loads, and while it starts (waiting for its drive or its router),
it stops at once instead of finishing the start first.

Under systemd (``Type=notify``, ``deploy/systemd/acn-node@.service``) it tells the service
manager ``READY=1`` once the Zenoh session is up, the drive answers a query and the metrics
page (if any) listens; pings the watchdog from the node's loop (``WatchdogSec=``: a loop that
hangs stops the pings and systemd restarts the node); and says ``STOPPING=1`` on the way out.
``[metrics] listen`` (or ``--metrics HOST:PORT``) serves Prometheus metrics
(:mod:`acn_mw.service.metrics`); the URL is logged.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from acn_mw.service.lean import builtin_hashes, import_asyncio, pydantic_entry_points_on_demand, release_freed_heap

builtin_hashes()  # before pydantic, whose first model imports hmac
pydantic_entry_points_on_demand()  # before the first model, whose validator imports the plugin loader

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.metrics import MetricsSection
from acn_mw.config.node import NodeConfig
from acn_mw.service.sd_notify import Notifier

if TYPE_CHECKING:
    from acn_mw.node import Node  # imported when the node starts: a SIGTERM while loading ends it at once

log = logging.getLogger("acn.node")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acn-node", description="One camera's daemon of an Active Camera Network.")
    parser.add_argument("--id", type=int, required=True, help="camera id; must match the config's id")
    parser.add_argument("--config", required=True, help="the node's TOML config (see acn config grid)")
    parser.add_argument("--stats", metavar="FILE",
                        help="write the node's message counters, clock and ACFSync measurements here as JSON on exit")
    parser.add_argument("--trace-latency", action="store_true",
                        help="stamp camera-to-camera messages and record delivery latency in the stats (same host)")
    parser.add_argument("--metrics", metavar="HOST:PORT",
                        help="serve Prometheus metrics at http://HOST:PORT/metrics (overrides [metrics] listen; "
                             "port 0: any free port)")
    return parser


def _stop_before_start(signum, frame) -> None:
    """SIGTERM or SIGINT before the node's loop runs: nothing is declared yet, so just go."""
    raise SystemExit(0)


async def _ready(node: Node, cfg: NodeConfig, notifier: Notifier):
    """After start: the drive answers, the metrics page listens, systemd is told. Returns the
    metrics server (or None); raises with the reason when the node cannot be ready."""
    if node.actuator is not None:
        try:
            await node.actuator.query()
        except Exception as exc:  # any failure of the drive's first answer is a failed start
            raise RuntimeError(f"the drive at {cfg.actuator.address} does not answer: {exc}") from None
    server = None
    if cfg.metrics.listen is not None:
        from acn_mw.service.metrics import MetricsServer, NodeCollector

        server = MetricsServer(cfg.metrics.listen)
        server.register(NodeCollector(node, server.registry))
        try:
            url = server.start()
        except OSError as exc:
            raise RuntimeError(f"metrics: cannot listen on {cfg.metrics.listen}: {exc.strerror or exc}") from None
        log.info("metrics at %s", url)
    node.tick = notifier.watchdog
    notifier.ready(f"camera {cfg.id}: connected to {', '.join(cfg.zenoh.connect) or 'peers'}, drive "
                   f"{cfg.actuator.driver}")
    return server


async def _amain(cfg: NodeConfig, stats_path: str | None, trace_latency: bool) -> int:
    import asyncio

    from acn_mw.node import Node

    node = Node(cfg, trace_latency)
    notifier = Notifier()
    for signum in (signal.SIGINT, signal.SIGTERM):
        node.loop.add_signal_handler(signum, node.stopping.set)
    signal.signal(signal.SIGCONT, node.continued)  # at once, before the loop runs anything overdue
    server = None

    async def start():
        await node.start()
        return await _ready(node, cfg, notifier)

    starting = asyncio.ensure_future(start())
    stopping = asyncio.ensure_future(node.stopping.wait())
    await asyncio.wait({starting, stopping}, return_when=asyncio.FIRST_COMPLETED)
    if not starting.done():
        starting.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await starting
        log.info("stopped while starting")
        await node.stop()
        notifier.close()
        return 0
    stopping.cancel()
    try:
        server = starting.result()
    except Exception as exc:  # every start failure ends in one clear line and exit 1
        log.error("cannot start: %s", exc)
        await node.stop()
        return 1
    release_freed_heap()
    try:
        await node.run()
    finally:
        notifier.stopping()
        if server is not None:
            server.close()
        stats = node.stats()
        await node.stop()
        notifier.close()
        if stats_path:
            Path(stats_path).write_text(json.dumps(stats), encoding="utf-8")
        log.info("stopped: %s", json.dumps(stats))
    return 0


def main(argv: list[str] | None = None) -> int:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _stop_before_start)
    args = build_parser().parse_args(argv)
    try:
        cfg = load_toml(NodeConfig, args.config)
    except ConfigError as exc:
        print(exc.render(), file=sys.stderr)
        return 2
    if cfg.id != args.id:
        print(f"acn-node: --id {args.id} does not match id = {cfg.id} in {args.config}", file=sys.stderr)
        return 2
    if args.metrics is not None:
        try:
            cfg = cfg.model_copy(update={"metrics": MetricsSection(listen=args.metrics)})
        except ValueError:
            print(f"acn-node: --metrics {args.metrics!r}: not HOST:PORT, e.g. 127.0.0.1:9464", file=sys.stderr)
            return 2
    logging.basicConfig(level=cfg.log_level, stream=sys.stdout,
                        format=f"%(asctime)s node {cfg.id} %(levelname)s %(name)s: %(message)s")
    # Only a real drive's vision may speak TLS in Python (https snapshots); Zenoh's is Rust's.
    asyncio = import_asyncio(python_tls=cfg.actuator.driver != "sim")
    release_freed_heap()  # what loading and validating the config left
    return asyncio.run(_amain(cfg, args.stats, args.trace_latency))


if __name__ == "__main__":
    sys.exit(main())
