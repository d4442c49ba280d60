"""Fault schedules in the simulator, and what followed each fault in any run (DESIGN.md §12, faults).

:class:`SimFaults` plays a schedule (:mod:`acn_mw.config.faults`) in a
:class:`~acn_mw.sim.simulation.Simulation`, the way ``acn up`` plays it on processes:

- ``kill``: the camera stops for good — no inputs, no timers, its drive halts; every other
  camera hears its liveliness token go (``neighbour_left``) one δ_lat later, as Zenoh tells them;
- ``freeze``: for ``duration_s`` the camera takes no inputs (messages to it are lost, as a
  stopped process loses them) and fires no timers; its drive goes on, and the drive's events
  wait for the thaw; a freeze longer than Zenoh's lease (the camera's ``zenoh.lease_s``)
  withdraws its token then, as the router does (a real router may do it up to a quarter lease
  sooner: ``benchmarks/bench_lease.py``). At the thaw the camera is told it was stopped whole
  (``resumed``, as the daemon's SIGCONT) and catches up: its overdue timers fire, the drive's
  events are delivered;
- ``delay``, ``loss``, ``partition``: the virtual network asks the same
  :class:`~acn_mw.layer1_comm.faults.LinkFaults` the daemon's Layer 1 asks.

:class:`FaultLedger` reads what followed from the camera TIMs of a run (the simulator's, or
those ``acn up`` hears on the wire): for each camera a kill or freeze hit, the target it held
(its latest claim not released, observed or lost to a lower id), how long until another camera
claimed or observed it (``takeover_s``), whether it was then captured at all (``captured``), and, after a freeze or restart, the targets captured
twice — by that camera once it ran again, and by another that had taken them meanwhile
(``duplicates_after``; only neighbours of the frozen camera count as "another": a target taken
far away and captured again here is the broken chain of forwarded "observed" TIMs, which the
run's ``duplicate_captures`` counts).
"""

from __future__ import annotations

import statistics
from collections import Counter, defaultdict

import numpy as np

from acn_mw.config.faults import Fault, FaultSchedule
from acn_mw.config.grid import grid_centers
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.layer1_comm.channels import TIM_CAMERA, Transmit
from acn_mw.layer1_comm.faults import LinkFaults
from acn_mw.layer1_comm.wire import TIM, DecodeError
from acn_mw.sim.engine import DELIVERY, DRIVE

def grid_neighbours(scenario: ScenarioConfig) -> dict[int, set[int]]:
    """Each camera of the scenario's grid → the cameras within its transmission range."""
    centers = grid_centers(scenario.grid, scenario.area_m)
    reach = scenario.transmission_factor * scenario.actuation_radius_m
    d2 = ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    return {k: set(np.flatnonzero(d2[k] <= reach * reach).tolist()) - {k} for k in range(len(centers))}


def picked(fault: Fault, holders: dict[int, int], down: set[int], killed: set[int],
           neighbours: dict[int, set[int]] | None) -> Fault | None:
    """``fault`` with its ``pick = "holder"`` made ``nodes``: the camera holding the most targets
    of ``holders`` (target → camera), lowest id on a tie, passing over the cameras ``down``
    (killed or frozen) and those next to a killed one (so each kill leaves live neighbours to
    take over); None: no such camera holds one."""
    out = down | killed | {n for k in killed for n in (neighbours or {}).get(k, ())}
    counts = Counter(camera for camera in holders.values() if camera not in out)
    if not counts:
        return None
    return fault.model_copy(update={"nodes": [min(counts, key=lambda camera: (-counts[camera], camera))]})


