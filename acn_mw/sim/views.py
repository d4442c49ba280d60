"""What the simulated cameras see, for their clock task (``[clocks] views``, DESIGN.md §6).

The discrete-event simulator gives a camera frames only when the scenario asks for them, to
run ACFSync on them (its DRofACN needs none): frame j of camera k is exposed at true time
``phase_k + j/fps`` and handed to the camera core stamped with the camera's local clock then.

- ``beacon``: an optical beacon (DESIGN.md §9) in every camera's view, rendered by
  :class:`~acn_mw.sim.beacon_video.BeaconRenderer` in beacon time = true time (mode 1);
- ``scene``: one scene of people — the thesis's walker who stops to look at his watch,
  again every ``SCENE_PERIOD_S`` — seen by each camera from a circle around it, camera (i, j) of
  the grid at azimuth 10°·(i + j), so grid neighbours look at it from within 20° of each other
  (mode 2 needs overlapping views: the thesis finds offsets up to about 45°, §6.4.4), rendered
  by :func:`~acn_mw.sim.scenes.render_frame`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from acn_mw.config.scenario import ClockScenario
from acn_mw.sim.beacon_video import BeaconRenderer, BeaconScene
from acn_mw.sim.scenes import circle_camera, render_frame, watch_scene

SCENE_PERIOD_S = 12.0
"""The scene's walker crosses again every this many seconds: one salient event per period."""


class CameraViews:
    """Frames of every camera of a run; ``frame(k, j)`` is camera k's frame j."""

    def __init__(self, clocks: ClockScenario, grid: int, duration_s: float, rng: np.random.Generator):
        cameras = grid * grid
        self.fps, self.kind = clocks.fps, clocks.views
        self.phases = rng.uniform(0.0, 1.0 / self.fps, cameras)
        self.frames = int(math.ceil(duration_s * self.fps)) + 1
        width = clocks.width
        height = int(round(width * 9 / 11 / 2)) * 2  # CIF's aspect (352×288)
        if self.kind == "beacon":
            scene = BeaconScene(width=width, height=height, fps=self.fps, area_px=200.0 * (width / 352) ** 2)
            self._renderers = [BeaconRenderer(scene.model_copy(update={"phase_s": float(self.phases[k])}), 0.0,
                                              self.frames, np.random.default_rng(rng.integers(2**63)))
                               for k in range(cameras)]
        else:
            self._scene = watch_scene(1, stop_at_s=2.0, stop_for_s=2.0, start_x=-3.0)
            self._cameras = [circle_camera(10.0 * (k % grid + k // grid)) for k in range(cameras)]
            self._size = (width, height)
            self._noise = [np.random.default_rng(rng.integers(2**63)) for _ in range(cameras)]

    def exposure(self, k: int, j: int) -> float:
        """True time at which camera ``k``'s frame ``j`` is exposed."""
        return float(self.phases[k]) + j / self.fps

    def frame(self, k: int, j: int) -> np.ndarray:
        if self.kind == "beacon":
            return self._renderers[k].frame(j)
        t = self.exposure(k, j) % SCENE_PERIOD_S
        image = render_frame(self._scene, self._cameras[k], t, 2.0, self._noise[k])
        return image if image.shape[1] == self._size[0] else cv2.resize(image, self._size, interpolation=cv2.INTER_AREA)
