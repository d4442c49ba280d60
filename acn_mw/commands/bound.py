"""``acn bound [scenario flags] [--json FILE]``: the bounds of a scenario's TAR (issue 12 item 4).

The clairvoyant planner's TAR (achievable: a lower bound of the optimum, the report of
``acn sim --policy oracle``), the reachability bound (an upper bound: targets some camera could
capture at all) and, with ``--drofacn``, DRofACN's own run between them (:mod:`acn_mw.sim.oracle`).
"""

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
    parser.add_argument("--drofacn", action="store_true", help="also run DRofACN (acn sim) on the scenario")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON here ('-' for stdout)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args: argparse.Namespace) -> int:
    from acn_mw.sim.oracle import ClairvoyantPlanner, reachability_bound
    from acn_mw.sim.simulation import Simulation

    scenario = scenario_from_args(args, ScenarioConfig())
    if args.json and args.json != "-" and not Path(args.json).parent.exists():
        print(f"acn bound: --json: directory {str(Path(args.json).parent)!r} does not exist", file=sys.stderr)
        return 2
    if scenario.enra.enabled:
        print("acn bound: --enra: the bounds are for cameras at their deployment centers", file=sys.stderr)
        return 2
    out: dict = {}
    if not args.quiet:
        print("acn bound: reachability bound ...", file=sys.stderr)
    reach = reachability_bound(scenario)
    out["reachability_bound"] = {"tar": reach["bound"], "targets": reach["targets"], "reachable": reach["reachable"]}
    runs = [("oracle", scenario.model_copy(update={"policy": "oracle"}), ClairvoyantPlanner)]
    if args.drofacn:
        runs.append(("drofacn", scenario.model_copy(update={"policy": "drofacn"}), Simulation))
    for name, s, kind in runs:
        progress = Progress(s.duration_s, f"acn bound: {name}", " s", enabled=not args.quiet)
        report = kind(s).run(progress.update)
        progress.close()
        out[name] = {k: report[k] for k in ("targets", "tar", "duplicate_captures", "detection_time_mean_s", "load")}
    text = json.dumps(out, indent=2)
    if args.json == "-":
        print(text)
        return 0
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    lines = [f"reachability bound (upper): TAR {out['reachability_bound']['tar']:.3f} "
             f"({reach['reachable']} of {reach['targets']} targets)",
             f"clairvoyant planner (achievable, lower): TAR {out['oracle']['tar']:.3f}, "
             f"detection {out['oracle']['detection_time_mean_s']:.1f} s"]
    if "drofacn" in out:
        lines.append(f"DRofACN: TAR {out['drofacn']['tar']:.3f}, detection {out['drofacn']['detection_time_mean_s']:.1f} s, "
                     f"duplicates {out['drofacn']['duplicate_captures']}")
    print("\n".join(lines))
    return 0
