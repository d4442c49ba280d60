"""The capture store: the close-ups a network delivered, one JPEG and one JSON sidecar each (DESIGN.md §12).

Layout: ``<dir>/<camera>/<target>-<ms>.jpg`` and ``<target>-<ms>.json`` beside it, ``<ms>``
being the exposure's corrected local time in ms since midnight (the clock the network agrees
on after ACFSync, DESIGN.md §6). The sidecar holds at least ``target_id``, ``camera_id``,
``time_ms``, ``quality`` (the imaging quality the camera expected) and ``score`` (the
detector's), and beside them the uncorrected local time, the pose, the boxes and where the
image came from. Several nodes may share one store: each writes only its own folder.

**Writes are atomic**: each file is written to a temporary name in its folder, flushed to
the disk (``fsync``) and renamed over its final name (POSIX ``rename`` is atomic within a
file system), the JPEG before its sidecar — so a crash at any instant leaves either nothing,
a JPEG without its sidecar yet (listed as such), or both, never half an image. A full disk
(``ENOSPC``, ``EDQUOT``) or any other write failure raises :class:`StoreError` (``full``
set for a full disk) after removing the temporary file, and the JPEG too when it was its
sidecar that failed; the caller counts it and goes on.

Reading: :func:`list_captures` (``acn captures DIR``) and :func:`contact_sheet`, one picture
of every close-up with its label. (The live map reads the same layout with its own
:mod:`acn_mw.map.store`.)
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from acn_mw.layer1_comm.wire import MS_PER_DAY

if TYPE_CHECKING:
    import numpy as np

NAME = re.compile(r"^(?P<target>\d{1,10})-(?P<ms>\d{1,8})\.jpg$")
CAMERA = re.compile(r"^\d{1,10}$")
SIDECAR_KEYS = ("target_id", "camera_id", "time_ms", "quality", "score")
"""Keys every sidecar has."""
FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class StoreError(Exception):
    """A close-up not stored; ``full`` when the disk (or quota) is full. The text names the file."""

    def __init__(self, message: str, full: bool):
        super().__init__(message)
        self.message = message
        self.full = full


def capture_name(target_id: int, time_ms: int) -> str:
    """``<target>-<ms>``: the stem of a close-up's two files."""
    return f"{int(target_id)}-{int(time_ms) % MS_PER_DAY}"


def encode_jpeg(image: np.ndarray, quality: int = 90) -> bytes:
    import cv2  # here, so that the store's readers (the map) need no OpenCV

    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"image of shape {image.shape} cannot be encoded as JPEG")
    return data.tobytes()


def _write_atomically(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        full = exc.errno in FULL_ERRNOS
        raise StoreError(f"cannot write {path}: {exc.strerror or exc}" + (" (disk full)" if full else ""),
                         full) from None


@dataclass
class StoreStats:
    written: int = 0
    failed: int = 0
    full: int = 0
    bytes: int = 0


class CaptureStore:
    """The writing side, for one or more cameras of this host."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.stats = StoreStats()

    def open(self, camera_id: int) -> Path:
        """Make (or find) the camera's folder; StoreError naming it when it cannot be had."""
        folder = self.root / str(int(camera_id))
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / f".probe.{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise StoreError(f"capture store {folder}: cannot write there ({exc.strerror or exc})",
                             exc.errno in FULL_ERRNOS) from None
        return folder

    def write(self, camera_id: int, target_id: int, time_ms: int, jpeg: bytes, sidecar: dict) -> str:
        """Store one close-up; returns its path relative to the store (``<camera>/<name>.jpg``).

        ``sidecar`` gets ``target_id``, ``camera_id`` and ``time_ms`` set from the arguments
        and must hold ``quality`` and ``score``."""
        missing = [k for k in ("quality", "score") if k not in sidecar]
        if missing:
            raise ValueError(f"sidecar lacks {', '.join(missing)}")
        stem = capture_name(target_id, time_ms)
        folder = self.root / str(int(camera_id))
        meta = {**sidecar, "target_id": int(target_id), "camera_id": int(camera_id),
                "time_ms": int(time_ms) % MS_PER_DAY}
        text = json.dumps(meta, indent=1, sort_keys=True, allow_nan=False).encode("utf-8")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.stats.failed += 1
            raise StoreError(f"cannot make {folder}: {exc.strerror or exc}", exc.errno in FULL_ERRNOS) from None
        image = folder / f"{stem}.jpg"
        try:
            _write_atomically(image, jpeg)
            try:
                _write_atomically(folder / f"{stem}.json", text)
            except StoreError:
                image.unlink(missing_ok=True)  # a close-up without its sidecar would say nothing of itself
                raise
        except StoreError as exc:
            self.stats.failed += 1
            self.stats.full += exc.full
            raise
        self.stats.written += 1
        self.stats.bytes += len(jpeg) + len(text)
        return f"{int(camera_id)}/{stem}.jpg"


