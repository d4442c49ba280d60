"""The fault executor of ``acn up --faults`` (DESIGN.md §12, faults): a schedule played on processes.

Times are scenario seconds from the world's start (``epoch``, the host's monotonic clock at
scenario t = 0, which ``acn world --started`` writes); :meth:`FaultExecutor.poll` runs what is
due. ``kill``: SIGKILL, and the supervisor holds the node down; ``freeze``: SIGSTOP, SIGCONT
``duration_s`` later; ``restart``: SIGKILL, started again ``duration_s`` later (default at
once) and supervised again; ``router_restart``: the router stopped (SIGKILL, as a crash) and
started on the same endpoint ``duration_s`` later, and the time it accepts connections again
noted. ``delay``, ``loss`` and ``partition`` act in the nodes' own Layer 1, which knows the
schedule; here their start and end are only noted. A kill or freeze with ``pick = "holder"``
hits the camera that holds the most targets when it runs, by ``holders`` (the launcher's wire
observer: the camera TIMs of the run so far, up to its half-second flush).

A fault never aborts the run: one that cannot be done (the node is not running) is recorded
with why, and the run goes on.
"""

from __future__ import annotations

import heapq
import itertools
import signal
import socket
from collections.abc import Callable

from acn_mw.commands.launcher.children import Child
from acn_mw.commands.launcher.supervisor import Supervisor
from acn_mw.config.faults import FaultSchedule
from acn_mw.layer1_comm.zenoh_io.session import tcp_host_port
from acn_mw.sim.faults import picked


