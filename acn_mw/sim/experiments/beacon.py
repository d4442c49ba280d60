"""ACFSync mode 1 experiments (thesis §6.3): the beacon rendered by :mod:`acn_mw.sim.beacon_video`
and decoded by :class:`~acn_mw.layer3_coordination.acfsync.beacon.receiver.BeaconReceiver`.

* ``beacon-area`` — error rate over signal area, dynamic vs fixed mask (Fig. 6.22);
* ``beacon-intensity`` — error rate over LED intensity, normal vs over-exposed, fixed mask (Fig. 6.23);
* ``beacon-duration`` — reception duration from a random arrival, over LED intensity (Fig. 6.25/6.26);
* ``beacon-accuracy`` — clock-offset error with a modelled camera-link delay (Fig. 6.21);
* ``beacon-rate`` — beyond the thesis: error rate over the camera's rate against the beacon's
  (1.00 … 1.05, and a 30 fps camera) and its exposure (the whole frame period … a quarter).

The error rate is the thesis's: the fraction of beacon frames sent while the camera watched
that did not come out decoded (CRC-valid, in range and with the right time). Every scene is
CIF (352×288) with read and shot noise, per-frame JPEG compression (an MJPEG IP camera like
the thesis's Axis), a textured background and moving clutter — the ``REALISTIC`` scene below.
Each point is several independent videos (own start phase, noise and clutter), decoded in a
pool of worker processes, one per core; the results do not depend on the number of workers.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from acn_mw.layer3_coordination.acfsync.beacon.code import BEACON_HZ
from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconReceiver, BeaconReceiverConfig
from acn_mw.progress import Progress
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene, transmitted_frames
from acn_mw.sim.experiments.common import Experiment, line_plot, markdown_table, run_pool, write_csv, write_markdown

REALISTIC = dict(noise=3.0, shot_noise=0.05, ambient=0.35, clutter=0.3, jpeg_quality=75, blur=0.7)
CRYSTAL_PPM = 100e-6  # camera vs beacon clock rate difference: the sampling phase drifts slowly
OVER_EXPOSED_GAIN = 4.0
NOON = 43_200.0


def _scene(rng: np.random.Generator, **overrides) -> BeaconScene:
    values = {**REALISTIC, "fps": 25.0 * (1 + CRYSTAL_PPM), "phase_s": float(rng.random() / 25.0), **overrides}
    return BeaconScene(**values)


def _decode_video(task: tuple[BeaconScene, int, tuple[int, ...], tuple[str, ...]]) -> dict[str, Any]:
    """One video decoded by a receiver per mask: frames sent and, per mask, decoded right, wrong,
    refused by reason.

    Sent: the frames wholly seen. A frame seen only in part may still be decoded (then it is
    neither counted nor wrong); wrong is a CRC-valid fix whose time the beacon never sent.
    """
    scene, frames, seed, masks = task
    renderer = BeaconRenderer(scene, NOON, frames, np.random.default_rng(seed))
    receivers = {mask: BeaconReceiver(BeaconReceiverConfig(mask=mask),
                                      fixed_mask=renderer.led_mask if mask == "fixed" else None) for mask in masks}
    for j in range(frames):
        frame = renderer.frame(j)
        for receiver in receivers.values():
            receiver.feed(j / scene.fps, frame)
    sent = {int(s) % 86_400 for s in transmitted_frames(renderer)}
    shown = {int(s) % 86_400 for s in renderer.frame_start_times()}
    out: dict[str, Any] = {"sent": len(sent)}
    for mask, receiver in receivers.items():
        got = [fix.seconds for fix in receiver.fixes]
        out[mask] = (len(sent & set(got)), sum(1 for s in got if s not in shown), Counter(receiver.rejected))
    return out


def _error_columns(prefix: str, videos: list[dict[str, Any]], mask: str) -> dict[str, Any]:
    sent = sum(v["sent"] for v in videos)
    ok = sum(v[mask][0] for v in videos)
    refused = sum((v[mask][2] for v in videos), Counter())
    return {f"{prefix}_error_rate": 1.0 - ok / sent, f"{prefix}_missed": sent - ok,
            f"{prefix}_wrong": sum(v[mask][1] for v in videos),
            f"{prefix}_refused": " ".join(f"{k}:{n}" for k, n in sorted(refused.items())) or "-"}


# --- Fig. 6.22 ---------------------------------------------------------------------------


def run_area(out: Path, quick: bool, seed: int) -> list[Path]:
    areas = [5, 20, 60] if quick else [2, 3, 5, 8, 12, 20, 30, 50, 100, 200]
    videos, seconds = (1, 8.0) if quick else (4, 100.0)
    frames = int(seconds * 25)
    tasks = [(_scene(np.random.default_rng([seed, k, v]), area_px=float(area), intensity=0.5), frames,
              (seed, k, v), ("dynamic", "fixed")) for k, area in enumerate(areas) for v in range(videos)]
    progress = Progress(len(tasks), "beacon-area", " videos")
    results = run_pool(_decode_video, tasks, progress)
    progress.close()
    rows = []
    for k, area in enumerate(areas):
        mine = results[k * videos:(k + 1) * videos]
        rows.append({"area_px": area, **_error_columns("dynamic", mine, "dynamic"),
                     **_error_columns("fixed", mine, "fixed"), "frames_sent": sum(v["sent"] for v in mine)})
    csv = write_csv(out / "beacon-area.csv", rows)
    png = line_plot(out / "beacon-area.png",
                    {"dynamic mask": (areas, [r["dynamic_error_rate"] for r in rows]),
                     "fixed mask": (areas, [r["fixed_error_rate"] for r in rows])},
                    "signal area (pixels)", "error rate", "Beacon error rate over signal area (cf. Fig. 6.22)",
                    logx=True, hlines={"5 %": 0.05})
    dyn_ok = [r["area_px"] for r in rows if r["dynamic_error_rate"] < 0.05]
    fix_ok = [r["area_px"] for r in rows if r["fixed_error_rate"] < 0.05]
    body = (f"Scene: CIF, LED intensity 0.5, {_describe()}; per area {videos} videos of {seconds:g} s, each "
            f"with its own start phase and noise, each fed to both receivers.\n\n"
            + markdown_table(rows)
            + f"\nError rate below 5 % from {min(dyn_ok) if dyn_ok else '—'} px with the dynamic mask "
              f"and from {min(fix_ok) if fix_ok else '—'} px with the fixed mask "
              "(the smallest area tried at which it holds). `missed` = sent − decoded; `wrong` counts CRC-valid "
              "frames with a time the beacon did not send; `refused` the decode attempts the receiver refused, "
              "by the check that failed (length: run lengths not adding up to a frame, marker: a wrong marker "
              "tail, rll/crc/range: the channel checks). A frame missed but not refused was never tried: its "
              "marker run was not seen as 9 cycles, or the mask was not there.\n")
    md = write_markdown(out / "beacon-area.md", "Error rate over signal area (ACFSync mode 1)",
                        "Fig. 6.22 — the dynamic mask needs a signal of at least 20 px, a fixed mask 5 px, for "
                        "error rates below 5 %.", body, [png])
    return [csv, png, md]


def _describe() -> str:
    r = REALISTIC
    return (f"read noise {r['noise']:g} grey levels, shot noise {r['shot_noise']:g}, JPEG quality "
            f"{r['jpeg_quality']}, moving clutter {r['clutter']:g}, camera clock {CRYSTAL_PPM * 1e6:.0f} ppm off "
            "the beacon's, random start phase")


# --- Fig. 6.23 ---------------------------------------------------------------------------

MODES = (("normal", 1.0), ("overexposed", OVER_EXPOSED_GAIN))


def run_intensity(out: Path, quick: bool, seed: int) -> list[Path]:
    levels = [0.02, 0.2, 1.0] if quick else [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]
    videos, seconds = (1, 6.0) if quick else (2, 60.0)
    frames = int(seconds * 25)
    tasks = [(_scene(np.random.default_rng([seed, k, m, v]), area_px=100.0, intensity=intensity, gain=gain),
              frames, (seed, k, m, v), ("fixed",))
             for k, intensity in enumerate(levels) for m, (_, gain) in enumerate(MODES) for v in range(videos)]
    progress = Progress(len(tasks), "beacon-intensity", " videos")
    results = run_pool(_decode_video, tasks, progress)
    progress.close()
    rows = []
    for k, intensity in enumerate(levels):
        row: dict[str, Any] = {"intensity": intensity}
        for m, (mode, _) in enumerate(MODES):
            first = (k * len(MODES) + m) * videos
            mine = results[first:first + videos]
            row.update(_error_columns(mode, mine, "fixed"))
        row["frames_sent"] = sum(v["sent"] for v in mine)
        rows.append(row)
    csv = write_csv(out / "beacon-intensity.csv", rows)
    png = line_plot(out / "beacon-intensity.png",
                    {"normal exposure": (levels, [r["normal_error_rate"] for r in rows]),
                     f"over-exposed (gain {OVER_EXPOSED_GAIN:g})": (levels, [r["overexposed_error_rate"] for r in rows])},
                    "LED intensity (fraction of maximum)", "error rate",
                    "Beacon error rate over LED intensity, fixed mask (cf. Fig. 6.23)", logx=True,
                    hlines={"5 %": 0.05})
    body = (f"Scene: CIF, LED area 100 px, fixed mask, {_describe()}; over-exposed = sensor gain "
            f"{OVER_EXPOSED_GAIN:g} (the background and the lit LED saturate); per point {videos} videos of "
            f"{seconds:g} s. Columns as in beacon-area.\n\n" + markdown_table(rows, digits=3))
    md = write_markdown(out / "beacon-intensity.md", "Error rate over LED intensity (ACFSync mode 1)",
                        "Fig. 6.23 — below 10 % intensity the over-exposed mode does better (more contrast); "
                        "above 60 % over-exposure raises the error rate (sensor non-linearity).", body, [png])
    return [csv, png, md]


# --- Fig. 6.25 / 6.26 --------------------------------------------------------------------


def reception_durations(scene: BeaconScene, trials: int, seed: int, timeout_s: float = 12.0,
                        spread_s: float = 16.0, config: BeaconReceiverConfig | None = None) -> list[float]:
    """Seconds from a camera's arrival (its first frame) until its first correct fix.

    One long video is rendered; each trial starts a fresh receiver at a random frame of its
    first ``spread_s`` seconds (several 2-s beacon periods) and stops at the first correct
    decode, or records ``inf`` after ``timeout_s``.
    """
    rng = np.random.default_rng(seed)
    span = int(timeout_s * scene.fps)
    frames = span + int(spread_s * scene.fps)
    renderer = BeaconRenderer(scene, NOON, frames, np.random.default_rng([seed, 1]))
    images = [renderer.frame(j) for j in range(frames)]
    period = 1.0 / scene.fps
    truth = {int(s) % 86_400 for s in renderer.frame_start_times()}
    out = []
    for _ in range(trials):
        first = int(rng.integers(0, frames - span))
        receiver = BeaconReceiver(config or BeaconReceiverConfig())
        duration = math.inf
        for j in range(first, first + span):
            fixes = receiver.feed(j * period, images[j])
            good = [f for f in fixes if f.seconds in truth]
            if good:
                duration = good[0].decoded_at + period - first * period
                break
        out.append(duration)
    return out


def _durations(task: tuple[BeaconScene, int, int, float, float]) -> list[float]:
    return reception_durations(*task)


def run_duration(out: Path, quick: bool, seed: int) -> list[Path]:
    levels = [0.02, 1.0] if quick else [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0]
    trials, timeout, spread = (8, 6.0, 2.0) if quick else (100, 12.0, 16.0)
    tasks = [(_scene(np.random.default_rng([seed, k, m]), area_px=100.0, intensity=intensity, gain=gain), trials,
              seed * 1000 + 10 * k + m, timeout, spread)
             for k, intensity in enumerate(levels) for m, (_, gain) in enumerate(MODES)]
    progress = Progress(len(tasks), "beacon-duration", " conditions")
    results = iter(run_pool(_durations, tasks, progress))
    progress.close()
    rows = []
    for intensity in levels:
        row: dict[str, Any] = {"intensity": intensity}
        for mode, _ in MODES:
            d = np.asarray(next(results))
            done = d[np.isfinite(d)]
            row[f"{mode}_mean_s"] = float(done.mean()) if done.size else math.nan
            row[f"{mode}_std_s"] = float(done.std()) if done.size else math.nan
            row[f"{mode}_timeouts"] = int((~np.isfinite(d)).sum())
        rows.append(row)
    csv = write_csv(out / "beacon-duration.csv", rows)
    png = line_plot(out / "beacon-duration.png",
                    {"normal exposure": (levels, [r["normal_mean_s"] for r in rows]),
                     f"over-exposed (gain {OVER_EXPOSED_GAIN:g})": (levels, [r["overexposed_mean_s"] for r in rows])},
                    "LED intensity (fraction of maximum)", "mean reception duration (s)",
                    "Reception duration from a random arrival (cf. Fig. 6.25/6.26)", logx=True,
                    hlines={"optimum 3 s": 3.0, "thesis 3.2 s": 3.2})
    body = (f"Scene: CIF, LED area 100 px, dynamic mask (the arriving camera must find the beacon), "
            f"{_describe()}; {trials} arrivals per point, each a fresh receiver at a random frame; "
            f"duration = arrival (first frame's exposure start) to the end of the exposure of the frame that "
            f"completed the first correct decode; a trial without one in {timeout:g} s is a timeout "
            "(not in the mean).\n\n" + markdown_table(rows, digits=3))
    md = write_markdown(out / "beacon-duration.md", "Reception duration over LED intensity (ACFSync mode 1)",
                        "Fig. 6.25/6.26 — 100 random arrivals per point; at high intensity the mean falls to "
                        "3.2 s (optimum 3 s); over-exposed reaches 3.2 s already above 10 % intensity.",
                        body, [png])
    return [csv, png, md]


# --- Fig. 6.21 ---------------------------------------------------------------------------

LINK_BASE_S = 0.140  # §6.3.2: the measured mean delay of reception
LINK_JITTER_S = 0.005
LINK_STALL_P = 0.03  # per frame: a TCP retransmission holds the stream up
LINK_STALL_S = (0.05, 0.20)


def link_arrivals(capture: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Local-clock arrival stamps of frames captured at ``capture`` over a TCP camera link:
    base delay + Gaussian jitter, occasional stalls, and no frame overtaking the one before."""
    delay = LINK_BASE_S + LINK_JITTER_S * rng.standard_normal(capture.size)
    stalls = rng.random(capture.size) < LINK_STALL_P
    delay[stalls] += rng.uniform(*LINK_STALL_S, stalls.sum())
    arrival = capture + delay
    step = np.arange(capture.size) * 1e-4  # a frame arrives at least 0.1 ms after the one before
    return np.maximum.accumulate(arrival - step) + step


