"""Live network on this machine: TIM latency between node processes, per-node CPU and RSS.

Runs ``acn up --trace-latency`` at 3×3 and 6×6 (the camera density of ``acn up``: a_r =
12.5 m, ToI rate in proportion to the side) and, while it runs, samples every node process's
CPU time and resident memory from /proc. Latency is Zenoh delivery from a node's ``put`` to
another node's subscriber callback, through the router, on the host's monotonic clock.

Beside it, under the same load, a plain eclipse-zenoh pair — two processes of nothing but a
Zenoh client each, a publisher of 30-byte payloads (the TIM's size) at ``--pair-rate`` and a
subscriber, on the same router — measures the same delivery the same way (send time in the
attachment); the ratio of the two is what the middleware adds. The load average is printed
before and after each run: on a shared machine it says what the figures mean.

    .venv/bin/python benchmarks/bench_live.py [--grids 3 6] [--duration 60] [--pair-rate 20]

Goals (issue 4, 17): p99 TIM latency under 5 ms at 6×6 (or beside the plain pair's); a node
without frames ≤ 60 MB RSS and ≤ 1 % of a core.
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
    """Each node process's CPU time and peak RSS from /proc, sampled as ``acn up`` runs. The CPU
    figure counts from ``settle_s`` after a process is first seen, so that a steady state's is
    not the start-up's (imports, first connections: about 1.4 s of CPU per node)."""

    def __init__(self, workdir: str, settle_s: float = 0.0):
        self.workdir = workdir
        self.settle_s = settle_s
        self.seen: dict[int, float] = {}
        self.first: dict[int, tuple[float, float]] = {}
        self.last: dict[int, tuple[float, float]] = {}
        self.peak_rss: dict[int, int] = {}
        self.peak_pss: dict[int, int] = {}

    def sample(self, now: float) -> None:
        for pid in node_pids(self.workdir):
            sample = cpu_rss(pid)
            if sample is None:
                continue
            cpu, rss = sample
            self.peak_rss[pid] = max(self.peak_rss.get(pid, 0), rss)
            self.peak_pss[pid] = max(self.peak_pss.get(pid, 0), pss(pid))
            if now - self.seen.setdefault(pid, now) < self.settle_s:
                continue
            self.first.setdefault(pid, (now, cpu))
            self.last[pid] = (now, cpu)

    def span_s(self) -> float:
        """The longest span a node was sampled over, s."""
        return max((self.last[p][0] - self.first[p][0] for p in self.first if p in self.last), default=0.0)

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


def pss(pid: int) -> int:
    """Proportional set size, bytes: the RSS with each page shared by n processes counted 1/n
    (the nodes of one machine share the pages of Python, numpy, Zenoh's library)."""
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        pass
    return 0


PAIR_KEY = "bench/plain-pair"

RSS_STEPS = """
import json, re, sys
def rss():
    return int(re.search(r"VmRSS:\\s+(\\d+)", open("/proc/self/status").read()).group(1)) / 1024
steps = [("python", rss())]
from acn_mw.service import lean
lean.builtin_hashes()  # as acn-node does first
import numpy; steps.append(("+ numpy", rss()))
import pydantic; steps.append(("+ pydantic", rss()))
import zenoh
session = zenoh.open(zenoh.Config.from_json5(json.dumps({"mode": "peer", "scouting": {"multicast": {"enabled": False}}})))
steps.append(("+ zenoh, a session open", rss()))
import acn_mw.commands.node
lean.import_asyncio(python_tls=False)  # as acn-node does for a node of the simulated plant
import acn_mw.node; steps.append(("+ the node's modules (asyncio, config models, layers)", rss()))
from acn_mw.camera import CameraCore
from acn_mw.config.grid import node_config
from acn_mw.config.scenario import ScenarioConfig
import numpy as np
cfg = node_config(ScenarioConfig(grid=3), 4)
core = CameraCore(cfg)
core.start(0.0); steps.append(("+ a camera core started", rss()))
core.layer3.drofacn.poses.success_probability(np.array([25.0]), np.array([3.0]), np.array([1.5]), np.array([1.0]),
                                              (np.array([0.04]), np.array([0.0]), np.array([0.01])))
steps.append(("+ a robust plan (its normal CDF needs no SciPy)", rss()))
from acn_mw.layer1_comm.zenoh_io.link import NodeLink
NodeLink(session, cfg, lambda *a: None, lambda k: None).place(cfg.actuation.center, core.perceiver_id)
steps.append(("+ its Zenoh link placed (30 subscriptions, no thread each)", rss()))
lean.release_freed_heap()
steps.append(("+ start-up's freed heap given back (malloc_trim)", rss()))
heavy = [m for m in ("scipy", "numpy.random", "cv2", "matplotlib", "ssl", "_hashlib") if m in sys.modules]
steps.append(("heavy modules loaded: " + (", ".join(heavy) or "none"), None))
print(json.dumps(steps))
session.close()
"""


