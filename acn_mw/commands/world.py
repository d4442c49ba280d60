"""``acn world --config world.toml``: the simulated plant as its own process (DESIGN.md §2).

The world itself is :class:`acn_mw.sim.world.World`; this is its command line. A run stopped
before the scenario's end (SIGTERM, Ctrl-C) still writes its report, marked ``partial`` with
why; ``--started FILE`` writes the host's monotonic clock at scenario t = 0, for a launcher
that times a fault schedule (``acn up --faults``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import signal
import sys
from pathlib import Path

from acn_mw.commands.outputs import write_atomic
from acn_mw.config.base import load_toml
from acn_mw.config.scenario import WorldConfig
from acn_mw.progress import Progress
from acn_mw.sim.world import World

log = logging.getLogger("acn.world")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, help="world.toml (see acn config grid)")
    parser.add_argument("--report", metavar="FILE", help="write the JSON report here (overrides [world] report)")
    parser.add_argument("--wait-nodes", type=float, default=30.0, metavar="S",
                        help="wait up to S seconds for every camera to come up before time starts (default 30)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--started", metavar="FILE",
                        help="write {\"monotonic\": T} here when scenario time starts (the host's monotonic clock)")
    parser.add_argument("--status", metavar="FILE",
                        help="rewrite FILE every perceiver period with the run so far as JSON (captures, "
                             "targets seen, TAR so far; acn up shows it)")
    parser.add_argument("--linger", action="store_true",
                        help="after writing the report keep serving the drives until SIGTERM/SIGINT "
                             "(so the nodes can stop cleanly; acn up uses it)")


class StatusFile:
    """The progress line's stand-in that also writes the run so far to a file, whole each time
    (``acn up`` reads it for its live summary: no Zenoh session, no log parsing, in the launcher)."""

    def __init__(self, path: Path, world: World, progress: Progress):
        self.path, self.world, self.progress = path, world, progress

    def update(self, t: float) -> None:
        self.progress.update(t)
        status = {"t": t, "duration_s": self.world.scenario.duration_s, "warmup_s": self.world.scenario.warmup_s,
                  "cameras": self.world.scenario.cameras, "cameras_up": len(self.world.alive),
                  **self.world.metrics.so_far(t)}
        tmp = self.path.with_suffix(".partial")
        tmp.write_text(json.dumps(status), encoding="utf-8")
        tmp.replace(self.path)

    def close(self) -> None:
        self.progress.close()


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s world %(levelname)s %(name)s: %(message)s")
    cfg = load_toml(WorldConfig, args.config)
    report_path = args.report or cfg.world.report
    if report_path and not Path(report_path).resolve().parent.exists():
        print(f"acn world: --report: directory of {report_path!r} does not exist", file=sys.stderr)
        return 2
    if args.status and not Path(args.status).resolve().parent.exists():
        print(f"acn world: --status: directory of {args.status!r} does not exist", file=sys.stderr)
        return 2
    world = World(cfg)
    world.linger = args.linger
    progress = Progress(cfg.scenario.duration_s, "acn world", " s", enabled=not args.quiet)
    if args.status:
        progress = StatusFile(Path(args.status), world, progress)
    interrupted = []

    def started(monotonic: float) -> None:
        if args.started:
            write_atomic(args.started, json.dumps({"monotonic": monotonic}) + "\n")

    def finished(report: dict) -> None:
        progress.close()
        interrupted.append(world.stop.is_set())
        reached = world.scenario_now()
        if world.stop.is_set() and reached < cfg.scenario.duration_s:
            report.update(partial=True, why=f"stopped at t = {reached:.1f} s of {cfg.scenario.duration_s:g} s; "
                                           "targets and captures counted up to then")
        text = json.dumps(report, indent=2)
        if report_path:
            write_atomic(report_path, text + "\n")  # appears whole, for whoever waits for it
        else:
            print(text, flush=True)
        log.info("done: %d targets, observed %d, TAR %.3f, %d requests published",
                 report["targets"], report["observed"], report["tar"], world.published)

    async def main() -> None:
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, world.stop.set)
        await world.run(args.wait_nodes, progress, finished, started)

    try:
        asyncio.run(main())
    except (RuntimeError, OSError) as exc:
        print(f"acn world: {exc}", file=sys.stderr)
        return 1
    return 1 if interrupted and interrupted[0] else 0
