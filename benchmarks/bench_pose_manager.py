"""The pose manager's ``best_poses`` alone, on calls recorded from a headline run (issue 17).

``--record FILE`` runs the headline (10×10, 15 ToIs/s, seed 1, the default profile) for
``--duration`` simulated seconds and pickles every ``--every``-th ``best_poses`` call — its
pose manager, arguments and result. ``--replay FILE`` replays them with the code on the path:
it checks that every call returns exactly the recorded poses (an optimisation must not change
them) and prints the CPU µs per call, best of ``--repeat``, overall and per kind of call. With
another checkout first on the path it times that code on the same calls:

    .venv/bin/python benchmarks/bench_pose_manager.py --record /tmp/calls.pkl
    .venv/bin/python benchmarks/bench_pose_manager.py --replay /tmp/calls.pkl
    PYTHONPATH=/tmp/old .venv/bin/python benchmarks/bench_pose_manager.py --replay /tmp/calls.pkl
    .venv/bin/python benchmarks/bench_pose_manager.py --replay /tmp/calls.pkl --against /tmp/old

``--against DIR`` times DIR's pose manager (``DIR/acn_mw/layer2_positioning/pose_manager.py``)
beside this one call by call, alternately in this process, so that a loaded machine's noise
falls on both alike, and prints the CPU ratio and how many calls pick the same poses.

The pickle holds this code's ``PoseManager`` objects; replay it with code whose pose manager
has the same attributes.
"""

from __future__ import annotations

import argparse
import collections
import os
import pickle
import sys
import time
from pathlib import Path


def record(path: Path, duration: float, every: int) -> None:
    from acn_mw.config.scenario import ScenarioConfig
    from acn_mw.layer2_positioning import pose_manager
    from acn_mw.sim.simulation import Simulation

    calls, seen = [], [0]
    original = pose_manager.PoseManager.best_poses

    def recording(self, now, camera, mapping, tx, ty, tvx, tvy, cov=None, p_min=None):
        out = original(self, now, camera, mapping, tx, ty, tvx, tvy, cov, p_min)
        seen[0] += 1
        if seen[0] % every == 0:
            drive = (mapping.center, mapping.actuation_radius, mapping.step, mapping.v_max, mapping.accel,
                     mapping.mobile)
            calls.append((self, now, camera, drive, tx.copy(), ty.copy(), tvx.copy(), tvy.copy(),
                          None if cov is None else tuple(c.copy() for c in cov), p_min, out))
        return out

    pose_manager.PoseManager.best_poses = recording
    scenario = ScenarioConfig(grid=10, area_m=250.0, rate=15.0, duration_s=duration, warmup_s=duration / 4, seed=1)
    Simulation(scenario).run()
    path.write_bytes(pickle.dumps(calls))
    print(f"recorded {len(calls):,} of {seen[0]:,} best_poses calls ({duration:g} s of the headline) in {path}")


def replay(path: Path, repeat: int) -> int:
    import numpy as np

    from acn_mw.layer2_positioning.mapping_engine import MappingEngine

    calls = pickle.loads(path.read_bytes())
    engines: dict[tuple, MappingEngine] = {}
    prepared = [(c[0], c[1], c[2], engines.setdefault(c[3], MappingEngine(*c[3])), *c[4:]) for c in calls]
    different = sum(poses.best_poses(*args) != out for poses, *args, out in prepared)
    best = float("inf")
    for _ in range(repeat):
        cpu0 = time.process_time()
        for poses, *args, _ in prepared:
            poses.best_poses(*args)
        best = min(best, time.process_time() - cpu0)
    print(f"{len(prepared):,} calls, {np.mean([len(c[4]) for c in prepared]):.2f} targets a call; "
          f"{different} with other poses than recorded; load average {os.getloadavg()[0]:.1f}")
    print(f"best_poses: {1e6 * best / len(prepared):.0f} µs CPU a call (best of {repeat})")
    kinds: dict[str, list[float]] = collections.defaultdict(list)
    for poses, *args, _ in prepared:
        camera, p_min, n = args[1], args[8], len(args[3])
        kind = ("replan" if p_min is not None else "schedule") + (", camera at rest" if camera[2] == camera[3] == 0
                                                                   else ", camera moving")
        kind += ", one target" if n == 1 else ", several targets"
        cpu0 = time.process_time()
        poses.best_poses(*args)
        kinds[kind].append(time.process_time() - cpu0)
    for kind, times in sorted(kinds.items()):
        print(f"  {kind}: {len(times):,} calls, {1e6 * sum(times) / len(times):.0f} µs a call")
    return 1 if different else 0