def rss_steps() -> list[tuple[str, float]]:
    """Where a node's resident memory goes: RSS (MB) of a fresh interpreter after each import."""
    out = subprocess.run([sys.executable, "-c", RSS_STEPS], capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def pair_child(role: str, endpoint: str, seconds: float, rate: float) -> None:
    """One side of the plain eclipse-zenoh pair: ``pub`` puts 30 bytes with the monotonic send
    time attached ``rate`` times a second; ``sub`` collects each delivery's latency (ms) and
    prints them as JSON when ``seconds`` are over (or at SIGTERM)."""
    import signal
    import struct

    import zenoh

    stamp = struct.Struct(">q")
    conf = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [endpoint]},
                                               "scouting": {"multicast": {"enabled": False}}}))
    session = zenoh.open(conf)
    end = time.monotonic() + seconds
    stopped = {"term": False}
    signal.signal(signal.SIGTERM, lambda *_: stopped.update(term=True))

    def going() -> bool:
        return time.monotonic() < end and not stopped["term"]

    if role == "pub":
        publisher = session.declare_publisher(PAIR_KEY)
        payload = bytes(30)
        while going():
            publisher.put(payload, attachment=stamp.pack(time.monotonic_ns()))
            time.sleep(1.0 / rate)
    else:
        latencies: list[float] = []

        def heard(sample) -> None:
            latencies.append((time.monotonic_ns() - stamp.unpack(sample.attachment.to_bytes())[0]) / 1e6)

        subscriber = session.declare_subscriber(PAIR_KEY, heard)
        while going():
            time.sleep(0.2)
        subscriber.undeclare()
        print(json.dumps(latencies))
    session.close()


def router_endpoint(workdir: str) -> str | None:
    """The router the nodes of ``acn up --workdir`` connect to (from camera 0's config)."""
    import tomllib

    try:
        cfg = tomllib.loads((Path(workdir) / "cam0.toml").read_text())
    except (OSError, ValueError):
        return None
    connect = cfg.get("zenoh", {}).get("connect") or []
    return connect[0] if connect else None


def start_pair(endpoint: str, seconds: float, rate: float) -> list[subprocess.Popen]:
    me = str(Path(__file__).resolve())
    sub = subprocess.Popen([sys.executable, me, "--pair-child", "sub", endpoint, str(seconds), str(rate)],
                           stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)  # the subscription declared before the first put
    pub = subprocess.Popen([sys.executable, me, "--pair-child", "pub", endpoint, str(seconds - 2.0), str(rate)])
    return [sub, pub]


def finish_pair(pair: list[subprocess.Popen]) -> np.ndarray:
    if not pair:
        return np.array([])
    sub, pub = pair
    for proc in (pub, sub):
        if proc.poll() is None:
            proc.terminate()
    pub.wait(timeout=10)
    out, _ = sub.communicate(timeout=10)
    try:
        return np.array(json.loads(out.splitlines()[-1]))
    except (IndexError, ValueError):
        return np.array([])


