"""How well does a close-up look tell one person's close-ups from different people's? (issue 13)

    python benchmarks/bench_looks.py [--labels FILE] [--look stripes body box …] [--limits H …]
                                     [--window-frames N] [--apart-frames N] [--worst K] [--originals]

Reads a labelled set of real close-ups (default ``benchmarks/data/looks/labels.json``: 85 crops
of live ``acn up --scene vtest`` runs, 10 persons judged by eye, each entry the crop, the
detection box in it, the person, the vtest frame), computes each look the seen-before gate can
compare (``[seen_before] appearance``: :func:`~acn_mw.layer0_sensing.people.stripes_look`,
:func:`~acn_mw.layer0_sensing.people.body_look`, :func:`~acn_mw.layer0_sensing.people.box_look`)
and the Hellinger distances of the pairs the gate could judge: both within ``--window-frames``
(600 frames: the gate's 60 s window at vtest's 10 fps); one person's pairs only when at least
``--apart-frames`` apart (10: a second later, not the same instant seen by two runs). Prints
per look the ROC AUC (the chance that one person's pair lies closer than a different persons'
pair), the share of one person's pairs within each ``--limits`` (a second close-up the gate
would suppress) and the number of different persons' pairs within it (lookalikes the gate then
relies on time and position to tell apart), the limit at 1 % and 5 % of different persons'
pairs with the share of one person's pairs under it, and the CPU time of one look.
``--worst K``: the K farthest pairs of one person and the K closest of different people.
``--originals``: each close-up as the node had it, full resolution (the capture store's JPEG
and its sidecar's box, at each entry's ``source``: only on the machine that kept the stores),
instead of the set's crops shrunk to 32 px: a look the node computes should come out the same.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from acn_mw.layer0_sensing import people
from acn_mw.layer2_positioning.tracker import hellinger

LABELS = Path(__file__).parent / "data" / "looks" / "labels.json"


MARGIN = 0.3
"""``[vision] margin`` of the runs the set comes from: the stored crop around the detection box."""


def load(labels: Path, originals: bool = False) -> list[dict]:
    """The labelled close-ups, each with its ``crop`` image read (``originals``: the store's
    full-resolution crop, its ``box`` the sidecar's, in the crop)."""
    entries = json.loads(labels.read_text())
    for entry in entries:
        path = Path(entry["source"] + ".jpg") if originals else labels.parent / entry["image"]
        entry["crop"] = cv2.imread(str(path))
        if entry["crop"] is None:
            raise FileNotFoundError(f"{path}: not an image")
        if originals:
            x, y, w, h = json.loads(Path(entry["source"] + ".json").read_text())["box"]
            entry["box"] = [x - max(0, math.floor(x - MARGIN * h)), y - max(0, math.floor(y - MARGIN * h)), w, h]
    return entries


def pairs(entries: list[dict], looks: list, window_frames: int = 600,
          apart_frames: int = 10) -> tuple[list[tuple[float, int, int]], list[tuple[float, int, int]]]:
    """(distance, i, j) of one person's pairs and of different persons' pairs the gate could judge."""
    same, different = [], []
    for i, j in itertools.combinations(range(len(entries)), 2):
        apart = abs(entries[i]["frame"] - entries[j]["frame"])
        if apart > window_frames or len(looks[i]) != len(looks[j]) or not len(looks[i]):
            continue
        d = float(hellinger(looks[i], looks[j]))
        if entries[i]["person"] != entries[j]["person"]:
            different.append((d, i, j))
        elif apart >= apart_frames:
            same.append((d, i, j))
    return same, different


def separation(same: list[float], different: list[float]) -> float:
    """ROC AUC: the chance that one person's pair lies closer than a different persons' (ties ½)."""
    s, d = np.asarray(same)[:, None], np.asarray(different)[None, :]
    return float(np.mean((s < d) + 0.5 * (s == d)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--labels", type=Path, default=LABELS, help="labelled close-ups (JSON, default: %(default)s)")
    parser.add_argument("--look", nargs="+", choices=sorted(people.LOOKS), default=["stripes", "body", "box"])
    parser.add_argument("--limits", type=float, nargs="+", default=[0.35, 0.45, 0.5])
    parser.add_argument("--window-frames", type=int, default=600)
    parser.add_argument("--apart-frames", type=int, default=10)
    parser.add_argument("--worst", type=int, default=0, metavar="K")
    parser.add_argument("--originals", action="store_true", help="the stores' full-resolution crops instead")
    args = parser.parse_args(argv)
    try:
        entries = load(args.labels, args.originals)
    except (OSError, ValueError, KeyError) as exc:
        print(f"bench_looks: {args.labels}: {exc}", file=sys.stderr)
        return 2
    print(f"{len(entries)} close-ups of {len(Counter(e['person'] for e in entries))} persons ({args.labels})")
    for name in args.look:
        look_of = people.LOOKS[name]
        start = time.thread_time()
        looks = [np.asarray(look_of(e["crop"], tuple(e["box"]))) for e in entries]
        cost_ms = 1000 * (time.thread_time() - start) / len(entries)
        same, different = pairs(entries, looks, args.window_frames, args.apart_frames)
        s, d = np.array([p[0] for p in same]), np.sort([p[0] for p in different])
        within = "; ".join(f"≤ {t:g}: one person's {np.mean(s <= t):.2f}, different {int(np.sum(d <= t))}"
                           for t in args.limits)
        at = "; ".join(f"{int(100 * q)} % different ≤ {d[int(q * len(d))]:.2f}: one person's "
                       f"{np.mean(s <= d[int(q * len(d))]):.2f}" for q in (0.01, 0.05))
        print(f"{name}: AUC {separation(s, d):.3f} ({len(s)} one person's pairs, {len(d)} different); "
              f"{within}; {at}; {cost_ms:.1f} ms CPU a look")
        if args.worst:
            def tell(p):
                i, j = entries[p[1]], entries[p[2]]
                return f"{p[0]:.2f} {i['person']}@{i['frame']}–{j['person']}@{j['frame']}"
            print("  farthest one person's:", ", ".join(tell(p) for p in sorted(same, reverse=True)[:args.worst]))
            print("  closest different:", ", ".join(tell(p) for p in sorted(different)[:args.worst]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
