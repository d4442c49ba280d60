"""Issue 7 goal: ≥ 90 % of events within ±1 frame on a real video with a known offset.

    .venv/bin/python benchmarks/real_video_sync.py [--out DIR] [--shifts=-12,25,3,7] [--seeds 1,2]

A = OpenCV's vtest.avi (people walking; fetched from Debian's opencv-doc once, see
acn_mw/sim/sample_video.py) re-encoded; B = a second view made from it (crop, perspective
warp, Gaussian noise, MPEG-4 re-encoding) lagging by a known shift. Runs the analysis of
``acn sync offset`` and prints, per pair, the offset found, the certainty and the share of
events within ±1 frame. The last pair is left in --out for ``acn sync offset DIR/a.mp4
DIR/b.mp4 --json``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


from acn_mw.commands.sync_offset import build_namespace, measure
from acn_mw.sim.sample_video import make_pair


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="vtest_pair", help="directory for a.mp4 and b.mp4 (default: vtest_pair)")
    parser.add_argument("--shifts", default="-12,25,3,7", help="shifts of B, frames; the last pair stays in --out")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--eq59", action="store_true", help="Eq. 5.9 as written (no mean removal)")
    parser.add_argument("--crop", type=float, default=0.15, help="share of each side cut off (default 0.15)")
    parser.add_argument("--warp", type=float, default=0.06, help="corner displacement of the warp (default 0.06)")
    parser.add_argument("--noise", type=float, default=4.0, help="σ of the Gaussian noise (default 4)")
    args = parser.parse_args()
    total = within = 0
    for seed in (int(s) for s in args.seeds.split(",")):
        for shift in (int(s) for s in args.shifts.split(",")):
            a, b = make_pair(Path(args.out), shift, seed=seed, crop=args.crop, warp=args.warp, noise_sigma=args.noise)
            t0 = time.perf_counter()
            out = measure(build_namespace(str(a), str(b), eq59=args.eq59))
            events = out["events"]
            good = sum(abs(e["offset_frames"] - shift) <= 1 for e in events)
            total += len(events)
            within += good
            print(f"seed {seed} shift {shift:+4d}: found {out['offset_frames']:+4d} (sub-frame {out['offset_subframe']:+.2f}), "
                  f"certainty {out['certainty']}, events {good}/{len(events)} within ±1 frame "
                  f"({time.perf_counter() - t0:.1f} s for {out['frames_a']} + {out['frames_b']} frames)")
    print(f"view: crop {args.crop}, warp {args.warp}, noise σ {args.noise}; correlation "
          f"{'Eq. 5.9 as written' if args.eq59 else 'mean removed'}")
    print(f"all pairs: {within}/{total} events within ±1 frame = {within / max(total, 1):.1%} (goal ≥ 90 %)")
    print(f"try it: acn sync offset {Path(args.out) / 'a.mp4'} {Path(args.out) / 'b.mp4'} --json")


if __name__ == "__main__":
    main()
