"""The oracle detector: exact boxes from the segmentation render (ablations, auto-labelling).

Input is an *item-id map*: (H, W) integers, the id of the item drawn at each pixel and -1
elsewhere (``RobotSim`` decodes MuJoCo's geom segmentation into it). Each item with at least
``min_pixels`` visible pixels gives one box — the bounding box of its visible pixels — with
score 1 and its item id.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.detection import Detection, as_box

DEFAULT_MIN_PIXELS = 50


@dataclass(frozen=True)
class ItemBoxes:
    """Visible items of one frame: ids (n,), boxes (n, 4) x0y0x1y1 (x1/y1 exclusive), pixel
    counts (n,)."""

    ids: np.ndarray
    boxes: np.ndarray
    pixels: np.ndarray


def check_item_map(seg: object) -> np.ndarray:
    """``seg`` as an integer (H, W) item-id map, or a one-line error."""
    arr = np.asarray(seg)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.integer):
        raise FiascoError(
            "expected an item-id map of shape (H, W) with integer ids (-1 = no item), "
            f"got {arr.shape} {arr.dtype}"
        )
    return arr


def item_boxes(seg: np.ndarray, min_pixels: int = 1) -> ItemBoxes:
    """Bounding boxes of the visible pixels of every item in an item-id map, ids ascending."""
    seg = check_item_map(seg)
    h, w = seg.shape
    flat = seg.reshape(-1)
    mask = flat >= 0
    if not mask.any():
        return ItemBoxes(np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0, np.int64))
    idx = np.nonzero(mask)[0]
    ids_per_px = flat[idx]
    ys, xs = idx // w, idx % w
    ids, inverse, counts = np.unique(ids_per_px, return_inverse=True, return_counts=True)
    n = len(ids)
    x0 = np.full(n, w, dtype=np.int64)
    y0 = np.full(n, h, dtype=np.int64)
    x1 = np.full(n, -1, dtype=np.int64)
    y1 = np.full(n, -1, dtype=np.int64)
    np.minimum.at(x0, inverse, xs)
    np.minimum.at(y0, inverse, ys)
    np.maximum.at(x1, inverse, xs)
    np.maximum.at(y1, inverse, ys)
    keep = counts >= min_pixels
    boxes = np.stack([x0, y0, x1 + 1, y1 + 1], axis=1).astype(np.float64)
    return ItemBoxes(ids[keep].astype(np.int64), boxes[keep], counts[keep].astype(np.int64))


class OracleDetector:
    """Detections straight from the item-id map: one per item with ≥ ``min_pixels`` visible
    pixels."""

    name = "oracle"

    def __init__(self, min_pixels: int = DEFAULT_MIN_PIXELS) -> None:
        if int(min_pixels) < 1:
            raise FiascoError(f"oracle min_pixels must be >= 1, got {min_pixels}")
        self.min_pixels = int(min_pixels)

    def detect(self, rgb: np.ndarray | None, seg: np.ndarray | None = None) -> list[Detection]:
        """Boxes of the items in ``seg``; ``rgb`` is unused (accepted for the common interface)."""
        if seg is None:
            raise FiascoError("the oracle detector needs the segmentation render (seg=item-id map)")
        seg = check_item_map(seg)
        if rgb is not None and np.shape(rgb)[:2] != seg.shape:
            raise FiascoError(
                f"rgb frame {np.shape(rgb)[:2]} and segmentation {seg.shape} differ in size"
            )
        found = item_boxes(seg, self.min_pixels)
        return [
            Detection(as_box(box), 1.0, int(i))
            for i, box in zip(found.ids, found.boxes, strict=True)
        ]
