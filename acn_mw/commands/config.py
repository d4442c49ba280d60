"""``acn config check FILE`` and ``acn config grid NxN --out DIR`` (DESIGN.md §10)."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

from acn_mw.config.base import ConfigError, load_toml
from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.grid import write_grid
from acn_mw.config.node import NodeConfig, ZenohSection
from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.config.scenario import LOCAL_DEFAULTS, ScenarioConfig, WorldConfig, parse_grid



def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="config_command", required=True, metavar="{check,grid}")
    check = sub.add_parser("check", help="validate a node, world or perceiver config: prints ok or every error")
    check.add_argument("file", help="a camN.toml, world.toml or perceiver config")
    check.add_argument("--kind", choices=("auto", "node", "world", "perceiver"), default="auto",
                       help="what the file is (auto: a [world] or [scenario] table means world, a [homography] "
                            "table perceiver)")
    check.add_argument("--json", action="store_true", help="print the result as JSON")
    grid = sub.add_parser("grid", help="write cam0.toml … camK.toml and world.toml for an n×n grid")
    grid.add_argument("size", metavar="NxN", help="grid size, e.g. 3x3")
    grid.add_argument("--out", required=True, help="directory to write into (created if missing)")
    grid.add_argument("--network", default="acn", help="network name, the <net> of the keys (default: acn)")
    grid.add_argument("--router", default="tcp/127.0.0.1:7447",
                      help="Zenoh router endpoint the nodes and world connect to (default: tcp/127.0.0.1:7447)")
    add_scenario_arguments(grid, ScenarioConfig(**LOCAL_DEFAULTS))


def _kind_of(path: Path) -> str:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "node"  # load_toml reports the reading problem itself
    if "homography" in data:
        return "perceiver"
    return "world" if "world" in data or "scenario" in data else "node"


def run_check(args: argparse.Namespace) -> int:
    path = Path(args.file)
    kind = _kind_of(path) if args.kind == "auto" else args.kind
    model = {"world": WorldConfig, "perceiver": PerceiverConfig}.get(kind, NodeConfig)
    try:
        load_toml(model, path)
    except ConfigError as exc:
        if args.json:
            problems = [{"path": p, "value": v if isinstance(v, (int, float, str, bool, list)) else None, "error": m}
                        for p, v, m in exc.problems]
            print(json.dumps({"ok": False, "file": str(path), "kind": kind, "errors": problems}))
        else:
            print(exc.render(), file=sys.stderr)
        return 1
    print(json.dumps({"ok": True, "file": str(path), "kind": kind}) if args.json else "ok")
    return 0


def run_grid(args: argparse.Namespace) -> int:
    try:
        n = parse_grid(args.size)
    except ValueError as exc:
        print(f"acn config grid: {exc}", file=sys.stderr)
        return 2
    base = ScenarioConfig(**{**LOCAL_DEFAULTS, "grid": n})
    try:
        scenario = scenario_from_args(args, base)
        zenoh = ZenohSection(connect=[args.router])
    except ConfigError as exc:
        print(exc.render(), file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"acn config grid: --router: {exc}", file=sys.stderr)
        return 2
    written = write_grid(scenario, args.out, network=args.network, zenoh=zenoh)
    print(f"wrote {len(written)} files to {args.out}: {written[0].name} … {written[-2].name}, {written[-1].name}")
    return 0


def run(args: argparse.Namespace) -> int:
    return run_check(args) if args.config_command == "check" else run_grid(args)