def _offset_errors(task: tuple[int, float, float, float, int]) -> tuple[list[float], list[float]]:
    """Errors of the clock offset over one camera run: ours (the receiver's fixes, ``delay``
    configured) and the thesis's (the stamp of the first frame after the marker's opening edge,
    ``delay_edge`` subtracted)."""
    k, seconds, delay, delay_edge, seed = task
    rng = np.random.default_rng([seed, k])
    scene = _scene(rng, area_px=100.0, intensity=0.7)
    frames = int(seconds * scene.fps)
    renderer = BeaconRenderer(scene, NOON + 2 * int(rng.integers(0, 1000)), frames, rng)
    clock_offset = float(rng.uniform(-100.0, 100.0))  # local clock − beacon time
    capture = np.array([renderer.exposure_start(j) for j in range(frames)]) + clock_offset
    arrival = link_arrivals(capture, rng)
    receiver = BeaconReceiver(BeaconReceiverConfig(reception_delay_s=delay))
    for j in range(frames):
        receiver.feed(float(arrival[j]), renderer.frame(j))
    truth = {int(s) % 86_400 for s in renderer.frame_start_times()}
    ours, one_edge = [], []
    for fix in receiver.fixes:
        if fix.seconds not in truth:
            continue
        ours.append(fix.offset_s + clock_offset)  # the true offset is −clock_offset
        thesis_start = arrival[fix.marker_frame] - delay_edge - 1.0 / BEACON_HZ
        one_edge.append(fix.seconds - thesis_start + clock_offset)
    return ours, one_edge


