"""Fixtures shared across the test packages."""

import os
import sys

# Bytecode is cached for the test run even where the environment asks otherwise
# (PYTHONDONTWRITEBYTECODE=1, as on this project's machines): without it every xdist worker
# parses, assert-rewrites and compiles all the test modules again (~15 s of CPU a worker), and
# every `python -m acn_mw` a test starts compiles the package's modules again.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from acn_mw.sim.scenes import circle_camera, render_frame, watch_scene  # noqa: E402

VIEW_FRAMES = 220
"""8.8 s at 25 fps. The walker stops at 0.8 s and walks on at 2.8 s, the salient event (frame
~72), after the cameras listened for 2 s: a request 25 frames later, the reply 49 after that
(frame ~146); the rest is slack for a node that lags behind its frames on a busy host."""


@pytest.fixture(scope="session")
def two_views():
    """Two genlocked CIF views (circle cameras 0° and 20°) of the thesis's watch scene, σ = 2
    noise: frame k of each shows true time k/25 s. Rendered once per session (~4 s of CPU)."""
    scene = watch_scene(1, stop_at_s=0.8, stop_for_s=2.0, start_x=-1.2)
    views = []
    for seed, angle in ((1, 0.0), (2, 20.0)):
        camera, rng = circle_camera(angle), np.random.default_rng(seed)
        views.append([render_frame(scene, camera, k / 25.0, 2.0, rng) for k in range(VIEW_FRAMES)])
    return views


@pytest.fixture(scope="session")
def vtest():
    """OpenCV's vtest.avi: found on this machine, or fetched once (``apt-get download``); a test
    that needs it skips, saying why, where it cannot be had."""
    from acn_mw.sim.sample_video import SampleUnavailable, vtest_path

    try:
        return vtest_path()
    except SampleUnavailable as exc:
        pytest.skip(f"vtest.avi cannot be had here: {exc}")
