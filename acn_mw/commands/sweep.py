"""``acn sweep NAME --out DIR``: an experiment of the thesis's chapter 6, as CSV + PNG + markdown.

Its independent runs go to a local process pool (one worker per core), or with ``--executor dask
--scheduler ADDRESS`` to the workers of a Dask distributed cluster (``pip install
'acn_mw[cluster]'`` here and on every worker); the files are the same either way."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import sys
import tempfile
from pathlib import Path

from acn_mw.sim.experiments.common import ClusterError, Experiment, on_dask_cluster


SCHEDULER = re.compile(r"^(?:(?:tcp|tls)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):\d{1,5}$")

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
    parser.add_argument("--profile", action="append", choices=("robust", "thesis"), metavar="NAME",
                        help="run only this DRofACN profile (robust or thesis; repeatable); the other profile's "
                             "rows are kept from the CSV already in --out (DRofACN sweeps only)")
    parser.add_argument("--from-csv", action="store_true",
                        help="run nothing: redraw the plots and the markdown page from the CSV in --out")
    parser.add_argument("--executor", choices=("process", "dask"), default="process",
                        help="where the runs go: a local process pool, one worker per core (default), or a Dask "
                             "cluster (the extra acn_mw[cluster])")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="the Dask scheduler, e.g. tcp://10.0.0.5:8786 (with --executor dask)")


def _unwritable(out: Path) -> str | None:
    """Why the sweep could not write its files to ``out`` (made if missing), or None: asked before
    the runs, which may take hours, not after them."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def run(args: argparse.Namespace) -> int:
    experiment = experiments()[args.name]
    out = Path(args.out)
    if args.from_csv:
        if experiment.replot is None:
            print(f"acn sweep: {args.name} cannot be redrawn from its CSV (--from-csv)", file=sys.stderr)
            return 2
        if not (out / f"{args.name}.csv").is_file():
            print(f"acn sweep: no {out / (args.name + '.csv')} to redraw from", file=sys.stderr)
            return 1
        for path in experiment.replot(out):
            print(path)
        return 0
    problem = _unwritable(out)
    if problem:
        print(f"acn sweep: cannot write to --out {args.out}: {problem}", file=sys.stderr)
        return 2
    options = {}
    if args.profile:
        if not experiment.profiles:
            print(f"acn sweep: {args.name} has no DRofACN profiles to pick from (--profile {args.profile[0]})",
                  file=sys.stderr)
            return 2
        options["profiles"] = tuple(p for p in experiment.profiles if p in args.profile)
    if args.executor == "process":
        if args.scheduler is not None:
            print("acn sweep: --scheduler goes with --executor dask", file=sys.stderr)
            return 2
        written = experiment.run(out, args.quick, args.seed, **options)
    else:
        if args.scheduler is None:
            print("acn sweep: --executor dask needs --scheduler ADDRESS (e.g. tcp://HOST:8786)", file=sys.stderr)
            return 2
        if not SCHEDULER.match(args.scheduler):
            print(f"acn sweep: --scheduler {args.scheduler!r} is not a Dask scheduler address like tcp://HOST:8786",
                  file=sys.stderr)
            return 2
        try:
            with on_dask_cluster(args.scheduler) as client:
                print(f"acn sweep: {len(client.scheduler_info().get('workers', {}))} Dask workers at "
                      f"{args.scheduler}", file=sys.stderr)
                written = experiment.run(out, args.quick, args.seed, **options)
        except ClusterError as exc:
            print(f"acn sweep: {exc}", file=sys.stderr)
            return 1
    for path in written:
        print(path)
    if not written:
        print(f"acn sweep {args.name}: wrote nothing", file=sys.stderr)
        return 1
    return 0
