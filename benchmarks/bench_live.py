"""Live network on this machine: TIM latency between node processes, per-node CPU and RSS.

Runs ``acn up --trace-latency`` at 3×3 and 6×6 (the camera density of ``acn up``: a_r =
12.5 m, ToI rate in proportion to the side) and, while it runs, samples every node process's
CPU time and resident memory from /proc. Latency is Zenoh delivery from a node's ``put`` to
another node's subscriber callback, through the router, on the host's monotonic clock.

    .venv/bin/python benchmarks/bench_live.py [--grids 3 6] [--duration 60]

Goal (issue 4): p99 TIM latency under 5 ms at 6×6.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")



class NodeSampler:
    """Each node process's CPU time and peak RSS from /proc, sampled as ``acn up`` runs."""

    def __init__(self, workdir: str):
        self.workdir = workdir
        self.first: dict[int, tuple[float, float]] = {}
        self.last: dict[int, tuple[float, float]] = {}
        self.peak_rss: dict[int, int] = {}

    def sample(self, now: float) -> None:
        for pid in node_pids(self.workdir):
            sample = cpu_rss(pid)
            if sample is None:
                continue
            cpu, rss = sample
            self.first.setdefault(pid, (now, cpu))
            self.last[pid] = (now, cpu)
            self.peak_rss[pid] = max(self.peak_rss.get(pid, 0), rss)

    def cpu_percent(self) -> list[float]:
        """Each node's CPU use between its first and last sample, % of one core."""
        return [100.0 * (self.last[p][1] - self.first[p][1]) / max(self.last[p][0] - self.first[p][0], 1e-9)
                for p in self.first if p in self.last]

def node_pids(workdir: str) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"acn_mw.commands.node" in cmd and any(workdir.encode() in part for part in cmd):
            pids.append(int(entry.name))
    return pids


def cpu_rss(pid: int) -> tuple[float, int] | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        rss_pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS, rss_pages * PAGE


def run(grid: int, duration: float) -> dict:
    area = 25.0 * grid  # a_r = 12.5 m
    rate = 0.5 * area / 75.0
    duration = max(duration, area / 1.5 + 30.0)  # counted targets must cross the area before the end
    workdir = tempfile.mkdtemp(prefix=f"bench-live-{grid}-")
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", f"{grid}x{grid}", "--area", str(area),
            "--rate", str(rate), "--duration", str(duration), "--warmup", str(min(20.0, duration / 3)),
            "--workdir", workdir, "--trace-latency", "--quiet", "--json"]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    nodes = NodeSampler(workdir)
    while up.poll() is None:
        nodes.sample(time.monotonic())
        time.sleep(1.0)
    out, err = up.communicate()
    if up.returncode != 0:
        raise SystemExit(f"acn up failed ({up.returncode}):\n{err}")
    report = json.loads(out)
    lat = {"tim": [], "hb": []}
    for k in range(grid * grid):
        stats = json.loads((Path(workdir) / f"cam{k}.stats.json").read_text())
        for channel in lat:
            lat[channel] += stats.get("latency_ms", {}).get(channel, [])
    shutil.rmtree(workdir, ignore_errors=True)
    cpu_pct = nodes.cpu_percent()
    return {
        "grid": grid, "nodes": grid * grid, "report": report, "lat": {c: np.array(v) for c, v in lat.items()},
        "cpu_pct": np.array(cpu_pct), "rss_mb": np.array(list(nodes.peak_rss.values())) / 2**20,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[3, 6])
    parser.add_argument("--duration", type=float, default=60.0,
                        help="scenario seconds per run, at least the crossing time plus 30 s (default 60)")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores; every process of a run shares them")
    for grid in args.grids:
        r = run(grid, args.duration)
        print(f"\n{grid}x{grid}: {r['nodes']} node processes, TAR {r['report']['tar']:.3f}, "
              f"{r['report']['faults']['c2c_received']} camera-to-camera messages received")
        for channel, values in r["lat"].items():
            if values.size:
                print(f"  {channel:>3} latency: n={values.size}, p50 {np.percentile(values, 50):.2f} ms, "
                      f"p99 {np.percentile(values, 99):.2f} ms, max {values.max():.2f} ms")
            else:
                print(f"  {channel:>3} latency: no samples")
        print(f"  per-node CPU: mean {r['cpu_pct'].mean():.1f} %, max {r['cpu_pct'].max():.1f} % of one core")
        print(f"  per-node RSS: mean {r['rss_mb'].mean():.0f} MB, max {r['rss_mb'].max():.0f} MB")


if __name__ == "__main__":
    main()
