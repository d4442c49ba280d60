"""What a node's Prometheus metrics cost: per-node CPU and RSS of a 3×3 ``acn up``, metrics on vs off.

Runs ``acn up`` (3×3, the defaults of ``acn up`` otherwise) with and without ``--metrics``,
the modes taking turns, and samples every node process's CPU time and resident memory from
/proc once a second (``bench_live.py``'s sampler). With metrics on, every node's page is
scraped every ``--scrape-interval`` seconds during the run (Prometheus's default is 60 s, a
common setting 15 s; 5 s by default here, to be pessimistic), and the scrapes' time and size
are recorded.

    .venv/bin/python benchmarks/bench_metrics.py [--rounds 2] [--duration 60] [--scrape-interval 5]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_live import NodeSampler  # noqa: E402  (the same /proc sampler)

URL = re.compile(r"acn up: node (\d+) metrics at (http://\S+/metrics)")


def run(metrics: bool, duration: float, seed: int, interval: float) -> dict:
    workdir = tempfile.mkdtemp(prefix=f"bench-metrics-{'on' if metrics else 'off'}-")
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", "3x3", "--duration", str(duration), "--seed", str(seed),
            "--workdir", workdir, "--quiet", "--json", *(["--metrics"] if metrics else [])]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(up.stderr.readline, "")), daemon=True)
    reader.start()
    nodes = NodeSampler(workdir)
    scrape_ms: list[float] = []
    scrape_bytes: list[int] = []
    next_scrape = time.monotonic() + interval
    while up.poll() is None:
        now = time.monotonic()
        nodes.sample(now)
        if metrics and now >= next_scrape:
            next_scrape += interval
            for line in list(lines):
                m = URL.search(line)
                if m is None:
                    continue
                start = time.perf_counter()
                try:
                    with urllib.request.urlopen(m[2], timeout=5) as response:
                        scrape_bytes.append(len(response.read()))
                    scrape_ms.append(1000 * (time.perf_counter() - start))
                except OSError:
                    pass  # the node is starting or stopping
        time.sleep(1.0)
    out, _ = up.communicate()
    reader.join(5)
    if up.returncode != 0:
        raise SystemExit(f"acn up failed ({up.returncode}):\n{''.join(lines)}")
    report = json.loads(out)
    shutil.rmtree(workdir, ignore_errors=True)
    cpu_pct = nodes.cpu_percent()
    return {"report": report, "cpu_pct": float(np.mean(cpu_pct)), "rss_mb": float(np.mean(list(nodes.peak_rss.values()))) / 2**20,
            "scrapes": len(scrape_ms), "scrape_ms": scrape_ms, "scrape_bytes": scrape_bytes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="runs per mode, the modes taking turns (default 2)")
    parser.add_argument("--duration", type=float, default=60.0, help="scenario seconds per run (default 60)")
    parser.add_argument("--scrape-interval", type=float, default=5.0, help="seconds between scrapes (default 5)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; 3x3 acn up, "
          f"{args.duration:g} s per run, {args.rounds} run(s) per mode; scrapes every {args.scrape_interval:g} s")
    results: dict[bool, list[dict]] = {False: [], True: []}
    for k in range(args.rounds):
        for metrics in ((False, True) if k % 2 == 0 else (True, False)):
            r = run(metrics, args.duration, args.seed, args.scrape_interval)
            results[metrics].append(r)
            print(f"  round {k + 1}, metrics {'on ' if metrics else 'off'}: per-node CPU {r['cpu_pct']:.2f} % of "
                  f"one core, RSS {r['rss_mb']:.1f} MB, TAR {r['report']['tar']:.3f}"
                  + (f", {r['scrapes']} scrapes" if metrics else ""), flush=True)
    off_cpu = np.mean([r["cpu_pct"] for r in results[False]])
    on_cpu = np.mean([r["cpu_pct"] for r in results[True]])
    off_rss = np.mean([r["rss_mb"] for r in results[False]])
    on_rss = np.mean([r["rss_mb"] for r in results[True]])
    scrape_ms = np.concatenate([r["scrape_ms"] for r in results[True]])
    scrape_kb = np.concatenate([r["scrape_bytes"] for r in results[True]]) / 1024
    print(f"per-node CPU: off {off_cpu:.2f} %, on {on_cpu:.2f} % (×{on_cpu / off_cpu:.3f}, "
          f"{on_cpu - off_cpu:+.2f} points)")
    print(f"per-node RSS: off {off_rss:.1f} MB, on {on_rss:.1f} MB (×{on_rss / off_rss:.3f}, {on_rss - off_rss:+.1f} MB)")
    if scrape_ms.size:
        print(f"scrape: n={scrape_ms.size}, p50 {np.percentile(scrape_ms, 50):.1f} ms, p99 "
              f"{np.percentile(scrape_ms, 99):.1f} ms, {np.mean(scrape_kb):.1f} kB per page")


if __name__ == "__main__":
    main()
