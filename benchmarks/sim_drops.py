"""``acn sim`` with the cameras' drop counters (issue 14): the report plus, summed over the
cameras, the messages layer 1 decoded but dropped, by reason — ``stale`` counts the camera TIMs
the freshness rule refused (replays; in a run without attacks, TIMs overtaken on the way).

    python benchmarks/sim_drops.py [acn sim flags] [--faults FILE] --json OUT
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter

from acn_mw.commands.sim import add_arguments
from acn_mw.config.faults import load_schedule
from acn_mw.config.flags import scenario_from_args
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.simulation import Simulation


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    scenario = scenario_from_args(args, ScenarioConfig())
    sim = Simulation(scenario, faults=load_schedule(args.faults) if args.faults else None)
    report = sim.run()
    dropped: Counter[str] = Counter()
    came_back = 0
    for core in sim.cores:
        dropped.update(core.dropped)
        came_back += core.takeover["came_back"]
    report["dropped"] = dict(dropped)
    report["came_back"] = came_back
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1)
    print(json.dumps({k: report.get(k) for k in ("tar", "duplicate_captures", "detection_time_mean_s", "dropped",
                                                  "came_back", "takeover", "stuck_scheduled", "wall_seconds")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
