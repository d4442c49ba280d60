"""``acn-node --id N --config camN.toml``: one camera's daemon (:class:`acn_mw.node.Node`).

SIGTERM / SIGINT: withdraw the liveliness token, stop the drive, flush the bag, close, exit 0 —
at any time: while the node loads, and while it starts (waiting for its drive or its router),
it stops at once instead of finishing the start first.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import signal
import sys
from pathlib import Path

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.node import NodeConfig

log = logging.getLogger("acn.node")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acn-node", description="One camera's daemon of an Active Camera Network.")
    parser.add_argument("--id", type=int, required=True, help="camera id; must match the config's id")
    parser.add_argument("--config", required=True, help="the node's TOML config (see acn config grid)")
    parser.add_argument("--stats", metavar="FILE",
                        help="write the node's message counters, clock and ACFSync measurements here as JSON on exit")
    parser.add_argument("--trace-latency", action="store_true",
                        help="stamp camera-to-camera messages and record delivery latency in the stats (same host)")
    return parser


def _stop_before_start(signum, frame) -> None:
    """SIGTERM or SIGINT before the node's loop runs: nothing is declared yet, so just go."""
    raise SystemExit(0)


async def _amain(cfg: NodeConfig, stats_path: str | None, trace_latency: bool) -> int:
    from acn_mw.node import Node

    node = Node(cfg, trace_latency)
    for signum in (signal.SIGINT, signal.SIGTERM):
        node.loop.add_signal_handler(signum, node.stopping.set)
    starting = asyncio.ensure_future(node.start())
    stopping = asyncio.ensure_future(node.stopping.wait())
    await asyncio.wait({starting, stopping}, return_when=asyncio.FIRST_COMPLETED)
    if not starting.done():
        starting.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await starting
        log.info("stopped while starting")
        await node.stop()
        return 0
    stopping.cancel()
    try:
        starting.result()
    except Exception as exc:  # every start failure ends in one clear line and exit 1
        log.error("cannot start: %s", exc)
        await node.stop()
        return 1
    try:
        await node.run()
    finally:
        stats = node.stats()
        await node.stop()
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
    logging.basicConfig(level=cfg.log_level, stream=sys.stdout,
                        format=f"%(asctime)s node {cfg.id} %(levelname)s %(name)s: %(message)s")
    return asyncio.run(_amain(cfg, args.stats, args.trace_latency))


if __name__ == "__main__":
    sys.exit(main())
