"""``acn up``: a whole network on this machine — the project's main job (DESIGN.md §2, §10).

Writes the configs of the scenario's n×n grid into a work directory, starts ``acn router``,
``acn world`` and one ``acn-node`` per camera as separate OS processes, waits for the world
to finish the scenario, stops the nodes and the router, and prints the report (DESIGN.md §8,
plus ``faults``: what each node's Layer 1 received and dropped by the injected loss).
With ``--map`` it also starts ``acn map`` on a free loopback port and prints the page's URL.

Every child gets SIGTERM if ``acn up`` dies (Linux parent-death signal), and ``acn up``
itself stops them all on Ctrl-C, on a child that exits early, and on a failed start — saying
which child and showing the end of its log — so no process is left behind.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.grid import write_grid
from acn_mw.config.node import NAME_PATTERN, ZenohSection
from acn_mw.config.scenario import LOCAL_DEFAULTS, ScenarioConfig
from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp
from acn_mw.commands import up_mesh
from acn_mw.commands.sim import summary


UNIX_PATH_MAX = 100


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, ScenarioConfig(**LOCAL_DEFAULTS))
    parser.add_argument("--report", metavar="FILE", help="write the JSON report here")
    parser.add_argument("--json", action="store_true", help="print the JSON report instead of the summary")
    parser.add_argument("--workdir", metavar="DIR", help="keep configs and logs here (default: a temporary "
                        "directory, removed after a successful run)")
    parser.add_argument("--network", default="acn", help="network name, the <net> of the keys (default: acn)")
    parser.add_argument("--router", metavar="ENDPOINT", help="router endpoint (default: tcp/127.0.0.1 on a free port)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--trace-latency", action="store_true",
                        help="nodes record camera-to-camera delivery latency in their stats (benchmarks/bench_live.py)")
    parser.add_argument("--map", action="store_true",
                        help="also start acn map beside the network and print its URL (http://127.0.0.1:PORT/)")
    parser.add_argument("--routers", type=int, default=1, metavar="K",
                        help="a mesh of K linked routers, one per site; cameras split by position (default 1)")
    parser.add_argument("--metrics", action="store_true",
                        help="give every node a Prometheus metrics port and print each URL "
                             "(http://127.0.0.1:PORT/metrics) as the node starts")
    parser.add_argument("--scene", metavar="NAME", help="instead of the simulated world, real footage: 'vtest' runs "
                        "a perceiver and e-PTZ cameras over vtest.avi (of the scenario flags only --duration applies)")
    parser.add_argument("--captures", metavar="DIR", help="--scene: the capture store (default: in the work directory)")


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the launching process dies, however it dies."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Child:
    def __init__(self, name: str, argv: list[str], log_path: Path):
        self.name, self.log_path = name, log_path
        self._log = log_path.open("wb")
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + line for line in text[-lines:])

    def terminate(self) -> None:
        if self.alive():
            self.proc.send_signal(signal.SIGTERM)

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None
        finally:
            self._log.close()


def _stop(children: list[Child], timeout: float = 10.0) -> dict[str, int | None]:
    for child in children:
        child.terminate()
    return {child.name: child.wait(timeout) for child in children}


def _faults(workdir: Path, cameras: int) -> dict:
    received: dict[str, int] = {}
    dropped: dict[str, int] = {}
    decode_errors = 0
    for k in range(cameras):
        try:
            stats = json.loads((workdir / f"cam{k}.stats.json").read_text())
        except (OSError, ValueError):
            continue
        for channel, n in stats.get("received", {}).items():
            received[channel] = received.get(channel, 0) + n
        for channel, n in stats.get("dropped_by_loss", {}).items():
            dropped[channel] = dropped.get(channel, 0) + n
        decode_errors += sum(stats.get("decode_errors", {}).values())
    c2c = ("hb", "tim", "com")
    return {
        "received": received,
        "dropped_by_loss": dropped,
        "c2c_dropped": sum(dropped.get(c, 0) for c in c2c),
        "c2c_received": sum(received.get(c, 0) for c in c2c),
        "perceiver_dropped": dropped.get("tr", 0),
        "perceiver_received": received.get("tr", 0),
        "decode_errors": decode_errors,
    }


def run(args: argparse.Namespace) -> int:
    if args.scene is not None:  # real footage: acn_mw.commands.scene
        from acn_mw.commands.scene import run_scene

        return run_scene(args)
    if not re.match(NAME_PATTERN, args.network):
        print(f"acn up: --network {args.network!r}: use letters, digits, '_' or '-'", file=sys.stderr)
        return 2
    if not 1 <= args.routers <= up_mesh.MAX_ROUTERS:
        print(f"acn up: --routers {args.routers}: give 1 … {up_mesh.MAX_ROUTERS}", file=sys.stderr)
        return 2
    scenario = scenario_from_args(args, ScenarioConfig(**LOCAL_DEFAULTS))
    if scenario.policy == "oracle":
        print("acn up: --policy oracle: the clairvoyant planner runs in acn sim only", file=sys.stderr)
        return 2
    router = args.router or f"tcp/127.0.0.1:{free_tcp_port()}"
    try:
        zenoh = ZenohSection(connect=[router])
    except ValueError as exc:
        print(f"acn up: --router: {exc}", file=sys.stderr)
        return 2
    temporary = args.workdir is None
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="acn-up-"))
    workdir.mkdir(parents=True, exist_ok=True)
    n = scenario.cameras
    sockets = [str(workdir / f"cam{k}.sock") for k in range(n)]
    if any(len(p) > UNIX_PATH_MAX for p in sockets):
        sockets = [f"127.0.0.1:{free_tcp_port()}" for _ in range(n)]
    write_grid(scenario, workdir, network=args.network, zenoh=zenoh, actuator_addresses=sockets)
    mesh = up_mesh.endpoints(router, args.routers)  # router 0 is `router`
    up_mesh.write_site_configs(scenario, workdir, args.network, mesh, sockets)
    report_path = workdir / "report.json"
    python = sys.executable
    print(f"acn up: {scenario.grid}x{scenario.grid} cameras on {scenario.area_m:g} m, {scenario.rate:g} ToIs/s, "
          f"{scenario.duration_s:g} s (warm-up {scenario.warmup_s:g} s), router {router}, logs in {workdir}",
          file=sys.stderr)
    children: list[Child] = []
    started = time.monotonic()
    live = LiveSummary(sys.stderr, enabled=not args.quiet)
    try:
        router_proc = Child("router", [python, "-m", "acn_mw", "router", "--listen", router], workdir / "router.log")
        children.append(router_proc)
        if not wait_for_tcp(router, 15.0) or not router_proc.alive():
            return _fail(children, router_proc, "the router did not come up")
        more_routers, failed = up_mesh.start_more_routers(mesh, Child, python, workdir)
        children.extend(more_routers)
        if failed is not None:
            return _fail(children, failed, "did not come up")
        maps: list[Child] = []
        if args.map:  # the live map: one more child, stopped with the others; the run goes on without it
            listen = f"127.0.0.1:{free_tcp_port()}"
            maps.append(Child("map", [python, "-m", "acn_mw", "map", "--router", router, "--network", args.network,
                                      "--listen", listen], workdir / "map.log"))
            children.extend(maps)
            if not wait_for_tcp(f"tcp/{listen}", 15.0) or not maps[0].alive():
                return _fail(children, maps[0], "did not come up")
            print(f"acn up: live map at http://{listen}/", file=sys.stderr, flush=True)
        status_path = workdir / "status.json"
        world = Child("world", [python, "-m", "acn_mw", "world", "--config", str(workdir / "world.toml"),
                                "--report", str(report_path), "--quiet", "--linger", "--status", str(status_path)],
                      workdir / "world.log")
        children.append(world)
        metrics_ports = [free_tcp_port() for _ in range(n)] if args.metrics else []
        nodes = [Child(f"node {k}", [python, "-m", "acn_mw.commands.node", "--id", str(k), "--config",
                                     str(workdir / f"cam{k}.toml"), "--stats", str(workdir / f"cam{k}.stats.json"),
                                     *(["--trace-latency"] if args.trace_latency else []),
                                     *(["--metrics", f"127.0.0.1:{metrics_ports[k]}"] if args.metrics else [])],
                       workdir / f"cam{k}.log") for k in range(n)]
        children.extend(nodes)
        budget = scenario.duration_s + 120.0
        unannounced = dict(enumerate(metrics_ports))
        while not report_path.exists():
            for child in [router_proc, *more_routers, world, *nodes]:
                if not child.alive():
                    live.close()
                    return _fail(children, child, f"exited early with code {child.proc.returncode}")
            if time.monotonic() - started > budget:
                live.close()
                return _fail(children, world, f"did not finish within {budget:g} s")
            _announce_metrics(unannounced, live)
            live.update(time.monotonic() - started, _read_status(status_path))
            time.sleep(0.2)
        live.close()
        codes = _stop(nodes)
        codes.update(_stop(maps))
        codes.update(_stop([world]))
        codes.update(_stop([*more_routers, router_proc]))
    except KeyboardInterrupt:
        live.close()
        _stop(list(reversed(children)))
        print(f"acn up: interrupted; every process stopped; logs in {workdir}", file=sys.stderr)
        return 130
    report = json.loads(report_path.read_text())
    report["faults"] = _faults(workdir, n)
    unclean = {name: code for name, code in codes.items() if code != 0}
    text = json.dumps(report, indent=2)
    if args.report:
        Path(args.report).write_text(text + "\n", encoding="utf-8")
    print(text if args.json else summary(report))
    if unclean:
        print(f"acn up: these did not exit cleanly: {unclean}; logs in {workdir}", file=sys.stderr)
        return 1
    if temporary:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0


def _announce_metrics(unannounced: dict[int, int], live: "LiveSummary") -> None:
    """Print the metrics URL of every node whose port now listens (a node serves it once started)."""
    for k, port in list(unannounced.items()):
        if wait_for_tcp(f"tcp/127.0.0.1:{port}", 0.01):
            live.say(f"acn up: node {k} metrics at http://127.0.0.1:{port}/metrics")
            del unannounced[k]


def _read_status(path: Path) -> dict | None:
    """The world's run so far (``acn world --status``), or None before its first one."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def summary_line(elapsed_s: float, status: dict | None) -> str:
    """One line of a run in progress: scenario time, captures, targets seen, TAR so far."""
    if status is None:
        return f"acn up: {elapsed_s:.0f} s, starting"
    s = status
    if s["t"] <= 0 and s["cameras_up"] < s["cameras"]:
        return f"acn up: {elapsed_s:.0f} s, {s['cameras_up']} of {s['cameras']} cameras up"
    warmup = " (warm-up)" if s["t"] < s["warmup_s"] else ""
    tar = "– (none has left yet)" if s["tar"] is None else \
        f"{s['tar']:.3f} ({s['observed_left']} of {s['targets_left']} that left)"
    return (f"acn up: {s['t']:.0f}/{s['duration_s']:.0f} s{warmup} · captures {s['captures']} "
            f"({s['failed_captures']} failed, {s['duplicate_captures']} duplicate) · targets seen "
            f"{s['targets_seen']} · TAR so far {tar}")