class FaultLedger:
    """Camera TIMs of a run with their times, and what followed each fault; ``neighbours``
    (camera → the cameras in its transmission range) limits "taken meanwhile" to the cameras a
    frozen one would have heard."""

    def __init__(self, neighbours: dict[int, set[int]] | None = None) -> None:
        self.tims: list[tuple[float, int, TIM]] = []
        self.neighbours = neighbours

    def tim(self, t: float, sender: int, tim: TIM) -> None:
        self.tims.append((t, sender, tim))

    def tim_bytes(self, t: float, sender: int, data: bytes) -> None:
        try:
            self.tim(t, sender, TIM.decode(data))
        except DecodeError:
            pass  # not a TIM a camera could have sent: nothing to follow

    def holders_at(self, t: float) -> dict[int, int]:
        """Which camera holds each target scheduled just before ``t`` (Alg. 2: the lowest id of
        the claims not since released or observed)."""
        holder: dict[int, int] = {}
        done: set[int] = set()
        for at, _, tim in sorted(self.tims, key=lambda e: e[0]):
            if at >= t:
                break
            tid, camera = tim.target_id, tim.camera_id
            if tid in done:
                continue
            if tim.observed:
                done.add(tid)
                holder.pop(tid, None)
            elif tim.scheduled:
                if tid not in holder or camera < holder[tid]:
                    holder[tid] = camera
            elif holder.get(tid) == camera:
                del holder[tid]
        return holder

    def followed(self, fault: Fault, at: float, back: float | None) -> dict:
        """What followed ``fault`` run at ``at`` (``back``: when a frozen or restarted camera
        ran again)."""
        out: dict = {}
        if fault.kind not in ("kill", "freeze", "restart"):
            return out
        events = sorted(self.tims, key=lambda e: e[0])
        holders = self.holders_at(at)
        held = []
        for camera in fault.nodes:
            for target in sorted(tid for tid, c in holders.items() if c == camera):
                entry = {"camera": camera, "target": target, "takeover_s": None, "by": None, "outcome": "not taken"}
                for t, sender, tim in events:
                    if t < at or tim.target_id != target or not (tim.scheduled or tim.observed):
                        continue
                    if tim.camera_id == camera:
                        entry["outcome"] = "kept by its camera"
                    else:
                        entry.update(takeover_s=t - at, by=tim.camera_id, outcome="taken")
                    break
                entry["captured"] = any(t >= at and tim.target_id == target and tim.observed and tim.camera_id == sender
                                        for t, sender, tim in events)
                held.append(entry)
        out["held"] = held
        if back is not None:
            out["duplicates_after"] = self._duplicates_after(fault.nodes, at, back, events)
        return out

    def _duplicates_after(self, cameras: list[int], at: float, back: float, events) -> int:
        """Targets captured twice: by a camera of ``cameras`` after ``back``, and by a neighbour
        of it that had claimed or observed it meanwhile (from ``at`` to ``back``)."""
        near = None if self.neighbours is None else set().union(*(self.neighbours.get(c, set()) for c in cameras))
        taken_since: dict[int, float] = {}  # target → first claim or capture by another camera meanwhile
        ours: dict[int, float] = {}  # target → its capture by one of ``cameras`` after ``back``
        theirs: set[int] = set()  # targets another camera captured
        for t, sender, tim in events:
            own = tim.camera_id == sender
            if tim.camera_id in cameras:
                if tim.observed and own and t >= back:
                    ours.setdefault(tim.target_id, t)
            elif tim.scheduled or tim.observed:
                if at <= t <= back and (near is None or tim.camera_id in near):
                    taken_since.setdefault(tim.target_id, t)
                if tim.observed and own:
                    theirs.add(tim.target_id)
        return sum(1 for tid, t in ours.items() if tid in theirs and taken_since.get(tid, float("inf")) <= t)


def summarise(entries: list[dict]) -> dict:
    """Takeover times per kind of fault: how many held targets, how many taken, median and max."""
    out = {}
    for kind in ("kill", "freeze", "restart"):
        held = [h for e in entries if e["kind"] == kind for h in e.get("held", [])]
        if not held:
            continue
        times = [h["takeover_s"] for h in held if h["takeover_s"] is not None]
        out[kind] = {"held": len(held), "taken": len(times),
                     "median_s": statistics.median(times) if times else None,
                     "max_s": max(times) if times else None}
    return out


