"""Decoding cost of the beacon receiver per CIF frame (goal: ≤ 1 ms on one core, issue 6).

Renders a CIF (352×288) beacon video in memory — JPEG-compressed, noisy, with moving clutter —
then times ``BeaconReceiver.feed`` alone over it, for the dynamic and the fixed mask, grey and
BGR input, with OpenCV on one thread. Prints, per frame, the CPU time of this process
(``time.process_time``: what a shared machine cannot inflate much) and the wall time
(``time.perf_counter``), the minimum and the median of the passes, plus the frames decoded, so
a fast run that decodes nothing is visible. The load average is printed too: on a loaded
machine even CPU time grows (shared caches and cores), and the minimum is the least disturbed
pass. "no beacon" is a camera searching in vain: the dynamic mask rebuilds every 3 frames. Run: ``python benchmarks/bench_beacon.py [--seconds S]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import cv2
import numpy as np

from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconReceiver, BeaconReceiverConfig
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene


def time_receiver(frames: list[np.ndarray], fps: float, config: BeaconReceiverConfig,
                  repeats: int) -> tuple[list[float], list[float], int]:
    """(CPU ms per frame, wall ms per frame) of each pass, and the beacon frames decoded."""
    cpu, wall, decoded = [], [], 0
    for _ in range(repeats):
        receiver = BeaconReceiver(config)
        c0, w0 = time.process_time(), time.perf_counter()
        for j, frame in enumerate(frames):
            receiver.feed(j / fps, frame)
        cpu.append((time.process_time() - c0) / len(frames) * 1000.0)
        wall.append((time.perf_counter() - w0) / len(frames) * 1000.0)
        decoded = len(receiver.fixes)
    return cpu, wall, decoded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="video length (default 20 s)")
    parser.add_argument("--repeats", type=int, default=5, help="timed passes (default 5)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    scene = BeaconScene(area_px=40, clutter=0.5, noise=3.0, jpeg_quality=75)
    frames = int(args.seconds * scene.fps)
    renderer = BeaconRenderer(scene, 43_200, frames, np.random.default_rng(7))
    gray = list(renderer)
    bgr = [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in gray]
    dark = list(BeaconRenderer(scene.model_copy(update={"intensity": 0.0}), 43_200, frames, np.random.default_rng(7)))
    print(f"CIF {scene.width}x{scene.height}, {len(gray)} frames, one OpenCV thread, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at the start; {args.repeats} passes each, ms per frame")
    print(f"{'':<28} {'CPU min':>8} {'CPU median':>11} {'wall min':>9} {'wall median':>12}")
    for label, config, video in [
        ("dynamic mask, grey", BeaconReceiverConfig(), gray),
        ("dynamic mask, BGR", BeaconReceiverConfig(), bgr),
        ("dynamic mask, no beacon", BeaconReceiverConfig(), dark),
        ("fixed mask, grey", BeaconReceiverConfig(mask="fixed", roi=renderer.led_roi), gray),
        ("fixed mask, BGR", BeaconReceiverConfig(mask="fixed", roi=renderer.led_roi), bgr),
    ]:
        cpu, wall, decoded = time_receiver(video, scene.fps, config, args.repeats)
        print(f"{label:<28} {min(cpu):8.3f} {statistics.median(cpu):11.3f} {min(wall):9.3f} "
              f"{statistics.median(wall):12.3f}   decoded {decoded} beacon frames")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
