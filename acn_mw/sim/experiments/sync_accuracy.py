"""How well ACFSync sets a clock, across cameras (issue 16; thesis §6.3.2, §6.4.5, Figs. 6.38/6.39).

* ``sync-accuracy`` — the residual clock error after a fix, as an RMSE over many runs:
  mode 1 (the beacon, :mod:`acn_mw.sim.beacon_video`) for cameras in step with the beacon,
  3.8 % off its rate, at 30 fps, with whole-period and short exposures; mode 2 (saliency
  correlation, :mod:`acn_mw.sim.scenes`) for rendered pairs of views with known sub-frame
  lags (7, 7.25, 7.4, 7.5, 7.75 frames), still cameras and cameras that sway and shake each
  on their own, with and without the camera's motion compensated.
* ``sync-events`` — §6.4.5's real-world table: the offset error of each salient event of a
  real video (OpenCV's vtest.avi, people walking, against a made second view with a known
  shift) by the event's duration, short (< 10 frames) against long.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from acn_mw.config.acfsync import BeaconReceiverConfig, SyncSection
from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconReceiver
from acn_mw.layer3_coordination.acfsync.cooperative.correlation import offset_of_curves
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import SaliencyMeter
from acn_mw.progress import Progress
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene
from acn_mw.sim.experiments.beacon import NOON, REALISTIC
from acn_mw.sim.experiments.common import Experiment, line_plot, markdown_table, run_pool, write_csv, write_markdown
from acn_mw.sim.scenes import FPS, CameraMotion, View, circle_camera, watch_scene

STAMP_JITTER_S = 0.001
"""σ of the local-clock stamps' jitter around each exposure start (a camera that stamps its frames)."""

BEACON_CAMERAS = {
    "25 fps, in step": dict(rate=1.0001, base=25.0, exposure=None),
    "25 fps × 1.038": dict(rate=1.038, base=25.0, exposure=None),
    "25 fps × 1.038, exposure ½": dict(rate=1.038, base=25.0, exposure=0.5),
    "30 fps": dict(rate=1.0001, base=30.0, exposure=None),
    "30 fps, exposure ¼": dict(rate=1.0001, base=30.0, exposure=0.25),
    "30 fps, exposure ¼, configured": dict(rate=1.0001, base=30.0, exposure=0.25, configured=True),
}


def _beacon_run(task: tuple[str, int, float, int]) -> dict[str, Any]:
    """One camera run: the error of every correct fix's clock offset, s, and the frames sent."""
    kind, k, seconds, seed = task
    cam = BEACON_CAMERAS[kind]
    rng = np.random.default_rng([seed, k, len(kind)])
    fps = cam["base"] * cam["rate"]
    exposure = None if cam["exposure"] is None else cam["exposure"] / fps
    scene = BeaconScene(**{**REALISTIC, "fps": fps, "phase_s": float(rng.random() / 25), "area_px": 100.0,
                           "intensity": 0.7, "exposure_s": exposure})
    renderer = BeaconRenderer(scene, NOON + 2 * int(rng.integers(0, 1000)), int(seconds * fps), rng)
    clock_offset = float(rng.uniform(-100.0, 100.0))  # local clock − beacon time
    receiver = BeaconReceiver(BeaconReceiverConfig(exposure_s=exposure if cam.get("configured") else None))
    for j in range(renderer.frames):
        stamp = renderer.exposure_start(j) + clock_offset + STAMP_JITTER_S * float(rng.standard_normal())
        receiver.feed(stamp, renderer.frame(j))
    truth = {int(s) % 86_400 for s in renderer.frame_start_times()}
    errors = [fix.offset_s + clock_offset for fix in receiver.fixes if fix.seconds in truth]
    wrong = sum(1 for fix in receiver.fixes if fix.seconds not in truth)
    return {"kind": kind, "errors": errors, "wrong": wrong}


MODE2_PAIRS = {
    "0° vs 0°, own noise": dict(angle=0.0, moving=False),
    "0° vs 20°": dict(angle=20.0, moving=False),
    "0° vs 180°": dict(angle=180.0, moving=False),
    "0° vs 20°, both cameras moving": dict(angle=20.0, moving=True),
}
LAGS = (7.0, 7.25, 7.4, 7.5, 7.75)
MODE2_FRAMES = 180


