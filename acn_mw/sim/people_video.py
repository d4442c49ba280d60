"""A rendered overview camera watching people walk on a ground plane, with its ground truth.

For the perceiver's tests and benchmark (DESIGN.md §12): a fixed pinhole camera ``height_m``
above the ground, tilted ``tilt_deg`` below the horizon, films walkers — legs swinging with
the gait, a torso, a head — moving at constant velocity on the ground (x, y in m, z up). The
background is a textured ground with a path and a few static objects, and every frame gets
Gaussian sensor noise, so a background model sees what it sees on a real camera. The
camera's exact image → ground homography (:attr:`OverviewCamera.homography`) and the true
positions of the walkers at any instant (:meth:`PeopleScene.truth`) are known.

:func:`crowd_scene` is the hard case for a tracker: people crossing the view both ways, so
that they pass in front of each other, and an upright :class:`Panel` (a sign) they walk
behind — the occlusions that break a track into pieces, each a new target id unless the
perceiver re-identifies the person (``benchmarks/bench_reid.py`` counts them against the
ground truth).
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

PERSON_HEIGHT_M = 1.75
PERSON_WIDTH_M = 0.45
CART_AHEAD_M = 0.7
CART_SIZE_M = (0.6, 1.0)
"""Width and height of a pushed trolley."""
CART_COLOR = (150, 60, 30)


@dataclass(frozen=True)
class OverviewCamera:
    """A pinhole at (x, y_m, height_m) looking along +y, tilted down; ``cv2`` axes (x right, y down, z forward)."""

    width: int = 352
    height: int = 288
    hfov_deg: float = 60.0
    x_m: float = 0.0
    y_m: float = -8.0
    height_m: float = 6.0
    tilt_deg: float = 30.0

    @property
    def intrinsics(self) -> np.ndarray:
        f = self.width / 2 / math.tan(math.radians(self.hfov_deg) / 2)
        return np.array([[f, 0.0, self.width / 2], [0.0, f, self.height / 2], [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> np.ndarray:
        s, c = math.sin(math.radians(self.tilt_deg)), math.cos(math.radians(self.tilt_deg))
        forward = np.array([0.0, c, -s])
        right = np.array([1.0, 0.0, 0.0])
        return np.stack([right, np.cross(forward, right), forward])

    @property
    def center(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.height_m])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N×3 world points → N×2 pixels and their depths (m along the optical axis)."""
        cam = (np.asarray(points, dtype=float) - self.center) @ self.rotation.T
        pix = cam @ self.intrinsics.T
        return pix[:, :2] / pix[:, 2:3], cam[:, 2]

    @property
    def homography(self) -> np.ndarray:
        """Image pixels → ground (x, y) m, scaled so that w > 0 on the visible ground."""
        r = self.rotation
        ground_to_image = self.intrinsics @ np.column_stack([r[:, 0], r[:, 1], -r @ self.center])
        h = np.linalg.inv(ground_to_image)  # w = 1 / depth: positive in front of the camera
        return h / abs(h[2, 2])


@dataclass(frozen=True)
class Walker:
    """A person walking at constant velocity from ``start`` (m) between ``t_in`` and ``t_out`` (s)."""

    start: tuple[float, float]
    velocity: tuple[float, float]
    t_in: float = 0.0
    t_out: float = math.inf
    color: tuple[int, int, int] = (40, 40, 60)
    cart: bool = False
    """Pushes a trolley :data:`CART_AHEAD_M` ahead of him: a second moving blob beside the
    person, shorter than a person — what splits one person into two tracks."""

    def position(self, t: float) -> tuple[float, float]:
        dt = t - self.t_in
        return self.start[0] + self.velocity[0] * dt, self.start[1] + self.velocity[1] * dt

    def present(self, t: float) -> bool:
        return self.t_in <= t < self.t_out


@dataclass(frozen=True)
class Panel:
    """A flat upright board across the view from x0 to x1 (m) at ground depth ``y`` (m): a
    sign or a kiosk. It is part of the background; people behind it are hidden."""

    x0: float
    x1: float
    y: float
    height_m: float = 2.2
    color: tuple[int, int, int] = (60, 90, 150)


