"""Image ↔ ground-plane mapping of a fixed camera: a planar homography (thesis §3.2, DESIGN.md §12).

A perceiver reports where a target stands on the ground (thesis §3.2: a target request
carries the target's position). For a fixed camera looking at a flat ground the pixel
(u, v) of a ground point and its coordinates (x, y) in the network's frame (m) are related
by a 3×3 homography H, (x, y, 1)ᵀ ~ H (u, v, 1)ᵀ (Hartley & Zisserman, *Multiple View
Geometry*, 2nd ed., §2.3); a person's foot point is such a ground point.

:func:`fit_homography` estimates H from ≥ 4 image ↔ ground point pairs with
``cv2.findHomography`` (least squares over all pairs, the DLT of H&Z §4.1 refined by
Levenberg–Marquardt) and gives the reprojection error both ways (H&Z §4.2.2): in pixels
(ground points mapped into the image) and in metres (image points mapped onto the ground).
Degenerate input is refused with :class:`HomographyError` naming the problem: fewer than 4
pairs, points that are not finite, all points (image or ground) on one line, three of four
points on one line, a duplicated point, or a fit that is singular.

H is scaled so that its third coordinate w is positive for points that are on the ground in
front of the camera (``fit_homography`` writes it that way); image points with w ≤ 0 lie
above the horizon and map to NaN. Everything is vectorised over points.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

COLLINEAR_TOLERANCE = 1e-3
"""Points whose spread across their best-fit line is below this share of their extent count as on one line."""
CONDITION_LIMIT = 1e12
"""A homography whose condition number exceeds this is treated as singular."""


class HomographyError(ValueError):
    """A homography that cannot be fitted or used; the text names the problem."""


def _points(points: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 2:
        raise HomographyError(f"{name}: expected N×2 coordinates, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise HomographyError(f"{name}: a coordinate is not a finite number")
    return array


def _collinearity(points: NDArray[np.float64]) -> float:
    """Spread across the best-fit line relative to the extent along it (0 for points on a line)."""
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    return 0.0 if singular[0] == 0 else float(singular[1] / singular[0])


def check_pairs(image_points: ArrayLike, ground_points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The pairs as two N×2 arrays, or :class:`HomographyError` saying why no homography fits them."""
    image = _points(image_points, "image points")
    ground = _points(ground_points, "ground points")
    if len(image) != len(ground):
        raise HomographyError(f"{len(image)} image points but {len(ground)} ground points")
    if len(image) < 4:
        raise HomographyError(f"{len(image)} point pairs: a homography needs at least 4")
    for name, pts in (("image", image), ("ground", ground)):
        rounded = {tuple(p) for p in np.round(pts, 9)}
        if len(rounded) < len(pts):
            raise HomographyError(f"two {name} points are the same")
        if _collinearity(pts) < COLLINEAR_TOLERANCE:
            raise HomographyError(f"the {name} points are collinear (all on one line): no homography")
        if len(pts) == 4:
            for triple in itertools.combinations(range(4), 3):
                if _collinearity(pts[list(triple)]) < COLLINEAR_TOLERANCE:
                    numbers = ", ".join(str(i + 1) for i in triple)
                    raise HomographyError(f"{name} points {numbers} are collinear: 4 points need no 3 on one line")
    return image, ground


def _check_matrix(matrix: ArrayLike) -> NDArray[np.float64]:
    h = np.asarray(matrix, dtype=float)
    if h.shape != (3, 3):
        raise HomographyError(f"homography: expected a 3×3 matrix, got shape {h.shape}")
    if not np.isfinite(h).all():
        raise HomographyError("homography: an entry is not a finite number")
    singular = np.linalg.svd(h, compute_uv=False)
    if singular[-1] == 0 or singular[0] / singular[-1] > CONDITION_LIMIT:
        raise HomographyError("homography is singular (it maps the image onto a line or a point)")
    return h


