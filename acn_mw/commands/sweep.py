"""``acn sweep NAME --out DIR``: an experiment of the thesis's chapter 6, as CSV + PNG + markdown."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from pathlib import Path

from acn_mw.sim.experiments.common import Experiment


# Modules that define EXPERIMENTS: dict[str, Experiment].
EXPERIMENT_MODULES = (
    "acn_mw.sim.experiments.drofacn",
    "acn_mw.sim.experiments.beacon",
    "acn_mw.sim.experiments.saliency",
    "acn_mw.sim.experiments.sync_accuracy",
)


def experiments() -> dict[str, Experiment]:
    found: dict[str, Experiment] = {}
    for name in EXPERIMENT_MODULES:
        if importlib.util.find_spec(name) is not None:
            found.update(importlib.import_module(name).EXPERIMENTS)
    return found


def add_arguments(parser: argparse.ArgumentParser) -> None:
    known = experiments()
    listing = "\n".join(f"  {name:<20} {exp.help}" for name, exp in sorted(known.items()))
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "experiments:\n" + listing
    parser.add_argument("name", metavar="NAME", choices=sorted(known), help="experiment (listed below)")
    parser.add_argument("--out", required=True, help="directory for the CSV, PNG and markdown")
    parser.add_argument("--quick", action="store_true", help="fewer points and shorter runs (a smoke test)")
    parser.add_argument("--seed", type=int, default=1, help="base seed (default: 1)")


def run(args: argparse.Namespace) -> int:
    experiment = experiments()[args.name]
    out = Path(args.out)
    written = experiment.run(out, args.quick, args.seed)
    for path in written:
        print(path)
    if not written:
        print(f"acn sweep {args.name}: wrote nothing", file=sys.stderr)
        return 1
    return 0
