"""How the discrete-event simulator grows with the network: 100, 400, 1,000 cameras (issue 17).

Each grid n×n runs at the thesis's density (§6.2.1–6.2.2): area 25·n m (a_r = 12.5 m, the
headline's 10×10 on 250 m), ToI rate 15·n/10 ToIs/s — in proportion to the side, since ToIs
enter across it, so the number of targets per m² stays the headline's (32×32: 800 m, 48 ToIs/s,
~25,000 targets in the area once the first ones have crossed it) —, 800 s with a 200 s warm-up.
Every run is its own process; it prints simulated seconds per wall second and per CPU second of
that process (on a shared machine the CPU figure is the one to compare), its peak resident
memory, the events processed, the CPU time per event (flat if the work grows linearly with
the events: the events themselves grow with cameras × targets in reach, not with their
product), the CPU time the cyclic garbage collector took (``gc.callbacks``), the speed over
the run's last quarter alone (the steady state once the area has filled: a run shorter than a
crossing measures a network with fewer targets than the thesis's density gives) and the targets in the area at the end; the load average before
and after says what the machine was doing. ``--against DIR`` runs the same scenarios with the
code of another checkout (``DIR/acn_mw``, e.g. ``git archive main acn_mw | tar -x -C DIR``),
alternating with this one, and prints the ratios. ``--png FILE`` plots the table. The TAR counts targets that crossed the whole area
within the run ("none counted" when ``--duration`` is shorter than a crossing: 333 s at 20×20,
533 s at 32×32).

    .venv/bin/python benchmarks/bench_sim.py --grids 10 20 32 --png sim-scaling.png
    .venv/bin/python benchmarks/bench_sim.py --grids 10 --against /tmp/old      # ratio to the old code
    .venv/bin/python benchmarks/bench_sim.py --grids 32 --duration 300 --profile  # cProfile, in this process

Goal: 32×32 at ≥ 2 simulated seconds per second on one core, growing linearly.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import json
import os
import pstats
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def scenario_of(grid: int, duration: float, warmup: float, seed: int, settings: list[str] = ()) -> dict:
    """The headline's density on an n×n grid (the ScenarioConfig fields), with ``settings``
    (``KEY=VALUE``, e.g. ``drofacn.profile=thesis``; the value is JSON or a string) applied."""
    scenario = {"grid": grid, "area_m": 25.0 * grid, "rate": 1.5 * grid, "duration_s": duration,
                "warmup_s": min(warmup, duration / 2), "seed": seed}
    from acn_mw.config.flags import apply_set  # here: a child may run another version's code

    for item in settings:
        apply_set(scenario, item, create=True)
    return scenario


def child(scenario_json: str) -> None:
    """One run in this process; prints its figures as JSON."""
    import resource
    import time

    from acn_mw.config.scenario import ScenarioConfig
    from acn_mw.sim.simulation import Simulation

    scenario = ScenarioConfig.model_validate_json(scenario_json)
    collector = [0.0, 0.0]  # CPU s in the cyclic garbage collector, the start of the current collection

    def collecting(phase: str, info: dict) -> None:
        if phase == "start":
            collector[1] = time.process_time()
        else:
            collector[0] += time.process_time() - collector[1]

    gc.callbacks.append(collecting)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    sim = Simulation(scenario)
    ticks: list[tuple[float, float, int]] = []  # (simulated s, CPU s, targets in the area) once a simulated second
    report = sim.run(on_progress=lambda now: ticks.append((now, time.process_time(),
                                                           int(sim.targets.active(now).size))))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    last = [tick for tick in ticks if tick[0] >= 0.75 * scenario.duration_s]  # the run's last quarter
    last_speed = (last[-1][0] - last[0][0]) / (last[-1][1] - last[0][1]) if len(last) > 1 else float("nan")
    gc.callbacks.remove(collecting)
    print(json.dumps({"wall": wall, "cpu": cpu, "gc_cpu": collector[0], "sim_per_cpu_last": last_speed, "curve": curve(ticks, scenario.duration_s),
                      "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "events": sim.loop.processed, "in_area": int(sim.targets.active(scenario.duration_s).size),
                      "generated": len(sim.targets),
                      **{k: report[k] for k in ("targets", "observed", "tar", "duplicate_captures")}}))


def curve(ticks: list[tuple[float, float, int]], duration: float, parts: int = 8) -> list[dict]:
    """The run cut into ``parts`` equal spans of simulated time: each one's simulated s per CPU s
    and its mean number of targets in the area — how the cost of a simulated second grows as the
    area fills (linear work: CPU per simulated s in proportion to the targets)."""
    out = []
    for k in range(parts):
        span = [tick for tick in ticks if k * duration / parts <= tick[0] <= (k + 1) * duration / parts]
        if len(span) > 1 and span[-1][1] > span[0][1]:
            out.append({"until_s": round(span[-1][0]), "sim_per_cpu": (span[-1][0] - span[0][0]) / (span[-1][1] - span[0][1]),
                        "in_area": sum(tick[2] for tick in span) / len(span)})
    return out


def measure(code_root: Path, scenario: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code_root))
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(scenario)], env=env, check=True,
                         capture_output=True, text=True, cwd=code_root).stdout
    result = json.loads(out.splitlines()[-1])
    result.update(load_before=load, load_after=os.getloadavg()[0], cameras=scenario["grid"] ** 2,
                  sim_per_wall=scenario["duration_s"] / result["wall"], sim_per_cpu=scenario["duration_s"] / result["cpu"])
    return result


def row(label: str, grid: int, r: dict) -> str:
    tar = f"{r['tar']:.3f}" if r["targets"] else "none counted"
    return (f"| {label} | {grid}x{grid} | {r['cameras']} | {r['in_area']:,} | {r['events']:,} | {r['wall']:.0f} | "
            f"{r['cpu']:.0f} | {1e6 * r['cpu'] / r['events']:.0f} | {r['sim_per_wall']:.2f} | {r['sim_per_cpu']:.2f} | "
            f"{r.get('sim_per_cpu_last', float('nan')):.2f} | "
            f"{r.get('gc_cpu', float('nan')):.1f} ({100 * r.get('gc_cpu', float('nan')) / r['cpu']:.1f} %) | "
            f"{r['rss_mb']:.0f} | "
            f"{tar} | {r['duplicate_captures']} | {r['load_before']:.1f}–{r['load_after']:.1f} |")


def plot(path: Path, results: dict[str, list[dict]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (speed, memory) = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    for label, runs in results.items():
        cams = [r["cameras"] for r in runs]
        speed.plot(cams, [r["sim_per_cpu"] for r in runs], marker="o", label=f"{label}: per CPU s")
        speed.plot(cams, [r["sim_per_wall"] for r in runs], marker="x", linestyle=":", label=f"{label}: per wall s")
        memory.plot(cams, [r["rss_mb"] for r in runs], marker="o", label=label)
    speed.axhline(2.0, color="grey", linestyle="--", linewidth=1)
    speed.annotate("goal at 1,000 cameras: 2", (100, 2.0), fontsize=8, color="grey", va="bottom")
    speed.set_xscale("log")
    speed.set_yscale("log")
    speed.set_xlabel("cameras (thesis density)")
    speed.set_ylabel("simulated s per s")
    speed.set_title("speed (linear growth: slope −1)", fontsize=10)
    memory.set_xlabel("cameras (thesis density)")
    memory.set_ylabel("peak RSS, MB")
    memory.set_title("memory of one run", fontsize=10)
    for ax in (speed, memory):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def profile(scenario: dict, top: int) -> None:
    from acn_mw.config.scenario import ScenarioConfig
    from acn_mw.sim.simulation import Simulation

    sim = Simulation(ScenarioConfig(**scenario))
    profiler = cProfile.Profile()
    profiler.runcall(sim.run)
    pstats.Stats(profiler).sort_stats("tottime").print_stats(top)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[10], help="n of each n×n grid (default: 10)")
    parser.add_argument("--duration", type=float, default=800.0, help="simulated span, s (default 800)")
    parser.add_argument("--warmup", type=float, default=200.0, help="warm-up, s (default 200)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--against", type=Path, metavar="DIR", help="also run the code of DIR/acn_mw, alternately")
    parser.add_argument("--png", type=Path, metavar="FILE", help="plot speed and memory against cameras here")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write every run's figures here")
    parser.add_argument("--profile", action="store_true", help="instead: cProfile each grid in this process")
    parser.add_argument("--top", type=int, default=25, help="functions the profile prints (default 25)")
    parser.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario key for every run, e.g. --set drofacn.profile=thesis")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    for item in args.settings:
        if "=" not in item:
            parser.error(f"--set {item!r}: expected KEY=VALUE")
    if args.child:
        child(args.child)
        return
    if args.profile:
        for grid in args.grids:
            print(f"profile of {grid}x{grid}, {args.duration:g} s simulated")
            profile(scenario_of(grid, args.duration, args.warmup, args.seed, args.settings), args.top)
        return
    codes = {"this": ROOT} | ({"against": args.against.resolve()} if args.against else {})
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; {args.duration:g} s simulated "
          f"({args.warmup:g} s warm-up), seed {args.seed}" + "".join(f", --set {item}" for item in args.settings))
    print("| code | grid | cameras | targets in area | events | wall s | CPU s | CPU µs / event | sim s / wall s | "
          "sim s / CPU s | the last quarter's sim s / CPU s | garbage collector CPU s | peak RSS MB | TAR | duplicates | "
          "load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    results: dict[str, list[dict]] = {label: [] for label in codes}
    for grid in args.grids:
        scenario = scenario_of(grid, args.duration, args.warmup, args.seed, args.settings)
        for label, code in codes.items():
            r = measure(code, scenario)
            results[label].append(r)
            print(row(label, grid, r), flush=True)
            if r.get("curve"):
                print(f"|   | {label} {grid}x{grid} by span of the run (until s: sim s / CPU s, mean targets in the area, "
                      f"CPU ms per simulated s per 1,000 targets): " + "; ".join(
                          f"{c['until_s']}: {c['sim_per_cpu']:.2f}, {c['in_area']:,.0f}, "
                          f"{1e6 / c['sim_per_cpu'] / max(c['in_area'], 1):.0f}" for c in r["curve"]) + " |", flush=True)
        if args.against:
            new, old = results["this"][-1], results["against"][-1]
            print(f"|   | {grid}x{grid} ratio this/against: CPU speed {new['sim_per_cpu'] / old['sim_per_cpu']:.2f}×, "
                  f"wall speed {new['sim_per_wall'] / old['sim_per_wall']:.2f}×, "
                  f"RSS {new['rss_mb'] / old['rss_mb']:.2f}× |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if args.png:
        plot(args.png, results)
        print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
