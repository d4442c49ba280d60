"""What the faults of ``acn up --faults`` did: the report's ``faults``, ``takeover`` and
``stuck_scheduled`` (DESIGN.md §12, faults), from three sources on the host's monotonic clock —
the executor's records, the wire observer's TIMs and heartbeats, and the nodes' stats.

Per fault, beside the schedule's own fields and when it ran:

- kill, freeze, restart: ``held`` — each target the camera held, and ``takeover_s`` until
  another camera claimed or observed it (the same :class:`~acn_mw.sim.faults.FaultLedger` the
  simulator uses); kill: ``heard_gone_s``, the latest of the nodes that heard the camera's
  liveliness token go; freeze, restart: ``duplicates_after``; restart: ``rejoined_s``, until
  the node's first heartbeat on the wire;
- router_restart: ``down_s`` (until the router accepts connections again), and from then
  ``reconnected_s`` (the last node's link back), ``messages_resumed_s`` (the last node's first
  camera-to-camera message received) and ``tims_resumed_s`` (the first camera TIM on the
  wire); nodes a kill, freeze or restart had down around it are left out;
- delay, loss, partition: ``dropped`` and ``delayed``, summed over the nodes.

``stuck_scheduled``: records in the caches of the nodes that ran to the end still marked
scheduled by a camera that was killed. ``gave_up``: the tasks given up after a gap, by frozen
nodes and by the others.
"""

from __future__ import annotations

from acn_mw.config.faults import LINK_KINDS, FaultSchedule
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.faults import FaultLedger, grid_neighbours, summarise


def fault_report(schedule: FaultSchedule, records: list[dict], epoch: float | None, observed: list,
                 stats: dict[int, dict], killed: set[int], scenario: ScenarioConfig) -> dict:
    """``{"faults": [...], "takeover": {...}, "stuck_scheduled": n}``; ``observed`` is the
    observer's (monotonic s, channel, sender, payload), ``stats`` the nodes' ``--stats`` by id."""
    ledger = FaultLedger(grid_neighbours(scenario))
    heartbeats: dict[int, list[float]] = {}
    tims: list[float] = []
    if epoch is not None:
        for t, channel, sender, payload in observed:
            if sender is None:
                continue
            if channel == "tim":
                ledger.tim_bytes(t - epoch, sender, payload)
                tims.append(t - epoch)
            elif channel == "hb":
                heartbeats.setdefault(sender, []).append(t - epoch)
    link_index = {i: j for j, i in enumerate(i for i, f in enumerate(schedule.fault) if f.kind in LINK_KINDS)}
    entries = []
    for i, fault in enumerate(schedule.fault):
        record = records[i] if i < len(records) else {}
        entry = {"index": i, **fault.model_dump(exclude_unset=True), "ran_at_s": None, **record}
        at = entry["ran_at_s"]
        if at is not None:
            if fault.kind in ("kill", "freeze", "restart"):
                back = record.get("ended_at_s") if fault.kind == "freeze" else record.get("restarted_at_s")
                entry.update(ledger.followed(fault, at, back))
            if fault.kind == "kill":
                entry["heard_gone_s"] = _heard_gone(fault.nodes, at, epoch, stats)
            elif fault.kind == "restart" and record.get("restarted_at_s") is not None:
                restarted = record["restarted_at_s"]
                entry["rejoined_s"] = _latest_first(heartbeats, fault.nodes, restarted)
            elif fault.kind == "router_restart" and record.get("router_back_at_s") is not None:
                back = record["router_back_at_s"]
                entry["down_s"] = round(back - at, 3)
                busy = _disturbed(schedule, records, at - 1.0, back + 10.0) | killed
                entry["reconnected_s"] = _reconnected({k: v for k, v in stats.items() if k not in busy}, at, back,
                                                      epoch)
                entry["messages_resumed_s"] = _first_messages({k: v for k, v in stats.items() if k not in busy}, at,
                                                              back, epoch)
                later = [t for t in tims if t >= back]
                entry["tims_resumed_s"] = round(min(later) - back, 3) if later else None
            elif fault.kind in LINK_KINDS:
                j = str(link_index[i])  # the nodes count by the position among the link faults
                entry["dropped"] = sum(s.get("link_faults", {}).get("dropped", {}).get(j, 0) for s in stats.values())
                entry["delayed"] = sum(s.get("link_faults", {}).get("delayed", {}).get(j, 0) for s in stats.values())
        entries.append(entry)
    stuck = sum(n for k, s in stats.items() if k not in killed
                for camera, n in s.get("takeover", {}).get("claims", {}).items() if int(camera) in killed)
    return {"faults": entries, "takeover": summarise(entries), "stuck_scheduled": stuck,
            "gave_up": _gave_up(schedule, stats)}


