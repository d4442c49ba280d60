"""Speed of the discrete-event simulator on the thesis's headline scenario (§6.2.2).

Runs 10×10 cameras, 15 ToIs/s, 800 s with a 200 s warm-up (``--duration`` to shorten) and
prints simulated seconds per wall second and per CPU second of this process (the CPU figure
is the one to compare across runs when the machine is shared). Goal: ≥ 10 on one core.

    .venv/bin/python benchmarks/bench_sim.py [--duration 800] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.simulation import Simulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=800.0, help="simulated span, s (default 800)")
    parser.add_argument("--warmup", type=float, default=200.0, help="warm-up, s (default 200)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--profile", action="store_true", help="print the 20 costliest functions (cProfile)")
    args = parser.parse_args()
    scenario = ScenarioConfig(grid=10, rate=15.0, duration_s=args.duration,
                              warmup_s=min(args.warmup, args.duration / 2), seed=args.seed)
    sim = Simulation(scenario)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    if args.profile:
        profiler = cProfile.Profile()
        report = profiler.runcall(sim.run)
    else:
        report = sim.run()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    print(f"headline 10x10, 15 ToIs/s, {args.duration:g} s simulated")
    print(f"  wall {wall:.1f} s, cpu {cpu:.1f} s, {sim.loop.processed:,} events")
    print(f"  simulated seconds per wall second: {args.duration / wall:.2f}")
    print(f"  simulated seconds per CPU second:  {args.duration / cpu:.2f}   (goal >= 10)")
    print(f"  TAR {report['tar']:.3f}, detection {report['detection_time_mean_s']:.2f} s, "
          f"duplicates {report['duplicate_captures']}")
    if args.profile:
        pstats.Stats(profiler).sort_stats("tottime").print_stats(20)


if __name__ == "__main__":
    main()