class SimFaults:
    """A fault schedule played in one simulation (``sim`` is the Simulation; its small hooks call
    :meth:`absent` and :meth:`transmitted`)."""

    def __init__(self, sim, schedule: FaultSchedule, seed: int):
        self.sim = sim
        self.schedule = schedule.model_copy(deep=True)  # a picked camera becomes its fault's nodes
        self.rng = np.random.default_rng([seed, 14])
        self.link = LinkFaults(schedule.fault, np.random.default_rng([seed, 15]))
        self.ledger = FaultLedger(grid_neighbours(sim.scenario))
        self.killed: set[int] = set()
        self.frozen: set[int] = set()
        self._held: dict[int, list] = defaultdict(list)
        self._ran: dict[int, dict] = {}
        sim.network.link_faults = self.link
        for i, fault in enumerate(schedule.fault):
            sim.loop.schedule(fault.at_s, DELIVERY, self._run, i)

    # --- the hooks ------------------------------------------------------------------------

    def absent(self, k: int, callback=None, *args) -> bool:
        """Whether camera ``k`` is killed or frozen; a frozen one's ``callback(*args)`` (a drive
        event) waits for its thaw."""
        if k in self.killed:
            return True
        if k in self.frozen:
            if callback is not None:
                self._held[k].append((callback, args))
            return True
        return False

    def transmitted(self, t: float, k: int, action: Transmit) -> None:
        if action.channel == TIM_CAMERA:
            self.ledger.tim_bytes(t, k, action.data)

    # --- playing the schedule --------------------------------------------------------------

    def _run(self, i: int) -> None:
        fault, t = self.schedule.fault[i], self.sim.loop.now
        self._ran[i] = {"ran_at_s": t}
        if fault.pick is not None:
            fault = picked(fault, self.ledger.holders_at(t), self.frozen, self.killed, self.ledger.neighbours)
            if fault is None:
                self._ran[i]["error"] = "no camera held a target"
                return
            self.schedule.fault[i] = fault
        if fault.kind == "kill":
            for k in fault.nodes:
                self._kill(k, t)
        elif fault.kind == "freeze":
            for k in fault.nodes:
                if k in self.killed:
                    continue
                self.frozen.add(k)
                lease = self.sim.configs[k].zenoh.lease_s
                if fault.duration_s > lease:
                    self.sim.loop.schedule(t + lease, DELIVERY, self._lease_over, k)
            self.sim.loop.schedule(t + fault.duration_s, DELIVERY, self._thaw, i)
        else:
            self.sim.loop.schedule(t + fault.duration_s, DELIVERY, self._ended, i)

    def _kill(self, k: int, t: float) -> None:
        if k in self.killed:
            return
        self.killed.add(k)
        self.frozen.discard(k)
        self._held.pop(k, None)
        self.sim.drives[k].halt(t)
        self.sim.metrics.state_changed(k, t, False)
        self._tell_departure(k, t)

    def _tell_departure(self, k: int, t: float) -> None:
        """Every other camera hears camera ``k``'s liveliness token go, one δ_lat later."""
        lo, hi = self.sim.network.latency
        for j in range(len(self.sim.cores)):
            if j != k and j not in self.killed:
                self.sim.loop.schedule(t + float(self.rng.uniform(lo, hi)), DELIVERY, self.sim._left, j, k)

    def _lease_over(self, k: int) -> None:
        if k in self.frozen:
            self._tell_departure(k, self.sim.loop.now)

    def _thaw(self, i: int) -> None:
        t = self.sim.loop.now
        self._ran[i]["ended_at_s"] = t
        for k in self.schedule.fault[i].nodes:
            if k not in self.frozen:
                continue
            self.frozen.discard(k)
            self.sim.cores[k].resumed(self.sim.clocks[k].now())  # SIGCONT: its first input
            for callback, args in self._held.pop(k, []):
                self.sim.loop.schedule(t, DRIVE, callback, *args)
            self.sim._timer_at[k] = None  # the timer it missed: re-armed, overdue, now
            self.sim._service(k)

    def _ended(self, i: int) -> None:
        self._ran[i]["ended_at_s"] = self.sim.loop.now

    # --- the report --------------------------------------------------------------------------

    def report(self) -> dict:
        """``faults`` (each fault, when it ran, what followed), ``takeover`` (a summary),
        ``stuck_scheduled``: records in the live cameras' caches still held by a killed camera, and
        ``gave_up``: tasks given up after a gap, by the frozen cameras and by the others."""
        counts = self.link.counts()
        entries = []
        for i, fault in enumerate(self.schedule.fault):
            entry = {"index": i, **fault.model_dump(exclude_unset=True), **self._ran.get(i, {"ran_at_s": None})}
            if i in self._ran:
                back = entry.get("ended_at_s") if fault.kind == "freeze" else None
                entry.update(self.ledger.followed(fault, entry["ran_at_s"], back))
            if fault.kind in ("delay", "loss", "partition"):
                entry["dropped"] = counts["dropped"].get(str(i), 0)
                entry["delayed"] = counts["delayed"].get(str(i), 0)
            entries.append(entry)
        stuck = 0
        for j, core in enumerate(self.sim.cores):
            if j not in self.killed:
                stuck += sum(n for camera, n in core.layer3.drofacn.claims().items() if camera in self.killed)
        frozen = {k for fault in self.schedule.fault if fault.kind == "freeze" for k in fault.nodes}
        gave_up = {"frozen": 0, "others": 0, "long_gaps_others": 0}
        for j, core in enumerate(self.sim.cores):
            gave_up["frozen" if j in frozen else "others"] += core.takeover["came_back"]
            if j not in frozen:
                gave_up["long_gaps_others"] += core.takeover["long_gaps"]
        return {"faults": entries, "takeover": summarise(entries), "stuck_scheduled": stuck, "gave_up": gave_up}
