"""A* on an 8-connected grid without corner cutting, exact, searched by python-tcod (C).

Orthogonal steps cost 1, diagonal steps √2 (times the cell size for world units). A diagonal
step is allowed only when both orthogonal neighbours it passes between are free, so a path
never squeezes between two obstacle cells that touch at a corner. When no path exists the
result is None.

The search is ``tcod.path`` (libtcod's C pathfinder): a :class:`tcod.path.CustomGraph` with
orthogonal edges, one diagonal edge rule per direction whose ``condition`` mask marks the cells
from which that diagonal does not cut a corner, and the octile heuristic (A*). tcod works in
32-bit integers, so the step costs are scaled to K and R with R/K a convergent of √2 (99/70,
8119/5741, ...). That search returns a path optimal for the integer costs; it is optimal for
the true costs 1 and √2 too unless some other path differs from it by n diagonals and m
orthogonal steps with 0 < m + n√2 ≤ |R - K√2|·|n|/K. Every such pair has |n| ≤ cost/√2, so
after the search :func:`_certified` checks all n in that range (√2 is badly approximable:
this holds for paths of up to about K diagonal steps). The scale is the largest convergent
for which no distance can pass 2³¹ (from the size of the start's 4-connected component before
the search; from the first path's cost for a second, finer search when the first is not
certified). Start and goal in different components (a scipy label) return None unsearched.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    import tcod.path

    from fiasco_sim.navigation.occupancy import OccupancyGrid

SQRT2 = math.sqrt(2.0)
_INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class GridPath:
    """A found path: cells (n, 2) from start to goal, its cost in cell units, and ``expanded``:
    the cells the search reached (tcod reports no expansion count; this is an upper bound)."""

    cells: np.ndarray
    cost: float
    expanded: int


def octile(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Octile distance for |dx|, |dy| (cell units): the 8-connected cost on an empty grid."""
    dx = np.abs(dx)
    dy = np.abs(dy)
    return np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)


@lru_cache(maxsize=1)
def _sqrt2_convergents() -> tuple[tuple[int, int], ...]:
    """(K, R) with R/K the continued-fraction convergents of √2: (2, 3), (5, 7), (12, 17), ..."""
    out, k, r = [], 2, 3
    while r <= _INT32_MAX:
        out.append((k, r))
        k, r = k + r, r + 2 * k
    return tuple(out)


def _scale_for(max_steps: float) -> tuple[int, int] | None:
    """The finest (K, R) such that ``max_steps`` diagonal steps (R each) fit in int32."""
    fit = [kr for kr in _sqrt2_convergents() if kr[1] * max_steps <= _INT32_MAX]
    return fit[-1] if fit else None


def _certified(k: int, r: int, cost: float) -> bool:
    """True when a path optimal for integer step costs (K, R) of true cost ``cost`` is also
    optimal for (1, √2): no n ≤ cost/√2 has dist(n√2, ℤ)·K ≤ |R - K√2|·n (module docstring)."""
    n_max = int(cost / SQRT2) + 1
    n = np.arange(1, n_max + 1, dtype=np.float64)
    frac = n * SQRT2
    gap = np.abs(frac - np.rint(frac))
    delta = abs(r * r - 2 * k * k) / (r + k * SQRT2)  # |R - K√2| without cancellation
    return bool(np.all(k * gap > delta * n * (1.0 + 1e-6) + 1e-9))


def _graph(free: np.ndarray, k: int, r: int) -> tcod.path.CustomGraph:
    """tcod graph: orthogonal steps cost K into free cells, diagonals R where no corner is cut."""
    import tcod.path

    nx, ny = free.shape
    cost = free.astype(np.int8)
    graph = tcod.path.CustomGraph((nx, ny))
    for step in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        graph.add_edge(step, k, cost=cost)
    for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        # condition at the source cell (x, y): (x+dx, y) and (x, y+dy) are both free
        ok = np.zeros((nx, ny), dtype=np.int8)
        xs = slice(max(0, -dx), nx - max(0, dx))  # x with x+dx inside
        ys = slice(max(0, -dy), ny - max(0, dy))
        ok[xs, ys] = free[xs.start + dx : xs.stop + dx, ys] & free[xs, ys.start + dy : ys.stop + dy]
        graph.add_edge((dx, dy), r, cost=cost, condition=ok)
    graph.set_heuristic(cardinal=k, diagonal=r)
    return graph


