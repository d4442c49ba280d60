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
    if not re.match(NAME_PATTERN, args.network):
        print(f"acn up: --network {args.network!r}: use letters, digits, '_' or '-'", file=sys.stderr)
        return 2
    if not 1 <= args.routers <= up_mesh.MAX_ROUTERS:
        print(f"acn up: --routers {args.routers}: give 1 … {up_mesh.MAX_ROUTERS}", file=sys.stderr)
        return 2
    scenario = scenario_from_args(args, ScenarioConfig(**LOCAL_DEFAULTS))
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
        world = Child("world", [python, "-m", "acn_mw", "world", "--config", str(workdir / "world.toml"),
                                "--report", str(report_path), "--quiet", "--linger"], workdir / "world.log")
        children.append(world)
        nodes = [Child(f"node {k}", [python, "-m", "acn_mw.commands.node", "--id", str(k), "--config",
                                     str(workdir / f"cam{k}.toml"), "--stats", str(workdir / f"cam{k}.stats.json"),
                                     *(["--trace-latency"] if args.trace_latency else [])],
                       workdir / f"cam{k}.log") for k in range(n)]
        children.extend(nodes)
        budget = scenario.duration_s + 120.0
        last_shown = -1
        while not report_path.exists():
            for child in [router_proc, *more_routers, world, *nodes]:
                if not child.alive():
                    return _fail(children, child, f"exited early with code {child.proc.returncode}")
            if time.monotonic() - started > budget:
                return _fail(children, world, f"did not finish within {budget:g} s")
            elapsed = int(time.monotonic() - started)
            if not args.quiet and elapsed != last_shown and elapsed % 10 == 0:
                print(f"acn up: {elapsed} s", file=sys.stderr)
                last_shown = elapsed
            time.sleep(0.2)
        codes = _stop(nodes)
        codes.update(_stop(maps))
        codes.update(_stop([world]))
        codes.update(_stop([*more_routers, router_proc]))
    except KeyboardInterrupt:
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


def _fail(children: list[Child], culprit: Child, what: str) -> int:
    _stop(list(reversed(children)))
    print(f"acn up: {culprit.name} {what}; every process stopped. End of its log ({culprit.log_path}):\n"
          f"{culprit.tail()}", file=sys.stderr)
    return 1
