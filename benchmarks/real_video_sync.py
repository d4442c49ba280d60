"""Issue 7 / 16 goals: ACFSync mode 2 on real (and moving-camera) video with a known offset.

    .venv/bin/python benchmarks/real_video_sync.py [--out DIR] [--shifts=-12,25,3,7] [--seeds 1,2]
        [--source vtest.avi|Megamind.avi|tree.avi|moving-qcif|moving-cif] [--motion similarity|homography|none]

A = the source re-encoded; B = a second view made from it (crop, perspective warp, Gaussian
noise, MPEG-4 re-encoding) lagging by a known shift. Sources: OpenCV's samples from Debian's
opencv-doc (fetched once, see acn_mw/sim/sample_video.py) — vtest.avi (people walking, a still
camera), Megamind.avi (a film scene, the camera moving and cutting, 11 s), tree.avi (a tree
and a hand, 4.5 s) — or a rendering of the thesis's scene by a swaying, shaking camera
(moving-qcif: 4 s at 176×144, a small walker; moving-cif: 10 s at 352×288; the camera up to
~9 px per frame at 352 px wide). For a moving camera (and with --trim) both videos are cut
from the source instead of padding B's start. Runs the analysis of ``acn sync offset`` and
prints, per pair, the offset found, the certainty and the share of events within ±1 frame.
The last pair is left in --out for ``acn sync offset DIR/a.mp4 DIR/b.mp4 --json``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from acn_mw.commands.sync_offset import NoOffset, build_namespace, measure
from acn_mw.sim.sample_video import SAMPLES, lagged_pair, make_pair, write_video
from acn_mw.sim.scenes import CameraMotion, View, circle_camera, watch_scene

RENDERED = ("moving-qcif", "moving-cif")


def rendered_pair(out: Path, source: str, shift: int, seed: int, **view) -> tuple[Path, Path]:
    if source == "moving-qcif":
        scene = watch_scene(1, stop_at_s=1.2, start_x=-1.8)
        camera = circle_camera(0.0, width=176, height=144)
        motion = CameraMotion(sway_px=(35.0, 10.0), period_frames=25.0, seed=seed)
        n = 100
    else:
        scene = watch_scene(1, stop_at_s=2.0)
        camera = circle_camera(0.0)
        motion = CameraMotion(seed=seed)
        n = 250
    frames = list(View(scene, camera, noise_sigma=2, seed=seed, motion=motion).frames(n + abs(shift)))
    a, b = lagged_pair(frames, shift, np.random.default_rng(seed), **view)
    out.mkdir(parents=True, exist_ok=True)
    return write_video(out / "a.mp4", a[:n], 25.0), write_video(out / "b.mp4", b[:n], 25.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="vtest_pair", help="directory for a.mp4 and b.mp4 (default: vtest_pair)")
    parser.add_argument("--shifts", default="-12,25,3,7", help="shifts of B, frames; the last pair stays in --out")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--source", default="vtest.avi", choices=SAMPLES + RENDERED)
    parser.add_argument("--trim", action="store_true", help="cut both videos from the source (no padded start)")
    parser.add_argument("--motion", default="similarity", choices=("similarity", "homography", "none"),
                        help="acn sync offset --motion (default similarity)")
    parser.add_argument("--eq59", action="store_true", help="Eq. 5.9 as written (no mean removal)")
    parser.add_argument("--crop", type=float, default=0.15, help="share of each side cut off (default 0.15)")
    parser.add_argument("--warp", type=float, default=0.06, help="corner displacement of the warp (default 0.06)")
    parser.add_argument("--noise", type=float, default=4.0, help="σ of the Gaussian noise (default 4)")
    args = parser.parse_args()
    view = dict(crop=args.crop, warp=args.warp, noise_sigma=args.noise)
    total = within = pairs = right = 0
    for seed in (int(s) for s in args.seeds.split(",")):
        for shift in (int(s) for s in args.shifts.split(",")):
            if args.source in RENDERED:
                a, b = rendered_pair(Path(args.out), args.source, shift, seed, **view)
            else:
                a, b = make_pair(Path(args.out), shift, seed=seed, source=args.source, trim=args.trim, **view)
            t0 = time.perf_counter()
            pairs += 1
            try:
                out = measure(build_namespace(str(a), str(b), eq59=args.eq59, motion=args.motion))
            except NoOffset as exc:
                print(f"seed {seed} shift {shift:+4d}: no offset: {exc}")
                continue
            events = out["events"]
            good = sum(abs(e["offset_frames"] - shift) <= 1 for e in events)
            total += len(events)
            within += good
            right += abs(out["offset_frames"] - shift) <= 1
            print(f"seed {seed} shift {shift:+4d}: found {out['offset_frames']:+4d} (sub-frame {out['offset_subframe']:+.2f}), "
                  f"certainty {out['certainty']}, events {good}/{len(events)} within ±1 frame "
                  f"({time.perf_counter() - t0:.1f} s for {out['frames_a']} + {out['frames_b']} frames)")
    print(f"source {args.source}; view: crop {args.crop}, warp {args.warp}, noise σ {args.noise}; motion {args.motion}; "
          f"correlation {'Eq. 5.9 as written' if args.eq59 else 'mean removed'}")
    print(f"all pairs: offset right (±1) in {right}/{pairs}; {within}/{total} events within ±1 frame = "
          f"{within / max(total, 1):.1%} (goal ≥ 90 %)")
    print(f"try it: acn sync offset {Path(args.out) / 'a.mp4'} {Path(args.out) / 'b.mp4'} --json")


if __name__ == "__main__":
    main()
