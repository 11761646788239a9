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

from fiasco_sim.world.sight_kernel import visible_kernel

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
        self._c = np.ascontiguousarray(b[:, :2])
        self._h = np.ascontiguousarray(b[:, 2:4])
        self._cos, self._sin = np.cos(b[:, 4]), np.sin(b[:, 4])

    def __len__(self) -> int:
        return self._c.shape[0]

    def visible(self, origin: np.ndarray, points: np.ndarray) -> np.ndarray:
        """True for each point (n, 2) whose straight line from ``origin`` crosses no wall."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if len(self) == 0 or pts.shape[0] == 0:
            return np.ones(pts.shape[0], dtype=bool)
        o = np.asarray(origin, dtype=np.float64)[:2]
        return visible_kernel(
            float(o[0]),
            float(o[1]),
            np.ascontiguousarray(pts),
            self._c,
            self._h,
            self._cos,
            self._sin,
        )