@dataclass
class PeopleScene:
    camera: OverviewCamera
    walkers: list[Walker]
    noise_sigma: float = 2.0
    seed: int = 0
    panels: list[Panel] = field(default_factory=list)
    _background: np.ndarray | None = field(default=None, repr=False)

    def background(self) -> np.ndarray:
        if self._background is None:
            rng = np.random.default_rng(self.seed)
            w, h = self.camera.width, self.camera.height
            grain = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.5)
            image = np.empty((h, w, 3), np.float32)
            image[:] = (70, 120, 80)  # grass, BGR
            # a paved square on the ground, drawn through the camera
            square = np.array([[-6, 0, 0], [6, 0, 0], [6, 14, 0], [-6, 14, 0]], float)
            pix, _ = self.camera.project(square)
            cv2.fillPoly(image, [np.round(pix).astype(np.int32)], (128, 128, 132))
            image += grain[..., None] * 12
            horizon = int(max(0, min(h, self.camera.project(np.array([[0, 1e4, 0]]))[0][0, 1])))
            image[:horizon] = (150, 140, 120)
            for corner in ((-4.0, 3.0), (4.5, 9.0)):  # two static posts
                foot, _ = self.camera.project(np.array([[corner[0], corner[1], 0.0]]))
                top, _ = self.camera.project(np.array([[corner[0], corner[1], 1.0]]))
                cv2.line(image, tuple(np.round(foot[0]).astype(int)), tuple(np.round(top[0]).astype(int)),
                         (30, 60, 200), 3)
            self._background = np.clip(image, 0, 255).astype(np.uint8)
            for panel in self.panels:
                self._draw_panel(self._background, panel)
        return self._background

    def truth(self, t: float) -> dict[int, tuple[float, float]]:
        """Walker index → ground position (m) of the walkers present at ``t``."""
        return {k: w.position(t) for k, w in enumerate(self.walkers) if w.present(t)}

    def render(self, t: float, rng: np.random.Generator) -> np.ndarray:
        image = self.background().copy()
        people = []
        for k, walker in enumerate(self.walkers):
            if walker.present(t):
                x, y = walker.position(t)
                people.append((walker, x, y))
        people.sort(key=lambda p: -p[2])  # the farthest first
        for walker, x, y in people:
            if walker.cart:
                self._draw_cart(image, walker, x, y)
            self._draw(image, walker, x, y, t)
            for panel in self.panels:  # a panel nearer than this walker covers him
                if panel.y < y:
                    self._draw_panel(image, panel)
        if self.noise_sigma > 0:
            noisy = image.astype(np.float32) + rng.normal(0, self.noise_sigma, image.shape).astype(np.float32)
            image = np.clip(noisy, 0, 255).astype(np.uint8)
        return image

    def _draw_panel(self, image: np.ndarray, panel: Panel) -> None:
        corners = np.array([[panel.x0, panel.y, 0.0], [panel.x1, panel.y, 0.0], [panel.x1, panel.y, panel.height_m],
                            [panel.x0, panel.y, panel.height_m]])
        pix, depth = self.camera.project(corners)
        if (depth > 0).all():
            cv2.fillPoly(image, [np.round(pix).astype(np.int32)], panel.color, cv2.LINE_AA)

    def _draw_cart(self, image: np.ndarray, walker: Walker, x: float, y: float) -> None:
        speed = math.hypot(*walker.velocity)
        if speed == 0:
            return
        cx = x + CART_AHEAD_M * walker.velocity[0] / speed
        cy = y + CART_AHEAD_M * walker.velocity[1] / speed
        w, h = CART_SIZE_M
        corners = np.array([[cx - w / 2, cy, 0.0], [cx + w / 2, cy, 0.0], [cx + w / 2, cy, h], [cx - w / 2, cy, h]])
        pix, depth = self.camera.project(corners)
        if (depth > 0).all():
            cv2.fillPoly(image, [np.round(pix).astype(np.int32)], CART_COLOR, cv2.LINE_AA)

    def _draw(self, image: np.ndarray, walker: Walker, x: float, y: float, t: float) -> None:
        speed = math.hypot(*walker.velocity)
        phase = 2 * math.pi * 1.8 * t if speed > 0 else 0.0
        pts, depth = self.camera.project(np.array([[x, y, 0.0], [x, y, PERSON_HEIGHT_M], [x, y, 0.95]]))
        if (depth <= 0).any():
            return
        foot, head, hip = pts
        height_px = foot[1] - head[1]
        if height_px < 2:
            return
        half = PERSON_WIDTH_M / PERSON_HEIGHT_M * height_px / 2
        swing = 0.35 * half * math.sin(phase)
        thickness = max(1, int(half * 0.5))
        sole = foot[1] - thickness / 2  # a thick line's round cap reaches half its thickness beyond its end
        for sign in (-1, 1):
            ankle_x = hip[0] + sign * half * 0.3 + sign * swing
            cv2.line(image, tuple(np.round(hip).astype(int)), (int(round(ankle_x)), int(round(sole))),
                     walker.color, thickness, cv2.LINE_AA)
        torso_top = head + (foot - head) * 0.16
        center = tuple(np.round((torso_top + hip) / 2).astype(int))
        axes = (max(1, int(half)), max(1, int((hip[1] - torso_top[1]) / 2)))
        torso = tuple(int(min(255, c * 1.6)) for c in walker.color)
        cv2.ellipse(image, center, axes, 0, 0, 360, torso, -1, cv2.LINE_AA)
        head_center = head + (foot - head) * 0.07
        cv2.circle(image, tuple(np.round(head_center).astype(int)), max(1, int(height_px * 0.07)), (120, 150, 190),
                   -1, cv2.LINE_AA)


