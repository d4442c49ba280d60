"""Same seed, same report: the simulator's reports of this code and of another checkout (issue 17).

An optimisation of the simulator or of the camera core must not change what a run computes.
This runs ``acn sim … --json`` for each reference scenario with this checkout's code and with
``DIR/acn_mw`` (``git archive BASE acn_mw | tar -x -C DIR``), in turn, and compares the two
reports key by key — every key but ``wall_seconds``. It prints one line per scenario (same, or
the keys that differ with both values) and exits 1 if any report differs.

    .venv/bin/python benchmarks/same_report.py --against /tmp/base
    .venv/bin/python benchmarks/same_report.py --against /tmp/base --only headline --duration 300
    .venv/bin/python benchmarks/same_report.py --against /tmp/base --cache /tmp/base-reports  # the other side once
    .venv/bin/python benchmarks/same_report.py --against /tmp/base --actions --only 3x3_c2c thesis_6x6

The scenarios: the headline (10×10, 15 ToIs/s), 6×6 with ENRA (spread 2.5 m), a 3×3 with
camera-to-camera loss 0.5, and a 5×5 parabolic with localization error 0.5 m, all seed 1.
``--cache DIR`` keeps the other checkout's reports (one file per scenario and flags) and reuses
them, so comparing a series of changes against one base runs the base once. ``--actions`` runs
each scenario in a child that also hashes every action every camera's core asked for, in order,
with its simulated time and every field (``actions_sha256``, ``actions``): a report can hide a
changed decision that happens to count the same, the hash cannot. ``thesis_6x6`` is the 6×6
with the thesis's DRofACN profile (``--set drofacn.profile=thesis``), not among the defaults.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCENARIOS = {
    "headline": ["--grid", "10x10", "--rate", "15"],
    "6x6_enra": ["--grid", "6x6", "--rate", "6", "--enra", "--spread", "2.5"],
    "3x3_c2c": ["--grid", "3x3", "--area", "75", "--rate", "1.5", "--loss-c2c", "0.5"],
    "5x5_parabolic": ["--grid", "5x5", "--rate", "4", "--trajectory", "parabolic", "--loc-error", "0.5"],
}
EXTRA = {"thesis_6x6": ["--grid", "6x6", "--rate", "6", "--set", "drofacn.profile=thesis"]}
"""Scenarios run only when named in ``--only``."""

HASHED_RUN = """
import argparse, hashlib, json, sys
from acn_mw.config.flags import add_scenario_arguments, scenario_from_args
from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.simulation import Simulation

parser = argparse.ArgumentParser()
add_scenario_arguments(parser, ScenarioConfig())
parser.add_argument("--json")
args = parser.parse_args(sys.argv[1:])
sim = Simulation(scenario_from_args(args, ScenarioConfig()))
digest, count = hashlib.sha256(), [0]

def hashed(execute):
    def run(k, action):
        digest.update(repr((sim.loop.now, k, action)).encode())
        count[0] += 1
        execute(k, action)
    return run

sim._execute_action = {kind: hashed(execute) for kind, execute in sim._execute_action.items()}
report = sim.run()
report.update(actions_sha256=digest.hexdigest(), actions=count[0])
with open(args.json, "w", encoding="utf-8") as out:
    json.dump(report, out)
"""
"""The child of ``--actions``: ``acn sim``'s scenario flags, the report and the actions' hash."""


def report(code: Path, args: list[str], out: Path, actions: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code))
    command = ["-c", HASHED_RUN] if actions else ["-m", "acn_mw", "sim", "--quiet"]
    subprocess.run([sys.executable, *command, *args, "--json", str(out)], env=env, cwd=code, check=True)
    return json.loads(out.read_text(encoding="utf-8"))


def differences(a, b, path: str = "") -> list[str]:
    """Where two reports differ (``wall_seconds`` left out), as ``key: a != b`` lines."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if key == "wall_seconds":
                continue
            out += differences(a.get(key), b.get(key), f"{path}.{key}" if path else key)
        return out
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, required=True, metavar="DIR", help="the other checkout (DIR/acn_mw)")
    parser.add_argument("--only", nargs="+", choices=sorted(SCENARIOS | EXTRA), help="these scenarios only")
    parser.add_argument("--duration", type=float, default=400.0, help="simulated span, s (default 400)")
    parser.add_argument("--warmup", type=float, default=100.0, help="warm-up, s (default 100)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--cache", type=Path, metavar="DIR", help="keep and reuse the other checkout's reports here")
    parser.add_argument("--actions", action="store_true", help="also compare a hash of every camera's actions")
    args = parser.parse_args()
    if not (args.against / "acn_mw").is_dir():
        print(f"same_report: {args.against}/acn_mw is not a directory", file=sys.stderr)
        return 2
    common = ["--duration", f"{args.duration:g}", "--warmup", f"{args.warmup:g}", "--seed", str(args.seed)]
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        scenarios = SCENARIOS | EXTRA
        for name in args.only or SCENARIOS:
            flags = scenarios[name] + common
            this = report(ROOT, flags, Path(tmp) / f"{name}.this.json", args.actions)
            key = "_".join(flags + (["actions"] if args.actions else [])).replace("-", "").replace("=", "")
            cached = args.cache / f"{name}_{key}.json" if args.cache else None
            if cached is not None and cached.is_file():
                other = json.loads(cached.read_text(encoding="utf-8"))
            else:
                other = report(args.against.resolve(), flags, Path(tmp) / f"{name}.other.json", args.actions)
                if cached is not None:
                    cached.parent.mkdir(parents=True, exist_ok=True)
                    cached.write_text(json.dumps(other), encoding="utf-8")
            diff = differences(this, other)
            speed = other["wall_seconds"] / this["wall_seconds"]
            if diff:
                failed += 1
                print(f"{name}: DIFFERENT in {len(diff)} key(s) (wall {speed:.2f}× the other's speed)")
                for line in diff[:20]:
                    print(f"    {line}")
            else:
                hashed = f", {this['actions']:,} actions alike" if args.actions else ""
                print(f"{name}: same report (targets {this['targets']}, TAR {this['tar']:.3f}, duplicates "
                      f"{this['duplicate_captures']}{hashed}; wall {this['wall_seconds']:.1f} s vs "
                      f"{other['wall_seconds']:.1f} s)", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