def _curves(view: View, frames: int) -> dict[str, np.ndarray]:
    """Saliency curves of one view, with and without the camera's motion compensated."""
    meters = {m: SaliencyMeter(SyncSection(fps=view.fps, motion_compensation=m), 0.0, listening=True)
              for m in ("similarity", "none")}
    values: dict[str, list[float]] = {m: [] for m in meters}
    for k, frame in enumerate(view.frames(frames)):
        for m, meter in meters.items():
            values[m].append(meter.feed(frame, k / view.fps).value)
    return {m: np.asarray(v) for m, v in values.items()}


def _view(pair: str, which: str, lag: float, seed: int) -> View:
    p = MODE2_PAIRS[pair]
    scene = watch_scene(1, seed=seed)
    angle = 0.0 if which == "a" else p["angle"]
    motion = CameraMotion(seed=seed * 10 + (which == "b")) if p["moving"] else None
    return View(scene, circle_camera(angle), lag_frames=lag if which == "b" else 0.0, noise_sigma=2.0,
                seed=seed * 100 + (which == "b") * 7 + int(lag * 4), motion=motion)


def _mode2_run(task: tuple[str, float, int, int]) -> dict[str, Any]:
    pair, lag, seed, frames = task
    s_a = _curves(_view(pair, "a", 0.0, seed), frames)
    s_b = _curves(_view(pair, "b", lag, seed), frames)
    out: dict[str, Any] = {"pair": pair, "lag": lag, "seed": seed}
    for m in ("similarity", "none"):
        result = offset_of_curves(s_a[m], s_b[m], 1.0 / FPS)
        c = result.combined
        out[m] = None if c is None else c.offset_subframe - lag
    return out


def _rmse(values: list[float]) -> float:
    return float(math.sqrt(np.mean(np.square(values)))) if values else math.nan


def run_accuracy(out: Path, quick: bool, seed: int) -> list[Path]:
    kinds = ["25 fps × 1.038", "30 fps, exposure ¼, configured"] if quick else list(BEACON_CAMERAS)
    runs, seconds = (1, 8.0) if quick else (6, 20.0)
    pairs = ["0° vs 20°", "0° vs 20°, both cameras moving"] if quick else list(MODE2_PAIRS)
    lags = (7.4,) if quick else LAGS
    seeds = (seed,) if quick else (seed, seed + 1)
    frames = 120 if quick else MODE2_FRAMES
    beacon_tasks = [(kind, k, seconds, seed) for kind in kinds for k in range(runs)]
    mode2_tasks = [(pair, lag, s, frames) for pair in pairs for lag in lags for s in seeds]
    progress = Progress(len(beacon_tasks) + len(mode2_tasks), "sync-accuracy", " runs")
    beacon = run_pool(_beacon_run, beacon_tasks, progress)
    mode2 = run_pool(_mode2_run, mode2_tasks, progress, len(beacon_tasks))
    progress.close()

    beacon_rows = []
    for kind in kinds:
        mine = [r for r in beacon if r["kind"] == kind]
        errors_ms = np.array([e for r in mine for e in r["errors"]]) * 1000.0
        beacon_rows.append({"camera": kind, "fixes": int(errors_ms.size), "wrong": sum(r["wrong"] for r in mine),
                            "rmse_ms": _rmse(list(errors_ms)), "mean_ms": float(errors_ms.mean()) if errors_ms.size else math.nan,
                            "max_abs_ms": float(np.abs(errors_ms).max()) if errors_ms.size else math.nan})
    mode2_rows = []
    for pair in pairs:
        mine = [r for r in mode2 if r["pair"] == pair]
        row: dict[str, Any] = {"pair": pair, "runs": len(mine)}
        for m in ("similarity", "none"):
            errs = [r[m] for r in mine if r[m] is not None]
            row[f"{m}_rmse_frames"] = _rmse(errs)
            row[f"{m}_rmse_ms"] = _rmse(errs) * 1000.0 / FPS
            row[f"{m}_within_half"] = float(np.mean(np.abs(errs) <= 0.5)) if errs else math.nan
            row[f"{m}_found"] = len(errs)
        mode2_rows.append(row)
    lag_rows = [{"pair": r["pair"], "lag_frames": r["lag"], "seed": r["seed"],
                 "error_frames": None if r["similarity"] is None else round(r["similarity"], 3),
                 "error_frames_uncompensated": None if r["none"] is None else round(r["none"], 3)} for r in mode2]

    csv = write_csv(out / "sync_accuracy_beacon.csv", beacon_rows)
    mode2_csv = write_csv(out / "sync_accuracy_mode2.csv", mode2_rows)
    lag_csv = write_csv(out / "sync_accuracy_lags.csv", lag_rows)
    series = {}
    for pair in pairs:
        xs = [r["lag_frames"] for r in lag_rows if r["pair"] == pair and r["error_frames"] is not None]
        ys = [r["error_frames"] for r in lag_rows if r["pair"] == pair and r["error_frames"] is not None]
        series[pair] = (xs, ys)
    png = line_plot(out / "sync_accuracy_subframe.png", series, "true lag of B, frames",
                    "found − true sub-frame offset, frames", "ACFSync mode 2: sub-frame offset against known lags",
                    hlines={"+½ frame": 0.5, "−½ frame": -0.5})
    body = (f"**Mode 1, the beacon.** Per camera {runs} runs of {seconds:g} s (CIF, LED 100 px at 0.7, dynamic mask, "
            f"read and shot noise, JPEG 75, moving clutter 0.3, random phase and clock offset); every frame stamped "
            f"at its exposure start on the local clock with {STAMP_JITTER_S * 1000:g} ms jitter (a camera that stamps "
            "its frames; the camera link of Fig. 6.21 is `beacon-accuracy`). Error: the fix's clock offset minus "
            "the true one. Goal: RMSE ≤ 5 ms at 25 fps (RocSync's LED clock: 1.34 ms). 'configured': the "
            "receiver is told the exposure (`[acfsync.beacon] exposure_s`); otherwise it times edges as for a "
            "whole-period exposure, which puts a short exposure's edges up to half the gap between exposures "
            "late.\n\n"
            + markdown_table(beacon_rows, digits=2)
            + f"\n**Mode 2, saliency correlation.** The thesis's scene (a walker stops to look at his watch), "
              f"{frames} frames per view at CIF and 25 fps, noise σ = 2; B renders the scene {', '.join(f'{v:g}' for v in lags)} "
              f"frames later (seeds {', '.join(map(str, seeds))}); `acn sync offset`'s analysis (events above the 90th "
              "percentile, d = 50, Ψ summed over the events, the parabola's vertex for the sub-frame part). "
              "'both cameras moving': each camera sways (up to ~9 px per frame) and shakes on its own. "
              "Error: the combined sub-frame offset minus the true lag; goal RMSE ≤ ½ frame (20 ms).\n\n"
            + markdown_table(mode2_rows, digits=3) + "\nEvery run:\n\n" + markdown_table(lag_rows))
    md = write_markdown(out / "sync_accuracy.md", "Residual clock error after a fix (ACFSync modes 1 and 2)",
                        "§6.3.2 / Fig. 6.21 — with the reception delay known, ±20 ms in 71 % of the beacon fixes; "
                        "§6.4 gives mode 2's offset in whole frames only.", body, [png])
    return [csv, mode2_csv, lag_csv, png, md]