class LiveSummary:
    """The run's one-line summary on stderr: redrawn in place on a terminal, a line every 10 s
    otherwise (a log stays short); :meth:`say` prints a line of its own above it."""

    def __init__(self, stream, enabled: bool = True, every_s: float = 10.0):
        self.stream, self.enabled, self.every_s = stream, enabled, every_s
        self.tty = enabled and stream.isatty()
        self._line = ""
        self._next = every_s

    def update(self, elapsed_s: float, status: dict | None) -> None:
        if not self.enabled:
            return
        line = summary_line(elapsed_s, status)
        if self.tty:
            if line != self._line:
                self.stream.write(f"\r{line}\x1b[K")
                self.stream.flush()
        elif elapsed_s >= self._next:
            self._next += self.every_s
            print(line, file=self.stream, flush=True)
        self._line = line

    def say(self, text: str) -> None:
        if self.tty and self._line:
            self.stream.write(f"\r\x1b[K{text}\n{self._line}\x1b[K")
            self.stream.flush()
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty and self._line:
            self.stream.write("\n")
            self.stream.flush()
        self._line = ""


def _fail(children: list[Child], culprit: Child, what: str) -> int:
    _stop(list(reversed(children)))
    print(f"acn up: {culprit.name} {what}; every process stopped. End of its log ({culprit.log_path}):\n"
          f"{culprit.tail()}", file=sys.stderr)
    return 1