def against(path: Path, other_root: Path, repeat: int) -> int:
    """This pose manager and ``other_root``'s, alternately on every recorded call."""
    import importlib.util

    from acn_mw.layer2_positioning.mapping_engine import MappingEngine

    spec = importlib.util.spec_from_file_location(
        "other_pose_manager", other_root / "acn_mw" / "layer2_positioning" / "pose_manager.py")
    other = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = other  # dataclasses look their module up
    spec.loader.exec_module(other)
    engines: dict[tuple, MappingEngine] = {}
    pairs = []
    for poses, now, camera, drive, *arrays, _ in pickle.loads(path.read_bytes()):
        theirs = object.__new__(other.PoseManager)
        theirs.__dict__.update(poses.__dict__)
        pairs.append((poses, theirs, (now, camera, engines.setdefault(drive, MappingEngine(*drive)), *arrays)))
    mine = theirs_s = 0.0
    same = 0
    for _ in range(repeat):
        for poses, theirs, args in pairs:
            t0 = time.process_time()
            a = poses.best_poses(*args)
            t1 = time.process_time()
            b = theirs.best_poses(*args)
            theirs_s += time.process_time() - t1
            mine += t1 - t0
            same += [(p.target_index, p.x, p.y, p.capture_time) for p in a] == [
                (p.target_index, p.x, p.y, p.capture_time) for p in b]
    n = repeat * len(pairs)
    print(f"this {1e6 * mine / n:.0f} µs, {other_root}'s {1e6 * theirs_s / n:.0f} µs CPU a call: "
          f"ratio {mine / theirs_s:.3f}; {same} of {n} calls pick the same poses; load average {os.getloadavg()[0]:.1f}")
    return 0 if same == n else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--record", type=Path, metavar="FILE", help="run the headline and record calls here")
    group.add_argument("--replay", type=Path, metavar="FILE", help="replay the calls recorded here")
    parser.add_argument("--duration", type=float, default=120.0, help="simulated s to record (default 120)")
    parser.add_argument("--every", type=int, default=5, help="record every n-th call (default 5)")
    parser.add_argument("--repeat", type=int, default=3, help="timed passes over the calls (default 3)")
    parser.add_argument("--against", type=Path, metavar="DIR", help="with --replay: time DIR's pose manager "
                        "beside this one, call by call")
    args = parser.parse_args()
    if args.duration <= 0 or args.every < 1 or args.repeat < 1:
        parser.error("--duration must be > 0, --every and --repeat ≥ 1")
    if args.record:
        record(args.record, args.duration, args.every)
        return 0
    if not args.replay.is_file():
        print(f"bench_pose_manager: {args.replay} is not a file", file=sys.stderr)
        return 2
    if args.against is not None:
        if not (args.against / "acn_mw" / "layer2_positioning" / "pose_manager.py").is_file():
            print(f"bench_pose_manager: {args.against} holds no acn_mw/layer2_positioning/pose_manager.py",
                  file=sys.stderr)
            return 2
        return against(args.replay, args.against, args.repeat)
    return replay(args.replay, args.repeat)


if __name__ == "__main__":
    sys.exit(main())
