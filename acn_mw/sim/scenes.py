"""Synthetic multi-view scenes for ACFSync mode 2 (thesis §6.4.1, Figs. 6.27, 6.30, 6.32, 6.34).

The thesis renders a walking person in Blender who, after 2 s of walking at 1.5 m/s, stops to
look at his watch; virtual cameras 6 m above the scene film it at CIF (352×288) and 25 fps and
the videos get Gaussian noise. This module does the same with numpy and OpenCV:

- the ground is a textured plane (paving stones with fine grain, so the background has
  static feature points, as a real scene does), drawn through each camera by ``cv2.remap``;
- a person is an articulated body — torso in coloured bands, upper and lower limbs, head with
  hair — whose legs and arms swing with the gait phase; the salient walker stops, raises his
  left forearm across his chest and tilts his head, then walks on;
- a camera is a pinhole (``cv2`` convention: x right, y down, z forward) placed on the
  thesis's circle (every 10°, 6 m up, 15° above the horizon as seen from the scene centre) or
  on one of its two arcs over the scene (15° … 175°);
- every frame of every camera is rendered at the same true instant (the cameras are
  genlocked); a clock offset is injected by rendering a view at shifted times;
- beyond the thesis's cameras, which stood still, a view may move (:class:`CameraMotion`: a
  sway of up to ~9 px per frame plus shake, as a hand-held or vehicle camera): the view is
  rendered wider with the same focal length and a moving window is cut from it (for the
  narrow field of view a small pan or tilt is an image shift).

World frame: metres, x along the salient walker's path, y across it, z up. Camera 0° of the
circle stands at −y and sees the walker cross from left to right (the thesis's "vertically to
the moving person"); 90° stands at +x (the walker comes towards it), 180° at +y.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

CIF = (352, 288)
FPS = 25.0
CAMERA_HEIGHT_M = 6.0
ELEVATION_DEG = 15.0
"""Elevation of a circle camera's line of sight to the scene centre: the thesis's arcs start
at a "z-axis view angle" of 15°, which it equates with the circle camera."""
CIRCLE_RADIUS_M = CAMERA_HEIGHT_M / math.tan(math.radians(ELEVATION_DEG))
FOV_DEG = 16.0
"""Horizontal field of view: at the circle's 23 m the view is 6.5 m wide and the walker 98 px tall."""
WALK_SPEED = 1.5

_UP = np.array([0.0, 0.0, 1.0])


# --- cameras --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``rotation`` rows are its right, down and forward axes in the world."""

    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    width: int = CIF[0]
    height: int = CIF[1]
    fov_deg: float = FOV_DEG

    @property
    def focal_px(self) -> float:
        return self.width / 2.0 / math.tan(math.radians(self.fov_deg) / 2.0)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) in camera coordinates (N, 3)."""
        return (np.asarray(points, float) - np.asarray(self.position)) @ np.asarray(self.rotation).T

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and depths (N,) of world points."""
        cam = self.to_camera(points)
        z = cam[:, 2]
        safe = np.where(z > 1e-6, z, 1e-6)
        f = self.focal_px
        uv = np.stack([f * cam[:, 0] / safe + self.width / 2.0, f * cam[:, 1] / safe + self.height / 2.0], axis=1)
        return uv, z


