"""``acn captures DIR [--json] [--contact-sheet PNG]``: the close-ups a network delivered (DESIGN.md §12).

Lists the capture store (:mod:`acn_mw.capture_store`): one line per close-up — exposure time,
camera, target, the imaging quality the camera expected, the detector's score, the file, and
what is wrong with it if anything (a JPEG without its sidecar …) — then a summary with the
targets captured more than once. ``--json`` prints the same as one JSON object;
``--contact-sheet out.png`` also draws every close-up, labelled, into one picture.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", metavar="DIR", help="the capture store (<camera>/<target>-<ms>.jpg + .json)")
    parser.add_argument("--json", action="store_true", help="print the list and its summary as JSON")
    parser.add_argument("--contact-sheet", metavar="PNG", help="draw every close-up with its label into this picture")
    parser.add_argument("--cell", type=int, default=180, help="size of one close-up on the sheet, px (default 180)")
    parser.add_argument("--columns", type=int, help="close-ups per row of the sheet (default: about square)")
    parser.add_argument("--title", help="the sheet's title (default: the store's path and counts)")


def _clock(ms: int) -> str:
    s, ms = divmod(ms, 1000)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}.{ms:03d}"


def summarise(captures) -> dict:
    per_target = Counter(c.target_id for c in captures)
    return {"close_ups": len(captures), "cameras": len({c.camera_id for c in captures}),
            "targets": len(per_target), "duplicate_targets": sorted(t for t, n in per_target.items() if n > 1),
            "problems": sum(c.problem is not None for c in captures)}


def run(args: argparse.Namespace) -> int:
    from acn_mw.capture_store import contact_sheet, list_captures

    if args.cell < 32 or args.cell > 2048:
        print(f"acn captures: --cell {args.cell}: expected 32 … 2048 px", file=sys.stderr)
        return 2
    if args.columns is not None and not 1 <= args.columns <= 100:
        print(f"acn captures: --columns {args.columns}: expected 1 … 100", file=sys.stderr)
        return 2
    try:
        captures = list_captures(args.dir)
    except (FileNotFoundError, NotADirectoryError):
        print(f"acn captures: {args.dir}: no such folder", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"acn captures: {args.dir}: cannot read it ({exc.strerror or exc})", file=sys.stderr)
        return 1
    summary = summarise(captures)
    if args.contact_sheet:
        import cv2

        title = args.title if args.title is not None else (
            f"{args.dir}: {summary['close_ups']} close-ups of {summary['targets']} targets by "
            f"{summary['cameras']} cameras")
        sheet = contact_sheet(captures, cell=args.cell, columns=args.columns, title=title)
        out = Path(args.contact_sheet)
        try:
            ok = out.suffix.lower() == ".png" and cv2.imwrite(str(out), sheet)
        except cv2.error:
            ok = False
        if not ok:
            why = "it must end in .png" if out.suffix.lower() != ".png" else "cannot write it"
            print(f"acn captures: --contact-sheet {out}: {why}", file=sys.stderr)
            return 1
        summary["contact_sheet"] = str(out)
    if args.json:
        print(json.dumps({"dir": str(args.dir), "captures": [c.to_json() for c in captures], "summary": summary},
                         indent=2))
        return 0
    for c in captures:
        q = f"{c.quality:.2f}" if c.quality is not None else "  - "
        s = f"{c.score:6.2f}" if c.score is not None else "     -"
        problem = f"  ({c.problem})" if c.problem else ""
        print(f"{_clock(c.time_ms)}  camera {c.camera_id:>3}  target {c.target_id:>10}  q {q}  score {s}  "
              f"{c.image}{problem}")
    duplicates = summary["duplicate_targets"]
    print(f"{summary['close_ups']} close-ups of {summary['targets']} targets by {summary['cameras']} cameras; "
          f"targets captured more than once: {len(duplicates)}"
          + (f" ({', '.join(map(str, duplicates[:10]))}{' …' if len(duplicates) > 10 else ''})" if duplicates else "")
          + (f"; {summary['problems']} with problems" if summary["problems"] else "")
          + (f"; contact sheet {summary['contact_sheet']}" if "contact_sheet" in summary else ""))
    return 0