class FaultExecutor:
    def __init__(self, schedule: FaultSchedule, nodes: dict[int, Child], router: Child, supervisor: Supervisor,
                 router_endpoint: str, say: Callable[[str], None] = lambda text: None,
                 holders: Callable[[], dict[int, int]] = dict, neighbours: dict[int, set[int]] | None = None):
        self.schedule = schedule
        self.holders = holders
        """Target → the camera holding it now, for a fault's ``pick = "holder"``."""
        self.neighbours = neighbours
        self.nodes, self.router, self.supervisor = nodes, router, supervisor
        self.router_endpoint = router_endpoint
        self.say = say
        self.epoch: float | None = None
        self.records: list[dict] = [{} for _ in schedule.fault]
        """Per fault: ran_at_s, ended_at_s, restarted_at_s, router_back_at_s, error (scenario s)."""
        self.killed: set[int] = set()
        self._frozen: set[int] = set()
        self._due: list[tuple[float, int, Callable[[float], None]]] = []
        self._seq = itertools.count()
        self._router_probe: int | None = None  # the fault index waiting for the router to accept

    def start(self, epoch: float) -> None:
        """Scenario time started at host monotonic ``epoch``: arm the schedule."""
        self.epoch = epoch
        for i, fault in enumerate(self.schedule.fault):
            self._at(epoch + fault.at_s, lambda now, i=i: self._run(i, now))

    def poll(self, now: float) -> None:
        while self._due and self._due[0][0] <= now:
            _, _, action = heapq.heappop(self._due)
            action(now)
        if self._router_probe is not None and self._accepts():
            i, self._router_probe = self._router_probe, None
            self.records[i]["router_back_at_s"] = self._scenario(now)
            self.say(f"router accepts connections again at t = {self._scenario(now):.1f} s")

    def pending(self) -> bool:
        return bool(self._due) or self._router_probe is not None

    def thaw_all(self) -> None:
        """SIGCONT to every node still frozen (before the launcher stops them)."""
        for k in sorted(self._frozen):
            self.nodes[k].signal(signal.SIGCONT)
        self._frozen.clear()

    # --- the faults ---------------------------------------------------------------------------

    def _run(self, i: int, now: float) -> None:
        fault, record = self.schedule.fault[i], self.records[i]
        record["ran_at_s"] = self._scenario(now)
        errors = []
        if fault.pick is not None:
            fault = picked(fault, self.holders(), self._frozen, self.killed, self.neighbours)
            if fault is None:
                record["error"] = "no camera held a target"
                self.say(f"fault {i + 1}: {self.schedule.fault[i].kind} skipped at t = {record['ran_at_s']:.1f} s: "
                         "no camera held a target")
                return
            self.schedule.fault[i] = fault  # the report follows the camera picked
        if fault.kind == "kill":
            for k in fault.nodes:
                node = self.nodes[k]
                self.supervisor.hold(node)
                if node.signal(signal.SIGCONT) and node.signal(signal.SIGKILL):
                    self.killed.add(k)
                    self._frozen.discard(k)
                else:
                    errors.append(f"node {k} was not running")
        elif fault.kind == "freeze":
            frozen = [k for k in fault.nodes if k not in self._frozen and self.nodes[k].signal(signal.SIGSTOP)]
            errors += [f"node {k} was not running" for k in fault.nodes if k not in frozen and k not in self._frozen]
            self._frozen |= set(frozen)
            self._at(now + fault.duration_s, lambda t: self._thaw(i, frozen, t))
        elif fault.kind == "restart":
            down = []
            for k in fault.nodes:
                node = self.nodes[k]
                self.supervisor.hold(node)
                if node.signal(signal.SIGCONT) and node.signal(signal.SIGKILL):
                    node.wait(5.0)
                else:
                    errors.append(f"node {k} was not running; started anew")
                self._frozen.discard(k)
                down.append(k)
            self._at(now + (fault.duration_s or 0.0), lambda t: self._restart_nodes(i, down, t))
        elif fault.kind == "router_restart":
            self.supervisor.hold(self.router)
            if self.router.signal(signal.SIGKILL):
                self.router.wait(5.0)
            else:
                errors.append("the router was not running; started anew")
            self._at(now + (fault.duration_s or 0.0), lambda t: self._restart_router(i, t))
        else:
            self._at(now + fault.duration_s, lambda t: self._ended(i, t))
        if errors:
            record["error"] = "; ".join(errors)
        self.say(f"fault {i + 1}: {fault.kind} {self._names(fault)}at t = {record['ran_at_s']:.1f} s"
                 + (f" ({record['error']})" if errors else ""))

    def _thaw(self, i: int, frozen: list[int], now: float) -> None:
        for k in frozen:
            if k in self._frozen:
                self.nodes[k].signal(signal.SIGCONT)
                self._frozen.discard(k)
        self._ended(i, now)

    def _restart_nodes(self, i: int, nodes: list[int], now: float) -> None:
        for k in nodes:
            node = self.nodes[k]
            if not node.alive():
                node.start()
            self.supervisor.release(node)
        self.records[i]["restarted_at_s"] = self._scenario(now)
        self.say(f"fault {i + 1}: node(s) {', '.join(map(str, nodes))} started again")

    def _restart_router(self, i: int, now: float) -> None:
        if not self.router.alive():
            self.router.start()
        self.supervisor.release(self.router)
        self.records[i]["restarted_at_s"] = self._scenario(now)
        self._router_probe = i

    def _ended(self, i: int, now: float) -> None:
        self.records[i]["ended_at_s"] = self._scenario(now)

    # --- helpers --------------------------------------------------------------------------------

    def _at(self, when: float, action: Callable[[float], None]) -> None:
        heapq.heappush(self._due, (when, next(self._seq), action))

    def _scenario(self, now: float) -> float:
        return round(now - self.epoch, 3)

    def _accepts(self) -> bool:
        target = tcp_host_port(self.router_endpoint)
        if target is None:
            return True
        try:
            with socket.create_connection(target, timeout=0.05):
                return True
        except OSError:
            return False

    @staticmethod
    def _names(fault) -> str:
        if fault.nodes:
            return f"of node(s) {', '.join(map(str, fault.nodes))} "
        if fault.groups:
            return f"between {' | '.join(','.join(map(str, g)) for g in fault.groups)} "
        return ""
