"""Frame delivery through the frame bus: Zenoh shared memory against plain bytes.

One publisher process sends CIF (352×288) and 4CIF (704×576) BGR frames at 25 fps to three
subscriber processes over Zenoh on loopback (peers, explicit endpoints, no scouting) in three
modes: ``shm`` — the pixels written into the publisher's shared-memory buffer; ``auto`` —
plain bytes, which Zenoh's default ``transport/shared_memory/transport_optimization`` copies
into its own pool (payloads over 3 KB); ``bytes`` — shared memory disabled in every session,
so the bytes cross the TCP socket (the baseline). Each subscriber takes the
newest frame in a callback (``FrameSubscriber(callback=…)``, its own delivery thread) and
measures delivery latency: the system-wide
monotonic clock when the numpy array is in its hands, minus the one stamped at publish.
CPU % is process CPU time (all threads, Zenoh's included) over the measured wall time, in
percent of one core, for the publisher and summed over the subscribers.

    python benchmarks/bench_frames.py                  # 10 s per run, 4 runs
    python benchmarks/bench_frames.py --seconds 3      # quicker
    python benchmarks/bench_frames.py --json out.json  # also write the figures

Frames are rendered before the timed part, so the figures are the bus's, not OpenCV's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh

from acn_mw.cross_layer.frame_bus import FramePublisher, FrameSubscriber
from acn_mw.layer0_sensing.clock import LocalClock
from acn_mw.layer0_sensing.frames import SyntheticSource
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, zenoh_config

SIZES = {"cif": (352, 288), "4cif": (704, 576)}
NET = "bench"
CAMERA = 1
END_KEY = "bench/end"


def session(listen=(), connect=(), shared_memory=True) -> zenoh.Session:
    """A peer on loopback with explicit endpoints and multicast scouting off."""
    return zenoh.open(zenoh_config("peer", listen, connect, shared_memory=shared_memory))




def subscriber_main(endpoint: str, timeout: float, shared_memory: bool) -> None:
    """One subscriber process: a callback subscriber (its own delivery thread) until the end
    marker; prints latencies and CPU time as JSON."""
    zsession = session(connect=[endpoint], shared_memory=shared_memory)
    latencies, marks = [], {}

    def on_frame(frame):
        now = time.monotonic()
        if frame.index == 0:  # warm-up frames carry index 0
            return
        if not marks:
            marks.update(cpu0=time.process_time(), wall0=now)
        latencies.append(((now - frame.capture_time) * 1000.0, frame.via_shm))

    ended = threading.Event()
    end_listener = zsession.declare_subscriber(END_KEY, lambda sample: ended.set())
    subscriber = FrameSubscriber(zsession, NET, CAMERA, callback=on_frame)
    print("ready", flush=True)
    ended.wait(timeout)
    cpu1, wall1 = time.process_time(), time.monotonic()
    subscriber.close()
    end_listener.undeclare()
    zsession.close()
    print(json.dumps({"latencies_ms": [lat for lat, _ in latencies], "via_shm": sum(s for _, s in latencies),
                      "cpu_s": cpu1 - marks.get("cpu0", cpu1), "wall_s": wall1 - marks.get("wall0", wall1)}),
          flush=True)


MODES = {
    # mode: (FramePublisher(shm=…), shared memory enabled in the Zenoh sessions)
    "shm": (True, True),     # pixels written into our ShmProvider buffer
    "auto": (False, True),   # plain bytes, which Zenoh's transport optimisation moves into its own pool
    "bytes": (False, False),  # shared memory off in every session: the bytes cross the TCP socket
}


def run_one(size: str, mode: str, seconds: float, fps: float, n_subscribers: int) -> dict:
    shm, shared_memory = MODES[mode]
    width, height = SIZES[size]
    render = SyntheticSource(LocalClock(), width=width, height=height, fps=fps, realtime=False)
    images = [render.render(k) for k in range(25)]
    count = int(seconds * fps)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    zsession = session(listen=[endpoint], shared_memory=shared_memory)
    publisher = FramePublisher(zsession, NET, CAMERA, shm=shm)
    children = [subprocess.Popen([sys.executable, __file__, "--role", "sub", "--endpoint", endpoint,
                                  "--timeout", str(seconds + 20),
                                  "--shared-memory", str(int(shared_memory))],
                                 stdout=subprocess.PIPE, text=True) for _ in range(n_subscribers)]
    try:
        for child in children:
            if child.stdout.readline().strip() != "ready":
                raise RuntimeError("a subscriber process did not start")
        deadline = time.monotonic() + 10
        while not publisher.has_subscribers and time.monotonic() < deadline:
            time.sleep(0.01)
        for _ in range(25):  # warm the routes and the shared-memory pool
            publisher.publish(0, time.monotonic(), images[0])
            time.sleep(0.02)
        time.sleep(0.5)
        cpu0, wall0 = time.process_time(), time.monotonic()
        period = 1.0 / fps
        for k in range(1, count + 1):
            delay = wall0 + k * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            publisher.publish(k, time.monotonic(), images[k % len(images)])
        cpu1, wall1 = time.process_time(), time.monotonic()
        time.sleep(0.2)
        zsession.put(END_KEY, b"")
        results = [json.loads(child.communicate(timeout=seconds + 30)[0].strip().splitlines()[-1])
                   for child in children]
    finally:
        for child in children:
            if child.poll() is None:
                child.kill()
        publisher.close()
        zsession.close()
    latencies = np.concatenate([np.asarray(r["latencies_ms"]) for r in results])
    received = sum(len(r["latencies_ms"]) for r in results)
    return {
        "size": size, "width": width, "height": height, "mode": mode, "fps": fps,
        "frames": count, "subscribers": n_subscribers,
        "p50_ms": float(np.percentile(latencies, 50)), "p99_ms": float(np.percentile(latencies, 99)),
        "mean_ms": float(latencies.mean()),
        "delivered": received / (count * n_subscribers),
        "via_shm": sum(r["via_shm"] for r in results) / max(received, 1),
        "publisher_cpu_pct": 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
        "subscribers_cpu_pct": sum(100.0 * r["cpu_s"] / r["wall_s"] for r in results if r["wall_s"] > 0),
        "shm_fallbacks": publisher.stats.shm_fallbacks,
    }


def _cpu(row: dict) -> float:
    return row["publisher_cpu_pct"] + row["subscribers_cpu_pct"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="measured seconds per run (default 10)")
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument("--subscribers", type=int, default=3)
    parser.add_argument("--sizes", default="cif,4cif")
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--role", default="pub", help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    parser.add_argument("--timeout", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--shared-memory", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--modes", default="shm,auto,bytes", help="of shm, auto, bytes (default all)")
    args = parser.parse_args()
    if args.role == "sub":
        subscriber_main(args.endpoint, args.timeout, bool(args.shared_memory))
        return 0
    rows = []
    modes = args.modes.split(",")
    for size in args.sizes.split(","):
        for mode in modes:
            print(f"running {size} {mode} for {args.seconds:g} s …", file=sys.stderr, flush=True)
            rows.append(run_one(size, mode, args.seconds, args.fps, args.subscribers))
    print(f"frame bus, {args.subscribers} subscriber processes, {args.fps:g} fps, {args.seconds:g} s per run, "
          f"{os.cpu_count()} cores")
    print(f"{'size':>5} {'mode':>5} {'p50 ms':>8} {'p99 ms':>8} {'mean ms':>8} {'deliv.':>7} {'via shm':>8} "
          f"{'pub CPU%':>9} {'subs CPU%':>10}")
    for r in rows:
        print(f"{r['size']:>5} {r['mode']:>5} {r['p50_ms']:8.2f} {r['p99_ms']:8.2f} {r['mean_ms']:8.2f} "
              f"{r['delivered']:7.1%} {r['via_shm']:8.0%} {r['publisher_cpu_pct']:9.1f} {r['subscribers_cpu_pct']:10.1f}")
    if "bytes" in modes:
        print("ratios to bytes (shared memory off):")
        for size in args.sizes.split(","):
            base = next(r for r in rows if r["size"] == size and r["mode"] == "bytes")
            for row in (r for r in rows if r["size"] == size and r["mode"] != "bytes"):
                print(f"{size:>5} {row['mode']:>5}: p50 {row['p50_ms'] / base['p50_ms']:.2f}  "
                      f"p99 {row['p99_ms'] / base['p99_ms']:.2f}  total CPU {_cpu(row) / _cpu(base):.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
