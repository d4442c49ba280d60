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

from dataclasses import dataclass
from pathlib import Path

from acn_mw.capture_store import CAMERA, NAME, finite_number, read_sidecar
from acn_mw.layer1_comm.wire import MS_PER_DAY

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
        sidecar, _ = read_sidecar(folder / best[1], camera, target)
        return StoredCapture(f"/captures/{camera}/{best[1]}", _rounded(sidecar.get("quality")),
                             _rounded(sidecar.get("score")))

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


def _rounded(value: object) -> float | None:
    number = finite_number(value)
    return None if number is None else round(number, 3)
