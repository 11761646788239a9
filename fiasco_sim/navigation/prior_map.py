"""A prior map of furniture footprints, seen as a virtual range scan from the odometry pose.

The robot's range sensors sit at one height (0.30 m in ``models/robot``) and see only the
legs of a table whose top and cloth overhang higher up, where the robot's torso and arms
are. A building map of the furniture footprints (what a real robot would be given) fills
that gap: each beam also reads the distance to the nearest footprint along it, computed from
the *odometry* pose, and the navigator uses the minimum of the real and the virtual reading.
With drift the virtual scan is placed wrongly, as a map would be on a real robot.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.kernels import merge_scans_kernel, virtual_scan_kernel
from fiasco_sim.navigation.occupancy import OccupancyGrid


@runtime_checkable
class Footprint(Protocol):
    """A box object: centre and half sizes, (x, y) or (x, y, z) (e.g. ``world.layouts.Box``)."""

    @property
    def center(self) -> Sequence[float]: ...

    @property
    def half(self) -> Sequence[float]: ...


@runtime_checkable
class _Yawed(Protocol):
    """A footprint turned by ``yaw`` (rad; a footprint without one is axis-aligned)."""

    @property
    def yaw(self) -> float: ...


def _box_tuple(
    box: Footprint | Sequence[float], robot_height: float
) -> tuple[float, float, float, float, float] | None:
    """(cx, cy, half_x, half_y, yaw) from a tuple or an object with center/half/yaw.

    A 3-D box (center and half with z) entirely above ``robot_height`` (a door lintel) is
    no obstacle: None.
    """
    if isinstance(box, Footprint):
        if (
            len(box.center) >= 3
            and len(box.half) >= 3
            and float(box.center[2]) - float(box.half[2]) >= robot_height
        ):
            return None
        return (
            float(box.center[0]),
            float(box.center[1]),
            float(box.half[0]),
            float(box.half[1]),
            float(box.yaw) if isinstance(box, _Yawed) else 0.0,
        )
    b = [float(v) for v in box]
    if len(b) == 4:
        b.append(0.0)
    if len(b) != 5:
        raise FiascoError(f"a footprint is (cx, cy, half_x, half_y[, yaw]), got {len(b)} values")
    cx, cy, half_x, half_y, yaw = b
    return cx, cy, half_x, half_y, yaw


class PriorMap:
    """Rectangular footprints (n, 5) = (cx, cy, half_x, half_y, yaw) in the world frame."""

    def __init__(
        self,
        boxes: Iterable[Footprint | Sequence[float]],
        bounds: Sequence[float] | None = None,
        robot_height: float = 1.3,
    ) -> None:
        """``bounds`` = (xmin, ymin, xmax, ymax) of the mapped area: inside it, space not
        covered by a footprint is known free (planners may use it before seeing it). Boxes
        may be objects with ``center``/``half``/``yaw`` (e.g. ``world.layouts.Box``) or
        tuples; 3-D boxes whose bottom is above ``robot_height`` are left out."""
        rows = [r for r in (_box_tuple(b, robot_height) for b in boxes) if r is not None]
        self.boxes = np.array(rows, dtype=np.float64).reshape(-1, 5)
        if not np.isfinite(self.boxes).all() or (self.boxes[:, 2:4] < 0).any():
            raise FiascoError("prior map footprints must be finite with non-negative half sizes")
        self.bounds = None if bounds is None else tuple(float(v) for v in bounds)
        if self.bounds is not None and not (
            len(self.bounds) == 4
            and self.bounds[2] > self.bounds[0]
            and self.bounds[3] > self.bounds[1]
        ):
            raise FiascoError(f"prior map bounds must be (xmin, ymin, xmax, ymax), got {bounds!r}")
        self._grids: dict[tuple[float, float], OccupancyGrid] = {}
        self._cos = np.cos(self.boxes[:, 4])
        self._sin = np.sin(self.boxes[:, 4])
        self._radius = np.hypot(self.boxes[:, 2], self.boxes[:, 3])

    def __len__(self) -> int:
        return self.boxes.shape[0]

    def grid(self, cell_size: float, robot_radius: float) -> OccupancyGrid:
        """The mapped area as a known :class:`OccupancyGrid` (cached per cell size and radius);
        callers get a copy they may integrate scans into."""
        if self.bounds is None:
            raise FiascoError("this prior map has no bounds, so it cannot be turned into a grid")
        key = (float(cell_size), float(robot_radius))
        if key not in self._grids:
            margin = 2.0 * cell_size
            xmin, ymin, xmax, ymax = self.bounds
            grid = OccupancyGrid.from_boxes(
                self.boxes,
                (xmin - margin, ymin - margin, xmax + margin, ymax + margin),
                cell_size,
                robot_radius,
            )
            grid.blocked  # noqa: B018  (computed once here; the copies share it and add their scans' cells)
            self._grids[key] = grid
        return self._grids[key].copy()

    def virtual_scan(self, pose: Vector, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each robot-frame beam from ``pose`` to the nearest footprint.

        A beam that starts inside a footprint reads 0; no hit reads ``max_range``.
        """
        angles = np.ascontiguousarray(angles, dtype=np.float64).ravel()
        if len(self) == 0 or angles.size == 0:
            return np.full(angles.shape, float(max_range))
        x, y, yaw = (float(v) for v in pose[:3])
        return virtual_scan_kernel(
            x, y, yaw, angles, self.boxes, self._cos, self._sin, self._radius, float(max_range)
        )


def merge_scans(real: np.ndarray, virtual: np.ndarray) -> np.ndarray:
    """Per-beam minimum of a real and a virtual scan (invalid real readings defer to virtual)."""
    r = np.asarray(real, dtype=np.float64)
    v = np.asarray(virtual, dtype=np.float64)
    if r.shape != v.shape:
        r, v = np.broadcast_arrays(r, v)
    flat_r, flat_v = np.ascontiguousarray(r).reshape(-1), np.ascontiguousarray(v).reshape(-1)
    return merge_scans_kernel(flat_r, flat_v).reshape(r.shape)
