"""Perceiver figures on OpenCV's vtest.avi (issue 13): frames per second on one core, detector cost.

    python benchmarks/bench_perceiver.py [--frames N] [--look DIR]

For CIF (352×288) and 4CIF (704×576) — vtest's 768×576 frames resized to each — prints:

- the whole perceiver per frame on one core (``cv2.setNumThreads(1)``): the motion
  detector, the ground mapping and the tracker (:class:`PerceiverCore`), decoding excluded;
  frames per second, and the share of a 10 fps budget it uses;
- the HOG detector on whole frames (the alternative the perceiver does not use);
- one *confirmation*: :meth:`HogDetector.confirm` on a camera frame crop around a person
  (the persons of the motion detector's boxes, as a camera's prediction would give them).

``--look DIR`` writes the sampled frames (100, 250, 400, 550, 700) at 4CIF with the motion
detector's boxes (green) and the tracker's confirmed tracks (ids) — to count the people by
eye against what was found. Figures are medians over the frames of the CPU time of the one
thread that does the work (OpenCV runs in it with one thread), so other load on the machine
stretches them less than wall time would (it still costs cache); the line "wall" gives the
wall-clock figure of the whole pass for comparison.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from acn_mw.config.perceiver import PerceiverConfig
from acn_mw.layer0_sensing.people import HogDetector, MotionDetector
from acn_mw.layer0_sensing.video import VideoReader
from acn_mw.layer2_positioning.homography import GroundHomography
from acn_mw.perceiver.core import PerceiverCore
from acn_mw.sim.sample_video import vtest_path

SIZES = {"CIF": (352, 288), "4CIF": (704, 576)}
SAMPLES = (100, 250, 400, 550, 700)
FPS = 10.0


def frames(limit: int) -> list[np.ndarray]:
    with VideoReader(str(vtest_path())) as video:
        out = []
        for image in video:
            out.append(image)
            if len(out) >= limit:
                break
        return out


def vtest_homography(width: int, height: int) -> GroundHomography:
    """A plausible ground plane for vtest's view (a camera ~8 m up, looking down ~30°): the
    mapping only has to be smooth and finite for the timing."""
    s = width / 768
    image = np.array([[60, 560], [740, 560], [560, 120], [200, 130]], float) * [s, height / 576]
    ground = np.array([[-6, 0], [6, 0], [6, 25], [-6, 25]], float)
    h, _ = cv2.findHomography(image, ground, 0)
    return GroundHomography(h)


def bench_perceiver(images: list[np.ndarray], size: tuple[int, int], look: Path | None) -> dict:
    cfg = PerceiverConfig.model_validate({"id": 1, "source": {"uri": "vtest.avi"},
                                          "homography": {"matrix": np.eye(3).tolist()}})
    detector = MotionDetector(fps=FPS, min_height_px=20 * size[1] / 576)
    core = PerceiverCore(cfg, vtest_homography(*size))
    detect, whole, found = [], [], {}
    wall = time.perf_counter()
    for k, image in enumerate(images):
        frame = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        t0 = time.thread_time()
        dets = detector.detect(frame)
        t1 = time.thread_time()
        core.on_frame(k / FPS, dets)
        core.requests()
        t2 = time.thread_time()
        detect.append(t1 - t0)
        whole.append(t2 - t0)
        if k in SAMPLES:
            found[k] = (len(dets), len(core.salient(k / FPS)))
            if look is not None and size == SIZES["4CIF"]:
                draw(frame, dets, core, k, look)
    return {"detect_ms": 1000 * statistics.median(detect), "frame_ms": 1000 * statistics.median(whole),
            "wall_ms": 1000 * (time.perf_counter() - wall) / len(images), "found": found,
            "tracks": core.tracker.confirmed_total, "salient": len(core.salient_ids)}


def draw(frame, dets, core, k, look: Path) -> None:
    out = frame.copy()
    for d in dets:
        cv2.rectangle(out, (round(d.x), round(d.y)), (round(d.x + d.w), round(d.y + d.h)), (0, 255, 0), 2)
    for track in core.salient(k / FPS):
        if track.detection is not None and track.payload is not None:
            d = track.payload
            cv2.putText(out, str(track.id), (round(d.x), round(d.y) - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (0, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(out, f"frame {k}: {len(dets)} boxes", (10, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
    look.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(look / f"vtest_{k}.png"), out)


def bench_hog(images: list[np.ndarray], size: tuple[int, int], count: int) -> float:
    hog = HogDetector()
    costs = []
    for image in images[:count]:
        frame = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        t0 = time.thread_time()
        hog.detect(frame)
        costs.append(time.thread_time() - t0)
    return 1000 * statistics.median(costs)


def bench_confirm(images: list[np.ndarray]) -> tuple[float, int, int]:
    """HOG confirmation of the motion detector's people (4CIF), from frame 100 on."""
    size = SIZES["4CIF"]
    detector = MotionDetector(fps=FPS, min_height_px=40)
    hog = HogDetector()
    costs, confirmed, asked = [], 0, 0
    for k, image in enumerate(images):
        frame = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        dets = detector.detect(frame)
        if k < 100 or k % 25:
            continue
        for d in dets:
            t0 = time.thread_time()
            hit = hog.confirm(frame, d.box)
            costs.append(time.thread_time() - t0)
            asked += 1
            confirmed += hit is not None
    return 1000 * statistics.median(costs), confirmed, asked


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=795, help="vtest frames to use (default: all 795)")
    parser.add_argument("--hog-frames", type=int, default=10, help="frames for the whole-frame HOG timing")
    parser.add_argument("--look", type=Path, help="write the sampled 4CIF frames with boxes and track ids here")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    images = frames(args.frames)
    print(f"vtest.avi: {len(images)} frames, one core (cv2.setNumThreads(1)), budget 100 ms per frame at 10 fps")
    for name, size in SIZES.items():
        r = bench_perceiver(images, size, args.look)
        print(f"{name:>4} perceiver (motion + ground + tracker): {r['frame_ms']:6.2f} ms/frame = "
              f"{1000 / r['frame_ms']:6.1f} fps ({r['frame_ms'] / 100:.0%} of 10 fps); detector alone "
              f"{r['detect_ms']:.2f} ms; confirmed tracks {r['tracks']}, requested ids {r['salient']}")
        print(f"      wall: {r['wall_ms']:.2f} ms per frame over the pass, resizing included")
        print("      sampled frames (boxes, salient tracks): "
              + ", ".join(f"{k}: {b}/{s}" for k, (b, s) in r["found"].items()))
    for name, size in SIZES.items():
        ms = bench_hog(images, size, args.hog_frames)
        print(f"{name:>4} HOG on whole frames at their own scale (people ≥ 96 px tall): {ms:7.1f} ms/frame = "
              f"{1000 / ms:5.2f} fps")
    ms, confirmed, asked = bench_confirm(images)
    print(f"confirmation (HOG on a 4CIF crop around a person): {ms:.1f} ms each; "
          f"{confirmed} of {asked} motion-detected people confirmed")


if __name__ == "__main__":
    main()
