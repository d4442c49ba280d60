"""How far apart are the colours of one person's close-ups, and of different people's? (issue 13)

    python benchmarks/bench_looks.py STORE … [--same A:B …] [--region L,R,T,B …] [--look box|body]

Reads capture stores (``acn up --scene vtest --captures STORE``), takes each close-up's
detection box from its sidecar (``box``, in the camera image; the crop is that box widened by
``[vision] margin`` of its height), and computes the colour histogram the seen-before gate
compares (:func:`acn_mw.layer0_sensing.people.box_look`) over each ``--region`` of the box
(shares of its width and height; default: the current :data:`~acn_mw.layer0_sensing.people.BOX_LOOK`),
or with ``--look body`` the person's own pixels in it (:func:`~acn_mw.layer0_sensing.people.body_look`,
GrabCut; the region is then the part below the head it keeps). Also prints the CPU time of one look.
``--same A:B`` names two close-ups of one person as you judged them on the contact sheet,
``K/TARGET`` each (K: the store's place on the command line, from 0). Prints, per region, the
Hellinger distances of those pairs and, of every other pair of close-ups within one store (not
all of them different people), how many lie within each threshold.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import cv2
import numpy as np

from acn_mw.capture_store import list_captures
from acn_mw.layer0_sensing import people
from acn_mw.layer2_positioning.tracker import hellinger

MARGIN = 0.3
"""``[vision] margin`` of the scene's nodes: the crop around the detection box."""


def close_ups(stores: list[str]) -> dict[tuple[int, int], tuple[np.ndarray, tuple[float, float, float, float]]]:
    out = {}
    for k, store in enumerate(stores):
        for capture in list_captures(store):
            image = cv2.imread(str(capture.image))
            x, y, w, h = capture.sidecar["box"]
            x0, y0 = max(0, math.floor(x - MARGIN * h)), max(0, math.floor(y - MARGIN * h))
            out[(k, capture.target_id)] = (image, (x - x0, y - y0, w, h))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stores", nargs="+", help="capture stores")
    parser.add_argument("--same", nargs="*", default=[], metavar="K/T:K/T", help="two close-ups of one person")
    parser.add_argument("--region", nargs="*", default=[",".join(map(str, people.BOX_LOOK))], metavar="L,R,T,B")
    parser.add_argument("--thresholds", type=float, nargs="*", default=[0.3, 0.35, 0.4])
    parser.add_argument("--look", choices=["box", "body"], default="body", help="the box's colours or the person's own")
    args = parser.parse_args()
    shots = close_ups(args.stores)
    same = []
    for text in args.same:
        a, b = (tuple(int(v) for v in side.split("/")) for side in text.split(":"))
        for key in (a, b):
            if key not in shots:
                parser.error(f"--same {text}: no close-up {key[0]}/{key[1]}")
        same.append((a, b))
    alike = {frozenset(p) for p in same}
    for region in args.region:
        people.BOX_LOOK = tuple(float(v) for v in region.split(","))
        look_of = getattr(people, f"{args.look}_look")
        start = time.thread_time()
        looks = {key: np.asarray(look_of(image, box)) for key, (image, box) in shots.items()}
        cost_ms = 1000 * (time.thread_time() - start) / max(1, len(shots))
        pairs = [round(float(hellinger(looks[a], looks[b])), 2) for a, b in same]
        others = sorted(float(hellinger(looks[a], looks[b])) for a, b in itertools.combinations(looks, 2)
                        if a[0] == b[0] and frozenset((a, b)) not in alike)
        within = ", ".join(f"≤ {t:g}: {sum(o <= t for o in others)}" for t in args.thresholds)
        print(f"{args.look} colours, region {region}: one person's pairs {pairs}; other pairs within a store "
              f"{len(others)} ({within}); {cost_ms:.1f} ms CPU a look")


if __name__ == "__main__":
    main()
