"""``acn beacon bits HH:MM:SS`` and ``acn beacon render …`` (DESIGN.md §9, §10; thesis §5.3.3)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


# render flag → BeaconScene field, for error messages that name the flag the user typed
_FLAGS = {"width": "--size", "height": "--size", "fps": "--fps/--rate-ratio", "phase_s": "--phase-ms",
          "area_px": "--area", "intensity": "--intensity", "exposure_s": "--exposure-ms", "gain": "--gain",
          "ambient": "--ambient", "led_off": "--led-off", "clutter": "--clutter", "noise": "--noise",
          "shot_noise": "--shot-noise", "blur": "--blur", "jpeg_quality": "--jpeg-quality",
          "led_x": "--led-pos", "led_y": "--led-pos"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="beacon_command", required=True, metavar="{bits,render}")
    bits = sub.add_parser("bits", help="print the 50 channel bits (before NRZI) of the frame sent at HH:MM:SS",
                          description="Print the 50 channel bits (before NRZI) of the beacon frame that starts "
                                      "at HH:MM:SS: marker 01000000001000, then the (1,7)-RLL code of the time "
                                      "stamp (seconds since midnight ÷ 2) and its CRC-8. An odd second names the "
                                      "frame that started one second earlier.")
    bits.add_argument("time", metavar="HH:MM:SS", help="time of day")
    bits.add_argument("--json", action="store_true",
                      help="print time, ts, crc, data bits, channel bits and LED levels as JSON")

    render = sub.add_parser("render", help="write a synthetic camera video of the beacon",
                            description="Write a video of a camera watching the beacon: LED area, intensity, "
                                        "exposure (light integrated over it, Eq. 5.6), ambient light, clutter, "
                                        "sensor noise, saturation, JPEG and video compression, the camera's rate "
                                        "against the beacon clock and a start phase.")
    render.add_argument("--out", required=True, help="video file to write (.mp4 for mp4v, .avi, .mkv)")
    render.add_argument("--start", default="12:00:00", metavar="HH:MM:SS",
                        help="beacon time at the start of the video (default 12:00:00)")
    render.add_argument("--seconds", type=float, default=20.0, help="length of the video in seconds (default 20)")
    rate = render.add_mutually_exclusive_group()
    rate.add_argument("--fps", type=float, default=None, help="camera frame rate in beacon seconds (default 25)")
    rate.add_argument("--rate-ratio", type=float, default=None, metavar="R",
                      help="camera rate ÷ beacon clock rate, e.g. 1.0377 (Fig. 5.10); sets fps = 25·R")
    render.add_argument("--phase-ms", type=float, default=0.0,
                        help="the first exposure starts this long after --start (default 0)")
    render.add_argument("--size", default="352x288", metavar="WxH", help="image size (default CIF 352x288)")
    render.add_argument("--area", type=float, default=200.0, metavar="PX",
                        help="signal area: pixels covered by the LED (default 200)")
    render.add_argument("--intensity", type=float, default=1.0, help="LED intensity 0 … 1 (default 1)")
    render.add_argument("--exposure-ms", type=float, default=None,
                        help="exposure time (default: the whole frame period)")
    render.add_argument("--gain", type=float, default=1.0,
                        help="sensor gain; above 1 over-exposes and saturates (default 1)")
    render.add_argument("--ambient", type=float, default=0.35, help="background illumination 0 … 2 (default 0.35)")
    render.add_argument("--led-off", type=float, default=0.08, help="brightness of the dark LED (default 0.08)")
    render.add_argument("--clutter", type=float, default=0.0, help="moving background clutter 0 … 1 (default 0)")
    render.add_argument("--noise", type=float, default=2.0, help="read noise, grey levels std (default 2)")
    render.add_argument("--shot-noise", type=float, default=0.05,
                        help="shot-noise variance per grey level (default 0.05)")
    render.add_argument("--blur", type=float, default=0.7, help="optical blur std in pixels (default 0.7)")
    render.add_argument("--jpeg-quality", type=int, default=None, metavar="Q",
                        help="re-encode every frame as JPEG at quality Q (an MJPEG camera; default: off)")
    render.add_argument("--led-pos", default=None, metavar="X,Y", help="LED centre (default 60 %% / 40 %% of the image)")
    render.add_argument("--codec", choices=("mp4v", "MJPG", "FFV1"), default="mp4v",
                        help="video codec (H.264 is not in OpenCV's pip wheels; default mp4v)")
    render.add_argument("--bitrate", type=int, default=None, metavar="BPS",
                        help="video bit rate in bit/s (mp4v; default: the codec's)")
    render.add_argument("--seed", type=int, default=1, help="random seed of scene and noise (default 1)")
    render.add_argument("--json", action="store_true", help="print what was written as JSON")
    render.add_argument("--quiet", action="store_true", help="no progress line")


def _fail(message: str) -> int:
    print(f"acn beacon: {message}", file=sys.stderr)
    return 2


def run_bits(args: argparse.Namespace) -> int:
    from acn_mw.layer3_coordination.acfsync.beacon.code import (
        channel_bits,
        crc8,
        data_bits,
        format_hhmmss,
        nrzi,
        parse_hhmmss,
        timestamp_of_seconds,
    )

    try:
        seconds = parse_hhmmss(args.time)
    except ValueError as exc:
        return _fail(f"bits: {exc}")
    ts = timestamp_of_seconds(seconds)
    bits = channel_bits(ts)
    if seconds % 2:
        print(f"acn beacon bits: {args.time} is odd; the frame sent then started at {format_hhmmss(2 * ts)}",
              file=sys.stderr)
    if args.json:
        print(json.dumps({"time": format_hhmmss(2 * ts), "ts": ts, "crc": crc8(ts.to_bytes(2, "big")),
                          "data_bits": data_bits(ts), "channel_bits": bits,
                          "levels": "".join(str(v) for v in nrzi(bits))}))
    else:
        print(bits)
    return 0


def _scene_from_args(args: argparse.Namespace):
    from pydantic import ValidationError

    from acn_mw.layer3_coordination.acfsync.beacon.code import BEACON_HZ
    from acn_mw.sim.beacon_video import BeaconScene

    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size {args.size!r} is not WxH, e.g. 352x288") from None
    led_x = led_y = None
    if args.led_pos is not None:
        try:
            led_x, led_y = (float(v) for v in args.led_pos.split(","))
        except ValueError:
            raise ValueError(f"--led-pos {args.led_pos!r} is not X,Y") from None
    fps = 25.0 if args.fps is None else args.fps
    if args.rate_ratio is not None:
        fps = BEACON_HZ * args.rate_ratio
    values = dict(width=width, height=height, fps=fps, phase_s=args.phase_ms / 1000.0, area_px=args.area,
                  intensity=args.intensity, gain=args.gain, ambient=args.ambient, led_off=args.led_off,
                  clutter=args.clutter, noise=args.noise, shot_noise=args.shot_noise, blur=args.blur,
                  jpeg_quality=args.jpeg_quality, led_x=led_x, led_y=led_y,
                  exposure_s=None if args.exposure_ms is None else args.exposure_ms / 1000.0)
    try:
        return BeaconScene(**values)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err["loc"][0]) if err["loc"] else ""
        raise ValueError(f"{_FLAGS.get(field, field)} {err.get('input')!r}: {err['msg']}") from None


def run_render(args: argparse.Namespace) -> int:
    import numpy as np

    from acn_mw.layer3_coordination.acfsync.beacon.code import format_hhmmss, parse_hhmmss
    from acn_mw.progress import Progress
    from acn_mw.sim.beacon_video import BeaconRenderer, VideoError, transmitted_frames, write_video

    try:
        start = parse_hhmmss(args.start)
        scene = _scene_from_args(args)
        if not 0 < args.seconds <= 86_400:
            raise ValueError(f"--seconds {args.seconds}: must be > 0 and at most a day")
        if args.bitrate is not None and args.bitrate <= 0:
            raise ValueError(f"--bitrate {args.bitrate}: must be positive")
        frames = int(round(args.seconds * scene.fps))
        if frames < 1:
            raise ValueError(f"--seconds {args.seconds}: shorter than one frame")
        renderer = BeaconRenderer(scene, start, frames, np.random.default_rng(args.seed))
    except ValueError as exc:
        return _fail(f"render: {exc}")
    out = Path(args.out)
    if not out.parent.is_dir():
        return _fail(f"render: --out {args.out}: directory {out.parent} does not exist")
    progress = Progress(frames, f"rendering {out.name}", " frames", enabled=not args.quiet)

    def images():
        for j in range(frames):
            yield renderer.frame(j)
            progress.update(j + 1)

    try:
        written = write_video(out, images(), scene.fps, args.codec, args.bitrate)
    except VideoError as exc:
        return _fail(f"render: {exc}")
    finally:
        progress.close()
    sent = [format_hhmmss(int(s)) for s in transmitted_frames(renderer)]
    summary = {"out": str(out), "frames": written, "fps": scene.fps, "width": scene.width, "height": scene.height,
               "codec": args.codec, "start": args.start, "beacon_frames": sent, "led_roi": list(renderer.led_roi)}
    if args.json:
        print(json.dumps(summary))
    else:
        span = f"{sent[0]} … {sent[-1]}" if sent else "none complete"
        x, y, w, h = renderer.led_roi
        print(f"wrote {out}: {written} frames {scene.width}x{scene.height} at {scene.fps:g} fps ({args.codec}); "
              f"{len(sent)} whole beacon frames ({span}); LED at --roi {x},{y},{w},{h}")
    return 0


def run(args: argparse.Namespace) -> int:
    return run_bits(args) if args.beacon_command == "bits" else run_render(args)
