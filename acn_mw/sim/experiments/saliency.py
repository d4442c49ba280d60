"""ACFSync mode 2 on synthetic multi-view scenes (thesis §6.4.2–6.4.4, Figs. 6.29–6.37).

Every run renders the scene of §6.4.1 (:func:`acn_mw.sim.scenes.watch_scene`: a walker
stops ~2 s to look at his watch) through the reference camera (circle 0°) and another camera
whose video lags by ``LAG`` frames, 180 frames each at 352×288 and 25 fps with Gaussian noise,
and runs ``acn sync offset``'s analysis on the two saliency curves
(:func:`~acn_mw.layer3_coordination.acfsync.cooperative.correlation.offset_of_curves`: events of A above
the 90th percentile, d = 50, Ψ summed over the events). The thesis plots the offset it found
(0 = right, since its videos are in step); we inject a known lag and plot the **error**
(found − injected), so 0 is right here too. Two correlations are reported: Eq. 5.9 as
written, and with each curve's mean removed first (the default of ``acn sync offset``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acn_mw.layer3_coordination.acfsync.cooperative.correlation import offset_of_curves
from acn_mw.config.acfsync import SyncSection
from acn_mw.layer3_coordination.acfsync.cooperative.saliency import SaliencyMeter
from acn_mw.progress import Progress
from acn_mw.sim.experiments.common import Experiment, line_plot, markdown_table, write_csv, write_markdown
from acn_mw.sim.scenes import FPS, View, arc_angles, arc_camera, circle_angles, circle_camera, watch_scene

LAG = 7
FRAMES = 180
THERMAL_NOISE = 2.0
"""σ of the "minimal thermal noise" every video gets (§6.4.1) in the perspective and crowd runs."""


QUICK_FRAMES = 100
"""--quick: the walker stops after 0.8 s instead of 2 s; up to his restart plus a window; one
camera against 0° per sweep (circle 30°; crowd: 7 persons, 180°)."""


def scene_for(people: int, seed: int, quick: bool):
    return watch_scene(people, seed=seed, stop_at_s=0.8, start_x=-1.2) if quick else watch_scene(people, seed=seed)


def curve(view: View, frames: int = FRAMES) -> np.ndarray:
    config = SyncSection(fps=view.fps)
    meter = SaliencyMeter(config, 0.0, listening=True)
    return np.array([meter.feed(frame, k / view.fps).value for k, frame in enumerate(view.frames(frames))])


def compare(s_a: np.ndarray, s_b: np.ndarray) -> dict:
    """Error of the found offset (frames), certainty and the share of events within ±1 frame,
    for the mean-removed Ψ and for Eq. 5.9 as written."""
    out = {}
    for name, zero_mean in (("", True), ("eq59_", False)):
        result = offset_of_curves(s_a, s_b, 1.0 / FPS, zero_mean=zero_mean)
        c = result.combined
        within = [abs(e.correlation.offset_frames - LAG) <= 1 for e in result.events]
        out[f"{name}error_frames"] = (c.offset_frames - LAG) if c else None
        out[f"{name}subframe_error"] = round(c.offset_subframe - LAG, 3) if c else None
        out[f"{name}certainty"] = round(min(c.certainty, 99.0), 3) if c else None
        out[f"{name}events"] = len(result.events)
        out[f"{name}events_within_1"] = round(float(np.mean(within)), 3) if within else None
    return out


def _series(rows: list[dict], x: str, keys: dict[str, str]) -> dict:
    return {label: ([r[x] for r in rows if r[k] is not None], [r[k] for r in rows if r[k] is not None])
            for label, k in keys.items()}


def _plots(out: Path, stem: str, rows: list[dict], x: str, xlabel: str, title: str) -> list[Path]:
    error = line_plot(out / f"{stem}_error.png",
                      _series(rows, x, {"mean removed": "error_frames", "Eq. 5.9 as written": "eq59_error_frames"}),
                      xlabel, f"found − injected offset, frames (0 = right; injected {LAG})", title,
                      hlines={"+1": 1.0, "−1": -1.0})
    cert = line_plot(out / f"{stem}_certainty.png",
                     _series(rows, x, {"mean removed": "certainty", "Eq. 5.9 as written": "eq59_certainty"}),
                     xlabel, "certainty A_peak1/A_peak2 − 1 (§6.1)", title)
    return [error, cert]


def _summary(rows: list[dict], x: str, unit: str) -> str:
    right = [r[x] for r in rows if r["error_frames"] is not None and abs(r["error_frames"]) <= 1]
    right59 = [r[x] for r in rows if r["eq59_error_frames"] is not None and abs(r["eq59_error_frames"]) <= 1]
    return (f"Within ±1 frame (mean removed): {len(right)}/{len(rows)} — at {', '.join(f'{v:g}' for v in right)}{unit}.\n\n"
            f"Within ±1 frame (Eq. 5.9 as written): {len(right59)}/{len(rows)} — at "
            f"{', '.join(f'{v:g}' for v in right59)}{unit}.\n")


def run_noise(out: Path, quick: bool, seed: int) -> list[Path]:
    frames = QUICK_FRAMES if quick else FRAMES
    sigmas = [20.0] if quick else [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0]
    scene = scene_for(1, seed, quick)
    camera = circle_camera(0.0)
    rows = []
    progress = Progress(len(sigmas), "sync-noise", " levels")
    for i, sigma in enumerate(sigmas):
        s_a = curve(View(scene, camera, noise_sigma=sigma, seed=seed * 1000 + i), frames)
        s_b = curve(View(scene, camera, lag_frames=LAG, noise_sigma=sigma, seed=seed * 1000 + 500 + i), frames)
        rows.append({"noise_sigma": sigma, **compare(s_a, s_b)})
        progress.update(i + 1)
    progress.close()
    figures = _plots(out, "sync_noise", rows, "noise_sigma", "Gaussian noise σ (grey levels)",
                     "Camera 0° against itself, independent noise (cf. Fig. 6.29)")
    body = ("Camera 0° of the circle correlated with a second rendering of itself that has its own noise "
            f"and lags by {LAG} frames.\n\n" + _summary(rows, "noise_sigma", "") + "\n" + markdown_table(rows))
    md = write_markdown(out / "sync_noise.md", "ACFSync mode 2 under noise",
                        "Fig. 6.29 — the offset is right (0) with high certainty for noise σ up to 20; "
                        "above 30 the offsets are wrong.", body, figures)
    return [write_csv(out / "sync_noise.csv", rows), *figures, md]


def _perspective_rows(scene, cameras: list[tuple[str, float, object]], seed: int, label: str,
                      frames: int) -> list[dict]:
    s_a = curve(View(scene, circle_camera(0.0), noise_sigma=THERMAL_NOISE, seed=seed), frames)
    rows = []
    progress = Progress(len(cameras), label, " cameras")
    for i, (setting, angle, camera) in enumerate(cameras):
        s_b = curve(View(scene, camera, lag_frames=LAG, noise_sigma=THERMAL_NOISE, seed=seed + 1 + i), frames)
        rows.append({"setting": setting, "angle_deg": round(angle, 1), **compare(s_a, s_b)})
        progress.update(i + 1)
    progress.close()
    return rows


def run_perspective(out: Path, quick: bool, seed: int) -> list[Path]:
    circle = [30.0] if quick else circle_angles(10.0)
    arcs = [] if quick else arc_angles(15)
    cameras = [("circle", a, circle_camera(a)) for a in circle]
    cameras += [("arc_vertical", a, arc_camera(a, "vertical")) for a in arcs]
    cameras += [("arc_horizontal", a, arc_camera(a, "horizontal")) for a in arcs]
    rows = _perspective_rows(scene_for(1, seed, quick), cameras, seed * 1000, "sync-perspective",
                             QUICK_FRAMES if quick else FRAMES)
    written = [write_csv(out / "sync_perspective.csv", rows)]
    sections = []
    captions = {"circle": ("camera on the circle, azimuth (°)", "Circle of 36 cameras against 0° (cf. Fig. 6.31)",
                           "Fig. 6.31 — right up to 45° and between 170° and 200° (best at 180°); 25–50 frames off elsewhere."),
                "arc_vertical": ("z-axis view angle (°)", "Arc across the walk against 0° (cf. Fig. 6.33)",
                                 "Fig. 6.33 — best at 15° (= circle 0°), still good up to 30°, worse higher up."),
                "arc_horizontal": ("z-axis view angle (°)", "Arc along the walk against 0° (cf. Fig. 6.35)",
                                   "Fig. 6.35 — no view angle on this arc gives good correlation.")}
    for setting, (xlabel, title, thesis) in captions.items():
        part = [r for r in rows if r["setting"] == setting]
        if not part:
            continue
        figures = _plots(out, f"sync_perspective_{setting}", part, "angle_deg", xlabel, title)
        written += figures
        sections.append(f"## {title}\n\n**Thesis:** {thesis}\n\n" + _summary(part, "angle_deg", "°") + "\n"
                        + markdown_table(part) + "\n" + "".join(f"![{p.stem}]({p.name})\n" for p in figures))
    md = write_markdown(out / "sync_perspective.md", "ACFSync mode 2 and the perspective",
                        "Figs. 6.31, 6.33, 6.35 (below, per setting).",
                        f"Every camera's video lags by {LAG} frames; noise σ = {THERMAL_NOISE}.\n\n" + "\n".join(sections))
    return written + [md]


def run_crowd(out: Path, quick: bool, seed: int) -> list[Path]:
    angles = [180.0] if quick else circle_angles(10.0)
    written, sections = [], []
    thesis = {2: "Fig. 6.36 — pair scene: still right for the counterpart camera, with a lower certainty.",
              7: "Fig. 6.37 — crowded scene (7 persons): unacceptable correlation results."}
    all_rows = []
    for people in ((7,) if quick else (2, 7)):
        cameras = [("circle", a, circle_camera(a)) for a in angles]
        rows = _perspective_rows(scene_for(people, seed, quick), cameras, seed * 1000 + people, f"sync-crowd {people}",
                                 QUICK_FRAMES if quick else FRAMES)
        for r in rows:
            r["people"] = people
        all_rows += rows
        title = f"{people} persons on a circle of cameras against 0°"
        figures = _plots(out, f"sync_crowd_{people}", rows, "angle_deg", "camera on the circle, azimuth (°)", title)
        written += figures
        sections.append(f"## {title}\n\n**Thesis:** {thesis[people]}\n\n" + _summary(rows, "angle_deg", "°") + "\n"
                        + markdown_table(rows) + "\n" + "".join(f"![{p.stem}]({p.name})\n" for p in figures))
    md = write_markdown(out / "sync_crowd.md", "ACFSync mode 2 and the number of targets",
                        "Figs. 6.36 / 6.37 (below, per scene).",
                        f"One person looks at his watch, the others only cross; every camera's video lags by {LAG} "
                        f"frames; noise σ = {THERMAL_NOISE}.\n\n" + "\n".join(sections))
    return [write_csv(out / "sync_crowd.csv", all_rows), *written, md]


EXPERIMENTS = {
    "sync-noise": Experiment("ACFSync mode 2: frame offset under Gaussian noise (Fig. 6.29)", run_noise),
    "sync-perspective": Experiment("ACFSync mode 2: offset against view angle, circle and arcs (Figs. 6.31/6.33/6.35)",
                                   run_perspective),
    "sync-crowd": Experiment("ACFSync mode 2: pair and crowded scenes (Figs. 6.36/6.37)", run_crowd),
}
