"""The read side of the capture store, for the map's thumbnails (DESIGN.md §12, issue 13).

A node that confirms a capture writes ``<dir>/<camera>/<target>-<ms>.jpg`` and a JSON
sidecar ``<target>-<ms>.json`` beside it (keys ``target_id``, ``camera_id``, ``time_ms``,
``quality``, ``score``), each atomically, and announces it on ``acn/<net>/capture/<camera>``.
The report's timestamp and the file's ``<ms>`` need not be equal (the file may name the
corrected time), so :meth:`CaptureStore.find` takes the file of that camera and target whose
``<ms>`` is nearest to the report's, modulo one day. Only names of that exact form are ever
opened, so a request cannot reach outside the store.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from acn_mw.layer1_comm.wire import MS_PER_DAY

NAME = re.compile(r"^(?P<target>\d{1,10})-(?P<ms>\d{1,8})\.jpg$")
CAMERA = re.compile(r"^\d{1,10}$")
MAX_IMAGE_BYTES = 16 << 20


@dataclass(frozen=True)
class StoredCapture:
    url: str  # path on the map's web server
    quality: float | None
    score: float | None


class CaptureStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)

    def find(self, camera: int, target: int, timestamp_ms: int) -> StoredCapture | None:
        """The stored close-up of ``camera``'s capture of ``target`` nearest ``timestamp_ms``."""
        folder = self.root / str(camera)
        best: tuple[int, str] | None = None
        try:
            names = [p.name for p in folder.iterdir()]
        except OSError:
            return None
        for name in names:
            match = NAME.match(name)
            if match is None or int(match["target"]) != target:
                continue
            gap = abs((int(match["ms"]) - timestamp_ms + MS_PER_DAY // 2) % MS_PER_DAY - MS_PER_DAY // 2)
            if best is None or gap < best[0]:
                best = (gap, name)
        if best is None:
            return None
        quality, score = _sidecar(folder / best[1].replace(".jpg", ".json"))
        return StoredCapture(f"/captures/{camera}/{best[1]}", quality, score)

    def read(self, camera: str, name: str) -> bytes | None:
        """The JPEG ``<camera>/<name>``; None when the name is not a capture's or it cannot be read."""
        if CAMERA.match(camera) is None or NAME.match(name) is None:
            return None
        path = self.root / camera / name
        try:
            if path.stat().st_size > MAX_IMAGE_BYTES:
                return None
            return path.read_bytes()
        except OSError:
            return None


def _sidecar(path: Path) -> tuple[float | None, float | None]:
    """``quality`` and ``score`` of a sidecar; None for what is missing or not a number."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, None
    if not isinstance(data, dict):
        return None, None
    return _number(data.get("quality")), _number(data.get("score"))


def _number(value: object) -> float | None:
    if type(value) in (int, float) and math.isfinite(value):
        return round(float(value), 3)
    return None
