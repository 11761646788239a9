"""Line of sight past walls: which points a robot at a given position can see.

The interval protocol's observation radius (``navigation.d_far``) alone would let the robot
"observe" containers on the far side of a wall — the field then pulls it into the wall, where
it sits until the local-minimum escape fires. A real robot sees a container only through
open space: here, the straight line from the robot to the container must not cross a wall
footprint that reaches up to the camera (door lintels above it do not block). Shelves and
tables do not block: items stand on and between them at the camera's height.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from fiasco_sim.world.layouts import Box

#: Height (m) up to which a wall must reach to block the view: the head camera's (~1.2 m).
EYE_HEIGHT = 1.2


class WallOcclusion:
    """Vectorised segment-vs-rotated-box test against the walls' footprints."""

    def __init__(self, walls: Iterable[Box], eye_height: float = EYE_HEIGHT) -> None:
        rows = []
        for w in walls:
            cz, hz = float(w.center[2]), float(w.half[2])
            if cz - hz >= eye_height:
                continue  # a lintel above the camera
            rows.append(
                (
                    float(w.center[0]),
                    float(w.center[1]),
                    float(w.half[0]),
                    float(w.half[1]),
                    float(w.yaw),
                )
            )
        b = np.array(rows, dtype=np.float64).reshape(-1, 5)
        self._c = b[:, :2]
        self._h = b[:, 2:4]
        self._cos, self._sin = np.cos(b[:, 4]), np.sin(b[:, 4])

    def __len__(self) -> int:
        return self._c.shape[0]

    def visible(self, origin: np.ndarray, points: np.ndarray) -> np.ndarray:
        """True for each point (n, 2) whose straight line from ``origin`` crosses no wall."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if len(self) == 0 or pts.shape[0] == 0:
            return np.ones(pts.shape[0], dtype=bool)
        o = np.asarray(origin, dtype=np.float64)[:2]
        # origin and direction in each wall's frame: (points, walls)
        ox = (o[0] - self._c[:, 0]) * self._cos + (o[1] - self._c[:, 1]) * self._sin
        oy = -(o[0] - self._c[:, 0]) * self._sin + (o[1] - self._c[:, 1]) * self._cos
        d = pts - o
        dx = d[:, :1] * self._cos + d[:, 1:] * self._sin
        dy = -d[:, :1] * self._sin + d[:, 1:] * self._cos
        tiny = 1e-12
        dx = np.where(np.abs(dx) < tiny, tiny, dx)
        dy = np.where(np.abs(dy) < tiny, tiny, dy)
        hx, hy = self._h[:, 0], self._h[:, 1]
        t1x, t2x = (-hx - ox) / dx, (hx - ox) / dx
        t1y, t2y = (-hy - oy) / dy, (hy - oy) / dy
        tmin = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
        tmax = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
        # the segment (t in [0, 1]) overlaps the box
        blocked = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 1.0)
        return ~blocked.any(axis=1)
