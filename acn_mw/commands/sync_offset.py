"""``acn sync offset A B``: the frame offset of two videos of one scene (ACFSync mode 2 offline).

Both videos are read frame by frame into a :class:`SaliencyMeter` each (time stamps: frame
index ÷ frame rate), then every salient event of A is correlated with B (Eq. 5.9, §5.3.4)
and the events' Ψ are summed for the overall offset. The offset is B relative to A, positive
when B lags (an event of A's frame n shows in B's frame n + offset).

Footage from moving cameras: the saliency is measured on the flow less the camera's own
motion (a similarity fitted with RANSAC, ``--motion``), and a frame pair counts as the camera
slewing (Moving: no event there) only when that motion exceeds ``--slew-px`` or a third of the
feature points is lost — a shaking or walking camera still listens. Short clips: the horizon
is 50 frames, or half the clip when that is shorter (``--horizon auto``). When no offset can
be found the command says why in one line and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np



def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("a", metavar="A", help="reference video file")
    parser.add_argument("b", metavar="B", help="video file to measure against A")
    parser.add_argument("--json", action="store_true",
                        help="print offset_frames, offset_subframe, certainty, events … as JSON")
    parser.add_argument("--horizon", default="auto", metavar="D",
                        help="d: saliency values correlated per event; offsets up to ±(d−1) frames (default auto: "
                             "50, or half the shorter clip when that is less, at least 16)")
    parser.add_argument("--threshold", default="auto", metavar="DELTA",
                        help="δ_s, the saliency of an event: a number, or auto = the 90th percentile of A's curve (default)")
    parser.add_argument("--fps", type=float, default=0.0,
                        help="frame rate if the files do not say (default: read from A)")
    parser.add_argument("--width", type=int, default=352,
                        help="frames are scaled to this width for the optical flow; 0 = as they are (default 352, CIF)")
    parser.add_argument("--max-frames", type=int, default=0, metavar="N", help="read at most N frames of each (0: all)")
    parser.add_argument("--motion", choices=("similarity", "homography", "none"), default="similarity",
                        help="camera motion subtracted from the flow: a similarity or a homography fitted with "
                             "RANSAC, or none (the thesis's raw flow; default similarity)")
    parser.add_argument("--slew-px", type=float, default=SLEW_PX, metavar="PX",
                        help=f"camera motion (px per frame at --width) above which a frame pair counts as the camera "
                             f"slewing: no event there (default {SLEW_PX:g})")
    parser.add_argument("--eq59", action="store_true",
                        help="correlate the curves as Eq. 5.9 is written, without subtracting their means")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


SLEW_PX = 25.0
"""Offline, a camera counts as slewing above 25 px per frame at 352 px wide (7 % of the width)."""
SLEW_LOSS = 0.3
"""… or when it loses a third of its feature points from one frame to the next."""


class UsageError(Exception):
    pass


class NoOffset(Exception):
    """The videos were read, but no offset can be measured from them; the message says why."""


def build_namespace(a: str, b: str, **options) -> argparse.Namespace:
    """The arguments of ``acn sync offset A B`` with their defaults, for callers in Python."""
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args([a, b, "--quiet"])
    for name, value in options.items():
        setattr(args, name, value)
    return args


def _open(path: str):
    from acn_mw.layer0_sensing.video import VideoError, VideoReader

    try:
        return VideoReader(path)
    except VideoError as exc:
        raise UsageError(str(exc)) from None


def saliency_curve(path: str, config, max_frames: int, progress_label: str,
                   quiet: bool) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Saliency values, the Listening mask, the file's frame rate and the points tracked per
    frame, reading ``path`` once."""
    from acn_mw.layer3_coordination.acfsync.cooperative.saliency import MotionState, SaliencyMeter
    from acn_mw.progress import Progress

    video = _open(path)
    fps = video.fps or 0.0
    total = video.frame_count or 0
    if max_frames:
        total = min(total, max_frames) if total > 0 else max_frames
    period = 1.0 / (config.fps if config.fps else 25.0)
    meter = SaliencyMeter(config, 0.0, listening=True)
    progress = Progress(max(total, 1), progress_label, " frames", enabled=not quiet and total > 0)
    values, listening, tracked = [], [], []
    k = 0
    try:
        while not max_frames or k < max_frames:
            frame = video.read()
            if frame is None:
                break
            sample = meter.feed(frame, k * period)
            values.append(sample.value)
            listening.append(sample.state is MotionState.LISTENING)
            tracked.append(sample.tracked)
            k += 1
            progress.update(k)
    finally:
        video.close()
        progress.close()
    if k == 0:
        raise UsageError(f"{path}: no frame could be decoded")
    return np.asarray(values), np.asarray(listening, bool), float(fps), np.asarray(tracked)


def _frame_rate(path: str) -> float:
    with _open(path) as video:
        return video.fps or 0.0


def _frame_count(path: str) -> int:
    with _open(path) as video:
        return video.frame_count or 0


