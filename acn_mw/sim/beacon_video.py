"""A synthetic camera looking at the optical beacon (thesis §5.3.3, Eq. 5.6; §6.3 setup).

The beacon sends the frames of DESIGN.md §9 continuously, one cycle every 1/25 s of true time
(the beacon's clock is the reference). The camera exposes frame j from
``start + phase + j/fps`` for ``exposure`` seconds and records, per pixel,

    v = f( 255 · gain · T/T_frame · R(x, y) ) + n,   R = background·(1 − s) + s·(led_off + I·0.85·φ_j)

where s(x, y) ∈ [0, 1] is the LED's footprint (a disc of the given area in pixels, blurred by
the optics), φ_j the fraction of the exposure during which the LED was lit — the integral of
Eq. 5.6 — and I the LED intensity (0 … 1). The background is a static textured scene lit by
``ambient``, with ``clutter`` moving blobs. n is sensor noise (read noise and shot noise),
f clips to 0 … 255 (saturation: a larger gain over-exposes), and the frame is optionally
JPEG re-encoded (an MJPEG camera). A video written with :func:`write_video` is compressed
again by its codec. Sampling at a rate other than the beacon's (``fps`` ≠ 25, e.g. 1.0377 ×
25 as in Fig. 5.10) and any start phase are just other values of ``fps`` and ``phase_s``.

H.264 is not available in the opencv-python-headless wheels (no ``avc1``/``H264``/``X264``
writer), so videos are MPEG-4 part 2 (``mp4v``) by default; ``MJPG`` (.avi) and the lossless
``FFV1`` (.mkv) can also be written and read back.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np
from pydantic import Field

from acn_mw.config.base import Strict
from acn_mw.layer0_sensing.video import VideoError
from acn_mw.layer3_coordination.acfsync.beacon.code import BEACON_HZ, CYCLES_PER_FRAME, FRAME_SECONDS, TS_MAX, cycle_levels

LED_SWING = 0.85  # radiance added by the LED at full intensity (1.0 = full scale at gain 1)
CODECS = {"mp4v": (".mp4", ".avi", ".mkv", ".mov"), "MJPG": (".avi",), "FFV1": (".mkv", ".avi")}


class BeaconScene(Strict):
    """What the synthetic camera sees and how it records it."""

    width: int = Field(352, ge=16, le=4096, description="image width in pixels (CIF: 352)")
    height: int = Field(288, ge=16, le=4096, description="image height in pixels (CIF: 288)")
    fps: float = Field(25.0, gt=1.0, le=1000.0, description="camera frame rate in true (beacon) seconds")
    phase_s: float = Field(0.0, ge=0.0, le=86_400.0, description="first exposure starts this long after the start")
    area_px: float = Field(200.0, gt=0.0, le=100_000.0, description="area of the LED in the image, pixels")
    intensity: float = Field(1.0, ge=0.0, le=1.0, description="LED intensity, fraction of its maximum")
    exposure_s: float | None = Field(None, gt=0.0, le=1.0, description="exposure time; None: the frame period")
    gain: float = Field(1.0, gt=0.0, le=100.0, description="sensor gain: > 1 over-exposes (saturation)")
    ambient: float = Field(0.35, ge=0.0, le=2.0, description="background illumination (1.0 = full scale)")
    led_off: float = Field(0.08, ge=0.0, le=1.0, description="radiance of the LED when off")
    clutter: float = Field(0.0, ge=0.0, le=1.0, description="moving background clutter: 1.0 = 8 moving blobs")
    noise: float = Field(2.0, ge=0.0, le=100.0, description="read noise, grey levels (std)")
    shot_noise: float = Field(0.05, ge=0.0, le=10.0, description="shot-noise variance per grey level of signal")
    blur: float = Field(0.7, ge=0.0, le=20.0, description="optical blur of the LED, Gaussian std in pixels")
    jpeg_quality: int | None = Field(None, ge=1, le=100, description="re-encode each frame as JPEG at this quality")
    led_x: float | None = Field(None, description="LED centre x in pixels; None: 60 % of the width")
    led_y: float | None = Field(None, description="LED centre y in pixels; None: 40 % of the height")


class BeaconRenderer:
    """Renders the frames of a camera watching the beacon from beacon time ``start_s`` on.

    ``frames`` bounds how many frames may be asked for (the beacon's level sequence is
    precomputed for that span). The beacon's LED is off before the frame containing
    ``start_s``; it runs continuously from there.
    """

    def __init__(self, scene: BeaconScene, start_s: float, frames: int, rng: np.random.Generator):
        self.scene = scene
        self.start_s = float(start_s)
        self.frames = frames
        self.rng = rng
        self.period = 1.0 / scene.fps
        self.exposure = min(scene.exposure_s or self.period, self.period)
        first_ts = int(self.start_s // FRAME_SECONDS)
        self.stream_start = first_ts * FRAME_SECONDS
        span = scene.phase_s + frames * self.period + self.start_s - self.stream_start
        beacon_frames = int(math.ceil(span / FRAME_SECONDS)) + 1
        self.levels = cycle_levels(first_ts % (TS_MAX + 1), beacon_frames)
        self._lit_before = np.concatenate([[0.0], np.cumsum(self.levels, dtype=float)]) / BEACON_HZ
        self._background = self._make_background()
        self._footprint, self._box = self._make_led()
        self._blobs = self._make_blobs()

    # --- geometry ----------------------------------------------------------------------

    def _make_background(self) -> np.ndarray:
        sc = self.scene
        coarse = self.rng.random((max(2, sc.height // 24), max(2, sc.width // 24)), dtype=np.float32)
        texture = cv2.resize(coarse, (sc.width, sc.height), interpolation=cv2.INTER_CUBIC)
        return np.clip(sc.ambient * (0.55 + 0.45 * texture), 0.0, None).astype(np.float32)

    def _make_led(self) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        sc = self.scene
        cx = sc.width * 0.6 if sc.led_x is None else sc.led_x
        cy = sc.height * 0.4 if sc.led_y is None else sc.led_y
        radius = math.sqrt(sc.area_px / math.pi)
        reach = int(math.ceil(radius + 4 * sc.blur + 2))
        x0, y0 = max(0, int(cx) - reach), max(0, int(cy) - reach)
        x1, y1 = min(sc.width, int(cx) + reach + 1), min(sc.height, int(cy) + reach + 1)
        if x1 <= x0 or y1 <= y0:
            raise ValueError(f"the LED at ({cx}, {cy}) is outside the {sc.width}x{sc.height} image")
        sub = 8  # supersampling: the disc's coverage of each pixel
        ys = (np.arange(y0 * sub, y1 * sub) + 0.5) / sub
        xs = (np.arange(x0 * sub, x1 * sub) + 0.5) / sub
        inside = ((xs[None, :] - cx) ** 2 + (ys[:, None] - cy) ** 2 <= radius ** 2).astype(np.float32)
        cover = inside.reshape(y1 - y0, sub, x1 - x0, sub).mean(axis=(1, 3))
        if sc.blur > 0:
            cover = cv2.GaussianBlur(cover, (0, 0), sc.blur)
        return cover.astype(np.float32), (y0, y1, x0, x1)

    def _make_blobs(self) -> list[dict]:
        sc = self.scene
        blobs = []
        for _ in range(int(round(sc.clutter * 8))):
            blobs.append({
                "pos": self.rng.random(2) * (sc.width, sc.height),
                "vel": (self.rng.random(2) - 0.5) * 2 * 60.0,
                "axes": (int(self.rng.integers(6, 30)), int(self.rng.integers(6, 30))),
                "level": float(self.rng.random() * 1.2 * max(sc.ambient, 0.1)),
            })
        return blobs

    @property
    def led_mask(self) -> np.ndarray:
        """The pixels the LED covers by at least half (the hand-pointed fixed mask of §6.3.3)."""
        mask = np.zeros((self.scene.height, self.scene.width), bool)
        y0, y1, x0, x1 = self._box
        mask[y0:y1, x0:x1] = self._footprint >= 0.5 * self._footprint.max()
        return mask

    @property
    def led_roi(self) -> tuple[int, int, int, int]:
        """x, y, width, height of the bounding box of :attr:`led_mask`."""
        ys, xs = np.nonzero(self.led_mask)
        return int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)

    # --- time ----------------------------------------------------------------------------

    def exposure_start(self, j: int) -> float:
        """Beacon (true) time at which frame j's exposure starts."""
        return self.start_s + self.scene.phase_s + j * self.period

    def lit_fraction(self, j: int) -> float:
        """φ_j: the fraction of frame j's exposure during which the LED was on (Eq. 5.6)."""
        a = self.exposure_start(j) - self.stream_start
        return (self._lit_integral(a + self.exposure) - self._lit_integral(a)) / self.exposure

    def _lit_integral(self, s: float) -> float:
        """Seconds the LED was lit from the stream start to ``s`` seconds after it."""
        c = min(max(s * BEACON_HZ, 0.0), float(self.levels.size))
        whole = int(c)
        partial = (c - whole) * self.levels[whole] / BEACON_HZ if whole < self.levels.size else 0.0
        return float(self._lit_before[whole] + partial)

    def frame_start_times(self) -> list[float]:
        """Beacon times of the frames (every even second) overlapping the rendered span."""
        end = self.exposure_start(self.frames)
        first = math.floor(self.exposure_start(0) / FRAME_SECONDS) * FRAME_SECONDS
        return [float(s) for s in range(int(first), int(math.floor(end)) + 1, FRAME_SECONDS) if s < end]

    # --- pixels --------------------------------------------------------------------------

    def frame(self, j: int) -> np.ndarray:
        """Frame j as an 8-bit grey image."""
        if not 0 <= j < self.frames:
            raise IndexError(f"frame {j} outside 0 … {self.frames - 1}")
        sc = self.scene
        radiance = self._background.copy()
        mid = self.exposure_start(j) + 0.5 * self.exposure - self.start_s
        for blob in self._blobs:
            x, y = (blob["pos"] + blob["vel"] * mid) % (sc.width + 60, sc.height + 60) - 30
            cv2.ellipse(radiance, (int(x), int(y)), blob["axes"], 0.0, 0.0, 360.0, blob["level"], -1)
        y0, y1, x0, x1 = self._box
        led = sc.led_off + sc.intensity * LED_SWING * self.lit_fraction(j)
        patch = radiance[y0:y1, x0:x1]
        patch += self._footprint * (led - patch)
        value = radiance * np.float32(255.0 * sc.gain * self.exposure / self.period)
        if sc.noise > 0 or sc.shot_noise > 0:
            std = np.sqrt(sc.noise ** 2 + sc.shot_noise * np.maximum(value, 0.0))
            value += std * self.rng.standard_normal(value.shape, dtype=np.float32)
        image = np.clip(value + 0.5, 0, 255).astype(np.uint8)
        if sc.jpeg_quality is not None:
            ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, sc.jpeg_quality])
            image = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
        return image

    def __iter__(self) -> Iterator[np.ndarray]:
        return (self.frame(j) for j in range(self.frames))


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float, codec: str = "mp4v",
                bitrate: int | None = None) -> int:
    """Write grey frames as a colour video with OpenCV; returns the number of frames written."""
    path = Path(path)
    if codec not in CODECS:
        raise VideoError(f"codec {codec!r} is not one of {', '.join(CODECS)}")
    if path.suffix.lower() not in CODECS[codec]:
        raise VideoError(f"codec {codec} cannot be written to a {path.suffix or 'suffix-less'} file "
                         f"(use {', '.join(CODECS[codec])})")
    writer = None
    count = 0
    try:
        for image in frames:
            if writer is None:
                params = [] if bitrate is None else [cv2.VIDEOWRITER_PROP_BITRATE, int(bitrate)]
                size = (image.shape[1], image.shape[0])
                writer = cv2.VideoWriter(str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*codec), fps, size,
                                         params)
                if not writer.isOpened():
                    raise VideoError(f"cannot write {path} with codec {codec}")
            writer.write(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image)
            count += 1
    finally:
        if writer is not None:
            writer.release()
    return count


def transmitted_frames(renderer: BeaconRenderer) -> list[float]:
    """Beacon frames wholly seen by the camera: a whole exposure before the marker's opening
    toggle (cycle 1) and the end of its 50th cycle both inside the video."""
    first_end = renderer.exposure_start(0) + renderer.exposure
    end = renderer.exposure_start(renderer.frames - 1) + renderer.exposure
    return [s for s in renderer.frame_start_times()
            if first_end <= s + 1 / BEACON_HZ + 1e-9 and s + CYCLES_PER_FRAME / BEACON_HZ <= end + 1e-9]
