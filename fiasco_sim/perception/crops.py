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
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.detection import as_boxes, check_rgb

if TYPE_CHECKING:
    from fiasco_sim.perception.backbones import Backbone
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import Scene

DEFAULT_PADDING = 0.15
MIN_CROP_SIDE = 8


def square_boxes(
    boxes: ArrayLike, frame_shape: Sequence[int], padding: float = DEFAULT_PADDING
) -> np.ndarray:
    """Integer (n, 4) square crop windows around ``boxes``, padded, inside an HxW frame."""
    if not (math.isfinite(padding) and 0.0 <= padding <= 2.0):
        raise FiascoError(
            f"crop padding must be between 0 and 2 (fraction of the box side), got {padding}"
        )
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
    rgb: np.ndarray,
    boxes: ArrayLike,
    padding: float = DEFAULT_PADDING,
    min_side: int = MIN_CROP_SIDE,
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


def crop_features(
    backbone: Backbone, crops: Sequence[np.ndarray], batch_size: int = 32
) -> np.ndarray:
    """Backbone features (n, dim) float32 of crops, batched; (0, dim) when there are none."""
    if len(crops) == 0:
        return np.zeros((0, backbone.dim), dtype=np.float32)
    return backbone.extract(list(crops), batch_size=batch_size)


@dataclass(frozen=True)
class ApproachConfig:
    """Where camera-mode example views are taken along the robot's approach to an item."""

    distances: tuple[float, ...] = (2.0, 1.6, 1.3, 1.0, 0.8)
    """Distances (m, base centre to item) of the views, far to near."""
    lateral_jitter: float = 0.15
    """Std (m) of a sideways offset of each view position, so views differ in angle."""
    min_pixels: int = 200
    """An item needs this many visible pixels in a view to give a crop."""
    padding: float = DEFAULT_PADDING
    width: int = 640
    """Render size of the views the crops are cut from. The grocery items are small (a fruit
    at 1 m covers ~20x20 pixels at 320x240), so the head camera's crops come from a 640x480
    render of the same camera (the detector itself works on 320x240)."""
    height: int = 480

    def validate(self) -> ApproachConfig:
        if not self.distances or any(not (d > 0 and math.isfinite(d)) for d in self.distances):
            raise FiascoError(f"approach distances must be positive, got {self.distances}")
        if self.lateral_jitter < 0 or self.min_pixels < 1:
            raise FiascoError("approach lateral_jitter must be >= 0 and min_pixels >= 1")
        return self


@dataclass
class ItemViews:
    """Crops of items seen by the head camera, with where they were seen from."""

    crops: list[np.ndarray]
    item_ids: np.ndarray  # (n,) int64
    labels: np.ndarray  # (n,) int64 fine class ids
    poses: np.ndarray  # (n, 5): robot x, y, yaw, head pan, tilt
    pixels: np.ndarray  # (n,) visible pixels of the item in its frame

    def __len__(self) -> int:
        return len(self.crops)

    @staticmethod
    def empty() -> ItemViews:
        return ItemViews(
            [],
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
            np.zeros((0, 5)),
            np.zeros(0, np.int64),
        )

    @staticmethod
    def concat(parts: Sequence[ItemViews]) -> ItemViews:
        parts = [p for p in parts if len(p)]
        if not parts:
            return ItemViews.empty()
        return ItemViews(
            [c for p in parts for c in p.crops],
            np.concatenate([p.item_ids for p in parts]),
            np.concatenate([p.labels for p in parts]),
            np.concatenate([p.poses for p in parts]),
            np.concatenate([p.pixels for p in parts]),
        )


def item_world_aabb(sim: RobotSim, item_id: int) -> tuple[np.ndarray, np.ndarray]:
    """World-frame axis-aligned box ``(lo, hi)`` around the item's geoms (from their local AABBs).

    Works from geoms, not the item's body: the sim may fuse static bodies into the world.
    """
    los, his = [], []
    for g in sim.item(item_id).geom_ids:
        rot = sim.data.geom_xmat[g].reshape(3, 3)
        centre = sim.data.geom_xpos[g] + rot @ sim.model.geom_aabb[g][:3]
        half = np.abs(rot) @ sim.model.geom_aabb[g][3:]
        los.append(centre - half)
        his.append(centre + half)
    return np.min(los, axis=0), np.max(his, axis=0)