# --- reading ----------------------------------------------------------------------------------


@dataclass
class StoredCapture:
    """One close-up found in a store; ``problem`` says what is wrong with it (None: nothing)."""

    camera_id: int
    target_id: int
    time_ms: int
    image: Path
    sidecar: dict = field(default_factory=dict)
    problem: str | None = None

    @property
    def quality(self) -> float | None:
        return finite_number(self.sidecar.get("quality"))

    @property
    def score(self) -> float | None:
        return finite_number(self.sidecar.get("score"))

    def to_json(self) -> dict:
        return {"camera_id": self.camera_id, "target_id": self.target_id, "time_ms": self.time_ms,
                "image": str(self.image), "quality": self.quality, "score": self.score, "problem": self.problem,
                "sidecar": self.sidecar}


def finite_number(value: object) -> float | None:
    if type(value) in (int, float) and math.isfinite(value):
        return float(value)
    return None


def read_sidecar(image: Path, camera_id: int, target_id: int) -> tuple[dict, str | None]:
    """The JSON sidecar beside a close-up, and what is wrong with it (None: nothing)."""
    try:
        data = json.loads(image.with_suffix(".json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}, "no sidecar"
    except (OSError, ValueError) as exc:
        return {}, f"unreadable sidecar ({exc})"
    if not isinstance(data, dict):
        return {}, "sidecar is not a JSON object"
    missing = [k for k in SIDECAR_KEYS if k not in data]
    if missing:
        return data, f"sidecar lacks {', '.join(missing)}"
    if (data["target_id"], data["camera_id"]) != (target_id, camera_id):
        return data, "sidecar names another target or camera than the file"
    return data, None


def list_captures(root: str | Path) -> list[StoredCapture]:
    """Every close-up under ``root``, by time then camera; temporary files are skipped. Raises
    NotADirectoryError / FileNotFoundError for a ``root`` that is not a folder."""
    root = Path(root)
    if not root.is_dir():
        raise (NotADirectoryError if root.exists() else FileNotFoundError)(f"{root}: no such folder")
    out = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and CAMERA.match(p.name)):
        for image in sorted(folder.iterdir()):
            match = NAME.match(image.name)
            if match is None:
                continue
            entry = StoredCapture(int(folder.name), int(match["target"]), int(match["ms"]), image)
            entry.sidecar, entry.problem = read_sidecar(image, entry.camera_id, entry.target_id)
            out.append(entry)
    out.sort(key=lambda c: (c.time_ms, c.camera_id, c.target_id))
    return out


def _clock(ms: int) -> str:
    s, ms = divmod(int(ms), 1000)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}.{ms // 100}"


def contact_sheet(captures: list[StoredCapture], *, cell: int = 180, columns: int | None = None,
                  title: str = "") -> np.ndarray:
    """One BGR picture of every close-up, each fitted into a ``cell`` × ``cell`` square above
    its label (camera, target, time, expected quality, detector score); an image that cannot
    be read is a grey square saying so."""
    import cv2
    import numpy as np

    n = len(captures)
    columns = columns or max(1, min(8, math.ceil(math.sqrt(n * 1.6)) if n else 1))
    rows = max(1, math.ceil(n / columns))
    label_h, head_h, pad = 34, 30 if title else 0, 6
    width = columns * (cell + pad) + pad
    sheet = np.full((head_h + rows * (cell + label_h + pad) + pad, width, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    if title:
        cv2.putText(sheet, title, (pad, 21), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    for k, capture in enumerate(captures):
        r, c = divmod(k, columns)
        x0 = pad + c * (cell + pad)
        y0 = head_h + pad + r * (cell + label_h + pad)
        image = cv2.imread(str(capture.image), cv2.IMREAD_COLOR)
        box = sheet[y0:y0 + cell, x0:x0 + cell]
        box[:] = 200
        if image is None:
            cv2.putText(box, "unreadable", (8, cell // 2), font, 0.45, (0, 0, 160), 1, cv2.LINE_AA)
        else:
            h, w = image.shape[:2]
            s = min(cell / w, cell / h)
            small = cv2.resize(image, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
            oy, ox = (cell - small.shape[0]) // 2, (cell - small.shape[1]) // 2
            box[oy:oy + small.shape[0], ox:ox + small.shape[1]] = small
        q, sc = capture.quality, capture.score
        line1 = f"cam {capture.camera_id}  target {capture.target_id}"
        line2 = f"{_clock(capture.time_ms)}  q {q:.2f}" if q is not None else _clock(capture.time_ms)
        line2 += f"  s {sc:.2f}" if sc is not None else ""
        colour = (0, 0, 160) if capture.problem else (0, 0, 0)
        cv2.putText(sheet, line1, (x0, y0 + cell + 13), font, 0.36, colour, 1, cv2.LINE_AA)
        cv2.putText(sheet, line2, (x0, y0 + cell + 28), font, 0.36, colour, 1, cv2.LINE_AA)
    return sheet
