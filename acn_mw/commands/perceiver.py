"""``acn perceiver --id P --config FILE``: a perceiver from video; ``acn perceiver calibrate …``: its homography.

The perceiver (:class:`acn_mw.perceiver.process.Perceiver`) runs until its file ends or it
gets SIGTERM / SIGINT, then logs its counters (tracks, TIMs published), writes them to
``--stats FILE`` as JSON and exits 0. Bad input — a config error, an unopenable video, a
degenerate homography, a missing model file, no Zenoh — is one line naming it, exit 2 (1
when Zenoh cannot be opened).

``calibrate`` fits the image → ground homography to ≥ 4 pairs (``--points "u,v:x,y;…"`` or
``--pairs FILE.toml`` holding ``points = [[u, v, x, y], …]``) with ``cv2.findHomography``,
prints it with the reprojection error in pixels and metres, and prints (or writes to
``--out``) the ``[homography]`` table of the perceiver config.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import tomllib
from pathlib import Path

log = logging.getLogger("acn.perceiver")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--id", type=int, help="perceiver id; must match the config's id")
    parser.add_argument("--config", help="the perceiver's TOML config")
    parser.add_argument("--stats", metavar="FILE", help="write the perceiver's counters here as JSON on exit")
    sub = parser.add_subparsers(dest="action", metavar="{calibrate}")
    cal = sub.add_parser("calibrate", help="fit the image → ground homography from ≥ 4 point pairs",
                         description="Fit the image → ground homography of a perceiver's camera from ≥ 4 "
                                     "image ↔ ground point pairs (cv2.findHomography) and print it with its "
                                     "reprojection error and the [homography] table of the config.")
    given = cal.add_mutually_exclusive_group(required=True)
    given.add_argument("--points", metavar="PAIRS",
                       help='"u,v:x,y;u,v:x,y;…": pixel (u, v) of the image and ground point (x, y) in m')
    given.add_argument("--pairs", metavar="FILE", help="a TOML file with points = [[u, v, x, y], …]")
    cal.add_argument("--image", metavar="IMAGE", help="a frame of the camera: the pixels must lie inside it")
    cal.add_argument("--preview", metavar="PNG", help="draw the pairs, their reprojection and a 1 m ground grid "
                                                      "on --image into this PNG")
    cal.add_argument("--out", metavar="FILE", help="write the [homography] table to this file")
    cal.add_argument("--json", action="store_true", help="print matrix and errors as JSON")


class UsageError(Exception):
    pass


def parse_points(text: str) -> list[list[float]]:
    """``"u,v:x,y;…"`` → [[u, v, x, y], …]."""
    pairs = []
    for k, item in enumerate(filter(None, (p.strip() for p in text.split(";"))), start=1):
        image, sep, ground = item.partition(":")
        try:
            if not sep:
                raise ValueError
            u, v = (float(c) for c in image.split(","))
            x, y = (float(c) for c in ground.split(","))
        except ValueError:
            raise UsageError(f"--points pair {k} {item!r} is not u,v:x,y") from None
        pairs.append([u, v, x, y])
    return pairs


def read_pairs(path: str) -> list[list[float]]:
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"--pairs file {path!r} does not exist") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"--pairs file {path!r}: {exc}") from None
    points = data.get("points", data.get("homography", {}).get("points"))
    if not isinstance(points, list) or not all(isinstance(p, list) and len(p) == 4 and
                                               all(isinstance(c, (int, float)) for c in p) for p in points):
        raise UsageError(f"--pairs file {path!r}: needs points = [[u, v, x, y], …] (numbers)")
    return [[float(c) for c in p] for p in points]


def homography_table(matrix) -> str:
    rows = ",\n    ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in matrix)
    return f"[homography]\nmatrix = [\n    {rows},\n]\n"


def _calibrate(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from acn_mw.layer2_positioning.homography import HomographyError, fit_homography

    pairs = parse_points(args.points) if args.points else read_pairs(args.pairs)
    pts = np.asarray(pairs, dtype=float).reshape(-1, 4)
    image = None
    if args.image:
        image = cv2.imread(args.image)
        if image is None:
            raise UsageError(f"--image {args.image!r} cannot be read as an image")
        h, w = image.shape[:2]
        for k, (u, v) in enumerate(pts[:, :2], start=1):
            if not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
                raise UsageError(f"pair {k}: pixel ({u:g}, {v:g}) lies outside the {w}×{h} image")
    elif args.preview:
        raise UsageError("--preview needs --image")
    try:
        cal = fit_homography(pts[:, :2], pts[:, 2:])
    except HomographyError as exc:
        raise UsageError(str(exc)) from None
    matrix = cal.homography.matrix
    table = homography_table(matrix)
    if args.json:
        print(json.dumps({"matrix": matrix.tolist(), "pairs": cal.pairs, "rms_px": cal.rms_px, "max_px": cal.max_px,
                          "rms_m": cal.rms_m, "max_m": cal.max_m}))
    else:
        print(f"homography image px → ground m from {cal.pairs} pairs")
        print(f"reprojection error: rms {cal.rms_px:.3g} px (max {cal.max_px:.3g}), "
              f"rms {cal.rms_m:.3g} m (max {cal.max_m:.3g})")
        if cal.pairs == 4:
            print("(4 pairs determine H exactly: the error says nothing; give more pairs to check the fit)")
        print()
        print(table, end="")
    if args.out:
        Path(args.out).write_text(table, encoding="utf-8")
    if args.preview:
        _preview(image, cal.homography, pts, args.preview)
    return 0


def _preview(image, homography, pts, path: str) -> None:
    import cv2
    import numpy as np

    out = image.copy()
    ground = pts[:, 2:]
    lo, hi = np.floor(ground.min(axis=0)) - 1, np.ceil(ground.max(axis=0)) + 1
    for x in np.arange(lo[0], hi[0] + 1):
        line = homography.to_image(np.column_stack([np.full(50, x), np.linspace(lo[1], hi[1], 50)]))
        cv2.polylines(out, [np.round(line[np.isfinite(line).all(axis=1)]).astype(np.int32)], False, (255, 200, 0), 1)
    for y in np.arange(lo[1], hi[1] + 1):
        line = homography.to_image(np.column_stack([np.linspace(lo[0], hi[0], 50), np.full(50, y)]))
        cv2.polylines(out, [np.round(line[np.isfinite(line).all(axis=1)]).astype(np.int32)], False, (255, 200, 0), 1)
    back = homography.to_image(ground)
    for (u, v), (bu, bv) in zip(pts[:, :2], back):
        cv2.circle(out, (round(u), round(v)), 5, (0, 255, 0), 2)
        cv2.drawMarker(out, (round(bu), round(bv)), (0, 0, 255), cv2.MARKER_CROSS, 10, 1)
    if not cv2.imwrite(path, out):
        raise UsageError(f"--preview {path!r} cannot be written")


def _perceive(args: argparse.Namespace) -> int:
    import threading

    from acn_mw.config.base import load_toml
    from acn_mw.config.perceiver import PerceiverConfig
    from acn_mw.perceiver.process import Perceiver, PerceiverError, ZenohUnavailable
    from acn_mw.service.sd_notify import Notifier

    if args.id is None or args.config is None:
        raise UsageError("--id and --config are required (or: acn perceiver calibrate …)")
    cfg = load_toml(PerceiverConfig, args.config)
    if cfg.id != args.id:
        raise UsageError(f"--id {args.id} does not match id = {cfg.id} in {args.config}")
    logging.basicConfig(level=cfg.log_level, stream=sys.stdout,
                        format=f"%(asctime)s perceiver {cfg.id} %(levelname)s %(name)s: %(message)s")
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    perceiver = Perceiver(cfg, stop)
    try:
        perceiver.open()
    except PerceiverError as exc:
        perceiver.close()
        print(f"acn perceiver: {exc}", file=sys.stderr)
        return 1 if isinstance(exc, ZenohUnavailable) else 2
    metrics = _serve_metrics(cfg, perceiver)
    if metrics is False:
        perceiver.close()
        return 1
    notifier = Notifier()
    notifier.ready(f"perceiver {cfg.id}: publishing on {perceiver.key}")
    try:
        perceiver.run()
    finally:
        notifier.stopping()
        if metrics is not None:
            metrics.close()
        stats = perceiver.stats()
        perceiver.close()
        if args.stats:
            Path(args.stats).write_text(json.dumps(stats), encoding="utf-8")
        log.info("stopped: %s", json.dumps(stats))
    return 0


def _serve_metrics(cfg, perceiver):
    """The perceiver's Prometheus page when ``[metrics] listen`` asks for one: the server, None,
    or False when it cannot listen (said in one line)."""
    if cfg.metrics.listen is None:
        return None
    from acn_mw.service.metrics import MetricsServer, PerceiverCollector

    server = MetricsServer(cfg.metrics.listen)
    server.register(PerceiverCollector(cfg.id, cfg.network, perceiver.stats))
    try:
        log.info("metrics at %s", server.start())
    except OSError as exc:
        print(f"acn perceiver: metrics: cannot listen on {cfg.metrics.listen}: {exc.strerror or exc}",
              file=sys.stderr)
        return False
    return server


def run(args: argparse.Namespace) -> int:
    try:
        return _calibrate(args) if args.action == "calibrate" else _perceive(args)
    except UsageError as exc:
        print(f"acn perceiver{' calibrate' if args.action == 'calibrate' else ''}: {exc}", file=sys.stderr)
        return 2