def _horizon(text: str, frames: int) -> int:
    """--horizon: a number, or auto = 50, or half the shorter clip (at least 16) when that is less."""
    if text == "auto":
        return 50 if frames <= 0 else max(16, min(50, frames // 2))
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"--horizon {text!r}: expected 5 … 1000 frames or auto") from None
    if not 5 <= value <= 1000:
        raise UsageError(f"--horizon {text}: expected 5 … 1000 frames or auto")
    return value


def _threshold(text: str) -> float | None:
    if text == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--threshold {text!r}: expected a positive number or auto") from None
    if not math.isfinite(value) or value <= 0:
        raise UsageError(f"--threshold {text!r}: expected a positive number or auto")
    return value


def measure(args: argparse.Namespace) -> dict:
    from acn_mw.layer3_coordination.acfsync.cooperative.correlation import no_offset_reason, offset_of_curves
    from acn_mw.config.acfsync import SyncSection

    _horizon(str(args.horizon), 0)
    if not math.isfinite(args.slew_px) or not 0 < args.slew_px <= 1000:
        raise UsageError(f"--slew-px {args.slew_px}: expected 0 … 1000 px per frame")
    if args.width < 0 or args.width > 8192:
        raise UsageError(f"--width {args.width}: expected 0 … 8192")
    if args.max_frames < 0:
        raise UsageError(f"--max-frames {args.max_frames}: expected ≥ 0")
    if args.fps < 0 or args.fps > 1000 or not math.isfinite(args.fps):
        raise UsageError(f"--fps {args.fps}: expected 0 … 1000")
    threshold = _threshold(args.threshold)
    for path in (args.a, args.b):
        _open(path).close()
    fps = args.fps or _frame_rate(args.a) or 25.0
    fps_b = _frame_rate(args.b)
    if not args.fps and fps_b and abs(fps_b - fps) > 0.01 * fps:
        raise UsageError(f"{args.b}: {fps_b:g} fps, but {args.a} has {fps:g} fps; resample one, or force --fps")
    counts = [n for n in (_frame_count(args.a), _frame_count(args.b)) if n > 0]
    if args.max_frames:
        counts = [min(n, args.max_frames) for n in counts] or [args.max_frames]
    horizon = _horizon(str(args.horizon), min(counts) if counts else 0)
    config = SyncSection(fps=fps, horizon_frames=horizon, process_width=args.width,
                         send_delay_frames=horizon // 2, zero_mean=not args.eq59,
                         motion_compensation=args.motion, global_motion_px=args.slew_px, loss_threshold=SLEW_LOSS)
    s_a, listening_a, _, tracked_a = saliency_curve(args.a, config, args.max_frames, "A", args.quiet)
    s_b, _, _, _ = saliency_curve(args.b, config, args.max_frames, "B", args.quiet)
    if str(args.horizon) == "auto":
        shorter = _horizon("auto", min(len(s_a), len(s_b)))
        if shorter != horizon:  # the container's frame count was wrong
            horizon = shorter
            config = config.model_copy(update={"horizon_frames": horizon, "send_delay_frames": horizon // 2})
    result = None
    if len(s_a) >= horizon and len(s_b) >= horizon:
        result = offset_of_curves(s_a, s_b, 1.0 / fps, horizon=horizon, send_delay=config.send_delay_frames,
                                  threshold=threshold, zero_mean=config.zero_mean, listening_a=listening_a)
    if result is None or result.combined is None:
        used = result.threshold if result is not None else (threshold if threshold is not None else math.inf)
        raise NoOffset(no_offset_reason(s_a, s_b, horizon, config.send_delay_frames, used, listening_a, tracked_a))
    combined = result.combined
    events = [{"frame_a": e.frame, "offset_frames": e.correlation.offset_frames,
               "offset_subframe": round(e.correlation.offset_subframe, 3),
               "certainty": _finite(e.correlation.certainty)} for e in result.events]
    out = {
        "offset_frames": combined.offset_frames,
        "offset_subframe": round(combined.offset_subframe, 3),
        "offset_s": round(combined.offset_s, 4),
        "certainty": _finite(combined.certainty),
        "events": events,
        "agreeing_events": sum(1 for e in events if abs(e["offset_frames"] - combined.offset_frames) <= 1),
        "threshold": result.threshold,
        "horizon": horizon,
        "fps": fps,
        "frames_a": len(s_a),
        "frames_b": len(s_b),
        "drift_ppm": round(result.drift.drift_ppm, 1) if result.drift else None,
    }
    return out


def _finite(value: float) -> float | None:
    """JSON has no infinity: a certainty of ∞ (Ψ with a single peak) is written as null."""
    return round(value, 4) if math.isfinite(value) else None


def run(args: argparse.Namespace) -> int:
    try:
        out = measure(args)
    except UsageError as exc:
        print(f"acn sync offset: {exc}", file=sys.stderr)
        return 2
    except NoOffset as exc:
        if args.json:
            print(json.dumps({"offset_frames": None, "reason": str(exc), "events": []}))
        print(f"acn sync offset: no offset: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(out))
    else:
        lag = "B lags A" if out["offset_frames"] > 0 else ("B leads A" if out["offset_frames"] < 0 else "in step")
        certainty = "∞ (single peak)" if out["certainty"] is None else f"{out['certainty']:.2f}"
        print(f"offset: {out['offset_frames']:+d} frames ({lag}; {out['offset_s']:+.3f} s at {out['fps']:g} fps)")
        print(f"sub-frame offset: {out['offset_subframe']:+.2f} frames")
        print(f"certainty: {certainty}")
        print(f"events: {len(out['events'])}, {out['agreeing_events']} within ±1 frame of the offset "
              f"(horizon {out['horizon']} frames)")
    return 0
