"""Real videos, and a second view made from one with a known offset (§6.4.5).

The videos are OpenCV's samples in Debian's ``opencv-doc`` (examples/data; Apache-2.0 AND
BSD-3-Clause, as its copyright file states):

- ``vtest.avi`` — pedestrians on a campus seen by a still camera, 768×576, 10 fps, 795 frames;
- ``Megamind.avi`` — a film scene, two people talking, the camera moving and cutting,
  720×528, 24 fps, 270 frames (11 s): footage from a moving camera;
- ``tree.avi`` — a tree in the wind and a hand coming into view, 320×240, 15 fps, 68
  decodable frames (4.5 s): a short clip.

They are not in this repository: :func:`sample_path` finds one in an installed
``opencv-doc``, in ``$ACN_VTEST`` (vtest.avi only), or in the user cache, and otherwise
fetches the ``opencv-doc`` package with ``apt-get download`` (about 96 MB, once) and
extracts the three files into the cache.

:func:`second_view` makes another camera's video of the same scene from it: a crop, a
perspective warp, Gaussian noise, re-encoding (MPEG-4) and a shift by a known number of
frames — B lags A by ``shift`` frames, the sign ``acn sync offset`` reports.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import tarfile
import tempfile
from pathlib import Path

import cv2
import numpy as np

from acn_mw.layer0_sensing.video import VideoReader

log = logging.getLogger(__name__)

DATA = "usr/share/doc/opencv-doc/examples/data"
SAMPLES = ("vtest.avi", "Megamind.avi", "tree.avi")


class SampleUnavailable(RuntimeError):
    """The sample video is not on this machine and cannot be fetched."""


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "acn_mw"


def _apt_download(workdir: Path) -> Path:
    """``apt-get download opencv-doc`` into ``workdir`` (once, bounded: no package index update
    here — a machine whose index is stale gets its ``apt-get update`` from its owner or CI)."""
    if shutil.which("apt-get") is None or shutil.which("dpkg-deb") is None:
        raise SampleUnavailable("vtest.avi needs Debian's apt-get and dpkg-deb to fetch opencv-doc")
    try:
        result = subprocess.run(["apt-get", "download", "opencv-doc"], cwd=workdir, capture_output=True,
                                text=True, timeout=300)
    except subprocess.TimeoutExpired:
        raise SampleUnavailable("apt-get download opencv-doc took more than 300 s") from None
    debs = sorted(workdir.glob("opencv-doc_*.deb"))
    if result.returncode != 0 or not debs:
        raise SampleUnavailable(f"apt-get download opencv-doc failed: {result.stderr.strip()[-300:]}")
    return debs[-1]


def sample_path(name: str = "vtest.avi") -> Path:
    """The path of one of :data:`SAMPLES`, fetching them once into the cache when needed."""
    if name not in SAMPLES:
        raise ValueError(f"{name!r} is not one of {', '.join(SAMPLES)}")
    env = os.environ.get("ACN_VTEST") if name == "vtest.avi" else None
    for candidate in (env, Path("/") / DATA / name, cache_dir() / name):
        if candidate and Path(candidate).is_file():
            return Path(candidate)
    target = cache_dir() / name
    target.parent.mkdir(parents=True, exist_ok=True)
    wanted = {f"./{DATA}/{n}": cache_dir() / n for n in SAMPLES}
    with tempfile.TemporaryDirectory() as tmp:
        deb = _apt_download(Path(tmp))
        log.info("extracting %s from %s", ", ".join(SAMPLES), deb.name)
        with subprocess.Popen(["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL) as proc:
            with tarfile.open(fileobj=proc.stdout, mode="r|") as tar:
                for member in tar:
                    out_path = wanted.get(member.name)
                    if out_path is None or not member.isfile() or out_path.is_file():
                        continue
                    source = tar.extractfile(member)
                    partial = out_path.with_suffix(".part")
                    with partial.open("wb") as out:
                        shutil.copyfileobj(source, out)
                    partial.replace(out_path)
    if not target.is_file():
        raise SampleUnavailable(f"opencv-doc no longer ships examples/data/{name}")
    return target


def vtest_path() -> Path:
    """The path of vtest.avi, fetching it once into the cache when needed."""
    return sample_path("vtest.avi")


def read_frames(path: Path, limit: int = 0) -> tuple[list[np.ndarray], float]:
    with VideoReader(str(path)) as video:
        frames = []
        while not limit or len(frames) < limit:
            frame = video.read()
            if frame is None:
                break
            frames.append(frame)
        return frames, video.fps or 25.0


def write_video(path: Path, frames: list[np.ndarray], fps: float) -> Path:
    """MPEG-4 part 2 (``mp4v``), the codec every OpenCV build writes."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"cannot write {path}")
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def second_view(frames: list[np.ndarray], shift: int, rng: np.random.Generator, crop: float = 0.15,
                warp: float = 0.06, noise_sigma: float = 4.0) -> list[np.ndarray]:
    """Another camera's view of ``frames``, lagging by ``shift`` frames (> 0: B shows each
    moment ``shift`` frames later; its first frames repeat the scene's first).

    The view keeps (1 − crop) of each side's extent, off-centre, and is warped by a random
    homography moving each corner by up to ``warp`` of the image size (a different viewpoint
    on the ground plane), then gets Gaussian noise; re-encoding happens on writing.
    """
    h, w = frames[0].shape[:2]
    x0, y0 = int(w * crop * rng.uniform(0.2, 0.8)), int(h * crop * rng.uniform(0.2, 0.8))
    cw, ch = int(w * (1 - crop)), int(h * (1 - crop))
    src = np.float32([[0, 0], [cw, 0], [cw, ch], [0, ch]])
    dst = src + rng.uniform(-warp, warp, (4, 2)).astype(np.float32) * np.float32([cw, ch])
    homography = cv2.getPerspectiveTransform(src, dst)
    out = []
    for k in range(len(frames)):
        source = frames[min(max(k - shift, 0), len(frames) - 1)]
        view = cv2.warpPerspective(source[y0:y0 + ch, x0:x0 + cw], homography, (cw, ch),
                                   borderMode=cv2.BORDER_REFLECT)
        if noise_sigma > 0:
            noisy = view.astype(np.float32) + rng.standard_normal(view.shape, dtype=np.float32) * np.float32(noise_sigma)
            view = np.clip(noisy, 0, 255).astype(np.uint8)
        out.append(view)
    return out


