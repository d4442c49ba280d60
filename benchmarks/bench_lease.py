"""Zenoh's lease on real processes (issue 14): how soon a frozen node's liveliness token goes, and
whether a loaded host makes healthy nodes look gone (false alarms).

    python benchmarks/bench_lease.py [--lease 3] [--clients 6] [--freezes 3] [--freeze-s 6]
                                     [--load-s 30] [--burners 4]

Starts ``acn router`` on a free port and ``--clients`` client processes, each a Zenoh session
with the node's config (:func:`~acn_mw.layer1_comm.zenoh_io.session.zenoh_config`, lease
``--lease`` s) holding a liveliness token ``acn/bench/node/<k>/alive``; an observer session
watches the tokens. Then:

1. freeze: ``--freezes`` times, SIGSTOP one client for ``--freeze-s`` s, SIGCONT; prints the
   time from the SIGSTOP to the token's DELETE, and how long until it is back;
2. load: ``--burners`` busy processes (as nice as the clients) for ``--load-s`` s; prints how
   many tokens went (false alarms: no client was stopped) and the load average.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import threading
import time

import zenoh

from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp, zenoh_config

CLIENT = """
import sys, time, zenoh
from acn_mw.layer1_comm.zenoh_io.session import zenoh_config
s = zenoh.open(zenoh_config("client", connect=[sys.argv[1]], lease_s=float(sys.argv[3])))
t = s.liveliness().declare_token("acn/bench/node/%s/alive" % sys.argv[2])
print("up", flush=True)
while True:
    time.sleep(1)
"""
BURN = "while True: pass"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lease", type=float, default=3.0)
    ap.add_argument("--clients", type=int, default=6)
    ap.add_argument("--freezes", type=int, default=3)
    ap.add_argument("--freeze-s", type=float, default=6.0)
    ap.add_argument("--load-s", type=float, default=30.0)
    ap.add_argument("--burners", type=int, default=4)
    args = ap.parse_args()
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "acn_mw", "router", "--listen", endpoint],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        if not wait_for_tcp(endpoint, 20):
            print("router did not start", file=sys.stderr)
            return 1
        events: list[tuple[float, str, int]] = []
        lock = threading.Lock()

        def heard(sample) -> None:
            k = int(str(sample.key_expr).split("/")[3])
            with lock:
                events.append((time.monotonic(), "DELETE" if sample.kind == zenoh.SampleKind.DELETE else "PUT", k))

        observer = zenoh.open(zenoh_config("client", connect=[endpoint]))
        observer.liveliness().declare_subscriber("acn/bench/node/*/alive", heard)
        clients = []
        for k in range(args.clients):
            p = subprocess.Popen([sys.executable, "-c", CLIENT, endpoint, str(k), str(args.lease)],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            procs.append(p)
            clients.append(p)
        for p in clients:
            p.stdout.readline()
        time.sleep(2)
        print(f"lease {args.lease} s, {args.clients} clients, router {endpoint}")
        gone_after, back_after, missed = [], [], 0
        for i in range(args.freezes):
            k = i % args.clients
            with lock:
                events.clear()
            t0 = time.monotonic()
            clients[k].send_signal(signal.SIGSTOP)
            time.sleep(args.freeze_s)
            t1 = time.monotonic()
            clients[k].send_signal(signal.SIGCONT)
            time.sleep(max(3.0, args.lease))
            with lock:
                mine = [(t, kind) for t, kind, j in events if j == k]
            dels = [t for t, kind in mine if kind == "DELETE"]
            puts = [t for t, kind in mine if kind == "PUT" and dels and t > dels[0]]
            if dels:
                gone_after.append(dels[0] - t0)
                if puts:
                    back_after.append(puts[0] - t1)
            else:
                missed += 1
            print(f"  freeze {i + 1}: client {k} stopped {args.freeze_s} s: token gone after "
                  f"{'%.2f s' % (dels[0] - t0) if dels else 'never'}, back "
                  f"{'%.2f s after SIGCONT' % (puts[0] - t1) if puts else '-'}")
        if gone_after:
            print(f"freeze -> token gone: median {statistics.median(gone_after):.2f} s, max {max(gone_after):.2f} s "
                  f"({len(gone_after)} of {args.freezes}; never: {missed})")
        if args.load_s > 0:
            with lock:
                events.clear()
            burners = [subprocess.Popen([sys.executable, "-c", BURN]) for _ in range(args.burners)]
            procs.extend(burners)
            time.sleep(args.load_s)
            load = os.getloadavg()[0]
            for b in burners:
                b.kill()
            with lock:
                false = [(round(t, 2), k) for t, kind, k in events if kind == "DELETE"]
            print(f"load: {args.burners} burners for {args.load_s} s (load average {load:.1f}): "
                  f"{len(false)} false alarms {false}")
        observer.close()
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.kill()
            p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
