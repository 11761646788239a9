"""A* on an 8-connected grid: binary heap, admissible octile heuristic, no corner cutting.

Orthogonal steps cost 1, diagonal steps √2 (times the cell size for world units). A diagonal
step is allowed only when both orthogonal neighbours it passes between are free, so a path
never squeezes between two obstacle cells that touch at a corner. The octile distance is the
exact cost on an empty grid, hence admissible and consistent: the first time the goal is
popped its cost is optimal. When no path exists the search exhausts and returns None.

Speed: the grid is flattened with a one-cell blocked border (no bounds checks), the heuristic
is precomputed for every cell with numpy, and the inner loop works on Python lists.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fiasco_sim.errors import FiascoError

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class GridPath:
    """A found path: cells (n, 2) from start to goal and its cost in cell units."""

    cells: np.ndarray
    cost: float
    expanded: int


def octile(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Octile distance for |dx|, |dy| (cell units): the 8-connected cost on an empty grid."""
    dx = np.abs(dx)
    dy = np.abs(dy)
    return np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)


def astar(blocked: np.ndarray, start: Sequence[int], goal: Sequence[int]) -> GridPath | None:
    """Shortest 8-connected path on ``blocked`` (bool, [ix, iy]) from ``start`` to ``goal``.

    Returns None when start or goal is blocked/outside the grid or when no path exists.
    """
    grid = np.asarray(blocked)
    if grid.ndim != 2 or grid.size == 0:
        raise FiascoError(f"A* needs a non-empty 2-D grid, got shape {grid.shape}")
    nx, ny = grid.shape
    sx, sy = (int(v) for v in start)
    gx, gy = (int(v) for v in goal)
    for x, y in ((sx, sy), (gx, gy)):
        if not (0 <= x < nx and 0 <= y < ny):
            return None
        if grid[x, y]:
            return None
    if (sx, sy) == (gx, gy):
        return GridPath(np.array([[sx, sy]], dtype=np.int64), 0.0, 0)

    # padded, flattened: index = (x+1)*W + (y+1)
    W = ny + 2
    padded = np.ones((nx + 2, W), dtype=bool)
    padded[1:-1, 1:-1] = grid.astype(bool)
    wall = padded.ravel().tolist()
    px, py = np.meshgrid(np.arange(nx + 2) - 1, np.arange(W) - 1, indexing="ij")
    h = octile(px - gx, py - gy).ravel().tolist()

    s = (sx + 1) * W + (sy + 1)
    g_idx = (gx + 1) * W + (gy + 1)
    size = len(wall)
    inf = math.inf
    gcost = [inf] * size
    parent = [-1] * size
    closed = bytearray(size)
    gcost[s] = 0.0
    heap: list[tuple[float, float, int]] = [(h[s], h[s], s)]
    push, pop = heapq.heappush, heapq.heappop
    N, S, E, Wn = W, -W, 1, -1  # +x, -x, +y, -y offsets
    orth = (N, S, E, Wn)
    diag = ((N + E, N, E), (N + Wn, N, Wn), (S + E, S, E), (S + Wn, S, Wn))
    expanded = 0
    while heap:
        _, _, u = pop(heap)
        if closed[u]:
            continue
        if u == g_idx:
            break
        closed[u] = 1
        expanded += 1
        gu = gcost[u]
        for off in orth:
            v = u + off
            if wall[v] or closed[v]:
                continue
            nv = gu + 1.0
            if nv < gcost[v]:
                gcost[v] = nv
                parent[v] = u
                hv = h[v]
                push(heap, (nv + hv, hv, v))
        nd = gu + SQRT2
        for off, a, b in diag:
            v = u + off
            if wall[v] or closed[v] or wall[u + a] or wall[u + b]:
                continue
            if nd < gcost[v]:
                gcost[v] = nd
                parent[v] = u
                hv = h[v]
                push(heap, (nd + hv, hv, v))
    else:
        return None
    if gcost[g_idx] == inf:
        return None
    chain = [g_idx]
    while chain[-1] != s:
        chain.append(parent[chain[-1]])
    idx = np.asarray(chain[::-1], dtype=np.int64)
    cells = np.stack([idx // W - 1, idx % W - 1], axis=-1)
    return GridPath(cells, float(gcost[g_idx]), expanded)


def path_cost(cells: np.ndarray) -> float:
    """Cost (cell units) of a cell path: 1 per orthogonal step, √2 per diagonal step."""
    c = np.asarray(cells)
    if c.shape[0] < 2:
        return 0.0
    steps = np.abs(np.diff(c, axis=0))
    if np.any(steps.max(axis=1) != 1):
        raise FiascoError("cell path has a step that is not to an 8-neighbour")
    return float(np.sum(np.where(steps.sum(axis=1) == 2, SQRT2, 1.0)))


def shortcut_path(points: np.ndarray, segment_free: Callable[[np.ndarray, np.ndarray], bool]) -> np.ndarray:
    """Drop waypoints while the straight segment from the last kept point stays free.

    Greedy forward extension (about one segment check per waypoint); the result is a
    polyline whose every segment passed ``segment_free``.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n <= 2:
        return pts
    out = [pts[0]]
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n and segment_free(pts[i], pts[j + 1]):
            j += 1
        out.append(pts[j])
        i = j
    return np.asarray(out)


def plan_astar(grid, start: Sequence[float], goal: Sequence[float], shortcut: bool = True) -> np.ndarray | None:
    """World-coordinate A* path on an :class:`~fiasco_sim.navigation.occupancy.OccupancyGrid`.

    The path runs start → cell centres → goal; with ``shortcut`` the waypoints are thinned by
    straight segments that pass the grid's dense check. None when no path exists.
    """
    cells = grid.world_to_cell(np.array([start[:2], goal[:2]], dtype=np.float64))
    found = astar(grid.blocked, cells[0], cells[1])
    if found is None:
        return None
    pts = grid.cell_to_world(found.cells)
    pts[0] = np.asarray(start[:2], dtype=np.float64)
    pts[-1] = np.asarray(goal[:2], dtype=np.float64)
    if shortcut:
        pts = shortcut_path(pts, grid.segment_free)
    return pts
