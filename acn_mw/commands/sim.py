"""``acn sim [scenario flags] [--json FILE]``: one discrete-event run (DESIGN.md §8, §10)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.progress import Progress



def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, ScenarioConfig())
    parser.add_argument("--json", metavar="FILE", help="write the JSON report here ('-' for stdout)")
    parser.add_argument("--quiet", action="store_true", help="no progress line and no summary")


def summary(report: dict) -> str:
    s = report["scenario"]
    return (
        f"{s['grid']}x{s['grid']} cameras, {s['area_m']:g} m, {s['rate']:g} ToIs/s, policy {s['policy']}, "
        f"seed {s['seed']}: {report['sim_seconds']:g} s simulated in {report['wall_seconds']:.1f} s\n"
        f"  targets {report['targets']}, observed {report['observed']}, TAR {report['tar']:.3f}\n"
        f"  captures per target {report['captures_per_target']:.3f}, duplicates {report['duplicate_captures']}\n"
        f"  detection time {report['detection_time_mean_s']:.2f} ± {report['detection_time_std_s']:.2f} s, "
        f"load {report['load']:.3f}, imaging quality {report['imaging_quality_mean']:.3f}"
    )


def run(args: argparse.Namespace) -> int:
    from acn_mw.sim.simulation import runner

    scenario = scenario_from_args(args, ScenarioConfig())
    out = None
    if args.json and args.json != "-":
        out = Path(args.json)
        if not out.parent.exists():
            print(f"acn sim: --json: directory {str(out.parent)!r} does not exist", file=sys.stderr)
            return 2
    progress = Progress(scenario.duration_s, "acn sim", " s", enabled=not args.quiet)
    report = runner(scenario).run(progress.update)
    progress.update(scenario.duration_s)
    progress.close()
    text = json.dumps(report, indent=2)
    if out is not None:
        out.write_text(text + "\n", encoding="utf-8")
    elif args.json == "-":
        print(text)
    if not args.quiet and args.json != "-":
        print(summary(report))
    return 0
