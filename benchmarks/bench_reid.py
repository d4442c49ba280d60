"""One person, one target id? The perceiver's re-identification, counted against ground truth (issue 13).

    python benchmarks/bench_reid.py [--seconds 60] [--people 16] [--seeds 1 2 3] [--fps 10] [--carts N]
                                    [--vtest [--every K …]]

A track that breaks (a person hidden behind a panel or another person for longer than the
tracker's ``max_coast_s``) comes back as a new track. Unless the perceiver hands the lost
track's target id to it, the cameras see a new target and capture the same person again
(Theorem 2 is exactly-once per target id, not per person).

**Rendered crowd** (:func:`acn_mw.sim.people_video.crowd_scene`, CIF at ``--fps``, the real
motion detector and :class:`~acn_mw.perceiver.core.PerceiverCore`): every request (TIM) is
matched to the nearest walker at its t_occ (within 1.5 m), and each target id to the walker
most of its requests are about. Printed per re-identification mode — ``off``
(``reassociate_s = 0``), ``previous`` (position and time within 3 s and 1.5 m, no colours:
close to the gate before the colours came, which had no uncertainty gate), ``position`` (the
default gates of time and position, no colours: ``reassociate_look = 1``), ``appearance``
(position, time and the colour histogram: the default):

- ``people``: walkers requested at least once; ``ids``: target ids requested;
- ``people_multi_id``: walkers requested under more than one target id — each one a person
  the network would capture more than once (``extra_ids``: how many ids beyond the first);
- ``ids_mixed``: ids whose requests are about more than one walker (≥ 20 % of them about
  another one) — a hand-over to the wrong person, who then goes uncaptured;
- ``handovers``: ids handed over by the perceiver (``PerceiverCore.reassociated``);
- ``merged``: tracks merged into another of the same person (``PerceiverCore.merged``; the
  ``merge`` mode is the default, the others have ``merge_m = 0``).

``--carts N``: N of each crowd's walkers push a trolley (a second blob beside the person).

``--vtest``: the same modes on OpenCV's vtest.avi (the scene's perceiver config; no ground
truth: ids requested and hand-overs only — compare with the contact sheet by eye).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import cv2
import numpy as np

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.people import MotionDetector
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.perceiver.core import PerceiverCore
from acn_mw.sim.people_video import crowd_scene, identities

FPS = 10.0
T0 = 1000.0
MODES = {"off": {"reassociate_s": 0.0, "merge_m": 0.0},
         "previous": {"reassociate_s": 3.0, "reassociate_m": 1.5, "reassociate_look": 1.0, "merge_m": 0.0},
         "position": {"reassociate_look": 1.0, "merge_m": 0.0}, "appearance": {"merge_m": 0.0}, "merge": {}}


def detect_crowd(seconds: float, people: int, seed: int, fps: float = FPS, carts: int = 0) -> tuple[list[list], object]:
    """The motion detector's detections in each frame of a rendered crowd, and the crowd."""
    scene = crowd_scene(seconds, people, seed=seed, carts=carts)
    rng = np.random.default_rng(seed + 100)
    detector = MotionDetector(fps=fps)
    return [detector.detect(scene.render(k / fps, rng)) for k in range(int(seconds * fps))], scene


def run(found: list[list], cfg: PerceiverConfig, fps: float = FPS) -> tuple[PerceiverCore, list]:
    """The perceiver's core over the detections of each frame; its requests with their video times."""
    core = PerceiverCore(cfg, GroundHomography(cfg.homography.matrix))
    sent = []
    for k, detections in enumerate(found):
        core.on_frame(T0 + k / fps, detections)
        sent.extend((k / fps, tim) for tim in core.requests())
    return core, sent


def crowd(args: argparse.Namespace) -> None:
    totals: dict[str, Counter] = {mode: Counter() for mode in MODES}
    for seed in args.seeds:
        found, scene = detect_crowd(args.seconds, args.people, seed, args.fps, args.carts)
        for mode, change in MODES.items():
            cfg = PerceiverConfig.model_validate({"id": 1, "f_p_hz": 1.0, "source": {"uri": "crowd.avi"},
                                                  "homography": {"matrix": scene.camera.homography.tolist()},
                                                  "tracker": change})
            start = time.perf_counter()
            core, sent = run(found, cfg, args.fps)
            s = identities(sent, scene)
            s["handovers"] = core.reassociated
            s["merged"] = core.merged
            totals[mode].update(s)
            print(f"seed {seed} {mode:>10}: " + ", ".join(f"{k} {v}" for k, v in s.items())
                  + f" ({time.perf_counter() - start:.1f} s)", flush=True)
    print(f"crowd: {len(args.seeds)} seeds × {args.people} walkers ({args.carts} pushing a trolley) × "
          f"{args.seconds:g} s at {args.fps:g} fps, totals:")
    for mode, c in totals.items():
        print(f"  {mode:>10}: " + ", ".join(f"{k} {c[k]}" for k in ("people", "ids", "people_multi_id", "extra_ids",
                                                                      "ids_mixed", "ids_not_a_person", "handovers",
                                                                      "merged")))


def vtest(every: list[int]) -> None:
    from acn_mw.commands.scene import perceiver_config
    from acn_mw.config.node import ZenohSection
    from acn_mw.layer0_sensing.people import open_detector
    from acn_mw.layer0_sensing.video import VideoReader
    from acn_mw.sim.sample_video import vtest_path

    base = perceiver_config(str(vtest_path()), ZenohSection(connect=["tcp/127.0.0.1:7447"]), "acn", 0.0)
    detector = open_detector("motion", fps=FPS, **base.detector.model_dump(exclude={"kind"}))
    with VideoReader(str(vtest_path())) as video:
        found = [detector.detect(image) for image in video]
    for step, mode in ((step, mode) for step in every for mode in MODES):
        data = base.model_dump(mode="json")
        data["tracker"].update(MODES[mode])
        cfg = PerceiverConfig.model_validate(data)
        core, sent = run(found[::step], cfg, FPS / step)
        print(f"vtest every {step}. frame {mode:>10}: ids requested {len({tim.target_id for _, tim in sent})}, handovers "
              f"{core.reassociated}, merged {core.merged}, tracks started {core.tracker.started}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="length of each rendered crowd (s)")
    parser.add_argument("--people", type=int, default=16, help="walkers per crowd")
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3], help="crowds to render (none: no crowd)")
    parser.add_argument("--fps", type=float, default=FPS, help="frame rate of the rendered crowds (default 10)")
    parser.add_argument("--carts", type=int, default=0, help="walkers per crowd pushing a trolley (default 0)")
    parser.add_argument("--vtest", action="store_true", help="also run the modes on vtest.avi")
    parser.add_argument("--every", type=int, nargs="+", default=[1], metavar="K",
                        help="--vtest: track every K-th frame only, as a perceiver under load (default 1)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    if args.seeds:
        crowd(args)
    if args.vtest:
        vtest(args.every)


if __name__ == "__main__":
    main()
