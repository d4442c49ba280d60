"""Start-up CPU of the scene's processes: what importing their modules costs (issue 13).

    python benchmarks/bench_startup.py [--base DIR] [--runs 5]

For each module a scene process imports first, the CPU (user + system, ``resource.getrusage``
of the child) of ``python -c "import M"`` less that of ``python -c "pass"``, median of
``--runs``, and whether SciPy got loaded. ``--base DIR``: also for another copy of the package
(a folder holding ``acn_mw/``, e.g. ``git archive main acn_mw | tar -x -C DIR``), to compare.
The machine's load average is printed before and after: the figures are CPU, but a loaded
machine still slows them.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

MODULES = ("acn_mw.perceiver.process", "acn_mw.vision", "acn_mw.node, acn_mw.vision", "scipy.optimize")


def cpu(code: str, env: dict) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd="/")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, help="another copy of the package to compare with")
    parser.add_argument("--runs", type=int, default=5, help="runs per module (median)")
    args = parser.parse_args()
    here = Path(__file__).resolve().parents[1]
    copies = ([(f"{args.base}", args.base)] if args.base else []) + [("this tree", here)]
    print("load average", " ".join(f"{v:.2f}" for v in os.getloadavg()), flush=True)
    for label, path in copies:
        env = {**os.environ, "PYTHONPATH": str(path)}
        empty = statistics.median(cpu("pass", env) for _ in range(3))
        for module in MODULES:
            runs = [cpu(f"import {module}", env) - empty for _ in range(args.runs)]
            scipy = subprocess.run([sys.executable, "-c", f"import {module}, sys; print('scipy' in sys.modules)"],
                                   env=env, capture_output=True, text=True, cwd="/").stdout.strip()
            print(f"{label:>24}: import {module:<28} {statistics.median(runs):.2f} s CPU (min {min(runs):.2f}), "
                  f"SciPy loaded: {scipy}", flush=True)
    print("load average", " ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
