"""The simulator's two parts that grew with cameras × targets before issue 17, timed alone per
grid at the thesis's density (as ``bench_sim.py``): one perceiver sampling instant (every
perceiver's search for its targets and the encoding of the 30-byte requests) once the area has
filled up (t = 600 s), and one heartbeat broadcast of the virtual network. Prints CPU ms per
call; run it with another checkout first on the path to compare:

    .venv/bin/python benchmarks/bench_sim_parts.py --grids 10 20 32
    (cd /tmp/old && PYTHONPATH=/tmp/old /work/wt/scale/.venv/bin/python /work/wt/scale/benchmarks/bench_sim_parts.py)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from acn_mw.config.grid import grid_centers
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import HEARTBEAT
from acn_mw.layer1_comm.wire import timestamp_ms
from acn_mw.sim.network import VirtualNetwork
from acn_mw.sim.perceivers import Perceivers
from acn_mw.sim.targets import TargetPopulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[10, 20, 32], help="n of each n×n grid")
    parser.add_argument("--samples", type=int, default=10, help="sampling instants timed per grid (default 10)")
    args = parser.parse_args()
    print("| grid | salient targets | requests per instant | sampling instant, CPU ms | of it the search, CPU ms "
          "| one broadcast, CPU µs |")
    print("|---|---|---|---|---|---|")
    for g in args.grids:
        scenario = ScenarioConfig(grid=g, area_m=25.0 * g, rate=1.5 * g, duration_s=800.0, warmup_s=200.0, seed=1)
        targets = TargetPopulation.generate(scenario, np.random.default_rng(1))
        centers = grid_centers(g, scenario.area_m)
        perceivers = Perceivers(centers, scenario.sensing_factor * scenario.actuation_radius_m, 0.0,
                                np.random.default_rng(2))
        wanted = set(range(g * g))
        instants = [600.0 + k for k in range(args.samples)]
        cpu0, requests = time.process_time(), 0
        for t in instants:
            requests += sum(map(len, perceivers.requests(t, targets, wanted, timestamp_ms(t)).values()))
        sampling = (time.process_time() - cpu0) / len(instants)
        cpu0 = time.process_time()
        for t in instants:
            perceivers.sample(t, targets, wanted)
        search = (time.process_time() - cpu0) / len(instants)
        network = VirtualNetwork(scenario, centers, np.random.default_rng(3))
        cpu0 = time.process_time()
        for k in range(2000):
            network.broadcast(k % (g * g), HEARTBEAT)
        broadcast = (time.process_time() - cpu0) / 2000
        print(f"| {g}x{g} | {targets.salient_active(600.0).size:,} | {requests // len(instants):,} | "
              f"{1e3 * sampling:.1f} | {1e3 * search:.1f} | {1e6 * broadcast:.0f} |", flush=True)


if __name__ == "__main__":
    main()
