"""Decoding cost of the beacon receiver per CIF frame (goal: ≤ 1 ms on one core, issue 6).

Renders a CIF (352×288) beacon video in memory — JPEG-compressed, noisy, with moving clutter —
then times ``BeaconReceiver.feed`` alone over it, for the dynamic and the fixed mask, grey and
BGR input. Prints ms per frame (median of repeats) and the frames decoded, so a slow run that
also decodes nothing is visible. Run: ``python benchmarks/bench_beacon.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from acn_mw.layer3_coordination.acfsync.beacon_receiver import BeaconReceiver, BeaconReceiverConfig
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene


def time_receiver(frames: list[np.ndarray], fps: float, config: BeaconReceiverConfig, repeats: int) -> tuple[float, int]:
    per_frame, decoded = [], 0
    for _ in range(repeats):
        receiver = BeaconReceiver(config)
        start = time.perf_counter()
        for j, frame in enumerate(frames):
            receiver.feed(j / fps, frame)
        per_frame.append((time.perf_counter() - start) / len(frames) * 1000.0)
        decoded = len(receiver.fixes)
    return statistics.median(per_frame), decoded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="video length (default 20 s)")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes (default 3)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    scene = BeaconScene(area_px=40, clutter=0.5, noise=3.0, jpeg_quality=75)
    renderer = BeaconRenderer(scene, 43_200, int(args.seconds * scene.fps), np.random.default_rng(7))
    gray = list(renderer)
    bgr = [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in gray]
    print(f"CIF {scene.width}x{scene.height}, {len(gray)} frames, one OpenCV thread")
    for label, config, frames in [
        ("dynamic mask, grey", BeaconReceiverConfig(), gray),
        ("dynamic mask, BGR", BeaconReceiverConfig(), bgr),
        ("fixed mask, grey", BeaconReceiverConfig(mask="fixed", roi=renderer.led_roi), gray),
        ("fixed mask, BGR", BeaconReceiverConfig(mask="fixed", roi=renderer.led_roi), bgr),
    ]:
        ms, decoded = time_receiver(frames, scene.fps, config, args.repeats)
        print(f"{label:<20} {ms:6.3f} ms/frame   decoded {decoded} beacon frames")


if __name__ == "__main__":
    main()
