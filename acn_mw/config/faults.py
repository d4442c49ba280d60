"""Fault schedules: what goes wrong in a run, and when (``acn up --faults FILE``, ``acn sim --faults FILE``).

DESIGN.md §12 (faults). A schedule is a TOML list of ``[[fault]]`` tables, each at a scenario
time ``at_s`` (seconds after the scenario started, warm-up included)::

    [[fault]]
    at_s = 40
    kind = "kill"          # kill | freeze | restart | router_restart | delay | loss | partition
    nodes = [4]            # kill, freeze: or pick = "holder", the camera holding the most targets then

    [[fault]]
    at_s = 50
    kind = "delay"
    nodes = [0, 1]         # traffic to and from these cameras …
    peers = [3]            # … and these (default: every camera)
    duration_s = 15
    delay_ms = 200
    jitter_ms = 50

    [[fault]]
    at_s = 70
    kind = "partition"
    groups = [[0, 1, 3], [2, 4, 5]]
    duration_s = 10

Process faults (``acn up`` only where said): ``kill`` — SIGKILL, the camera stays dead;
``freeze`` — SIGSTOP for ``duration_s``, then SIGCONT; ``restart`` (``acn up``) — SIGKILL and
start it again after ``duration_s`` (default at once); ``router_restart`` (``acn up``) — stop
the router and start it on the same endpoint after ``duration_s`` (default at once).

Link faults act in the *receiving* camera's Layer 1 on camera-to-camera traffic (heartbeats,
TIMs, ENRA and sync messages; not target requests) for ``duration_s``: ``delay`` holds each
message back ``delay_ms`` ± ``jitter_ms`` (uniform, never below 0), ``loss`` drops each with probability
``p``, ``partition`` drops every message between cameras of different ``groups`` (a camera in
no group is not cut off). ``delay`` and ``loss`` hit a message between a camera of ``nodes``
and one of ``peers`` (either way round; ``peers`` unset: any camera). Draws come from the
receiver's seeded generator.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from acn_mw.config.base import Strict, load_toml

FaultKind = Literal["kill", "freeze", "restart", "router_restart", "delay", "loss", "partition"]
PROCESS_KINDS = ("kill", "freeze", "restart", "router_restart")
LINK_KINDS = ("delay", "loss", "partition")
SIMULATED_KINDS = ("kill", "freeze", "delay", "loss", "partition")
"""What ``acn sim`` can play: it has no processes to restart and no router."""

MAX_ID = 0xFFFFFFFE

# Which optional fields each kind takes; anything else given is refused by name.
_TAKES: dict[str, tuple[str, ...]] = {
    "kill": ("nodes", "pick"),
    "freeze": ("nodes", "duration_s", "pick"),
    "restart": ("nodes", "duration_s"),
    "router_restart": ("duration_s",),
    "delay": ("nodes", "peers", "duration_s", "delay_ms", "jitter_ms"),
    "loss": ("nodes", "peers", "duration_s", "p"),
    "partition": ("groups", "duration_s"),
}
_NEEDS: dict[str, tuple[str, ...]] = {
    "kill": ("nodes",), "freeze": ("nodes", "duration_s"), "restart": ("nodes",), "router_restart": (),
    "delay": ("nodes", "duration_s"), "loss": ("nodes", "duration_s"), "partition": ("groups", "duration_s"),
}


class Fault(Strict):
    """One fault of a schedule."""

    at_s: float = Field(ge=0, le=86400, description="scenario time the fault starts, s")
    kind: FaultKind = Field(description="kill, freeze, restart, router_restart, delay, loss or partition")
    nodes: list[int] = Field(default_factory=list, max_length=10000,
                             description="the cameras it hits (kill, freeze, restart, delay, loss)")
    pick: Literal["holder"] | None = Field(
        None, description="kill, freeze: instead of nodes, the camera holding the most targets scheduled when the "
                          "fault runs, by the camera TIMs heard so far (lowest id on a tie; one killed or frozen, "
                          "or next to a killed one, passed over); with none holding, the fault is skipped and "
                          "says so")
    peers: list[int] | None = Field(None, max_length=10000,
                                    description="delay, loss: the other end of the traffic hit (default: any camera)")
    groups: list[list[int]] | None = Field(None, max_length=100,
                                           description="partition: groups of cameras cut off from each other")
    duration_s: float | None = Field(None, gt=0, le=86400,
                                     description="how long it lasts (restart, router_restart: the downtime), s")
    delay_ms: float = Field(0.0, ge=0, le=60000, description="delay: added to each message, ms")
    jitter_ms: float = Field(0.0, ge=0, le=60000, description="delay: ± uniform jitter around delay_ms, ms")
    p: float = Field(0.5, ge=0, le=1, description="loss: probability that a message is dropped")

    @model_validator(mode="after")
    def _fits_its_kind(self) -> "Fault":
        given = self.model_fields_set - {"at_s", "kind"}
        extra = sorted(name for name in given - set(_TAKES[self.kind])
                       if getattr(self, name) != type(self).model_fields[name].get_default(call_default_factory=True))
        if extra:
            raise ValueError(f"{extra[0]} does not apply to a {self.kind} fault")
        if self.pick is not None and self.nodes:
            raise ValueError(f"a {self.kind} fault takes nodes or pick, not both")
        for name in _NEEDS[self.kind]:
            if name == "nodes" and self.pick is not None:
                continue
            if name not in given or getattr(self, name) in (None, []):
                raise ValueError(f"a {self.kind} fault needs {name}")
        for camera in [*self.nodes, *(self.peers or []), *(c for g in self.groups or [] for c in g)]:
            if not 0 <= camera <= MAX_ID:
                raise ValueError(f"camera id {camera} outside 0 … {MAX_ID}")
        if self.kind == "delay" and self.delay_ms == 0 and self.jitter_ms == 0:
            raise ValueError("a delay fault needs delay_ms or jitter_ms above 0")
        if self.groups is not None:
            if len(self.groups) < 2 or any(not g for g in self.groups):
                raise ValueError("a partition needs at least two non-empty groups")
            seen: set[int] = set()
            for group in self.groups:
                twice = seen & set(group)
                if twice:
                    raise ValueError(f"camera {min(twice)} is in two groups of the partition")
                seen |= set(group)
        return self

    @property
    def end_s(self) -> float | None:
        """When a fault that lasts ends (restart, router_restart: when it is up again)."""
        if self.kind == "kill":
            return None
        return self.at_s + (self.duration_s or 0.0)

    def cameras(self) -> set[int]:
        """Every camera the fault names."""
        return {*self.nodes, *(self.peers or []), *(c for g in self.groups or [] for c in g)}

    def hits(self, sender: int, receiver: int) -> bool:
        """Link faults: whether a message from ``sender`` to ``receiver`` is affected."""
        if self.kind == "partition":
            side = {c: i for i, group in enumerate(self.groups) for c in group}
            a, b = side.get(sender), side.get(receiver)
            return a is not None and b is not None and a != b
        if self.kind not in LINK_KINDS:
            return False
        nodes = self.nodes
        if sender in nodes:
            return self.peers is None or receiver in self.peers
        if receiver in nodes:
            return self.peers is None or sender in self.peers
        return False

    def active(self, t: float) -> bool:
        return self.duration_s is not None and self.at_s <= t < self.at_s + self.duration_s


class FaultSchedule(Strict):
    """A fault schedule file: ``[[fault]]`` tables."""

    fault: list[Fault] = Field(default_factory=list, max_length=1000, description="the faults, any order")

    def check(self, cameras: int, kinds: tuple[str, ...] | None = None, duration_s: float | None = None) -> None:
        """Raise ValueError naming the first fault that names a camera beyond ``cameras``, is of
        a kind not in ``kinds``, or starts after ``duration_s``."""
        for i, f in enumerate(self.fault):
            where = f"fault {i + 1} ({f.kind} at {f.at_s:g} s)"
            beyond = sorted(c for c in f.cameras() if c >= cameras)
            if beyond:
                raise ValueError(f"{where}: camera {beyond[0]} is not in this network of {cameras} cameras "
                                 f"(ids 0 … {cameras - 1})")
            if kinds is not None and f.kind not in kinds:
                raise ValueError(f"{where}: {f.kind} faults are not supported here (only {', '.join(kinds)})")
            if duration_s is not None and f.at_s >= duration_s:
                raise ValueError(f"{where}: starts after the scenario's end ({duration_s:g} s)")

    def link_faults(self) -> list[Fault]:
        """The faults the cameras' Layer 1 acts on (delay, loss, partition), in schedule order."""
        return [f for f in self.fault if f.kind in LINK_KINDS]


def load_schedule(path) -> FaultSchedule:
    """Read a fault schedule; raises :class:`~acn_mw.config.base.ConfigError` naming every bad key."""
    return load_toml(FaultSchedule, path)
