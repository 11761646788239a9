"""The line of sight's compiled loop (numba, ``@njit(cache=True)``; issue 23 decision 2).

:meth:`~fiasco_sim.world.sight.WallOcclusion.visible` ran once per control step as a dozen
numpy calls over a (points, walls) table; this loop does the same segment-vs-rotated-box slab
test per point and wall in the same arithmetic, skipping walls whose bounding circle is clear of the
segment's bounding box and stopping at the first wall that blocks.
``tests/test_navigation_kernels.py`` compares it with that numpy version on random inputs
(exactly: the result is a mask).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fiasco_sim.slab import slab_interval

#: Margin (m) of the bounding-box pre-test: far above any rounding in the slab test, so a
#: wall it skips is one the slab test would find clear too.
BOX_MARGIN = 1e-6


@njit(cache=True)
def visible_kernel(
    x: float,
    y: float,
    points: np.ndarray,
    centers: np.ndarray,
    halves: np.ndarray,
    cos_w: np.ndarray,
    sin_w: np.ndarray,
) -> np.ndarray:
    """True for each point (n, 2) whose segment from (x, y) crosses none of the boxes (centres
    (m, 2), half sizes (m, 2), yaw cosines and sines (m,)); the segment ``t ∈ [0, 1]``
    overlapping a box's slabs blocks it."""
    n = points.shape[0]
    m = centers.shape[0]
    ox = np.empty(m)
    oy = np.empty(m)
    reach = np.empty(m)  # bounding-circle radius + margin
    for w in range(m):
        ox[w] = (x - centers[w, 0]) * cos_w[w] + (y - centers[w, 1]) * sin_w[w]
        oy[w] = -(x - centers[w, 0]) * sin_w[w] + (y - centers[w, 1]) * cos_w[w]
        reach[w] = math.hypot(halves[w, 0], halves[w, 1]) + BOX_MARGIN
    out = np.ones(n, dtype=np.bool_)
    for i in range(n):
        ddx = points[i, 0] - x
        ddy = points[i, 1] - y
        lo_x = min(x, points[i, 0])
        hi_x = max(x, points[i, 0])
        lo_y = min(y, points[i, 1])
        hi_y = max(y, points[i, 1])
        for w in range(m):
            # a wall whose bounding circle is clear of the segment's bounding box cannot block
            cx = centers[w, 0]
            cy = centers[w, 1]
            r = reach[w]
            if cx < lo_x - r or cx > hi_x + r or cy < lo_y - r or cy > hi_y + r:
                continue
            dx = ddx * cos_w[w] + ddy * sin_w[w]
            dy = -ddx * sin_w[w] + ddy * cos_w[w]
            tmin, tmax = slab_interval(ox[w], oy[w], dx, dy, halves[w, 0], halves[w, 1])
            if tmax >= max(tmin, 0.0) and tmin <= 1.0:
                out[i] = False
                break
    return out
