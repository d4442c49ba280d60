"""Saliency cost per CIF frame on one core (issue 7 goal: ≤ 10 ms), and the correlation's.

    .venv/bin/python benchmarks/bench_saliency.py [--frames N]

Frames: a rendered view of the thesis's scene (352×288, σ = 2 noise), the same seen by a
swaying and shaking camera (up to ~9 px per frame) and, when it can be had, OpenCV's vtest.avi
scaled to 352×288 (real pedestrians); each with the camera's motion compensated (the default,
a similarity fitted with RANSAC), and the static ones also without (the thesis's raw flow) and
with a homography. OpenCV is held to one thread. The load average is printed: on a shared
machine the figures are upper bounds.
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np

from acn_mw.layer3_coordination.acfsync.cooperative.correlation import correlate
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import SaliencyMeter, camera_motion
from acn_mw.sim.scenes import CameraMotion, View, circle_camera, render_frame, watch_scene


def time_feed(frames: list[np.ndarray], repeats: int = 3, motion: str = "similarity") -> tuple[np.ndarray, np.ndarray]:
    """Per-frame wall time and CPU time of this thread (OpenCV runs in it: one thread), ms;
    the repeat with the lowest median CPU time."""
    best = None
    for _ in range(repeats):
        meter = SaliencyMeter(SyncSection(motion_compensation=motion), 0.0, listening=True)
        wall, cpu = [], []
        for k, frame in enumerate(frames):
            w0, c0 = time.perf_counter(), time.thread_time()
            meter.feed(frame, k * 0.04)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.thread_time() - c0)
        run = (np.array(wall[2:]) * 1e3, np.array(cpu[2:]) * 1e3)
        best = run if best is None or np.median(run[1]) < np.median(best[1]) else best
    return best


def report(name: str, times: tuple[np.ndarray, np.ndarray]) -> None:
    wall, cpu = times
    print(f"{name:<32} CPU median {np.median(cpu):5.2f} ms  mean {cpu.mean():5.2f}  p95 {np.percentile(cpu, 95):5.2f}"
          f"  | wall median {np.median(wall):5.2f} ms  p95 {np.percentile(wall, 95):5.2f}"
          f"  ({len(cpu)} frames; goal ≤ 10 ms CPU: {'met' if np.median(cpu) <= 10 else 'NOT met'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    print(f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}, load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    rng = np.random.default_rng(1)
    scene = watch_scene(1)
    synthetic = [render_frame(scene, circle_camera(0.0), k / 25, 2.0, rng) for k in range(args.frames)]
    for motion in ("similarity", "homography", "none"):
        report(f"synthetic CIF, {motion}", time_feed(synthetic, motion=motion))
    moving = list(View(scene, circle_camera(0.0), noise_sigma=2.0, seed=1, motion=CameraMotion(seed=1)).frames(args.frames))
    report("moving camera CIF, similarity", time_feed(moving))
    report("moving camera CIF, none", time_feed(moving, motion="none"))
    try:
        from acn_mw.sim.sample_video import SampleUnavailable, read_frames, vtest_path

        frames, _ = read_frames(vtest_path(), args.frames)
        real = [cv2.resize(f, (352, 288), interpolation=cv2.INTER_AREA) for f in frames]
        report("vtest.avi at CIF, similarity", time_feed(real))
        report("vtest.avi at CIF, none", time_feed(real, motion="none"))
    except SampleUnavailable as exc:
        print(f"vtest.avi: not measured ({exc})")
    # The motion compensation alone, on 480 tracks (30 of them a moving target): what it adds per frame.
    points = rng.uniform(0, 352, (480, 2)).astype(np.float32)
    turn = np.array([[np.cos(0.01), -np.sin(0.01)], [np.sin(0.01), np.cos(0.01)]]) * 1.01
    moved = (points @ turn.T + [3.0, 1.0]).astype(np.float32) + rng.normal(0, 0.2, points.shape).astype(np.float32)
    moved[:30] += 5.0
    for model in ("similarity", "homography"):
        c0 = time.thread_time()
        for _ in range(300):
            camera_motion(points, moved, model, (176.0, 144.0), 1.0)
        print(f"{'compensation alone, ' + model:<32} CPU {(time.thread_time() - c0) / 300 * 1e3:8.3f} ms per frame")
    # Correlation of a request (d = 50) against a reply (3d − 2 = 148): O(d²).
    s = rng.exponential(0.01, 200)
    ts = np.arange(200) * 0.04
    c0 = time.thread_time()
    n = 200
    for _ in range(n):
        correlate(ts[75:125], s[75:125], ts[26:174], s[26:174], 0.04, 49)
    print(f"{'correlation d=50 vs 148 values':<32} CPU {(time.thread_time() - c0) / n * 1e6:8.1f} µs per sync")


if __name__ == "__main__":
    main()