def _gave_up(schedule: FaultSchedule, stats: dict[int, dict]) -> dict:
    """How often the nodes gave their task up after a gap (``came_back``): ``frozen`` by the
    nodes a freeze hit, ``others`` by the rest — a stall the neighbours could not see; and
    ``long_gaps_others``, the rest's gaps longer than ``camera.stopped_after`` (each of which
    the guard gave up for before it asked for evidence)."""
    frozen = {k for fault in schedule.fault if fault.kind == "freeze" for k in fault.nodes}
    out = {"frozen": 0, "others": 0, "long_gaps_others": 0}
    for k, s in stats.items():
        out["frozen" if k in frozen else "others"] += s.get("takeover", {}).get("came_back", 0)
        if k not in frozen:
            out["long_gaps_others"] += s.get("takeover", {}).get("long_gaps", 0)
    return out


def _heard_gone(nodes: list[int], at: float, epoch: float | None, stats: dict[int, dict]) -> float | None:
    """The latest, over the nodes that stayed up, of hearing one of ``nodes`` go after ``at``."""
    if epoch is None:
        return None
    heard = [d["at"] - epoch - at for s in stats.values() for d in s.get("departures", [])
             if d["node"] in nodes and d["at"] - epoch >= at - 0.5]
    return round(max(heard), 3) if heard else None


def _latest_first(heartbeats: dict[int, list[float]], cameras, since: float) -> float | None:
    """The last of ``cameras``' first heartbeats on the wire after ``since``, from ``since``."""
    firsts = []
    for k in cameras:
        later = [t for t in heartbeats.get(k, []) if t >= since]
        if not later:
            return None
        firsts.append(min(later))
    return round(max(firsts) - since, 3) if firsts else None


def _reconnected(stats: dict[int, dict], at: float, back: float, epoch: float | None) -> float | None:
    """The last node's link back after the router came back, from then (the outages that began
    while it was down)."""
    if epoch is None:
        return None
    ends = [o["back"] - epoch for s in stats.values() for o in s.get("outages", [])
            if at - 0.5 <= o["lost"] - epoch <= back]
    return round(max(0.0, max(ends) - back), 3) if ends else None  # the probe polls: a link may be back first


def _first_messages(stats: dict[int, dict], at: float, back: float, epoch: float | None) -> float | None:
    """The last node's first camera-to-camera message received after the router came back."""
    if epoch is None:
        return None
    firsts = [min(o["first_rx"].values()) - epoch for s in stats.values() for o in s.get("outages", [])
              if at - 0.5 <= o["lost"] - epoch <= back and o["first_rx"]]
    return round(max(firsts) - back, 3) if firsts else None


def _disturbed(schedule: FaultSchedule, records: list[dict], t0: float, t1: float) -> set[int]:
    """Cameras a kill, freeze or restart had down at some time within [t0, t1]: their links
    and heartbeats say nothing about the router."""
    out: set[int] = set()
    for i, fault in enumerate(schedule.fault):
        ran = records[i].get("ran_at_s") if i < len(records) else None
        if ran is None or fault.kind not in ("kill", "freeze", "restart"):
            continue
        end = records[i].get("ended_at_s") or records[i].get("restarted_at_s") or float("inf")
        if ran <= t1 and end + 5.0 >= t0:
            out |= set(fault.nodes)
    return out