def _search(
    free: np.ndarray, start: tuple[int, int], goal: tuple[int, int], k: int, r: int
) -> tuple[np.ndarray, int, int, int] | None:
    """One tcod A*: (cells, orthogonal steps, diagonal steps, reached cells), or None."""
    import tcod.path

    pf = tcod.path.Pathfinder(_graph(free, k, r))
    pf.add_root(start)
    cells = np.asarray(pf.path_to(goal), dtype=np.int64)
    dist = pf.distance
    if dist[goal] == np.iinfo(dist.dtype).max:
        return None
    diagonal = int(np.count_nonzero(np.all(np.diff(cells, axis=0) != 0, axis=1)))
    orthogonal = cells.shape[0] - 1 - diagonal
    if k * orthogonal + r * diagonal != int(dist[goal]):
        raise FiascoError("tcod A* returned a path whose cost is not its distance")
    reached = int(np.count_nonzero(dist != np.iinfo(dist.dtype).max))
    return cells, orthogonal, diagonal, reached


def astar(blocked: np.ndarray, start: Sequence[int], goal: Sequence[int]) -> GridPath | None:
    """Shortest 8-connected path on ``blocked`` (bool, [ix, iy]) from ``start`` to ``goal``.

    Exact for step costs 1 and √2, no corner cutting. Returns None when start or goal is
    blocked/outside the grid or when no path exists.
    """
    grid = np.asarray(blocked)
    if grid.ndim != 2 or grid.size == 0:
        raise FiascoError(f"A* needs a non-empty 2-D grid, got shape {grid.shape}")
    nx, ny = grid.shape
    s = (int(start[0]), int(start[1]))
    g = (int(goal[0]), int(goal[1]))
    for x, y in (s, g):
        if not (0 <= x < nx and 0 <= y < ny):
            return None
        if grid[x, y]:
            return None
    if s == g:
        return GridPath(np.array([s], dtype=np.int64), 0.0, 0)
    free = ~grid.astype(bool)
    # Without corner cutting, 8-connected reachability is 4-connected reachability: a cheap
    # label answers "no path" without a search and bounds the component the search can see.
    labels, _ = ndimage.label(free)
    if labels[s] != labels[g]:
        return None
    component = int(np.count_nonzero(labels == labels[s]))
    # Any distance tcod stores or queues is at most R·(component cells + the heuristic's reach).
    scale = _scale_for(float(component + max(nx, ny) + 2))
    if scale is None:
        raise FiascoError(f"grid {nx}x{ny} is too large for tcod's 32-bit path costs")
    found = _search(free, s, g, *scale)
    if found is None:
        return None
    cost = found[1] + found[2] * SQRT2
    if not _certified(*scale, cost):
        # A second, finer search: the goal is reachable, so it stops before any queued
        # distance passes R·(this path's cost + 2 steps).
        finer = _scale_for(cost + 3.0)
        if finer is None or finer[0] <= scale[0]:
            raise FiascoError(
                f"A* path of cost {cost:.1f} cells is too long for exact 32-bit search"
            )
        scale = finer
        found = _search(free, s, g, *scale)
        assert found is not None  # the goal is reachable: the first search reached it
        cost = found[1] + found[2] * SQRT2
        if not _certified(*scale, cost):
            raise FiascoError(
                f"A* path of cost {cost:.1f} cells is too long for exact 32-bit search"
            )
    cells, orthogonal, diagonal, reached = found
    return GridPath(cells, float(cost), reached)


def path_cost(cells: np.ndarray) -> float:
    """Cost (cell units) of a cell path: 1 per orthogonal step, √2 per diagonal step."""
    c = np.asarray(cells)
    if c.shape[0] < 2:
        return 0.0
    steps = np.abs(np.diff(c, axis=0))
    if np.any(steps.max(axis=1) != 1):
        raise FiascoError("cell path has a step that is not to an 8-neighbour")
    return float(np.sum(np.where(steps.sum(axis=1) == 2, SQRT2, 1.0)))


def shortcut_path(
    points: np.ndarray, segment_free: Callable[[np.ndarray, np.ndarray], bool]
) -> np.ndarray:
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


def plan_astar(
    grid: OccupancyGrid, start: Vector, goal: Vector, shortcut: bool = True
) -> np.ndarray | None:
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
