"""The pinhole model of a camera in the network's world (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., §6.1).

One model serves three parts: the electronic PTZ drive renders its view of a real video
through it (:mod:`acn_mw.layer0_sensing.eptz`), the observation step predicts where a
target must appear in a camera's image (:mod:`acn_mw.layer2_positioning.confirmation`), and
a fixed overview camera's ground-plane homography follows from it (the perceiver's
``[homography] matrix``, thesis §3.2).

Conventions (those of :mod:`acn_mw.layer2_positioning.geometry`): the world's x, y span the
ground (m), z points up; the heading α is counter-clockwise from +x (°); the tilt τ is the
optical axis's elevation above the horizontal (°, negative looks down); no roll. The camera
frame is OpenCV's: X right, Y down, Z forward, so with forward f = (cos τ cos α, cos τ sin α,
sin τ) and right r = (sin α, −cos α, 0), down is f × r, and R (world → camera) has the rows
r, f × r, f. The intrinsics are square pixels of focal length ``focal_px`` with the principal
point at (cx, cy) — H&Z's K = [[f, 0, cx], [0, f, cy], [0, 0, 1]].

Two cameras with one centre of projection see views that differ by the homography
K₂ R₂ R₁ᵀ K₁⁻¹ (H&Z §8.4.2, "a camera rotating about its centre"): :func:`view_warp`, the
whole of an electronic PTZ. Everything is vectorised over points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray


def rotation(heading_deg: float, tilt_deg: float) -> NDArray[np.float64]:
    """R, world → camera, of a camera looking along heading α with tilt τ (no roll)."""
    a, t = math.radians(heading_deg), math.radians(tilt_deg)
    forward = np.array([math.cos(t) * math.cos(a), math.cos(t) * math.sin(a), math.sin(t)])
    right = np.array([math.sin(a), -math.cos(a), 0.0])
    return np.stack([right, np.cross(forward, right), forward])


@dataclass(frozen=True)
class PinholeCamera:
    """A camera of ``width`` × ``height`` px at ``position`` (x, y, z m) looking along
    (``heading_deg``, ``tilt_deg``) with focal length ``focal_px``."""

    width: int
    height: int
    focal_px: float
    position: tuple[float, float, float]
    heading_deg: float
    tilt_deg: float
    cx: float | None = None
    cy: float | None = None

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1 or not self.focal_px > 0:
            raise ValueError(f"camera of {self.width}×{self.height} px, focal {self.focal_px} px: all must be positive")
        if not -90.0 < self.tilt_deg < 90.0:
            raise ValueError(f"tilt {self.tilt_deg}° outside (−90, 90)°")
        if self.cx is None:
            object.__setattr__(self, "cx", (self.width - 1) / 2.0)
        if self.cy is None:
            object.__setattr__(self, "cy", (self.height - 1) / 2.0)

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, position: tuple[float, float, float],
                 heading_deg: float, tilt_deg: float) -> PinholeCamera:
        """A camera whose horizontal field of view is ``hfov_deg``."""
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"horizontal field of view {hfov_deg}° outside (0, 180)°")
        return cls(width, height, width / 2.0 / math.tan(math.radians(hfov_deg) / 2.0), tuple(position),
                   heading_deg, tilt_deg)

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width / 2.0 / self.focal_px))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height / 2.0 / self.focal_px))

    @property
    def intrinsics(self) -> NDArray[np.float64]:
        """K."""
        return np.array([[self.focal_px, 0.0, self.cx], [0.0, self.focal_px, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> NDArray[np.float64]:
        return rotation(self.heading_deg, self.tilt_deg)

    def turned(self, heading_deg: float, tilt_deg: float) -> PinholeCamera:
        """The same camera looking elsewhere (a PTZ head's pan and tilt)."""
        return replace(self, heading_deg=heading_deg, tilt_deg=tilt_deg)

    def zoomed(self, magnification: float, width: int | None = None, height: int | None = None) -> PinholeCamera:
        """The same camera with its focal length × ``magnification``, its image resampled to
        ``width`` × ``height`` (default: the same size)."""
        if not magnification > 0:
            raise ValueError(f"magnification {magnification} must be positive")
        w, h = width or self.width, height or self.height
        return PinholeCamera(w, h, self.focal_px * magnification * w / self.width, self.position, self.heading_deg,
                             self.tilt_deg)

    def project(self, points: ArrayLike) -> NDArray[np.float64]:
        """N×3 world points (m) → N×2 pixels; NaN for points not in front of the camera."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        cam = (pts - np.asarray(self.position, dtype=float)) @ self.rotation.T
        depth = cam[:, 2]
        ahead = depth > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx + self.focal_px * cam[:, 0] / depth
            v = self.cy + self.focal_px * cam[:, 1] / depth
        out = np.stack([u, v], axis=1)
        out[~ahead] = np.nan
        return out

    def rays(self, pixels: ArrayLike) -> NDArray[np.float64]:
        """N×2 pixels → N×3 unit directions of their rays in the world."""
        px = np.asarray(pixels, dtype=float).reshape(-1, 2)
        cam = np.stack([(px[:, 0] - self.cx) / self.focal_px, (px[:, 1] - self.cy) / self.focal_px,
                        np.ones(len(px))], axis=1)
        world = cam @ self.rotation
        return world / np.linalg.norm(world, axis=1, keepdims=True)

    def to_ground(self, pixels: ArrayLike, z: float = 0.0) -> NDArray[np.float64]:
        """N×2 pixels → N×2 points (m) where their rays meet the plane at height ``z``;
        NaN for rays that do not meet it in front of the camera (at or above the horizon)."""
        d = self.rays(pixels)
        height = z - self.position[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = height / d[:, 2]
        out = np.stack([self.position[0] + s * d[:, 0], self.position[1] + s * d[:, 1]], axis=1)
        out[~(s > 0)] = np.nan
        return out

    def in_image(self, pixels: ArrayLike) -> NDArray[np.bool_]:
        px = np.asarray(pixels, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (px[:, 0] >= -0.5) & (px[:, 0] <= self.width - 0.5) & (px[:, 1] >= -0.5) & \
                (px[:, 1] <= self.height - 0.5)

    def ground_homography(self) -> NDArray[np.float64]:
        """H with (x, y, 1)ᵀ ~ H (u, v, 1)ᵀ for ground points (z = 0), scaled so that its w is
        positive in front of the camera (the form of :class:`~acn_mw.layer2_positioning.homography.GroundHomography`).

        Ground → image is K [r₁ r₂ t] with r₁, r₂ the columns of R for x and y and t = −R C
        (H&Z §8.1.1); H is its inverse."""
        r = self.rotation
        t = -r @ np.asarray(self.position, dtype=float)
        to_image = self.intrinsics @ np.column_stack([r[:, 0], r[:, 1], t])
        h = np.linalg.inv(to_image)
        centre = np.array([self.cx, self.height - 1.0, 1.0])  # the bottom centre of the image: ground if any is
        if (h @ centre)[2] < 0:
            h = -h
        return h / abs(h[2, 2]) if abs(h[2, 2]) > 1e-12 else h


def view_warp(source: PinholeCamera, view: PinholeCamera) -> NDArray[np.float64]:
    """The 3×3 homography taking ``source`` pixels to ``view`` pixels, for two cameras with one
    centre of projection (H&Z §8.4.2): K_v R_v R_sᵀ K_s⁻¹."""
    return view.intrinsics @ view.rotation @ source.rotation.T @ np.linalg.inv(source.intrinsics)