# --- §6.4.5 ------------------------------------------------------------------------------

SHORT_EVENT = 10
"""Frames: the thesis's border between short and long events (§6.4.5)."""


def event_duration(values: np.ndarray, frame: int, threshold: float, bridge: int = 2) -> int:
    """Frames around ``frame`` whose saliency stays above δ_s, gaps of up to ``bridge`` frames
    bridged: how long the salient event lasted."""
    v = np.asarray(values, float)
    above = v > threshold
    lo = hi = frame
    gap = 0
    while lo - 1 >= 0 and gap <= bridge:
        lo -= 1
        gap = 0 if above[lo] else gap + 1
    lo += gap
    gap = 0
    while hi + 1 < len(v) and gap <= bridge:
        hi += 1
        gap = 0 if above[hi] else gap + 1
    hi -= gap
    return hi - lo + 1


def _vtest_events(task: tuple[int, int, int]) -> list[dict[str, Any]]:
    shift, seed, limit = task
    from acn_mw.sim.sample_video import lagged_pair, read_frames, sample_path

    frames, fps = read_frames(sample_path("vtest.avi"), limit)
    a, b = lagged_pair(frames, shift, np.random.default_rng(seed))
    config = SyncSection(fps=fps)
    curves = []
    for video in (a, b):
        meter = SaliencyMeter(config, 0.0, listening=True)
        curves.append(np.array([meter.feed(f, k / fps).value for k, f in enumerate(video)]))
    result = offset_of_curves(curves[0], curves[1], 1.0 / fps)
    return [{"shift": shift, "seed": seed, "frame": e.frame,
             "duration_frames": event_duration(curves[0], e.frame, result.threshold),
             "error_frames": abs(e.correlation.offset_frames - shift)} for e in result.events]


