r"""A colour-blob detector of a sphere: image + depth -> (pan, tilt, range) and a status.

Pure numpy (no MuJoCo): it works on any RGB-D pair, rendered or synthetic.

Conventions (those of vlink's spatial virtual link, ``vlink.attach_virtual_link``): the
optical frame has z forward, x right, y down; a point ``p`` in it has
``pan = atan2(p_x, p_z)``, ``tilt = atan2(-p_y, hypot(p_x, p_z))`` and range ``|p|``,
so ``p = r (cos(tilt) sin(pan), -sin(tilt), cos(tilt) cos(pan))``. Images are upright
(row 0 at the top): pixel (row i, column j) covers ``[j, j+1] x [i, i+1]`` in
continuous image coordinates, its centre is at ``(j + 0.5, i + 0.5)``, the principal
point is the image centre, and the ray through ``(u, v)`` is
``((u - c_x) / f, (v - c_y) / f, 1)`` with ``f`` the focal length in pixels.

Steps:

1. mask: pixels whose colour is within ``max_angle`` of the target's colour, as the angle
   between RGB vectors (so shading, which scales a colour, does not matter), and not
   darker than ``min_value``. The target's colour must therefore be saturated (a grey or
   white target cannot be told from a grey scene); every masked pixel counts (no
   connected components: one target of its colour in view);
2. fewer than ``min_pixels`` masked pixels: ``"not_found"``, no values;
3. direction: the mean of the pixels' unit rays, each weighted by its solid angle
   (``1 / |ray|^3``). A sphere's image is a circular cone about its centre's direction,
   so this mean is that direction exactly (up to pixelisation), where the centroid of
   the image ellipse is not, off axis;
4. range to the sphere's CENTRE: per pixel, the distance along the ray to the surface
   ``t = depth |ray|`` (depth is along the optical axis) and the angle ``a`` between the
   ray and the centre's direction give ``D = t cos(a) + sqrt(R^2 - t^2 sin^2(a))``
   (on the axis: ``t + R``, the radius added along the ray); the median over the blob;
5. status ``"partial"`` (values still given, but biased) when the blob touches the image
   edge, or when a pixel just outside the blob's boundary is nearer than the blob pixel
   next to it by more than ``occlusion_margin`` (an occluder cuts the blob); else ``"ok"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.validation import as_colour, as_count, as_float

STATUSES = ("ok", "partial", "not_found")


@dataclass(frozen=True)
class Detection:
    """What the detector found in one image.

    Attributes:
        status: ``"ok"``, ``"partial"`` (touches the image edge or an occluder) or ``"not_found"``.
        values: (pan [rad], tilt [rad], range [m]) of the sphere's centre in the optical
            frame, ``None`` when not found.
        pixels: Number of masked pixels.
        centroid: Mean (u, v) [px] of the masked pixels, ``None`` when not found.
        touches_edge: The blob reaches the image border.
        occluded_pixels: Boundary pixels of the blob next to a nearer surface.
    """

    status: str
    values: np.ndarray | None
    pixels: int
    centroid: tuple[float, float] | None = None
    touches_edge: bool = False
    occluded_pixels: int = 0

    @property
    def found(self) -> bool:
        return self.values is not None


class BlobDetector:
    """Finds a sphere of a known colour and radius in RGB-D images (see the module's docstring).

    Args:
        rgb: The sphere's colour, 3 numbers in [0, 1].
        radius: The sphere's radius [m], > 0.
        max_angle: Largest angle between a pixel's RGB vector and ``rgb`` [deg], in (0, 90).
        min_value: Darkest pixel considered, as the largest of its RGB components in [0, 1).
        min_pixels: Fewest masked pixels for a detection (>= 1).
        occlusion_margin: How much nearer [m] a neighbour of the blob must be to count as an occluder.
    """

    def __init__(
        self,
        rgb: Any,
        radius: float,
        *,
        max_angle: float = 15.0,
        min_value: float = 0.06,
        min_pixels: int = 6,
        occlusion_margin: float = 0.01,
    ) -> None:
        self.rgb = as_colour("rgb", rgb)
        if not np.any(self.rgb > 0.0):
            raise InvalidInput("rgb", rgb, "a colour other than black")
        self.radius = as_float("radius", radius, positive=True, unit="m")
        self.max_angle = as_float("max_angle", max_angle, positive=True, unit="deg")
        if self.max_angle >= 90.0:
            raise InvalidInput("max_angle", max_angle, "an angle in (0, 90) [deg]")
        self.min_value = as_float("min_value", min_value, nonnegative=True, unit="1")
        if self.min_value >= 1.0:
            raise InvalidInput("min_value", min_value, "a value in [0, 1)")
        self.min_pixels = as_count("min_pixels", min_pixels, 1)
        self.occlusion_margin = as_float("occlusion_margin", occlusion_margin, nonnegative=True, unit="m")
        self._unit = self.rgb / np.linalg.norm(self.rgb)
        self._cos_max = math.cos(math.radians(self.max_angle))

    def mask(self, rgb: np.ndarray) -> np.ndarray:
        """Boolean (H, W) mask of the pixels of the target's colour (``rgb``: uint8 or floats in [0, 1])."""
        image = _as_image(rgb)
        norm = np.linalg.norm(image, axis=2)
        cosine = (image @ self._unit) / np.maximum(norm, 1e-12)
        return (cosine >= self._cos_max) & (image.max(axis=2) >= max(self.min_value, 1e-6))

    def detect(self, rgb: np.ndarray, depth: np.ndarray, focal: float) -> Detection:
        """Detect the sphere.

        Args:
            rgb: Upright image (H, W, 3), uint8 or floats in [0, 1].
            depth: (H, W) depth along the optical axis [m] (``inf`` or <= 0 where nothing).
            focal: Focal length [px] (``(H / 2) / tan(fovy / 2)``).
        """
        focal = as_float("focal", focal, positive=True, unit="px")
        image = _as_image(rgb)
        depth = np.asarray(depth, dtype=float)
        height, width = image.shape[:2]
        if depth.shape != (height, width):
            raise InvalidInput("depth", f"array of shape {depth.shape}", f"an array of shape {(height, width)} [m]")
        mask = self.mask(image) & np.isfinite(depth) & (depth > 0.0)
        rows, cols = np.nonzero(mask)
        if rows.size < self.min_pixels:
            return Detection("not_found", None, int(rows.size))
        x = (cols + 0.5 - width / 2.0) / focal
        y = (rows + 0.5 - height / 2.0) / focal
        norm = np.sqrt(x * x + y * y + 1.0)
        rays = np.stack([x, y, np.ones_like(x)], axis=1) / norm[:, None]
        direction = (rays * (norm ** -3)[:, None]).sum(axis=0)
        direction /= np.linalg.norm(direction)
        cos_a = np.clip(rays @ direction, -1.0, 1.0)
        t = depth[rows, cols] * norm
        centre = t * cos_a + np.sqrt(np.maximum(self.radius**2 - t * t * (1.0 - cos_a * cos_a), 0.0))
        distance = float(np.median(centre))
        pan = math.atan2(direction[0], direction[2])
        tilt = math.atan2(-direction[1], math.hypot(direction[0], direction[2]))
        touches = bool(rows.min() == 0 or cols.min() == 0 or rows.max() == height - 1 or cols.max() == width - 1)
        occluded = _occluded_boundary(mask, depth, self.occlusion_margin)
        status = "partial" if touches or occluded else "ok"
        return Detection(
            status, np.array([pan, tilt, distance]), int(rows.size),
            (float(cols.mean() + 0.5), float(rows.mean() + 0.5)), touches, occluded,
        )


def _as_image(rgb: Any) -> np.ndarray:
    array = np.asarray(rgb)
    if array.ndim != 3 or array.shape[2] != 3 or array.shape[0] < 1 or array.shape[1] < 1:
        raise InvalidInput("rgb", f"array of shape {array.shape}", "an (H, W, 3) image")
    if array.dtype == np.uint8:
        return array.astype(float) / 255.0
    image = array.astype(float)
    if not np.all(np.isfinite(image)) or image.min() < 0.0 or image.max() > 1.0:
        raise InvalidInput("rgb", "float image outside [0, 1] or with NaN", "uint8, or floats in [0, 1]")
    return image


def _occluded_boundary(mask: np.ndarray, depth: np.ndarray, margin: float) -> int:
    """Blob pixels with a 4-neighbour outside the blob that is nearer by more than ``margin`` [m]."""
    near = np.where(np.isfinite(depth) & (depth > 0.0), depth, np.inf)
    hits = np.zeros_like(mask)
    for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
        neighbour_mask = np.roll(mask, shift, axis=axis)
        neighbour_depth = np.roll(near, shift, axis=axis)
        valid = np.ones_like(mask)  # np.roll wraps around: ignore the wrapped row/column
        edge: list[int | slice] = [slice(None), slice(None)]
        edge[axis] = 0 if shift == 1 else -1
        valid[tuple(edge)] = False
        hits |= mask & valid & ~neighbour_mask & (neighbour_depth < near - margin)
    return int(hits.sum())
