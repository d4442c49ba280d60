"""``acn up``: a whole network on this machine — the project's main job (DESIGN.md §2, §10).

Writes the configs of the scenario's n×n grid into a work directory, starts ``acn router``,
``acn world`` and one ``acn-node`` per camera as separate OS processes, waits for the world
to finish the scenario, stops the nodes and the router, and prints the report (DESIGN.md §8,
plus ``link``: what each node's Layer 1 received and dropped by injected loss, and
``faults``). With ``--map`` it also starts ``acn map`` on a free loopback port; with
``--metrics`` every node serves Prometheus metrics on a free port, each URL printed once it
listens. While it runs, one summary line (captures, targets seen, TAR so far, from the world's
``--status`` file) is redrawn on a terminal, or written every 10 s to a log.

Supervision (:mod:`.launcher.supervisor`): a node, the router or the map that dies is started
again (``Restart=on-failure``: back-off, at most 5 times a minute); nodes and the world
reconnect to a restarted router by themselves. The world holds the scenario and cannot be
restarted: if it dies the run ends with a report marked ``partial``, as does Ctrl-C.

``--faults FILE`` plays a fault schedule (:mod:`acn_mw.config.faults`) on the processes
(:mod:`.launcher.executor`) and in the nodes' Layer 1; a wire observer writes down the TIMs
and heartbeats, and the report's ``faults`` says what followed each fault
(:mod:`.launcher.faults_report`).

``--secure`` runs the network with mutual TLS and the router's access control: a CA and a
certificate per device under ``WORKDIR/certs/`` (kept and reused), ``tls/`` endpoints.

Outputs (``--report``, ``--workdir``) are checked before anything starts and the report is
written atomically. Every child gets SIGTERM if ``acn up`` itself dies (Linux parent-death
signal), so no process is left behind.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

from acn_mw.commands import up_mesh
from acn_mw.commands.launcher.children import Child, stop
from acn_mw.commands.outputs import check_directory, check_writable, write_atomic
from acn_mw.commands.sim import summary
from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.node import ENDPOINT, NAME_PATTERN, ZenohSection
from acn_mw.config.scenario import LOCAL_DEFAULTS, ScenarioConfig

UNIX_PATH_MAX = 100


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, ScenarioConfig(**LOCAL_DEFAULTS))
    parser.add_argument("--report", metavar="FILE", help="write the JSON report here")
    parser.add_argument("--json", action="store_true", help="print the JSON report instead of the summary")
    parser.add_argument("--workdir", metavar="DIR", help="keep configs, logs and certificates here (default: a "
                        "temporary directory, removed after a successful run)")
    parser.add_argument("--network", default="acn", help="network name, the <net> of the keys (default: acn)")
    parser.add_argument("--router", metavar="ENDPOINT",
                        help="router endpoint (default: tcp/127.0.0.1, with --secure tls/127.0.0.1, on a free port)")
    parser.add_argument("--faults", metavar="FILE", help="a fault schedule: TOML [[fault]] tables (kill, freeze, "
                        "restart, router_restart, delay, loss, partition)")
    parser.add_argument("--lease", type=float, metavar="S",
                        help="the nodes' Zenoh lease, s ([zenoh] lease_s; default 3): a frozen node is seen gone "
                             "about this soon, a starved one too")
    parser.add_argument("--secure", action="store_true",
                        help="mutual TLS and the router's access control; certificates in WORKDIR/certs/")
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
    parser.add_argument("--scene-quality", choices=("scene", "zoom"), default="scene",
                        help="--scene: the heads plan with the scene's fitted quality or with their zoom (Eq. 4.1's "
                             "reach × zoom range) (default scene)")
    parser.add_argument("--scene-zoom", choices=("fill", "planned"), default="fill",
                        help="--scene: on arrival the node's vision zooms so the person fills [vision] aim_fill of "
                             "the image, or to the zoom the heads planned (with --scene-quality zoom) (default fill)")
    parser.add_argument("--scene-observation", type=float, metavar="S",
                        help="--scene: the bound of the cameras' observation ([timers] observation_s: aim, image "
                             "and its verdict; it ends at the verdict, a later one is lost; 0.5 to 10 s, default 3)")
    parser.add_argument("--scene-seen-before", choices=("on", "off"), default="on",
                        help="--scene: the cameras' seen-before gate ([seen_before] enabled) (default on)")


def _say(text: str) -> None:
    print(f"acn up: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from acn_mw.config.faults import FaultSchedule, load_schedule
    from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port

    if args.scene is not None:  # real footage: acn_mw.commands.scene
        taken = [flag for flag, given in (("--faults", args.faults), ("--secure", args.secure)) if given]
        if taken:
            _say(f"--scene does not take {' or '.join(taken)} yet")
            return 2
        from acn_mw.commands.scene import run_scene

        return run_scene(args)
    if not re.match(NAME_PATTERN, args.network):
        _say(f"--network {args.network!r}: use letters, digits, '_' or '-'")
        return 2
    if not 1 <= args.routers <= up_mesh.MAX_ROUTERS:
        _say(f"--routers {args.routers}: give 1 … {up_mesh.MAX_ROUTERS}")
        return 2
    if args.routers > 1 and args.lease is not None:
        _say(f"--routers {args.routers} does not take --lease yet")
        return 2
    if args.routers > 1 and (args.faults or args.secure):
        _say(f"--routers {args.routers} does not take {'--faults' if args.faults else '--secure'} yet "
             "(the sites' routers take no certificates, and a fault schedule plays on one router)")
        return 2
    scenario = scenario_from_args(args, ScenarioConfig(**LOCAL_DEFAULTS))
    if scenario.policy == "oracle":
        _say("--policy oracle: the clairvoyant planner runs in acn sim only")
        return 2
    if args.lease is not None:
        from acn_mw.config.grid import node_config

        try:
            node_config(scenario, 0, zenoh=ZenohSection(lease_s=args.lease))
        except ValueError as exc:
            errors = getattr(exc, "errors", None)
            _say(f"--lease {args.lease:g}: {errors()[0]['msg'] if errors else exc}")
            return 2
    schedule = load_schedule(args.faults) if args.faults else FaultSchedule()
    try:
        schedule.check(scenario.cameras, duration_s=scenario.duration_s)
    except ValueError as exc:
        _say(f"--faults {args.faults}: {exc}")
        return 2
    if args.secure and args.map:
        _say("--map cannot run with --secure yet: acn map takes no certificate")
        return 2
    protocol = "tls" if args.secure else "tcp"
    router = args.router or f"{protocol}/127.0.0.1:{free_tcp_port()}"
    if args.secure != router.startswith("tls/"):
        _say(f"--router {router!r}: {'--secure needs a tls/ endpoint' if args.secure else 'a tls/ endpoint needs --secure'}")
        return 2
    if not ENDPOINT.match(router):
        _say(f"--router {router!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        return 2
    problems = [check_writable(args.report, "--report") if args.report else None,
                check_directory(args.workdir, "--workdir") if args.workdir else None]
    if any(problems):
        _say(next(p for p in problems if p))
        return 2
    temporary = args.workdir is None
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="acn-up-"))
    net, mesh = _write_configs(args, scenario, schedule, workdir, router)
    _say(f"{scenario.grid}x{scenario.grid} cameras on {scenario.area_m:g} m, {scenario.rate:g} ToIs/s, "
         f"{scenario.duration_s:g} s (warm-up {scenario.warmup_s:g} s), router {router}"
         f"{', mutual TLS' if args.secure else ''}, logs in {workdir}")
    run_ = LocalRun(args, scenario, schedule, workdir, router, net, mesh)
    code = run_.main()
    if code == 0 and temporary:
        shutil.rmtree(workdir, ignore_errors=True)
    return code


def _write_configs(args, scenario, schedule, workdir: Path, router: str):
    """The grid's configs (and, with --secure, the certificates): the SecureNetwork or None, and
    the routers' endpoints (``--routers K``: the cameras of site s connect to router s)."""
    from acn_mw.config.grid import write_grid
    from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port

    n = scenario.cameras
    sockets = [str(workdir / f"cam{k}.sock") for k in range(n)]
    if any(len(p) > UNIX_PATH_MAX for p in sockets):
        sockets = [f"127.0.0.1:{free_tcp_port()}" for _ in range(n)]
    net = None
    zenoh_of = None
    lease = {} if args.lease is None else {"lease_s": args.lease}
    if args.secure:
        from acn_mw.layer1_comm.zenoh_io.secure import prepare_local

        net = prepare_local(workdir / "certs", args.network, range(n))
        zenoh_of = lambda name: ZenohSection(connect=[router], tls=net.tls(name), **lease)  # noqa: E731
    write_grid(scenario, workdir, network=args.network,
               zenoh=None if zenoh_of else ZenohSection(connect=[router], **lease),
               actuator_addresses=sockets, zenoh_of=zenoh_of, link_faults=schedule.link_faults())
    mesh = up_mesh.endpoints(router, args.routers)  # router 0 is `router`
    up_mesh.write_site_configs(scenario, workdir, args.network, mesh, sockets)
    return net, mesh


