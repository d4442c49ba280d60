"""A stranger on the network (issue 14, item 4): what each attack costs plain ``acn up``, and
what ``acn up --secure`` stops.

Each round runs ``acn up`` (real processes on loopback: router, world, nodes) with the same
seed, and a stranger's plain Zenoh client in this process — no certificate, the project's code
not used to talk, only ``eclipse-zenoh``. It connects to the router, subscribes to ``acn/**``
(so it learns every key in use, as anyone on a plain network can), and from scenario second
``--from`` on plays one attack:

- ``clean``: nothing (the reference run);
- ``garbage``: random bytes (1–64) on every key it has seen, each key every 0.1 s;
- ``forge``: TIMs ``observed = 1`` for target ids 0–199 on every camera TIM key and every
  perceiver key it has seen, each naming the key's own id, twice a second — the forged
  "observed" of the issue;
- ``replay``: every camera TIM it hears, put again on the same key 3 s later;
- ``flood``: copies of the newest heartbeat it heard, 2,000 a second on that key.

For ``secure`` rounds (``acn up --secure``) the stranger first tries plain TCP and TLS without
a certificate; if both are refused it can do nothing, and the run is the attack's cost under
``--secure``. ``insider`` rounds are ``--secure`` runs where the stranger holds camera 0's own
certificate and key (a stolen or compromised device): it connects, the router's access
control lets it put only on camera 0's keys (and hear only what a camera hears), so it forges
on camera 0's TIM keys of the cells around.

The figures per round: targets, observed, TAR, duplicates from the report; what the stranger
put; and the nodes' own counters (decode errors, drops by reason) from their stats files.

    python benchmarks/bench_attack.py                          # every attack, plain, then secure
    python benchmarks/bench_attack.py --modes secure --attacks clean forge
    python benchmarks/bench_attack.py --modes insider --attacks forge
    python benchmarks/bench_attack.py --attacks clean forge --modes plain
    python benchmarks/bench_attack.py --json attack.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import zenoh

from acn_mw.layer1_comm.keys import camera_key
from acn_mw.layer1_comm.wire import TIM, timestamp_ms
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp

ATTACKS = ("clean", "garbage", "forge", "replay", "flood")


class Stranger:
    """A plain Zenoh client that listens to everything and plays one attack."""

    def __init__(self, endpoint: str, attack: str, start_at: float, seed: int, stolen: Path | None = None):
        self.endpoint, self.attack, self.start_at, self.stolen = endpoint, attack, start_at, stolen
        self.rng = np.random.default_rng(seed)
        self.keys: set[str] = set()
        self.heard = 0
        self.put = Counter()
        self.refused: list[str] = []
        self._lock = threading.Lock()
        self._replays: list[tuple[float, str, bytes]] = []
        self._newest_hb: tuple[str, bytes] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _open(self, endpoint: str, stolen: Path | None = None):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if stolen is not None:
            certs = stolen.parent
            conf.insert_json5("transport/link/tls", json.dumps({
                "root_ca_certificate": str(certs / "ca.pem"), "enable_mtls": True,
                "connect_certificate": str(stolen), "connect_private_key": str(stolen.with_suffix(".key"))}))
        return zenoh.open(conf)

    def connect(self) -> bool:
        """Plain TCP first, then TLS with no certificate of its own (for a tls/ router), or
        with the stolen one."""
        host_port = self.endpoint.split("/", 1)[1]
        if self.stolen is not None:
            self.session = self._open(f"tls/{host_port}", self.stolen)
            return True
        for endpoint in (f"tcp/{host_port}", f"tls/{host_port}"):
            try:
                self.session = self._open(endpoint)
            except zenoh.ZError as exc:
                self.refused.append(f"{endpoint}: {exc}")
                continue
            return True
        return False

    def start(self) -> None:
        self.session.declare_subscriber("acn/**", self._heard)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _heard(self, sample) -> None:
        key, data = str(sample.key_expr), bytes(sample.payload.to_bytes())
        with self._lock:
            self.heard += 1
            self.keys.add(key)
            if "/hb/" in key:
                self._newest_hb = (key, data)
            if self.attack == "replay" and "/tim/" in key and time.monotonic() >= self.start_at:
                self._replays.append((time.monotonic() + 3.0, key, data))

    def _put(self, key: str, data: bytes) -> None:
        try:
            self.session.put(key, data)
            self.put[key.split("/")[2]] += 1
        except zenoh.ZError:
            self.put["refused"] += 1

    def _run(self) -> None:
        while not self._stop.is_set() and time.monotonic() < self.start_at:
            time.sleep(0.05)
        period = {"garbage": 0.1, "forge": 0.5, "replay": 0.05, "flood": 0.0005}.get(self.attack)
        while period is not None and not self._stop.is_set():
            with self._lock:
                keys = sorted(self.keys)
                replays, self._replays = self._replays, []
                hb = self._newest_hb
            now = time.monotonic()
            if self.attack == "garbage":
                for key in keys:
                    self._put(key, self.rng.bytes(int(self.rng.integers(1, 65))))
            elif self.attack == "forge":
                if self.stolen is not None:  # the ACL hides the others' keys: it writes its own, in every cell near
                    keys = [camera_key("acn", "tim", (gx, gy), 0) for gx in range(-1, 3) for gy in range(-1, 3)]
                for key in keys:
                    if "/tim/" in key or "/tr/" in key:
                        sender = int(key.rsplit("/", 1)[1])
                        for tid in range(200):
                            self._put(key, TIM(tid, sender, 0, 0, 0, 0, timestamp_ms(time.time() % 86400),
                                               1, 1).encode())
            elif self.attack == "replay":
                due = [r for r in replays if r[0] <= now]
                with self._lock:
                    self._replays = [r for r in replays if r[0] > now] + self._replays
                for _, key, data in due:
                    self._put(key, data)
            elif self.attack == "flood" and hb is not None:
                for _ in range(20):
                    self._put(*hb)
                time.sleep(period * 20)
                continue
            time.sleep(period)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        if getattr(self, "session", None) is not None:
            self.session.close()


def node_counters(workdir: Path) -> dict:
    decode, dropped = Counter(), Counter()
    for stats_file in sorted(workdir.glob("cam*.stats.json")):
        stats = json.loads(stats_file.read_text())
        decode.update(stats.get("decode_errors", {}))
        dropped.update(stats.get("dropped", {}))
    return {"decode_errors": dict(decode), "dropped": dict(dropped)}


def one_round(args, attack: str, mode: str) -> dict:
    secure = mode != "plain"
    workdir = Path(tempfile.mkdtemp(prefix=f"attack-{attack}-"))
    port = free_tcp_port()
    endpoint = f"{'tls' if secure else 'tcp'}/127.0.0.1:{port}"
    report_path = workdir / "report.json"
    cmd = [sys.executable, "-m", "acn_mw", "up", "--grid", args.grid, "--area", str(args.area), "--rate",
           str(args.rate), "--duration", str(args.duration), "--warmup", str(args.warmup), "--seed", str(args.seed),
           "--router", endpoint, "--workdir", str(workdir / "run"), "--report", str(report_path), "--quiet"]
    if secure:
        cmd.append("--secure")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stranger = None
    try:
        if not wait_for_tcp(endpoint, 60.0):
            raise RuntimeError("the router never came up")
        while not (workdir / "run" / "started.json").exists():
            if proc.poll() is not None:
                raise RuntimeError(f"acn up ended early: {proc.stderr.read()[-500:]}")
            time.sleep(0.1)
        stolen = workdir / "run" / "certs" / "cam-0.pem" if mode == "insider" else None
        stranger = Stranger(endpoint, attack, time.monotonic() + args.start, args.seed, stolen)
        connected = stranger.connect()
        if connected:
            stranger.start()
        _, err = proc.communicate(timeout=args.duration + 180)
    finally:
        if stranger is not None:
            stranger.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    report = json.loads(report_path.read_text())
    counters = node_counters(workdir / "run")
    shutil.rmtree(workdir, ignore_errors=True)
    return {"attack": attack, "mode": mode, "exit": proc.returncode,
            "stranger_connected": connected, "refused": stranger.refused, "stranger_heard": stranger.heard,
            "stranger_put": dict(stranger.put), "keys_seen": len(stranger.keys),
            **{k: report.get(k) for k in ("targets", "observed", "tar", "duplicate_captures")},
            **counters}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--attacks", nargs="+", choices=ATTACKS, default=list(ATTACKS))
    parser.add_argument("--modes", nargs="+", choices=("plain", "secure", "insider"), default=["plain", "secure"])
    # 2×2 on 40 m: targets cross in under 27 s, so a minute's run counts a few dozen.
    parser.add_argument("--grid", default="2x2")
    parser.add_argument("--area", type=float, default=40.0)
    parser.add_argument("--rate", type=float, default=2.0)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--warmup", type=float, default=10.0)
    parser.add_argument("--start", type=float, default=5.0, help="scenario second the attack starts")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    rows = []
    for mode in args.modes:
        for attack in args.attacks:
            print(f"{mode} {attack} …", file=sys.stderr, flush=True)
            row = one_round(args, attack, mode)
            rows.append(row)
            print(f"{row['mode']:6} {row['attack']:8} connected={row['stranger_connected']!s:5} "
                  f"put={sum(row['stranger_put'].values()):7d} targets={row['targets']} observed={row['observed']} "
                  f"TAR={row['tar']:.3f} dup={row['duplicate_captures']} decode_errors={row['decode_errors']} "
                  f"dropped={row['dropped']}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("RUST_LOG", "error")
    sys.exit(main())