def _offsets(segments: int, seconds: float, delay: float, delay_edge: float, seed: int, progress: Progress,
             done: int) -> tuple[list[float], list[float]]:
    results = run_pool(_offset_errors, [(k, seconds, delay, delay_edge, seed) for k in range(segments)], progress, done)
    return [e for ours, _ in results for e in ours], [e for _, edge in results for e in edge]


def run_accuracy(out: Path, quick: bool, seed: int) -> list[Path]:
    calib_segments, test_segments = (1, 1) if quick else (4, 12)
    seconds = 10.0 if quick else 44.0
    progress = Progress(calib_segments + test_segments, "beacon-accuracy", " runs")
    # Calibration (§6.3.2): runs with no delay configured; the delay is the median error (ours) and
    # the mean (the thesis's "average time difference") of the one-edge estimate.
    cal_ours, cal_edge = _offsets(calib_segments, seconds, 0.0, 0.0, seed, progress, 0)
    delay = float(-np.median(cal_ours))
    delay_edge = float(-np.mean(cal_edge))
    ours, edge = _offsets(test_segments, seconds, delay, delay_edge, seed + 7919, progress, calib_segments)
    progress.close()
    ours_ms, edge_ms = np.asarray(ours) * 1000.0, np.asarray(edge) * 1000.0
    half_frame_ms = 20.0
    rows = [{"estimator": "capture grid + all edges (ours)", "calibrated_delay_ms": delay * 1000.0, "decodes": int(ours_ms.size),
             "within_20ms": float(np.mean(np.abs(ours_ms) <= half_frame_ms)),
             "mean_ms": float(ours_ms.mean()), "std_ms": float(ours_ms.std()),
             "p95_abs_ms": float(np.percentile(np.abs(ours_ms), 95))},
            {"estimator": "first edge, whole frames (thesis)", "calibrated_delay_ms": delay_edge * 1000.0,
             "decodes": int(edge_ms.size), "within_20ms": float(np.mean(np.abs(edge_ms) <= half_frame_ms)),
             "mean_ms": float(edge_ms.mean()), "std_ms": float(edge_ms.std()),
             "p95_abs_ms": float(np.percentile(np.abs(edge_ms), 95))}]
    edges = np.arange(-100, 201, 10)
    hist_rows = [{"bin_ms": f"{a}…{a + 10}", "ours": int(((ours_ms >= a) & (ours_ms < a + 10)).sum()),
                  "thesis_estimator": int(((edge_ms >= a) & (edge_ms < a + 10)).sum())} for a in edges[:-1]]
    csv = write_csv(out / "beacon-accuracy.csv", [{"estimator": "ours", "error_ms": v} for v in ours_ms]
                    + [{"estimator": "thesis", "error_ms": v} for v in edge_ms])
    png = _histogram(out / "beacon-accuracy.png", {"capture grid + all edges (ours)": ours_ms, "first edge (thesis)": edge_ms},
                     edges, "clock offset error after calibration (ms)",
                     "Offset error with a modelled camera link (cf. Fig. 6.21)")
    body = (f"Camera link: {LINK_BASE_S * 1000:.0f} ms base delay, {LINK_JITTER_S * 1000:.0f} ms jitter (std), "
            f"a stall of {LINK_STALL_S[0] * 1000:.0f}…{LINK_STALL_S[1] * 1000:.0f} ms on {LINK_STALL_P:.0%} of "
            "frames, frames never overtake each other. Scene: CIF, LED area 100 px at 0.7 intensity, dynamic "
            f"mask, {_describe()}. The delay is calibrated on {calib_segments} separate runs, then "
            f"{test_segments} runs of {seconds:g} s with random phase and clock offset are measured. Ours: the "
            "stamps put back on the camera's regular capture grid (the lower quartile of each stamp's excess "
            "over a regular grid — a link delays frames, never delivers them early), then the frame start from "
            "every edge of the decoded frame; the thesis's: the stamp of the first frame after the marker's "
            "opening edge.\n\n"
            + markdown_table(rows, digits=3) + "\n" + markdown_table(hist_rows))
    md = write_markdown(out / "beacon-accuracy.md", "Clock offset accuracy (ACFSync mode 1)",
                        "Fig. 6.21 — with the delay of reception (140 ms) known, ±20 ms in 71 % of the cases; "
                        "offsets above 50 ms stem from TCP/IP latency on the camera link.", body, [png])
    return [csv, png, md]