class LocalRun:
    """One ``acn up`` run: its children, their supervisor, the fault executor, the report."""

    def __init__(self, args, scenario: ScenarioConfig, schedule, workdir: Path, router: str, net,
                 mesh: list[str] | None = None):
        from acn_mw.commands.launcher.supervisor import Supervisor

        self.args, self.scenario, self.schedule = args, scenario, schedule
        self.workdir, self.router_endpoint, self.net = workdir, router, net
        self.mesh = mesh or [router]  # --routers K: every site's router endpoint, router 0 first
        self.report_path = workdir / "report.json"
        self.started_path = workdir / "started.json"
        self.observed_path = workdir / "observed.jsonl"
        self.status_path = workdir / "status.json"
        for stale in (self.report_path, self.started_path, self.observed_path, self.status_path,
                      *(workdir / f"cam{k}.stats.json" for k in range(scenario.cameras))):
            stale.unlink(missing_ok=True)  # a former run's, in a kept work directory
        self.supervisor = Supervisor()
        self.children: list[Child] = []
        self.nodes: dict[int, Child] = {}
        self.executor = None
        self.epoch: float | None = None
        self.partial: str | None = None
        self.live = LiveSummary(sys.stderr, enabled=not args.quiet)
        self.metrics_ports: dict[int, int] = {}
        self._unannounced: dict[int, int] = {}

    def _say(self, text: str) -> None:
        """A line of its own, above the live summary."""
        self.live.say(f"acn up: {text}")

    # --- the children --------------------------------------------------------------------------

    def _child(self, name: str, argv: list[str], log: str, restart: bool = True) -> Child:
        child = Child(name, [sys.executable, *argv], self.workdir / log)
        self.children.append(child)
        self.supervisor.add(child, restart)
        return child

    def _tls_flags(self, name: str) -> list[str]:
        if self.net is None:
            return []
        tls = self.net.tls(name)
        return ["--tls-ca", tls.ca, "--tls-cert", tls.certificate, "--tls-key", tls.key]

    def _start(self) -> str | None:
        """Start every child; why it failed, or None."""
        from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port, wait_for_tcp

        args, wd = self.args, self.workdir
        flags = self.net.router_flags() if self.net is not None else []
        self.router = self._child("router", ["-m", "acn_mw", "router", "--listen", self.router_endpoint, *flags],
                                  "router.log")
        if not wait_for_tcp(self.router_endpoint, 15.0) or not self.router.alive():
            return self._failed(self.router, "did not come up")
        _, failed = up_mesh.start_more_routers(  # --routers K: the other sites' routers, supervised alike
            self.mesh, lambda name, argv, log_path: self._child(name, argv[1:], log_path.name), sys.executable, wd)
        if failed is not None:
            return self._failed(failed, "did not come up")
        if args.map:
            listen = f"127.0.0.1:{free_tcp_port()}"
            mapper = self._child("map", ["-m", "acn_mw", "map", "--router", self.router_endpoint, "--network",
                                         args.network, "--listen", listen], "map.log")
            if not wait_for_tcp(f"tcp/{listen}", 15.0) or not mapper.alive():
                return self._failed(mapper, "did not come up")
            self._say(f"live map at http://{listen}/")
        if self.schedule.fault:
            self._child("observer", ["-m", "acn_mw.commands.launcher.observer", "--router", self.router_endpoint,
                                     "--network", args.network, "--out", str(self.observed_path),
                                     *self._tls_flags("observer")], "observer.log")
        self.world = self._child("world", ["-m", "acn_mw", "world", "--config", str(wd / "world.toml"), "--report",
                                           str(self.report_path), "--started", str(self.started_path), "--quiet",
                                           "--linger", "--status", str(self.status_path)], "world.log", restart=False)
        if args.metrics:
            self.metrics_ports = {k: free_tcp_port() for k in range(self.scenario.cameras)}
            self._unannounced = dict(self.metrics_ports)
        for k in range(self.scenario.cameras):
            self.nodes[k] = self._child(f"node {k}", ["-m", "acn_mw.commands.node", "--id", str(k), "--config",
                                                      str(wd / f"cam{k}.toml"), "--stats",
                                                      str(wd / f"cam{k}.stats.json"),
                                                      *(["--trace-latency"] if args.trace_latency else []),
                                                      *(["--metrics", f"127.0.0.1:{self.metrics_ports[k]}"]
                                                        if args.metrics else [])],
                                        f"cam{k}.log")
        if self.schedule.fault:
            from acn_mw.commands.launcher.executor import FaultExecutor
            from acn_mw.sim.faults import grid_neighbours

            self.executor = FaultExecutor(self.schedule, self.nodes, self.router, self.supervisor,
                                          self.router_endpoint, self._say, self._holders,
                                          grid_neighbours(self.scenario))
        return None

    @staticmethod
    def _failed(child: Child, what: str) -> str:
        return f"{child.name} {what}. End of its log ({child.log_path}):\n{child.tail()}"

    # --- the run ---------------------------------------------------------------------------------

    def main(self) -> int:
        try:
            failure = self._start()
            if failure is None:
                self._wait()
        except KeyboardInterrupt:
            self.partial = "interrupted (Ctrl-C)"
            failure = None
            self._say("interrupted; stopping every process")
        finally:
            self.live.close()
        codes = self._stop_all()
        if failure is not None:
            _say(f"{failure}\nacn up: every process stopped")
            return 1
        return self._finish(codes)

    def _wait(self) -> None:
        budget = self.scenario.duration_s + 120.0
        started = budget_from = time.monotonic()
        while not self.report_path.exists():
            now = time.monotonic()
            for event in self.supervisor.poll(now):
                self._told(event)
            if not self.world.alive():
                self.partial = f"the world exited with code {self.world.returncode}; no targets were counted"
                self._say(self._failed(self.world, f"exited early with code {self.world.returncode}"))
                return
            if self.epoch is None and self.started_path.exists():
                self._scenario_started()
                budget_from = now  # the budget is the scenario's: a start-up slowed by a busy host is not counted
            if self.executor is not None and self.epoch is not None:
                self.executor.poll(now)
            if now - budget_from > budget:
                self.partial = f"the world did not finish within {budget:g} s"
                self._say(self._failed(self.world, f"did not finish within {budget:g} s"))
                return
            self._announce_metrics()
            self.live.update(now - started, _read_status(self.status_path))
            time.sleep(0.1 if self.executor is not None else 0.2)

    def _scenario_started(self) -> None:
        try:
            self.epoch = float(json.loads(self.started_path.read_text())["monotonic"])
        except (OSError, ValueError, KeyError, TypeError):
            return
        if self.executor is not None:
            self.executor.start(self.epoch)

    def _told(self, event) -> None:
        text = {"died": f"exited with code {event.code}; starting it again",
                "restarted": "started again", "exited": f"exited with code {event.code}",
                "gave_up": f"exited with code {event.code} too often; left stopped"}[event.what]
        self._say(f"{event.name} {text}")

    def _stop_all(self) -> dict[str, int | None]:
        if self.executor is not None:
            self.executor.thaw_all()
        nodes = list(self.nodes.values())
        routers = [c for c in self.children if c.name.startswith("router")]
        others = [c for c in self.children if c not in nodes and c not in routers and c.name != "world"]
        codes = stop(nodes)
        codes.update(stop(others))
        codes.update(stop([c for c in self.children if c.name == "world"]))
        codes.update(stop(list(reversed(routers))))
        return codes

    def _announce_metrics(self) -> None:
        """Print the metrics URL of every node whose port now listens (a node serves it once started)."""
        from acn_mw.layer1_comm.zenoh_io.session import wait_for_tcp

        for k, port in list(self._unannounced.items()):
            if wait_for_tcp(f"tcp/127.0.0.1:{port}", 0.01):
                self._say(f"node {k} metrics at http://127.0.0.1:{port}/metrics")
                del self._unannounced[k]

    # --- the report --------------------------------------------------------------------------------

    def _finish(self, codes: dict[str, int | None]) -> int:
        report = self._report()
        text = json.dumps(report, indent=2)
        code = 0
        try:
            if self.args.report:
                write_atomic(self.args.report, text + "\n")
        except OSError as exc:
            _say(f"cannot write --report {self.args.report!r}: {exc.strerror or exc}")
            code = 1
        print(text if self.args.json else summary(report))
        killed = self.executor.killed if self.executor is not None else set()
        expected = {self.nodes[k].name for k in killed}
        unclean = {name: c for name, c in codes.items() if c != 0 and name not in expected}
        if unclean:
            _say(f"these did not exit cleanly: {unclean}; logs in {self.workdir}")
            code = 1
        gave_up = self.supervisor.gave_up()
        if gave_up:
            _say(f"gave up restarting {', '.join(gave_up)}; logs in {self.workdir}")
        if report.get("partial"):
            _say(f"the run ended early ({report['why']}); logs in {self.workdir}")
            code = 130 if self.partial and self.partial.startswith("interrupted") else 1
        return code

    def _holders(self) -> dict[int, int]:
        """Target → the camera holding it, by the wire observer's camera TIMs so far."""
        from acn_mw.commands.launcher.observer import read
        from acn_mw.sim.faults import FaultLedger

        ledger = FaultLedger()
        for t, channel, sender, payload in read(self.observed_path):
            if channel == "tim" and sender is not None:
                ledger.tim_bytes(t, sender, payload)
        return ledger.holders_at(float("inf"))

    def _report(self) -> dict:
        from acn_mw.commands.launcher.faults_report import fault_report
        from acn_mw.commands.launcher.observer import read

        try:
            report = json.loads(self.report_path.read_text())
        except (OSError, ValueError):
            report = {"scenario": self.scenario.model_dump(mode="json"), "targets": 0, "observed": 0, "tar": 0.0,
                      "captures_per_target": 0.0, "duplicate_captures": 0, "detection_time_mean_s": 0.0,
                      "detection_time_std_s": 0.0, "load": 0.0, "imaging_quality_mean": 0.0, "sim_seconds": 0.0,
                      "wall_seconds": 0.0, "partial": True, "why": self.partial or "no report from the world"}
        if self.partial:
            report["partial"] = True
            report["why"] = self.partial + (f"; {report['why']}" if report.get("why") and
                                            report["why"] != self.partial else "")
        stats = self._node_stats()
        report["link"] = _link_counts(stats)
        records = self.executor.records if self.executor is not None else []
        killed = self.executor.killed if self.executor is not None else set()
        observed = read(self.observed_path) if self.schedule.fault else []
        report.update(fault_report(self.schedule, records, self.epoch, observed, stats, killed, self.scenario))
        report["supervision"] = [e.as_dict(self.epoch) for e in self.supervisor.events]
        return report

    def _node_stats(self) -> dict[int, dict]:
        out = {}
        for k in range(self.scenario.cameras):
            try:
                out[k] = json.loads((self.workdir / f"cam{k}.stats.json").read_text())
            except (OSError, ValueError):
                continue
        return out


def _link_counts(stats: dict[int, dict]) -> dict:
    """What the nodes' Layer 1 received and dropped by the injected loss, summed over the nodes."""
    received: dict[str, int] = {}
    dropped: dict[str, int] = {}
    decode_errors = 0
    for s in stats.values():
        for channel, n in s.get("received", {}).items():
            received[channel] = received.get(channel, 0) + n
        for channel, n in s.get("dropped_by_loss", {}).items():
            dropped[channel] = dropped.get(channel, 0) + n
        decode_errors += sum(s.get("decode_errors", {}).values())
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


_stop = stop
"""The name acn up --scene (:mod:`acn_mw.commands.scene`) stops its children by."""


def _fail(children: list[Child], culprit: Child, what: str) -> int:
    """Stop every child, say which failed and show the end of its log (acn up --scene,
    :mod:`acn_mw.commands.scene`, which runs its processes without supervision)."""
    stop(list(reversed(children)))
    print(f"acn up: {culprit.name} {what}; every process stopped. End of its log ({culprit.log_path}):\n"
          f"{culprit.tail()}", file=sys.stderr)
    return 1
