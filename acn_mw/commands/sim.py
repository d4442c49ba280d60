"""``acn sim [scenario flags] [--faults FILE] [--json FILE]``: one discrete-event run (DESIGN.md §8, §10).

``--faults FILE`` plays a fault schedule (:mod:`acn_mw.config.faults`; kill, freeze, delay,
loss, partition) in the simulator, as ``acn up --faults`` does on processes. ``--json FILE`` is
checked before the run and written atomically after it; Ctrl-C ends the run early with a
report marked ``partial``.
"""

from __future__ import annotations

import argparse
import json
import sys

from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.progress import Progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, ScenarioConfig())
    parser.add_argument("--faults", metavar="FILE",
                        help="a fault schedule (TOML [[fault]] tables: kill, freeze, delay, loss, partition)")
    parser.add_argument("--json", metavar="FILE", help="write the JSON report here ('-' for stdout)")
    parser.add_argument("--quiet", action="store_true", help="no progress line and no summary")


def summary(report: dict) -> str:
    s = report["scenario"]
    text = (
        f"{s['grid']}x{s['grid']} cameras, {s['area_m']:g} m, {s['rate']:g} ToIs/s, policy {s['policy']}, "
        f"seed {s['seed']}: {report['sim_seconds']:g} s simulated in {report['wall_seconds']:.1f} s\n"
        f"  targets {report['targets']}, observed {report['observed']}, TAR {report['tar']:.3f}\n"
        f"  captures per target {report['captures_per_target']:.3f}, duplicates {report['duplicate_captures']}\n"
        f"  detection time {report['detection_time_mean_s']:.2f} ± {report['detection_time_std_s']:.2f} s, "
        f"load {report['load']:.3f}, imaging quality {report['imaging_quality_mean']:.3f}"
    )
    if isinstance(report.get("faults"), list) and report["faults"]:
        text += "\n" + fault_summary(report)
    if report.get("partial"):
        text += f"\n  PARTIAL: {report.get('why', 'the run ended early')}"
    return text


def fault_summary(report: dict) -> str:
    """The fault lines of a summary: how many faults ran, takeovers, stuck records."""
    ran = sum(1 for f in report["faults"] if f.get("ran_at_s") is not None)
    line = f"  faults {ran} of {len(report['faults'])} run"
    for kind, t in report.get("takeover", {}).items():
        median = "–" if t["median_s"] is None else f"{t['median_s']:.2f} s"
        worst = "–" if t["max_s"] is None else f"{t['max_s']:.2f} s"
        line += f"; {kind}: {t['taken']}/{t['held']} held targets taken over (median {median}, max {worst})"
    line += f"; stuck scheduled {report.get('stuck_scheduled', 0)}"
    if "gave_up" in report:
        g = report["gave_up"]
        line += (f"; tasks given up after a gap: {g['frozen']} frozen, {g['others']} others "
                 f"({g['long_gaps_others']} long gaps of others)")
    return line


def run(args: argparse.Namespace) -> int:
    from acn_mw.commands.outputs import check_writable, write_atomic
    from acn_mw.config.faults import SIMULATED_KINDS, load_schedule
    from acn_mw.sim.simulation import Simulation, runner

    scenario = scenario_from_args(args, ScenarioConfig())
    faults = None
    if args.faults and scenario.policy == "oracle":
        print("acn sim: --faults: the clairvoyant planner (--policy oracle) takes no fault schedule", file=sys.stderr)
        return 2
    if args.faults:
        faults = load_schedule(args.faults)
        try:
            faults.check(scenario.cameras, SIMULATED_KINDS, scenario.duration_s)
        except ValueError as exc:
            print(f"acn sim: --faults {args.faults}: {exc}", file=sys.stderr)
            return 2
    out = args.json if args.json and args.json != "-" else None
    if out is not None:
        problem = check_writable(out, "--json")
        if problem:
            print(f"acn sim: {problem}", file=sys.stderr)
            return 2
    progress = Progress(scenario.duration_s, "acn sim", " s", enabled=not args.quiet)
    sim = runner(scenario) if scenario.policy == "oracle" else Simulation(scenario, faults=faults)
    report = sim.run(progress.update)
    progress.update(report["sim_seconds"])
    progress.close()
    text = json.dumps(report, indent=2)
    code = 130 if report.get("partial") else 0
    if out is not None:
        try:
            write_atomic(out, text + "\n")
        except OSError as exc:
            print(f"acn sim: cannot write --json {out!r}: {exc.strerror or exc}", file=sys.stderr)
            code = 1
    elif args.json == "-":
        print(text)
    if not args.quiet and args.json != "-":
        print(summary(report))
    return code