def _histogram(path: Path, series: dict[str, np.ndarray], edges: np.ndarray, xlabel: str, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for label, values in series.items():
        ax.hist(np.clip(values, edges[0], edges[-1] - 1e-9), bins=edges, alpha=0.55, label=label)
    ax.axvspan(-20, 20, color="grey", alpha=0.12)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("decodes")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


# --- beyond the thesis: the camera's rate and exposure ------------------------------------

RATES = (("1.00", 25.0, 1.0), ("1.01", 25.0, 1.01), ("1.02", 25.0, 1.02), ("1.03", 25.0, 1.03),
         ("1.038", 25.0, 1.038), ("1.05", 25.0, 1.05), ("30 fps", 30.0, 1.0))
EXPOSURES = (1.0, 0.75, 0.5, 0.25)


def _rate_video(task: tuple[float, float, float, int, float]) -> dict[str, Any]:
    """One video of a camera at ``base`` × ``ratio`` fps exposing ``share`` of its frame period,
    stamped at its nominal rate ``base`` (a video file's), decoded with the dynamic mask."""
    base, ratio, share, seed, seconds = task
    fps = base * ratio
    rng = np.random.default_rng(seed)
    scene = BeaconScene(**{**REALISTIC, "clutter": 0.5, "fps": fps, "phase_s": float(rng.random() / 25.0),
                           "exposure_s": share / fps})
    renderer = BeaconRenderer(scene, NOON, int(seconds * fps), rng)
    receiver = BeaconReceiver(BeaconReceiverConfig())
    for j in range(renderer.frames):
        receiver.feed(j / base, renderer.frame(j))
    sent = {int(s) % 86_400 for s in transmitted_frames(renderer)}
    shown = {int(s) % 86_400 for s in renderer.frame_start_times()}
    got = [fix.seconds for fix in receiver.fixes]
    return {"sent": len(sent), "ok": len(sent & set(got)), "wrong": sum(1 for s in got if s not in shown)}


def run_rate(out: Path, quick: bool, seed: int) -> list[Path]:
    rates = [RATES[4], RATES[6]] if quick else list(RATES)
    exposures = (1.0, 0.25) if quick else EXPOSURES
    videos, seconds = (1, 8.0) if quick else (2, 20.0)
    tasks = [(base, ratio, share, seed * 1000 + 100 * k + 10 * e + v, seconds)
             for k, (_, base, ratio) in enumerate(rates) for e, share in enumerate(exposures) for v in range(videos)]
    progress = Progress(len(tasks), "beacon-rate", " videos")
    results = iter(run_pool(_rate_video, tasks, progress))
    progress.close()
    rows = []
    for label, base, ratio in rates:
        for share in exposures:
            mine = [next(results) for _ in range(videos)]
            sent = sum(r["sent"] for r in mine)
            ok = sum(r["ok"] for r in mine)
            rows.append({"camera": label if base == 25.0 else "30 fps", "rate_ratio": base * ratio / 25.0,
                         "exposure_share": share, "frames_sent": sent, "decoded": ok,
                         "decoded_share": ok / sent if sent else math.nan, "wrong": sum(r["wrong"] for r in mine)})
    csv = write_csv(out / "beacon-rate.csv", rows)
    series = {f"exposure {share:g} of the frame period": (
        [r["rate_ratio"] for r in rows if r["exposure_share"] == share],
        [r["decoded_share"] for r in rows if r["exposure_share"] == share]) for share in exposures}
    png = line_plot(out / "beacon-rate.png", series, "camera rate ÷ beacon rate (30 fps = 1.2)",
                    "beacon frames decoded", "Beacon frames decoded over the camera's rate and exposure",
                    hlines={"95 %": 0.95})
    worst = min(rows, key=lambda r: r["decoded_share"])
    body = (f"Scene: CIF, LED 200 px, {_describe().replace('camera clock 100 ppm off the beacon' + chr(39) + 's, ', '')}, "
            f"clutter 0.5; the camera runs at the rate given (camera ÷ beacon clock) and exposes the share of its "
            f"frame period given; its frames are stamped at its nominal rate (25 or 30 fps: a video file's), so "
            f"the receiver must find the true rate itself; dynamic mask; per point {videos} videos of {seconds:g} s. "
            f"Goal (issue 16): ≥ 95 % decoded and none wrong for ratios 1.00 … 1.05 and a 30 fps camera. Worst "
            f"point: {worst['camera']}, exposure {worst['exposure_share']:g}: {worst['decoded']}/{worst['frames_sent']}; "
            f"wrong: {sum(r['wrong'] for r in rows)} in all.\n\n" + markdown_table(rows, digits=3))
    md = write_markdown(out / "beacon-rate.md", "Beacon decoding over the camera's rate and exposure (ACFSync mode 1)",
                        "Fig. 5.10 samples the beacon at 1.0377 camera frames per cycle; the thesis gives no error "
                        "rate over the rate or the exposure.", body, [png])
    return [csv, png, md]


EXPERIMENTS = {
    "beacon-area": Experiment("ACFSync beacon: error rate over signal area, dynamic vs fixed mask (Fig. 6.22)",
                              run_area),
    "beacon-intensity": Experiment("ACFSync beacon: error rate over LED intensity, normal vs over-exposed "
                                   "(Fig. 6.23)", run_intensity),
    "beacon-duration": Experiment("ACFSync beacon: reception duration from a random arrival (Fig. 6.25/6.26)",
                                  run_duration),
    "beacon-accuracy": Experiment("ACFSync beacon: clock offset error with a camera-link delay (Fig. 6.21)",
                                  run_accuracy),
    "beacon-rate": Experiment("ACFSync beacon: frames decoded over the camera's rate (1.00-1.05, 30 fps) and "
                              "exposure (issue 16)", run_rate),
}