def look_at(position: Sequence[float], target: Sequence[float] = (0.0, 0.0, 1.0),
            right_hint: Sequence[float] | None = None, **kwargs) -> Camera:
    """A camera at ``position`` looking at ``target``; ``right_hint`` fixes the image's x axis
    (for cameras looking straight down, where "up" is undefined)."""
    pos, tgt = np.asarray(position, float), np.asarray(target, float)
    forward = tgt - pos
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, _UP) if right_hint is None else np.asarray(right_hint, float)
    right = right - forward * (right @ forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = tuple(tuple(float(v) for v in row) for row in (right, down, forward))
    return Camera(tuple(float(v) for v in pos), rotation, **kwargs)


def circle_camera(azimuth_deg: float, radius_m: float = CIRCLE_RADIUS_M, height_m: float = CAMERA_HEIGHT_M,
                  **kwargs) -> Camera:
    """A camera of Fig. 6.30: on a circle around the scene, ``azimuth_deg`` counter-clockwise from −y."""
    a = math.radians(azimuth_deg)
    return look_at((radius_m * math.sin(a), -radius_m * math.cos(a), height_m), (0.0, 0.0, 0.0), **kwargs)


def arc_camera(view_angle_deg: float, plane: str, radius_m: float | None = None, **kwargs) -> Camera:
    """A camera on an arc over the scene: Fig. 6.32 (``plane="vertical"``: the arc across the
    walking direction, 15° = circle camera 0°, 175° ≈ 180°) or Fig. 6.34 (``"horizontal"``: the
    arc along it, 15° = circle camera 90°). ``view_angle_deg`` is the thesis's "z-axis view angle"."""
    r = math.hypot(CIRCLE_RADIUS_M, CAMERA_HEIGHT_M) if radius_m is None else radius_m
    e = math.radians(view_angle_deg)
    horizontal, up = -r * math.cos(e), r * math.sin(e)
    if plane == "vertical":
        return look_at((0.0, horizontal, up), (0.0, 0.0, 0.0), right_hint=(1.0, 0.0, 0.0), **kwargs)
    if plane == "horizontal":
        return look_at((-horizontal, 0.0, up), (0.0, 0.0, 0.0), right_hint=(0.0, 1.0, 0.0), **kwargs)
    raise ValueError(f"arc plane {plane!r} is not 'vertical' or 'horizontal'")


def circle_angles(step_deg: float = 10.0) -> list[float]:
    return [float(a) for a in np.arange(0.0, 360.0, step_deg)]


def arc_angles(n: int = 15, first: float = 15.0, last: float = 175.0) -> list[float]:
    return [float(a) for a in np.linspace(first, last, n)]


# --- people ---------------------------------------------------------------------------------


def _smoothstep(x: np.ndarray | float) -> np.ndarray | float:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class Walker:
    """A person walking a straight line at ``speed``; during each ``(start, duration)`` of
    ``watch_stops`` he stops and looks at his watch (§6.4.1)."""

    start: tuple[float, float]
    heading_deg: float
    speed: float = WALK_SPEED
    watch_stops: tuple[tuple[float, float], ...] = ()
    shirt: tuple[int, int, int] = (40, 60, 170)
    stripe: tuple[int, int, int] = (210, 210, 220)
    trousers: tuple[int, int, int] = (60, 45, 35)
    gait_phase: float = 0.0
    ramp_s: float = 0.35

    def _speed_factor(self, t: np.ndarray | float) -> np.ndarray | float:
        """1 while walking, 0 while stopped, smooth in between."""
        factor = np.ones_like(np.asarray(t, float))
        for start, duration in self.watch_stops:
            stop = _smoothstep((t - start) / self.ramp_s) * (1.0 - _smoothstep((t - start - duration) / self.ramp_s))
            factor = np.minimum(factor, 1.0 - stop)
        return factor

    def _watch_weight(self, t: float) -> float:
        """How far the forearm is raised: 0 walking, 1 looking at the watch."""
        weight = 0.0
        for start, duration in self.watch_stops:
            lift = _smoothstep((t - start - self.ramp_s) / 0.4) * (1.0 - _smoothstep((t - start - duration + 0.45) / 0.4))
            weight = max(weight, float(lift))
        return weight

    def distance(self, t: float) -> float:
        """Path length walked since time 0 (negative before it): the integral of the speed."""
        grid = np.linspace(0.0, t, max(2, int(abs(t) * 400)))
        factor = self._speed_factor(grid)
        return self.speed * float(np.sum((factor[1:] + factor[:-1]) * np.diff(grid)) / 2.0)

    def joints(self, t: float) -> dict[str, np.ndarray]:
        """3-D joint positions at time t (m)."""
        h = math.radians(self.heading_deg)
        fwd = np.array([math.cos(h), math.sin(h), 0.0])
        lat = np.array([-math.sin(h), math.cos(h), 0.0])  # the walker's left
        walked = self.distance(t)
        base = np.array([*self.start, 0.0]) + fwd * walked
        gait = float(self._speed_factor(t))
        phase = self.gait_phase + 2.0 * math.pi * walked / 1.5  # stride 1.5 m: two steps of 0.75 m
        watch = self._watch_weight(t)
        bob = 0.025 * gait * abs(math.sin(phase))
        pelvis = base + _UP * (0.95 + bob)
        neck = pelvis + _UP * 0.52 + fwd * 0.03 * gait
        head = neck + _UP * 0.17 + fwd * 0.06 * watch

        def limb(root, angle, length):
            return root + length * (-math.cos(angle) * _UP + math.sin(angle) * fwd)

        out = {"pelvis": pelvis, "neck": neck, "head": head}
        for side, sign in (("l", 1.0), ("r", -1.0)):
            swing = sign * math.sin(phase)
            hip = pelvis + lat * sign * 0.11
            thigh = math.radians(24.0) * swing * gait
            knee_flex = math.radians(35.0) * max(0.0, math.sin(phase - sign * 1.2)) * gait
            knee = limb(hip, thigh, 0.47)
            ankle = limb(knee, thigh - knee_flex, 0.46)
            toe = ankle + fwd * 0.17 + _UP * 0.02
            shoulder = neck + lat * sign * 0.21 - _UP * 0.06
            arm = -math.radians(22.0) * swing * gait
            elbow = limb(shoulder, arm, 0.30)
            wrist = limb(elbow, arm + math.radians(15.0) * gait, 0.27)
            if side == "l" and watch > 0.0:
                # Upper arm forward and in, forearm level across the chest: looking at the watch.
                elbow_w = shoulder + 0.30 * (-0.45 * _UP + 0.85 * fwd - 0.27 * lat)
                wrist_w = elbow_w + 0.27 * (0.55 * _UP + 0.35 * fwd - 0.76 * lat)
                elbow = (1 - watch) * elbow + watch * elbow_w
                wrist = (1 - watch) * wrist + watch * wrist_w
            out |= {f"hip_{side}": hip, f"knee_{side}": knee, f"ankle_{side}": ankle, f"toe_{side}": toe,
                    f"shoulder_{side}": shoulder, f"elbow_{side}": elbow, f"wrist_{side}": wrist}
        return out


SKIN = (120, 150, 200)
HAIR = (30, 35, 45)
SHOES = (25, 25, 25)


def _body_parts(walker: Walker, t: float) -> list[tuple[np.ndarray, np.ndarray, float, tuple[int, int, int]]]:
    """Capsules (a, b, radius m, BGR colour) of one person, the torso in coloured bands."""
    j = walker.joints(t)
    parts = []
    for side, shade in (("l", 1.0), ("r", 0.8)):
        trousers = tuple(int(c * shade) for c in walker.trousers)
        sleeve = tuple(int(c * shade) for c in walker.shirt)
        parts += [
            (j[f"hip_{side}"], j[f"knee_{side}"], 0.085, trousers),
            (j[f"knee_{side}"], j[f"ankle_{side}"], 0.065, tuple(int(c * 0.85) for c in trousers)),
            (j[f"ankle_{side}"], j[f"toe_{side}"], 0.05, SHOES),
            (j[f"shoulder_{side}"], j[f"elbow_{side}"], 0.055, sleeve),
            (j[f"elbow_{side}"], j[f"wrist_{side}"], 0.045, SKIN),
        ]
    bands = 5
    for k in range(bands):
        a = j["pelvis"] + (j["neck"] - j["pelvis"]) * k / bands
        b = j["pelvis"] + (j["neck"] - j["pelvis"]) * (k + 1) / bands
        parts.append((a, b, 0.17, walker.shirt if k % 2 else walker.stripe))
    parts.append((j["head"], j["head"], 0.11, SKIN))
    parts.append((j["head"] + _UP * 0.05, j["head"] + _UP * 0.05, 0.085, HAIR))
    return parts


# --- the scene ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """People in the surveillance area; ``salient`` is the one who looks at his watch."""

    walkers: tuple[Walker, ...]
    salient: int = 0


def watch_scene(people: int = 1, seed: int = 0, stop_at_s: float = 2.0, stop_for_s: float = 2.2,
                start_x: float = -3.0) -> Scene:
    """The thesis's scene (§6.4.1, §6.4.4): a person walks for 2 s, stops about 2 s to look at
    his watch and walks on; ``people − 1`` others only cross the area (pair scene: 2, crowded: 7)."""
    rng = np.random.default_rng(seed)
    walkers = [Walker((start_x, 0.0), 0.0, watch_stops=((stop_at_s, stop_for_s),), gait_phase=0.3)]
    palette = [(30, 140, 40), (20, 20, 150), (160, 120, 30), (120, 40, 120), (20, 120, 160), (90, 90, 90)]
    for k in range(people - 1):
        heading = float(rng.uniform(0.0, 360.0))
        h = math.radians(heading)
        # Cross near the centre at a random moment of the first seconds.
        through = rng.uniform(-3.0, 3.0, 2)
        back = float(rng.uniform(3.0, 7.0))
        start = (float(through[0] - back * math.cos(h)), float(through[1] - back * math.sin(h)))
        shirt = palette[k % len(palette)]
        walkers.append(Walker(start, heading, speed=float(rng.uniform(1.3, 1.7)), shirt=shirt,
                              stripe=tuple(min(255, c + 90) for c in shirt),
                              trousers=tuple(int(v) for v in rng.integers(20, 110, 3)),
                              gait_phase=float(rng.uniform(0, 2 * math.pi))))
    return Scene(tuple(walkers))


@lru_cache(maxsize=1)
def ground_texture(size_m: float = 32.0, px_per_m: int = 40) -> tuple[np.ndarray, float, float]:
    """Paving stones (0.6 m) of random shades with mortar lines, grain and a few stains; fixed
    seed: the ground is part of the scene, not of an experiment's randomness."""
    rng = np.random.default_rng(12345)
    n = int(size_m * px_per_m)
    tile = 0.6 * px_per_m
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    ix, iy = (xx // tile).astype(int), (yy // tile).astype(int)
    shades = rng.uniform(95, 165, (ix.max() + 1, iy.max() + 1)).astype(np.float32)
    grey = shades[ix, iy]
    mortar = ((xx % tile) < 2.5) | ((yy % tile) < 2.5)
    grey = np.where(mortar, 60.0, grey)
    grain = cv2.GaussianBlur(rng.normal(0, 22, (n, n)).astype(np.float32), (0, 0), 2.0)
    coarse = rng.normal(0, 18, (n // 32 + 1, n // 32 + 1)).astype(np.float32)
    stains = cv2.resize(coarse, (n, n), interpolation=cv2.INTER_CUBIC)
    grey = np.clip(grey + grain + stains, 0, 255)
    tex = np.stack([grey * 0.95, grey * 1.0, grey * 1.04], axis=2)
    return np.clip(tex, 0, 255).astype(np.uint8), size_m, float(px_per_m)


@lru_cache(maxsize=256)
def background(camera: Camera) -> np.ndarray:
    """The static image of the ground (and sky above the horizon) as ``camera`` sees it."""
    tex, size_m, ppm = ground_texture()
    w, h = camera.width, camera.height
    f = camera.focal_px
    u, v = np.meshgrid(np.arange(w, dtype=np.float64) + 0.5, np.arange(h, dtype=np.float64) + 0.5)
    rays_cam = np.stack([(u - w / 2) / f, (v - h / 2) / f, np.ones_like(u)], axis=-1)
    rays = rays_cam @ np.asarray(camera.rotation)  # camera → world: R^T applied to row vectors
    pos = np.asarray(camera.position)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -pos[2] / rays[..., 2]
    hits = s > 0
    gx = pos[0] + s * rays[..., 0]
    gy = pos[1] + s * rays[..., 1]
    map_x = ((gx + size_m / 2) * ppm).astype(np.float32)
    map_y = ((gy + size_m / 2) * ppm).astype(np.float32)
    map_x[~hits] = -1
    map_y[~hits] = -1
    img = cv2.remap(tex, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(70, 110, 80))
    sky = np.array([225, 190, 150], np.uint8)
    img[~hits] = sky
    return img


def _draw_people(img: np.ndarray, scene: Scene, camera: Camera, t: float) -> None:
    f = camera.focal_px
    shift = 4
    scale = 1 << shift
    prims = []
    for walker in scene.walkers:
        for a, b, radius, colour in _body_parts(walker, t):
            uv, z = camera.project(np.stack([a, b]))
            if (z < 0.5).any():
                continue
            prims.append((float(z.mean()), uv, radius * f / float(z.mean()), colour))
    prims.sort(key=lambda p: -p[0])
    for _, uv, r_px, colour in prims:
        (x0, y0), (x1, y1) = uv
        d = np.array([x1 - x0, y1 - y0])
        length = float(np.hypot(*d))
        ends = [(x0, y0), (x1, y1)]
        if length > 1e-3:
            n = np.array([-d[1], d[0]]) / length * r_px
            quad = np.array([[x0 + n[0], y0 + n[1]], [x1 + n[0], y1 + n[1]], [x1 - n[0], y1 - n[1]], [x0 - n[0], y0 - n[1]]])
            cv2.fillConvexPoly(img, np.round(quad * scale).astype(np.int32), colour, cv2.LINE_AA, shift)
        for x, y in ends:
            cv2.circle(img, (round(x * scale), round(y * scale)), max(1, round(r_px * scale)), colour, -1, cv2.LINE_AA, shift)


def render_frame(scene: Scene, camera: Camera, t: float, noise_sigma: float = 0.0,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """One BGR uint8 frame at true time ``t``; Gaussian noise of ``noise_sigma`` (grey levels)
    is added to every channel of every pixel (§6.4.2)."""
    img = background(camera).copy()
    _draw_people(img, scene, camera, t)
    if noise_sigma > 0:
        if rng is None:
            raise ValueError("noise needs a numpy Generator (no global randomness)")
        noisy = img.astype(np.float32) + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(noise_sigma)
        img = np.clip(noisy, 0, 255).astype(np.uint8)
    return img


@dataclass(frozen=True)
class CameraMotion:
    """A camera's own motion in the image, px: a sway (x and y sinusoids of ``sway_px``
    amplitude and ``period_frames`` period, so its speed peaks at 2π·sway/period px per frame)
    plus a random shake (each frame's position ± ``shake_px``, Gaussian σ)."""

    sway_px: tuple[float, float] = (70.0, 20.0)
    period_frames: float = 50.0
    shake_px: float = 1.5
    seed: int = 0

    @property
    def margin(self) -> int:
        return int(math.ceil(max(self.sway_px) + 4 * self.shake_px)) + 2

    @property
    def peak_speed_px(self) -> float:
        """Bound of the sway's speed, px per frame (the shake adds to it)."""
        return 2 * math.pi * float(np.hypot(*self.sway_px)) / self.period_frames

    def offsets(self, n: int) -> np.ndarray:
        """The image window's offset (x, y) at frames 0 … n − 1."""
        k = np.arange(n)
        phase = 2 * math.pi * k / self.period_frames
        sway = np.stack([self.sway_px[0] * np.sin(phase), self.sway_px[1] * np.sin(phase + 0.7)], axis=1)
        return sway + np.random.default_rng(self.seed).normal(0.0, self.shake_px, (n, 2))


@dataclass
class View:
    """One camera's video of a scene: frame k shows true time ``(k − lag_frames)/fps``, so an
    event seen in frame n of a view with lag 0 appears in frame n + lag of this one."""

    scene: Scene
    camera: Camera
    fps: float = FPS
    lag_frames: float = 0.0
    noise_sigma: float = 0.0
    seed: int = 0
    motion: CameraMotion | None = None
    """The camera's own motion, frame k of the view (not of the scene: a lagging view moves
    with its frames)."""
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def true_time(self, k: int) -> float:
        return (k - self.lag_frames) / self.fps

    def frames(self, n: int, start: int = 0) -> Iterator[np.ndarray]:
        if self.motion is None:
            for k in range(start, start + n):
                yield render_frame(self.scene, self.camera, self.true_time(k), self.noise_sigma, self._rng)
            return
        m = self.motion.margin
        cam = self.camera
        wide = Camera(cam.position, cam.rotation, cam.width + 2 * m, cam.height + 2 * m,
                      math.degrees(2 * math.atan((cam.width / 2 + m) / cam.focal_px)))
        offsets = self.motion.offsets(start + n)
        for k in range(start, start + n):
            big = render_frame(self.scene, wide, self.true_time(k), 0.0)
            dx, dy = offsets[k]
            shift = np.float32([[1, 0, -(m + dx)], [0, 1, -(m + dy)]])
            img = cv2.warpAffine(big, shift, (cam.width, cam.height), flags=cv2.INTER_LINEAR)
            if self.noise_sigma > 0:
                noisy = img.astype(np.float32) + self._rng.standard_normal(img.shape, dtype=np.float32) * np.float32(
                    self.noise_sigma)
                img = np.clip(noisy, 0, 255).astype(np.uint8)
            yield img