def crossing_scene(camera: OverviewCamera | None = None, seed: int = 0) -> PeopleScene:
    """Two walkers crossing each other's path at 1.5 m/s and a third walking away, over 8 s;
    the first half second shows the empty ground (a background model's first frame)."""
    camera = camera or OverviewCamera()
    walkers = [
        Walker((-5.0, 4.0), (1.4, 0.5), t_in=0.5, color=(40, 40, 110)),
        Walker((5.0, 4.5), (-1.4, 0.6), t_in=0.5, color=(90, 50, 30)),
        Walker((1.0, 1.5), (0.0, 1.2), t_in=1.0, color=(30, 30, 30)),
    ]
    return PeopleScene(camera, walkers, seed=seed)


CLOTHES = [(40, 40, 110), (90, 50, 30), (30, 30, 30), (30, 100, 40), (120, 120, 120), (20, 70, 120),
           (100, 30, 90), (60, 60, 60), (20, 20, 80), (110, 90, 40)]
"""BGR of the walkers' legs (their torsos are 1.6× brighter); some alike, as in a real crowd."""


def crowd_scene(seconds: float = 60.0, people: int = 16, camera: OverviewCamera | None = None,
                seed: int = 0, carts: int = 0) -> PeopleScene:
    """``people`` walkers crossing the view from either side at 0.9–1.6 m/s, 1–9 m in front
    of a 3 m panel at 5.5 m depth, entering over the first 80 % of ``seconds`` (the first
    second shows the empty ground); each leaves on the far side. The first ``carts`` of every
    ``people`` push a trolley (:attr:`Walker.cart`) — one at every ``people // carts``-th
    walker. Seeded: the same ``seed`` gives the same crowd."""
    camera = camera or OverviewCamera()
    rng = np.random.default_rng(seed)
    walkers = []
    every = max(1, people // carts) if carts else 0
    for k, t_in in enumerate(np.sort(rng.uniform(1.0, 0.8 * seconds, people))):
        side = 1.0 if k % 2 else -1.0
        speed = rng.uniform(0.9, 1.6)
        y0 = rng.uniform(1.0, 9.0)
        vy = rng.uniform(-0.15, 0.15) * speed
        span = 18.0
        walkers.append(Walker((-side * span / 2, y0), (side * speed, vy), t_in=float(t_in),
                              t_out=float(t_in + span / speed), color=CLOTHES[int(rng.integers(len(CLOTHES)))],
                              cart=bool(carts) and k % every == 0 and k // every < carts))
    return PeopleScene(camera, walkers, seed=seed, panels=[Panel(-1.5, 1.5, 5.5)])


def identities(requests: list[tuple[float, object]], scene: PeopleScene, match_m: float = 1.5) -> dict[str, int]:
    """Target ids against the scene's walkers. ``requests``: (scene time s, TIM) pairs. Each
    request is about the nearest walker present then (none beyond ``match_m``), each id about
    the walker most of its requests are. Returns ``people`` (walkers some id is about), ``ids``,
    ``people_multi_id`` (walkers more than one id is about: each would be captured more than
    once), ``extra_ids`` (ids beyond one per walker), ``ids_mixed`` (ids ≥ 20 % of whose
    requests are about another walker or none) and ``ids_not_a_person``."""
    about: dict[int, Counter] = defaultdict(Counter)
    for t, tim in requests:
        truth = scene.truth(t)
        if not truth:
            continue
        x, y = tim.x_mm / 1000, tim.y_mm / 1000
        k, d = min(((k, math.hypot(x - px, y - py)) for k, (px, py) in truth.items()), key=lambda a: a[1])
        about[tim.target_id][k if d <= match_m else -1] += 1
    owner = {tid: c.most_common(1)[0][0] for tid, c in about.items()}
    per_person = Counter(k for k in owner.values() if k >= 0)
    mixed = sum(1 for c in about.values() if 1 - c.most_common(1)[0][1] / sum(c.values()) >= 0.2)
    return {"people": len(per_person), "ids": len(about),
            "people_multi_id": sum(1 for n in per_person.values() if n > 1),
            "extra_ids": sum(n - 1 for n in per_person.values()), "ids_mixed": mixed,
            "ids_not_a_person": sum(1 for k in owner.values() if k < 0)}


def write_clip(scene: PeopleScene, path: Path, fps: float, seconds: float, seed: int = 1) -> Path:
    """Render ``seconds`` of the scene at ``fps`` to an MJPG AVI (an encoder every OpenCV build has)."""
    rng = np.random.default_rng(seed)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (scene.camera.width,
                                                                               scene.camera.height))
    if not writer.isOpened():
        raise RuntimeError(f"cannot write {path}")
    for k in range(int(round(seconds * fps))):
        writer.write(scene.render(k / fps, rng))
    writer.release()
    return path