def item_target(sim: RobotSim, item_id: int) -> np.ndarray:
    """The world point to look at for an item: the centre of its world bounding box."""
    lo, hi = item_world_aabb(sim, item_id)
    return (lo + hi) / 2


def view_item(
    sim: RobotSim,
    item_id: int,
    pose: Vector,
    *,
    width: int = 320,
    height: int = 240,
    padding: float = DEFAULT_PADDING,
    min_pixels: int = 50,
    pan_offset: float = 0.0,
    tilt_offset: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """Put the robot at ``pose``, aim the head at the item, render; ``(crop, pose5, pixels)``
    or None.

    The crop is the padded square around the item's box from the segmentation render (the
    oracle box). None when fewer than ``min_pixels`` of the item are visible.
    """
    from fiasco_sim.perception.detector_training import aim_head
    from fiasco_sim.perception.oracle_detector import item_boxes

    sim.set_pose(*pose)
    aim_head(sim, item_target(sim, item_id), pan_offset, tilt_offset)
    seg = sim.item_mask(sim.render_head(width, height, "segmentation"))
    found = item_boxes(np.where(seg == item_id, seg, -1), min_pixels)
    if len(found.ids) == 0:
        return None
    rgb = sim.render_head(width, height, "rgb")
    crops, kept = extract_crops(rgb, found.boxes, padding)
    if not crops:
        return None
    return (
        crops[0],
        np.concatenate([np.asarray(sim.true_pose(), float), np.asarray(sim.head(), float)]),
        int(found.pixels[0]),
    )


def approach_crops(
    sim: RobotSim,
    item_id: int,
    config: ApproachConfig | None = None,
    *,
    seed: int = 0,
    start: Vector | None = None,
    scene: Scene | None = None,
) -> ItemViews:
    """Crops of one item seen from positions along the robot's approach to it (camera mode).

    The approach runs on the straight line from ``start`` (default: the robot's current
    pose) to the item; views are taken at ``config.distances`` from the item, each shifted
    sideways by a seeded random offset, turned toward the item with the head aimed at it. With
    ``scene`` given, positions inside walls or furniture are skipped. The robot is left at the
    last view pose.
    """
    from fiasco_sim.perception.detector_training import pose_is_free

    config = (config or ApproachConfig()).validate()
    item = sim.item(item_id)
    target = item_target(sim, item_id)
    x, y, _ = (float(v) for v in (start if start is not None else sim.true_pose()))
    direction = np.array([target[0] - x, target[1] - y])
    norm = float(np.linalg.norm(direction))
    if norm < 1e-6:
        raise FiascoError(f"the approach to item {item_id} starts on top of it")
    direction /= norm
    normal = np.array([-direction[1], direction[0]])
    rng = np.random.default_rng([int(seed), int(item_id)])
    views = []
    for d in config.distances:
        xy = target[:2] - d * direction + rng.normal(0.0, config.lateral_jitter) * normal
        if scene is not None and not pose_is_free(scene, xy):
            continue
        yaw = math.atan2(target[1] - xy[1], target[0] - xy[0])
        got = view_item(
            sim,
            item_id,
            (xy[0], xy[1], yaw),
            width=config.width,
            height=config.height,
            padding=config.padding,
            min_pixels=config.min_pixels,
        )
        if got is not None:
            views.append(got)
    if not views:
        return ItemViews.empty()
    crops, poses, pixels = zip(*views, strict=True)
    n = len(crops)
    return ItemViews(
        list(crops),
        np.full(n, item.id, np.int64),
        np.full(n, item.class_id, np.int64),
        np.stack(poses),
        np.asarray(pixels, np.int64),
    )