class GroundHomography:
    """H: image pixels → ground metres, and its inverse; vectorised over points."""

    def __init__(self, matrix: ArrayLike):
        self.matrix = _check_matrix(matrix)
        self.inverse = np.linalg.inv(self.matrix)

    @staticmethod
    def _apply(h: NDArray[np.float64], points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        w = h[2, 0] * pts[:, 0] + h[2, 1] * pts[:, 1] + h[2, 2]
        mapped = (pts @ h[:2, :2].T + h[:2, 2]) / np.where(w == 0, np.nan, w)[:, None]
        return mapped, w

    def to_ground(self, image_points: ArrayLike) -> NDArray[np.float64]:
        """N×2 pixels → N×2 ground points (m); NaN for pixels above the horizon (w ≤ 0)."""
        ground, w = self._apply(self.matrix, image_points)
        ground[w <= 0] = np.nan
        return ground

    def to_image(self, ground_points: ArrayLike) -> NDArray[np.float64]:
        """N×2 ground points (m) → N×2 pixels; NaN for ground points behind the camera."""
        image, w = self._apply(self.inverse, ground_points)
        image[w <= 0] = np.nan
        return image

    def jacobian(self, image_points: ArrayLike) -> NDArray[np.float64]:
        """N×2×2: ∂(x, y)/∂(u, v) at each pixel, for carrying a pixel covariance onto the ground."""
        pts = np.asarray(image_points, dtype=float).reshape(-1, 2)
        h = self.matrix
        num = pts @ h[:2, :2].T + h[:2, 2]
        w = h[2, 0] * pts[:, 0] + h[2, 1] * pts[:, 1] + h[2, 2]
        # d(num_i / w)/d(u_j) = (h_ij·w − num_i·h_2j) / w²
        return (h[None, :2, :2] * w[:, None, None] - num[:, :, None] * h[None, 2, None, :2]) / (w**2)[:, None, None]

    def covariance_to_ground(self, image_points: ArrayLike, pixel_covariances: ArrayLike) -> NDArray[np.float64]:
        """N×2×2 pixel covariances at ``image_points`` → N×2×2 ground covariances (m², first order)."""
        j = self.jacobian(image_points)
        return j @ np.asarray(pixel_covariances, dtype=float).reshape(-1, 2, 2) @ np.swapaxes(j, 1, 2)


@dataclass(frozen=True)
class Calibration:
    """A fitted homography and how well it reproduces its pairs."""

    homography: GroundHomography
    rms_px: float
    max_px: float
    rms_m: float
    max_m: float
    pairs: int


def fit_homography(image_points: ArrayLike, ground_points: ArrayLike) -> Calibration:
    """H from ≥ 4 image ↔ ground pairs (least squares, ``cv2.findHomography`` method 0)."""
    image, ground = check_pairs(image_points, ground_points)
    h, _ = cv2.findHomography(image.astype(np.float64), ground.astype(np.float64), 0)
    if h is None:
        raise HomographyError("cv2.findHomography found no homography for these pairs (degenerate configuration)")
    w = image @ h[2, :2] + h[2, 2]
    if (w > 0).sum() < (w < 0).sum():
        h = -h
    if not (image @ h[2, :2] + h[2, 2] > 0).all():
        raise HomographyError("the pairs put some points on the ground behind the camera: check their order")
    homography = GroundHomography(h / abs(h[2, 2]) if abs(h[2, 2]) > 1e-12 else h)
    px = np.linalg.norm(homography.to_image(ground) - image, axis=1)
    m = np.linalg.norm(homography.to_ground(image) - ground, axis=1)
    if not (np.isfinite(px).all() and np.isfinite(m).all()):
        raise HomographyError("the fitted homography maps some pairs to infinity (degenerate configuration)")
    return Calibration(homography, float(math.sqrt(np.mean(px**2))), float(px.max()),
                       float(math.sqrt(np.mean(m**2))), float(m.max()), len(image))