def run(grid: int, duration: float, pair_rate: float = 20.0, settle_s: float = 15.0) -> dict:
    area = 25.0 * grid  # a_r = 12.5 m
    rate = 0.5 * area / 75.0
    duration = max(duration, area / 1.5 + 30.0)  # counted targets must cross the area before the end
    workdir = tempfile.mkdtemp(prefix=f"bench-live-{grid}-")
    argv = [sys.executable, "-m", "acn_mw", "up", "--grid", f"{grid}x{grid}", "--area", str(area),
            "--rate", str(rate), "--duration", str(duration), "--warmup", str(min(20.0, duration / 3)),
            "--workdir", workdir, "--trace-latency", "--quiet", "--json"]
    load_before = os.getloadavg()[0]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    nodes = NodeSampler(workdir, settle_s=settle_s)
    pair: list[subprocess.Popen] = []
    while up.poll() is None:
        nodes.sample(time.monotonic())
        if not pair and pair_rate > 0 and nodes.seen and (endpoint := router_endpoint(workdir)):
            pair = start_pair(endpoint, duration, pair_rate)
        time.sleep(1.0)
    out, err = up.communicate()
    pair_ms = finish_pair(pair)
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
        "pss_mb": np.array(list(nodes.peak_pss.values())) / 2**20,
        "pair_ms": pair_ms, "load": (load_before, os.getloadavg()[0]), "sampled_s": nodes.span_s(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=int, nargs="+", default=[3, 6])
    parser.add_argument("--pair-rate", type=float, default=20.0,
                        help="puts per second of the plain eclipse-zenoh pair beside the nodes (0: none; default 20)")
    parser.add_argument("--settle", type=float, default=15.0,
                        help="count a node's CPU from this many seconds after it is first seen (default 15; on a "
                             "loaded host a node may still be starting then)")
    parser.add_argument("--pair-child", nargs=4, help=argparse.SUPPRESS)
    parser.add_argument("--rss-steps", action="store_true",
                        help="instead: where a node's RSS goes, import by import, in a fresh interpreter")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="scenario seconds per run, at least the crossing time plus 30 s (default 60)")
    args = parser.parse_args()
    if args.pair_child:
        role, endpoint, seconds, rate = args.pair_child
        pair_child(role, endpoint, float(seconds), float(rate))
        return
    if args.rss_steps:
        before = 0.0
        for step, mb in rss_steps():
            if mb is None:
                print(step)
                continue
            print(f"{step:58s} {mb:6.1f} MB  (+{mb - before:.1f})")
            before = mb
        return
    print(f"machine: {os.cpu_count()} cores; every process of a run shares them")
    for grid in args.grids:
        r = run(grid, args.duration, args.pair_rate, args.settle)
        print(f"\n{grid}x{grid}: {r['nodes']} node processes, TAR {r['report']['tar']:.3f}, "
              f"{r['report']['link']['c2c_received']} camera-to-camera messages received; load average "
              f"{r['load'][0]:.1f} before, {r['load'][1]:.1f} after")
        for channel, values in [*r["lat"].items(), ("plain zenoh pair", r["pair_ms"])]:
            if values.size:
                print(f"  {channel:>3} latency: n={values.size}, p50 {np.percentile(values, 50):.2f} ms, "
                      f"p99 {np.percentile(values, 99):.2f} ms, max {values.max():.2f} ms")
            else:
                print(f"  {channel:>3} latency: no samples")
        tim, pair = r["lat"]["tim"], r["pair_ms"]
        if tim.size and pair.size:
            print(f"  TIM / plain pair: p50 {np.percentile(tim, 50) / np.percentile(pair, 50):.2f}×, "
                  f"p99 {np.percentile(tim, 99) / np.percentile(pair, 99):.2f}×")
        print(f"  per-node CPU over {r['sampled_s']:.0f} s (from {args.settle:g} s after each node started): mean {r['cpu_pct'].mean():.2f} %, "
              f"max {r['cpu_pct'].max():.2f} % of one core")
        print(f"  per-node RSS: mean {r['rss_mb'].mean():.1f} MB, max {r['rss_mb'].max():.1f} MB; "
              f"PSS (shared pages split between the processes): mean {r['pss_mb'].mean():.1f} MB")


if __name__ == "__main__":
    main()
