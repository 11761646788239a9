"""A*: costs equal an independent Dijkstra (scipy csgraph) on many random grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from fiasco_sim.navigation.astar import astar, path_cost, plan_astar
from fiasco_sim.navigation.occupancy import OccupancyGrid


def reference_costs(blocked: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Dijkstra over the same move rules (8-connected, no corner cutting), built independently."""
    nx, ny = blocked.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    free = ~blocked
    rows, cols, w = [], [], []
    for dx, dy in [(1, 0), (0, 1), (1, 1), (1, -1)]:
        src_x = slice(0, nx - dx)
        dst_x = slice(dx, nx)
        src_y = slice(max(0, -dy), ny - max(0, dy))
        dst_y = slice(max(0, dy), ny - max(0, -dy))
        ok = free[src_x, src_y] & free[dst_x, dst_y]
        if dx and dy:
            # both orthogonal neighbours must be free: (x+dx, y) and (x, y+dy)
            ok &= free[dst_x, src_y] & free[src_x, dst_y]
        rows.append(idx[src_x, src_y][ok])
        cols.append(idx[dst_x, dst_y][ok])
        w.append(np.full(ok.sum(), math.sqrt(2) if dx and dy else 1.0))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                       shape=(nx * ny, nx * ny)).tocsr()
    return dijkstra(graph, indices=idx[start]).reshape(nx, ny)


def check_path(blocked, start, goal, found):
    cells = found.cells
    assert tuple(cells[0]) == tuple(start) and tuple(cells[-1]) == tuple(goal)
    assert not blocked[cells[:, 0], cells[:, 1]].any()
    steps = np.diff(cells, axis=0)
    assert np.abs(steps).max() == 1
    for (x, y), (dx, dy) in zip(cells[:-1], steps, strict=True):
        if dx and dy:
            assert not blocked[x + dx, y] and not blocked[x, y + dy], "corner cut"
    assert path_cost(cells) == pytest.approx(found.cost)


@pytest.mark.parametrize("density", [0.1, 0.3, 0.45])
def test_cost_equals_reference_on_random_grids(density):
    rng = np.random.default_rng(int(density * 100))
    n_none = n_found = 0
    for _ in range(60):
        nx, ny = rng.integers(5, 30, size=2)
        blocked = rng.random((nx, ny)) < density
        start = (int(rng.integers(nx)), int(rng.integers(ny)))
        goal = (int(rng.integers(nx)), int(rng.integers(ny)))
        blocked[start] = blocked[goal] = False
        ref = reference_costs(blocked, start)[goal]
        found = astar(blocked, start, goal)
        if np.isinf(ref):
            assert found is None
            n_none += 1
        else:
            assert found is not None
            assert found.cost == pytest.approx(ref, abs=1e-9)
            check_path(blocked, start, goal, found)
            n_found += 1
    assert n_found > 5
    if density >= 0.45:
        assert n_none > 5  # the "no path" branch is really exercised


def test_no_corner_cutting_between_diagonal_obstacles():
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 0] = blocked[0, 1] = True
    assert astar(blocked, (0, 0), (1, 1)) is None  # only the diagonal squeeze would connect
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[1, 0] = True
    found = astar(blocked, (0, 0), (1, 1))
    assert found is not None and found.cost == pytest.approx(2.0)


def test_blocked_or_outside_endpoints_give_none():
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[2, 2] = True
    assert astar(blocked, (2, 2), (0, 0)) is None
    assert astar(blocked, (0, 0), (2, 2)) is None
    assert astar(blocked, (0, 0), (9, 9)) is None
    assert astar(blocked, (0, 0), (0, 0)).cost == 0.0


def test_plan_astar_world_path_clears_obstacles():
    grid = OccupancyGrid.from_boxes([(2.5, 2.0, 0.1, 1.5)], (0, 0, 5, 5), 0.05, robot_radius=0.3)
    path = plan_astar(grid, (1.0, 2.0), (4.0, 2.0))
    assert path is not None
    np.testing.assert_allclose(path[0], [1.0, 2.0])
    np.testing.assert_allclose(path[-1], [4.0, 2.0])
    assert grid.path_free(path)
    assert len(path) < 10  # shortcutting thinned the cell path
    assert max(p[1] for p in path) > 3.5 or min(p[1] for p in path) < 0.5  # it went around
