"""Where a detection is in the world: its box and the depth image, back-projected through the
camera.

Plain numpy (no MuJoCo): the caller passes the camera's world position and orientation (MuJoCo's
``cam_xpos`` / ``cam_xmat``, the columns of ``rotation`` being the camera's x, y, z axes in the
world), its vertical field of view and the depth image (z-depth in metres, row 0 at the top, as
``RobotSim.render_head(kind="depth")`` gives it). The camera looks along its -z axis, x to the
right of the image, y up. A detection's point is the box centre's ray at the depth of the item's
front surface: a low quantile of the depth values in the central part of the box, so the
padding around a small item (the shelf, the wall behind it) does not pull the point backwards.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.detection import as_boxes

#: share of the box (per side, from its centre) whose depths describe the item
CENTRAL_FRACTION = 0.5
#: quantile of those depths taken as the item's front surface
DEPTH_QUANTILE = 0.25


def focal_length(height: int, fovy_degrees: float) -> float:
    """Focal length in pixels of a camera with vertical field of view ``fovy_degrees``."""
    if not 0.0 < fovy_degrees < 180.0:
        raise FiascoError(f"fovy must be in (0, 180) degrees, got {fovy_degrees}")
    return (height / 2.0) / math.tan(math.radians(fovy_degrees) / 2.0)


def box_depths(
    boxes: ArrayLike,
    depth: np.ndarray,
    max_depth: float,
    central: float = CENTRAL_FRACTION,
    quantile: float = DEPTH_QUANTILE,
) -> np.ndarray:
    """Per box: the ``quantile`` of the valid depths (0 < d <= ``max_depth``) in its central
    part; NaN where none is valid."""
    b = as_boxes(boxes)
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise FiascoError(f"depth must be an (H, W) image, got shape {depth.shape}")
    h, w = depth.shape
    out = np.full(len(b), np.nan)
    for k, (x0, y0, x1, y1) in enumerate(b):
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        hw, hh = max((x1 - x0) * central / 2, 0.5), max((y1 - y0) * central / 2, 0.5)
        u0, u1 = max(0, int(math.floor(cx - hw))), min(w, int(math.ceil(cx + hw)))
        v0, v1 = max(0, int(math.floor(cy - hh))), min(h, int(math.ceil(cy + hh)))
        if u1 <= u0 or v1 <= v0:
            continue
        patch = depth[v0:v1, u0:u1].reshape(-1)
        patch = patch[(patch > 0) & (patch <= max_depth) & np.isfinite(patch)]
        if patch.size:
            out[k] = float(np.quantile(patch, quantile))
    return out


def back_project(
    boxes: ArrayLike,
    depth: np.ndarray,
    fovy_degrees: float,
    position: ArrayLike,
    rotation: ArrayLike,
    max_depth: float = 30.0,
) -> tuple[np.ndarray, np.ndarray]:
    """World points (n, 3) of the box centres at their item depth, and a validity mask (n,)
    (False where the box has no valid depth; its point is NaN)."""
    b = as_boxes(boxes)
    depth = np.asarray(depth)
    h, w = depth.shape[:2]
    f = focal_length(h, fovy_degrees)
    z = box_depths(b, depth, max_depth)
    pos = np.asarray(position, dtype=np.float64).reshape(3)
    rot = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    if len(b) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    u = (b[:, 0] + b[:, 2]) / 2 - w / 2
    v = (b[:, 1] + b[:, 3]) / 2 - h / 2
    local = np.stack([u / f * z, -v / f * z, -z], axis=1)
    points = pos + local @ rot.T
    return points, np.isfinite(z)
