"""``acn sync beacon-decode VIDEO``: the time stamps an optical beacon sent in a video (§5.3.3).

Frame i of the video is taken to have been exposed at local time ``--t0 + i/fps`` (fps from
the container, or ``--fps``); the offset printed for each decoded beacon frame is beacon
time − local time of its start, so with the default ``--t0 0`` it is the time of day of the
video's first frame. Offsets are kept continuous across midnight.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path



def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("video", metavar="VIDEO", help="a video file OpenCV can read (mp4, avi, mkv, …)")
    parser.add_argument("--json", action="store_true",
                        help="print a JSON list of {frame, timestamp, seconds, offset_s}")
    parser.add_argument("--mask", choices=("dynamic", "fixed"), default="dynamic",
                        help="find the beacon from frame differences (default) or use --roi")
    parser.add_argument("--roi", default=None, metavar="X,Y,W,H", help="the beacon's region for --mask fixed")
    parser.add_argument("--delay-ms", type=float, default=0.0,
                        help="reception delay: exposure start to frame stamp (default 0 for a file)")
    parser.add_argument("--t0", default="0", metavar="SECONDS|HH:MM:SS[.fff]",
                        help="local time of the first frame (default 0)")
    parser.add_argument("--fps", type=float, default=None, help="frame rate, overriding the container's")
    parser.add_argument("--exposure-ms", type=float, default=None,
                        help="the camera's exposure time, for timing the edges (default: the whole frame period; "
                             "a shorter exposure left unsaid makes the offsets up to half the gap late)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def _fail(message: str) -> int:
    print(f"acn sync beacon-decode: {message}", file=sys.stderr)
    return 2


def _parse_t0(text: str) -> float:
    try:
        if ":" in text:
            h, m, s = text.split(":")
            value = int(h) * 3600 + int(m) * 60 + float(s)
        else:
            value = float(text)
    except ValueError:
        raise ValueError(f"--t0 {text!r} is neither seconds nor HH:MM:SS[.fff]") from None
    if not math.isfinite(value):
        raise ValueError(f"--t0 {text!r} is not finite")
    return value


def run(args: argparse.Namespace) -> int:
    from acn_mw.layer0_sensing.video import VideoError, VideoReader

    from acn_mw.layer3_coordination.acfsync.beacon.code import format_hhmmss
    from acn_mw.config.acfsync import BeaconReceiverConfig
    from acn_mw.layer3_coordination.acfsync.beacon.receiver import BeaconReceiver
    from acn_mw.progress import Progress

    try:
        t0 = _parse_t0(args.t0)
        roi = None
        if args.roi is not None:
            try:
                roi = tuple(int(v) for v in args.roi.split(","))
            except ValueError:
                raise ValueError(f"--roi {args.roi!r} is not X,Y,W,H") from None
            if len(roi) != 4 or min(roi[:2]) < 0 or min(roi[2:]) <= 0:
                raise ValueError(f"--roi {args.roi!r} is not X,Y,W,H with X, Y ≥ 0 and W, H > 0")
        if args.mask == "fixed" and roi is None:
            raise ValueError("--mask fixed needs --roi X,Y,W,H")
        if not 0 <= args.delay_ms <= 10_000:
            raise ValueError(f"--delay-ms {args.delay_ms}: must be 0 … 10000")
        if args.exposure_ms is not None and not 0 < args.exposure_ms <= 1000:
            raise ValueError(f"--exposure-ms {args.exposure_ms}: must be > 0 and at most 1000")
        config = BeaconReceiverConfig(mask=args.mask, roi=roi, reception_delay_s=args.delay_ms / 1000.0,
                                      exposure_s=None if args.exposure_ms is None else args.exposure_ms / 1000.0)
    except ValueError as exc:
        return _fail(str(exc))
    path = Path(args.video)
    try:
        video = VideoReader(args.video)
    except VideoError as exc:
        return _fail(str(exc))
    fps = args.fps or video.fps
    if not fps:
        video.close()
        return _fail(f"{args.video}: the container states no frame rate; give --fps")
    total = video.frame_count or 0
    progress = Progress(max(total, 1), f"decoding {path.name}", " frames", enabled=not args.quiet and total > 250)
    receiver = BeaconReceiver(config)
    index = 0
    try:
        for frame in video:
            receiver.feed(t0 + index / fps, frame)
            index += 1
            progress.update(index)
    finally:
        progress.close()
        video.close()
    if index == 0:
        return _fail(f"{args.video}: no frame could be read")
    rows, previous = [], None
    for fix in receiver.fixes:
        offset = fix.seconds - fix.local_start
        if previous is not None:
            offset -= 86_400.0 * round((offset - previous) / 86_400.0)
        previous = offset
        rows.append({"frame": fix.frame, "timestamp": format_hhmmss(fix.seconds), "seconds": fix.seconds,
                     "offset_s": round(offset, 4)})
    if args.json:
        print(json.dumps(rows))
    else:
        for row in rows:
            print(f"frame {row['frame']:>7}  {row['timestamp']}  offset {row['offset_s']:+.4f} s")
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(receiver.rejected.items())) or "none"
    print(f"{len(rows)} beacon frames decoded from {index} video frames at {fps:g} fps; refused: {rejected}",
          file=sys.stderr)
    return 0 if rows else 1
