"""Upper bound of the TAR of fixed (pan-only) cameras, from geometry alone (docs/results.md, ptz).

A fixed camera captures a target only if, at some instant after the target became salient
(plus one request period, to know its velocity), Q(d, β) of Eq. 5.4 exceeds q_min. This script
counts the headline scenario's targets (seed 1) for which such an instant exists at any camera
of the 10×10 grid — no scheduling, no busy cameras — so the simulator's ptz TAR can be no
higher. ``--zoom Z`` models a zoom lens: d_max (Eq. 4.1) and the distance coefficient c1 scale
with Z. ``--in-range`` adds Alg. 3's rule that the target be inside the camera's actuation
range A_r (12.5 m) at the capture; ``--sensing`` bounds d by the perceiver's sensing radius.

    .venv/bin/python docs/results/ptz_bound.py --zoom 1 3 6 [--in-range]
"""

import argparse
import math

import numpy as np

from acn_mw.config.scenario import ScenarioConfig
from acn_mw.sim.targets import TargetPopulation


def bound(zoom: float, sensing_m: float, in_range: bool, samples: int) -> float:
    sc = ScenarioConfig(seed=1)  # the headline: 10×10 over 250 m, 15 ToIs/s, 800 s after 200 s
    pop = TargetPopulation.generate(sc, np.random.default_rng(sc.seed))
    counted = np.flatnonzero((pop.start >= sc.warmup_s) & (pop.exit <= sc.duration_s))[:samples]
    step = sc.area_m / sc.grid
    cams = np.array([(step * (i + 0.5), step * (j + 0.5)) for i in range(sc.grid) for j in range(sc.grid)])
    c1 = math.log(sc.quality.q_min) / (zoom * 7.9) ** 2
    c2 = sc.quality.c2
    reach = min(sensing_m, sc.actuation_radius_m if in_range else math.inf)
    hits = 0
    for i in counted:
        ts = np.arange(pop.salient[i] + 1.0 / sc.perceiver_rate_hz, pop.exit[i], 0.25)
        x, y, vx, vy = pop.state(np.full(ts.size, i), ts)
        dx, dy = cams[:, 0:1] - x, cams[:, 1:2] - y
        d = np.hypot(dx, dy)
        cos_beta = (dx * vx + dy * vy) / np.maximum(d * np.hypot(vx, vy), 1e-9)
        beta = np.degrees(np.arccos(np.clip(cos_beta, -1.0, 1.0)))
        q = np.exp(c1 * d * d + c2 * beta * beta)
        hits += bool(np.any((q > sc.quality.q_min) & (d <= reach)))
    return hits / counted.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--zoom", type=float, nargs="+", default=[1.0])
    parser.add_argument("--sensing", type=float, default=25.0, help="perceiver sensing radius, m (default 25)")
    parser.add_argument("--in-range", action="store_true", help="the target must be inside A_r at the capture")
    parser.add_argument("--samples", type=int, default=3000, help="counted targets examined (default 3000)")
    args = parser.parse_args()
    for zoom in args.zoom:
        print(f"zoom {zoom:g}: TAR bound {bound(zoom, args.sensing, args.in_range, args.samples):.3f}")


if __name__ == "__main__":
    main()
