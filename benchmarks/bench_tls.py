"""The cost of ``--secure``: put → receive latency of 30-byte TIMs over TCP, mutual TLS, and
mutual TLS with the router's access control (DESIGN.md §12; issue 14's "TIM latency p50/p99
with and without TLS").

A router process (``acn router``, as a deployment runs it) on loopback, and two client
sessions in this process: a publisher declared as the node declares its TIM publisher
(express, interactive-high priority) and a subscriber on the 3×3 cell expressions a node
subscribes to. Each sample is a 30-byte TIM stamped with ``time.perf_counter_ns`` just
before ``put``; the latency is the same clock in the subscriber's callback. Samples are sent
at ``--rate`` one by one, so the figures are per-message latency, not throughput. The modes
take turns, ``--rounds`` times each, so that the machine's drift touches them alike; the
session-open time (TCP connect, or the TLS handshake with both certificates) is the median of
``--opens`` client opens.

    python benchmarks/bench_tls.py                     # 2000 samples × 3 rounds per mode
    python benchmarks/bench_tls.py --samples 500 --rounds 1
    python benchmarks/bench_tls.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

from acn_mw.config.tls import TlsSection
from acn_mw.layer1_comm import keys
from acn_mw.layer1_comm.wire import TIM
from acn_mw.layer1_comm.zenoh_io import certs
from acn_mw.layer1_comm.zenoh_io.acl import network_acl, write_acl
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config

NET = "bench"
CELL = (1, 1)
MODES = ("tcp", "tls", "tls+acl")


def start_router(mode: str, pki: Path) -> tuple[subprocess.Popen, str]:
    port = free_tcp_port()
    endpoint = f"{'tcp' if mode == 'tcp' else 'tls'}/127.0.0.1:{port}"
    cmd = [sys.executable, "-m", "acn_mw", "router", "--listen", endpoint]
    if mode != "tcp":
        cmd += ["--certs", str(pki)]
    if mode == "tls+acl":
        cmd += ["--acl", str(pki / "acl.json")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    if not wait_for_tcp(endpoint, 30.0):
        proc.kill()
        raise RuntimeError(f"router for {mode} did not come up")
    return proc, endpoint


def client_config(endpoint: str, mode: str, pki: Path, name: str) -> zenoh.Config:
    tls = None if mode == "tcp" else TlsSection(ca=str(pki / "ca.pem"), certificate=str(pki / f"{name}.pem"),
                                                key=str(pki / f"{name}.key"))
    return zenoh_config("client", connect=[endpoint], tls=tls)


def measure(mode: str, pki: Path, samples: int, rate: float, opens: int) -> dict:
    proc, endpoint = start_router(mode, pki)
    try:
        open_s = []
        for _ in range(opens):
            t0 = time.perf_counter()
            zenoh.open(client_config(endpoint, mode, pki, "cam-4")).close()
            open_s.append(time.perf_counter() - t0)
        sub_session = zenoh.open(client_config(endpoint, mode, pki, "cam-4"))
        pub_session = zenoh.open(client_config(endpoint, mode, pki, "cam-3"))
        latencies = np.full(samples, np.nan)
        sent = np.zeros(samples, dtype=np.int64)
        arrived = threading.Semaphore(0)
        count = [0]

        def on_sample(sample: zenoh.Sample) -> None:
            now = time.perf_counter_ns()
            tim = TIM.decode(sample.payload.to_bytes())
            latencies[tim.target_id] = (now - sent[tim.target_id]) / 1e6
            count[0] += 1
            arrived.release()

        subs = [sub_session.declare_subscriber(k, on_sample) for k in keys.camera_subscriptions(NET, "tim", CELL)]
        pub = pub_session.declare_publisher(keys.camera_key(NET, "tim", CELL, 3), express=True,
                                            priority=zenoh.Priority.INTERACTIVE_HIGH)
        matched = threading.Event()
        listener = pub.declare_matching_listener(lambda s: s.matching and matched.set())
        if not (pub.matching_status.matching or matched.wait(10.0)):
            raise RuntimeError(f"{mode}: the publisher never saw the subscriber")
        listener.undeclare()
        period = 1.0 / rate
        lost = 0
        for i in range(samples):
            payload = TIM(i, 3, 1000, 2000, 0, 0, 1234, 0, 1).encode()
            sent[i] = time.perf_counter_ns()
            pub.put(payload)
            if not arrived.acquire(timeout=1.0):
                lost += 1
            time.sleep(period)
        for s in subs:
            s.undeclare()
        pub.undeclare()
        pub_session.close()
        sub_session.close()
        got = latencies[~np.isnan(latencies)]
        return {"mode": mode, "samples": samples, "received": int(count[0]), "lost": lost,
                "p50_ms": float(np.percentile(got, 50)), "p99_ms": float(np.percentile(got, 99)),
                "mean_ms": float(got.mean()), "open_ms": 1000 * statistics.median(open_s)}
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000, help="TIMs per round and mode")
    parser.add_argument("--rounds", type=int, default=3, help="rounds; the modes take turns in each")
    parser.add_argument("--rate", type=float, default=200.0, help="TIMs per second, sent one at a time")
    parser.add_argument("--opens", type=int, default=10, help="client session opens timed per round and mode")
    parser.add_argument("--json", metavar="FILE", help="also write every round's figures")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        pki = Path(tmp)
        certs.write_network(pki, certs.network_devices([3, 4], [], ["bench"]))
        write_acl(pki / "acl.json", network_acl(NET, [3, 4]))
        rounds = []
        for r in range(args.rounds):
            for mode in MODES:
                result = measure(mode, pki, args.samples, args.rate, args.opens)
                result["round"] = r
                rounds.append(result)
                print(f"round {r} {mode:8s} p50 {result['p50_ms']:.3f} ms  p99 {result['p99_ms']:.3f} ms  "
                      f"open {result['open_ms']:.1f} ms  received {result['received']}/{result['samples']}",
                      flush=True)
    print(f"\n30-byte TIM put → receive through a router on loopback, {args.samples} × {args.rounds} per mode, "
          f"{args.rate:g}/s")
    print(f"{'mode':9s} {'p50 ms':>8s} {'p99 ms':>8s} {'open ms':>8s}  p50 / tcp  p99 / tcp")
    medians = {}
    for mode in MODES:
        mine = [r for r in rounds if r["mode"] == mode]
        medians[mode] = {k: statistics.median(r[k] for r in mine) for k in ("p50_ms", "p99_ms", "open_ms")}
    for mode in MODES:
        m, base = medians[mode], medians["tcp"]
        print(f"{mode:9s} {m['p50_ms']:8.3f} {m['p99_ms']:8.3f} {m['open_ms']:8.1f}  "
              f"{m['p50_ms'] / base['p50_ms']:9.2f} {m['p99_ms'] / base['p99_ms']:10.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rounds": rounds, "medians": medians}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
