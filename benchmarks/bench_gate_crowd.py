"""The seen-before gate's lock on a synthetic crowd: what one close-up's judgement costs (issue 13).

    python benchmarks/bench_gate_crowd.py [--persons 10 25 50] [--extra 15] [--requests 600] [--matches 10] [--looks 3]
                                          [--code DIR]

For each crowd size: ``persons`` + ``extra`` target ids, each requested by one perceiver at
10 Hz for ``requests`` / 10 s, each walking a straight line at up to 1 m/s in a 30 × 30 m
square. ``persons`` of them were captured (a sighting each) and then lost, at a random
instant of the last half of the requests, so a walk may have taken them anywhere; they wear
one of ``looks`` colour histograms (64 bins, a tenth of noise each), so most pass the
colours and the tracks must tell them apart — the gate's dearest case. Then ``matches``
close-ups of the other ids (tracked throughout) are judged, each as :meth:`Vision._seen_before`
does under the gate's lock: :meth:`SeenBefore.match` then :meth:`SeenBefore.heard`. Printed:
the lock held per close-up (median, max), the CPU per request heard, and how many of the
close-ups were found seen before (the same on any code: a check that both judge alike).

``--code DIR``: import ``acn_mw`` from DIR instead (e.g. an older checkout, to compare; the
ratio of two runs beside each other is what holds under load). Sans-IO, one process, one core.

Goal (issue 13): the lock held < 50 ms per match at 25 persons.
"""

from __future__ import annotations

import argparse
import sys
import time


def crowd(persons: int, extra: int, requests: int, matches: int, looks: int) -> dict:
    import numpy as np

    from acn_mw.config.vision import SeenBeforeSection
    from acn_mw.layer1_comm.wire import NO_CAMERA, TIM, timestamp_ms
    from acn_mw.layer2_positioning.seen_before import SeenBefore, Sighting

    rng = np.random.default_rng(1)
    gate = SeenBefore(SeenBeforeSection())
    start, period = 40.0, 0.1
    now = start + requests * period
    walks = [(rng.uniform(0, 30), rng.uniform(0, 30), rng.uniform(-1, 1), rng.uniform(-1, 1))
             for _ in range(persons + extra)]
    lost = [start + period * rng.integers(requests // 2, requests) for _ in range(persons)] + [now] * extra
    dress = rng.dirichlet(np.ones(64), looks)

    def look(k: int):
        return 0.9 * dress[k % looks] + 0.1 * rng.dirichlet(np.ones(64))

    heard_s = []
    for j in range(requests):  # one frame's requests after the other, as a perceiver sends them
        t = start + j * period
        for k, (x0, y0, vx, vy) in enumerate(walks):
            if t > lost[k]:
                continue
            tim = TIM(k, NO_CAMERA, round((x0 + vx * (t - start)) * 1000), round((y0 + vy * (t - start)) * 1000),
                      round(vx * 1000), round(vy * 1000), timestamp_ms(t), 0, 0)
            t0 = time.process_time()
            gate.requested(t, tim, 0)
            heard_s.append(time.process_time() - t0)
    for k in range(persons):
        x0, y0, vx, vy = walks[k]
        ts = lost[k] - 1
        gate.heard(now, Sighting(k, 1 + k % 4, x0 + vx * (ts - start), y0 + vy * (ts - start), ts, look(k)))
    held, found = [], 0
    for k in range(persons, persons + min(matches, extra)):
        x0, y0, vx, vy = walks[k]
        here = x0 + vx * (now - start), y0 + vy * (now - start)
        t0 = time.perf_counter()
        mine = look(k)
        match = gate.match(now, k, here[0], here[1], now, mine, 0)
        gate.heard(now, Sighting(k, 0, here[0], here[1], now, mine), None if match is None else match.person,
                   judged=True)
        held.append(time.perf_counter() - t0)
        found += match is not None
    return {"held_ms": np.array(held) * 1000, "heard_us": np.array(heard_s) * 1e6, "found": found}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--persons", type=int, nargs="+", default=[10, 25, 50], help="persons captured (each size)")
    parser.add_argument("--extra", type=int, default=15, help="ids tracked but not captured (judged ones among them)")
    parser.add_argument("--requests", type=int, default=600, help="requests per id (10 Hz)")
    parser.add_argument("--matches", type=int, default=10, help="close-ups judged per size")
    parser.add_argument("--looks", type=int, default=3, help="colour histograms the crowd wears")
    parser.add_argument("--code", help="import acn_mw from this directory")
    args = parser.parse_args()
    if min(args.persons) < 1 or args.extra < 1 or args.requests < 2 or args.matches < 1 \
            or args.looks < 1:
        parser.error("--persons, --extra, --matches and --looks must be at least 1, --requests at least 2")
    if args.code:
        sys.path.insert(0, args.code)
    import numpy as np

    import acn_mw

    print(f"acn_mw from {list(acn_mw.__path__)[0]}")
    print(f"{'persons':>7} {'ids':>4} {'requests':>8}  {'lock held per match ms: median':>30} {'max':>8}"
          f"  {'per request heard us: median':>28} {'p99':>6}  seen before")
    for persons in args.persons:
        r = crowd(persons, args.extra, args.requests, args.matches, args.looks)
        print(f"{persons:7d} {persons + args.extra:4d} {args.requests:8d}  {np.median(r['held_ms']):30.2f} "
              f"{r['held_ms'].max():8.2f}  {np.median(r['heard_us']):28.1f} {np.percentile(r['heard_us'], 99):6.1f}"
              f"  {r['found']} of {len(r['held_ms'])}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
