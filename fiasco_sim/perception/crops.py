"""Boxes -> padded square crops -> backbone features; camera-mode views along an approach.

A crop is the square around a detection's box, grown by ``padding`` (a fraction of the box's
longer side on each side), shifted to stay inside the frame where it fits and clipped where it
does not; the backbone resizes it to its own input size. In ``camera`` mode the examples the
robot learns from are crops of the item it approaches, seen from several positions along the
approach (:func:`approach_crops`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.detection import Detection, as_boxes, check_rgb

DEFAULT_PADDING = 0.15
MIN_CROP_SIDE = 8


def square_boxes(boxes: Any, frame_shape: Sequence[int], padding: float = DEFAULT_PADDING) -> np.ndarray:
    """Integer (n, 4) square crop windows around ``boxes``, padded, inside an HxW frame."""
    if not (math.isfinite(padding) and 0.0 <= padding <= 2.0):
        raise FiascoError(f"crop padding must be between 0 and 2 (fraction of the box side), got {padding}")
    h, w = int(frame_shape[0]), int(frame_shape[1])
    b = as_boxes(boxes)
    out = np.zeros((len(b), 4), dtype=np.int64)
    for k, (x0, y0, x1, y1) in enumerate(b):
        side = max(x1 - x0, y1 - y0) * (1.0 + 2.0 * padding)
        side = max(side, 1.0)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        sx0 = cx - side / 2
        sy0 = cy - side / 2
        # Shift into the frame when the square fits, so crops stay square near the border.
        if side <= w:
            sx0 = min(max(sx0, 0.0), w - side)
        if side <= h:
            sy0 = min(max(sy0, 0.0), h - side)
        cx0, cy0 = max(0, int(math.floor(sx0))), max(0, int(math.floor(sy0)))
        cx1, cy1 = min(w, int(math.ceil(sx0 + side))), min(h, int(math.ceil(sy0 + side)))
        out[k] = (cx0, cy0, cx1, cy1)
    return out


def extract_crops(
    rgb: np.ndarray, boxes: Any, padding: float = DEFAULT_PADDING, min_side: int = MIN_CROP_SIDE
) -> tuple[list[np.ndarray], np.ndarray]:
    """Crops (uint8 arrays) of ``boxes`` in ``rgb`` and the indices of the boxes they came from.

    Crops whose shorter side is under ``min_side`` pixels are dropped (too small to describe).
    """
    rgb = check_rgb(rgb)
    windows = square_boxes(boxes, rgb.shape, padding)
    crops, kept = [], []
    for k, (x0, y0, x1, y1) in enumerate(windows):
        if min(x1 - x0, y1 - y0) < min_side:
            continue
        crops.append(np.ascontiguousarray(rgb[y0:y1, x0:x1]))
        kept.append(k)
    return crops, np.asarray(kept, dtype=np.int64)


def crop_features(backbone: Any, crops: Sequence[np.ndarray], batch_size: int = 32) -> np.ndarray:
    """Backbone features (n, dim) float32 of crops, batched; (0, dim) when there are none."""
    if len(crops) == 0:
        return np.zeros((0, backbone.dim), dtype=np.float32)
    return backbone.extract(list(crops), batch_size=batch_size)


def detections_to_features(
    rgb: np.ndarray, detections: Sequence[Detection], backbone: Any, padding: float = DEFAULT_PADDING,
    batch_size: int = 32,
) -> tuple[np.ndarray, list[Detection]]:
    """Features of the crops of ``detections`` in ``rgb`` and the detections they belong to."""
    if not detections:
        return np.zeros((0, backbone.dim), dtype=np.float32), []
    crops, kept = extract_crops(rgb, [d.box for d in detections], padding)
    return crop_features(backbone, crops, batch_size), [detections[i] for i in kept]


@dataclass(frozen=True)
class ApproachConfig:
    """Where camera-mode example views are taken along the robot's approach to an item."""

    distances: tuple[float, ...] = (2.0, 1.6, 1.3, 1.0, 0.8)
    """Distances (m, base centre to item) of the views, far to near."""
    lateral_jitter: float = 0.15
    """Std (m) of a sideways offset of each view position, so views differ in angle."""
    min_pixels: int = 50
    """An item needs this many visible pixels in a view to give a crop."""
    padding: float = DEFAULT_PADDING
    width: int = 320
    height: int = 240

    def validate(self) -> ApproachConfig:
        if not self.distances or any(not (d > 0 and math.isfinite(d)) for d in self.distances):
            raise FiascoError(f"approach distances must be positive, got {self.distances}")
        if self.lateral_jitter < 0 or self.min_pixels < 1:
            raise FiascoError("approach lateral_jitter must be >= 0 and min_pixels >= 1")
        return self
