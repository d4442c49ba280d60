"""Log records that name their camera (DESIGN.md §11: "every record with the node id").

The simulator runs many cameras' cores in one process, so a core never logs through a bare
module logger: it is handed a :class:`CameraLog` — a ``logging.LoggerAdapter`` whose records
read ``camera N: …`` and carry ``record.camera = N`` for filters and formatters.
"""

from __future__ import annotations

import logging


class CameraLog(logging.LoggerAdapter):
    """``camera_log("acn.drofacn", 4).info("…")`` logs ``camera 4: …`` on logger ``acn.drofacn``."""

    def process(self, msg, kwargs):
        kwargs.setdefault("extra", {}).update(self.extra)
        return f"camera {self.extra['camera']}: {msg}", kwargs

    def child(self, name: str) -> CameraLog:
        """The same camera's log on the logger ``name``."""
        return CameraLog(logging.getLogger(name), self.extra)


def camera_log(name: str, camera_id: int) -> CameraLog:
    return CameraLog(logging.getLogger(name), {"camera": camera_id})