def lagged_pair(frames: list[np.ndarray], shift: int, rng: np.random.Generator,
                **view) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Two cameras that started ``shift`` frames apart: A and a :func:`second_view` B of the
    same length, B lagging ``shift`` frames, both cut from ``frames`` — no frame repeated.

    :func:`second_view` repeats the first frame while B waits, which is harmless for a still
    camera but, for a moving one, makes B's camera freeze and then start: a saliency spike
    that no real second camera shows."""
    n = len(frames)
    if abs(shift) >= n:
        raise ValueError(f"shift {shift} is not shorter than the {n} frames")
    a = frames[shift:] if shift >= 0 else frames[:n + shift]
    b = frames[:n - shift] if shift >= 0 else frames[-shift:]
    return a, second_view(b, 0, rng, **view)


def make_pair(out_dir: Path, shift: int, seed: int = 1, limit: int = 0, scale: float = 1.0,
              source: str = "vtest.avi", trim: bool = False, **view) -> tuple[Path, Path]:
    """``a.mp4`` (the sample ``source`` re-encoded) and ``b.mp4`` (its second view, lagging
    ``shift`` frames; ``view``: the crop, warp and noise of :func:`second_view`); ``scale`` < 1
    shrinks both (quicker tests; ``acn sync offset`` scales to 352 px wide anyway). ``trim``:
    cut both from the video (:func:`lagged_pair`) instead of padding B's start — for footage
    from a moving camera."""
    frames, fps = read_frames(sample_path(source), limit)
    if scale != 1.0:
        frames = [cv2.resize(f, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for f in frames]
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    a_frames, b_frames = lagged_pair(frames, shift, rng, **view) if trim else (frames, second_view(frames, shift, rng, **view))
    return write_video(out_dir / "a.mp4", a_frames, fps), write_video(out_dir / "b.mp4", b_frames, fps)