def run_events(out: Path, quick: bool, seed: int) -> list[Path]:
    from acn_mw.sim.sample_video import SampleUnavailable, sample_path

    try:
        sample_path("vtest.avi")
    except SampleUnavailable as exc:
        raise SystemExit(f"acn sweep sync-events: vtest.avi cannot be had here: {exc}") from None
    shifts = (7,) if quick else (-12, 3, 7, 12, 25)
    seeds = (seed,) if quick else (seed, seed + 1)
    limit = 300 if quick else 0
    tasks = [(shift, s, limit) for shift in shifts for s in seeds]
    progress = Progress(len(tasks), "sync-events", " pairs")
    events = [e for batch in run_pool(_vtest_events, tasks, progress) for e in batch]
    progress.close()

    def summary(label: str, chosen: list[dict[str, Any]], thesis: str) -> dict[str, Any]:
        errs = np.array([e["error_frames"] for e in chosen], float)
        return {"events": label, "count": len(chosen),
                "mean_error_frames": float(errs.mean()) if errs.size else math.nan,
                "std_frames": float(errs.std()) if errs.size else math.nan,
                "within_1_frame": float(np.mean(errs <= 1)) if errs.size else math.nan, "thesis": thesis}

    short = [e for e in events if e["duration_frames"] < SHORT_EVENT]
    long = [e for e in events if e["duration_frames"] >= SHORT_EVENT]
    rows = [summary(f"short (< {SHORT_EVENT} frames)", short, "2.5 ± 2.12 frames, seldom"),
            summary(f"long (≥ {SHORT_EVENT} frames)", long, "6.62 ± 2.74 frames, more often"),
            summary("all", events, "—")]
    bins = [(1, 3), (4, 6), (7, 9), (10, 19), (20, 39), (40, 10_000)]
    bin_rows = []
    for lo, hi in bins:
        chosen = [e for e in events if lo <= e["duration_frames"] <= hi]
        errs = np.array([e["error_frames"] for e in chosen], float)
        bin_rows.append({"duration_frames": f"{lo}…{hi}" if hi < 10_000 else f"≥ {lo}", "count": len(chosen),
                         "mean_error_frames": float(errs.mean()) if errs.size else math.nan,
                         "std_frames": float(errs.std()) if errs.size else math.nan})
    csv = write_csv(out / "sync_events.csv", events)
    mids = [float(np.mean(b)) if b[1] < 10_000 else 50.0 for b in bins]
    png = line_plot(out / "sync_events.png",
                    {"events": (mids, [r["count"] for r in bin_rows]),
                     "mean error, frames": (mids, [r["mean_error_frames"] for r in bin_rows])},
                    "event duration, frames", "events / mean offset error (frames)",
                    "Offset error by event duration, vtest.avi pairs (cf. Figs. 6.38/6.39)")
    body = (f"OpenCV's vtest.avi (people walking past a still camera, 10 fps) against a made second view "
            f"(15 % crop, 6 % warp, σ = 4 noise, MPEG-4; both cut from the video, B {', '.join(map(str, shifts))} "
            f"frames behind; seeds {', '.join(map(str, seeds))}{'; first 300 frames' if limit else ''}). Each "
            "salient event of A (the 90th percentile of the frames that can hold one) is correlated alone (d = 50); "
            "its error is |found − true shift|, whole frames. An event's duration: the frames around it whose "
            "saliency stays above δ_s, gaps of up to 2 frames bridged. The thesis's hallway was filmed at QCIF and "
            "25 fps by two real cameras 25 cm apart, 100 events.\n\n" + markdown_table(rows, digits=2)
            + "\nBy duration:\n\n" + markdown_table(bin_rows, digits=2))
    md = write_markdown(out / "sync_events.md", "Offset error by event duration (ACFSync mode 2, real video)",
                        "§6.4.5, Figs. 6.38/6.39 — short events (< 10 frames) are seldom but accurate (2.5 ± 2.12 "
                        "frames); long ones more frequent and worse (6.62 ± 2.74 frames).", body, [png])
    return [csv, png, md]


EXPERIMENTS = {
    "sync-accuracy": Experiment("ACFSync: residual clock error after a beacon fix and a mode-2 fix, RMSE over many "
                                "runs and cameras (issue 16)", run_accuracy),
    "sync-events": Experiment("ACFSync mode 2 on a real video: offset error by event duration (§6.4.5, Figs. "
                              "6.38/6.39)", run_events),
}
