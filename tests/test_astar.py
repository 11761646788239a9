"""A*: costs equal an independent Dijkstra (scipy csgraph) on many random grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from fiasco_sim.navigation import astar as astar_module
from fiasco_sim.navigation.astar import SQRT2, astar, octile, path_cost, plan_astar
from fiasco_sim.navigation.occupancy import OccupancyGrid


def reference_costs(
    blocked: np.ndarray, start: tuple[int, int], corner_cutting: bool = False
) -> np.ndarray:
    """Dijkstra over the same move rules (8-connected, no corner cutting), built independently.

    ``corner_cutting`` drops the corner rule (only to show that a test grid has traps)."""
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
        if dx and dy and not corner_cutting:
            # both orthogonal neighbours must be free: (x+dx, y) and (x, y+dy)
            ok &= free[dst_x, src_y] & free[src_x, dst_y]
        rows.append(idx[src_x, src_y][ok])
        cols.append(idx[dst_x, dst_y][ok])
        w.append(np.full(ok.sum(), math.sqrt(2) if dx and dy else 1.0))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix(
        (np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
        shape=(nx * ny, nx * ny),
    ).tocsr()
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


def corner_trap_grid(rng: np.random.Generator, nx: int, ny: int) -> np.ndarray:
    """Sparse clutter plus diagonal lines of blocked cells (touching only at corners, with a
    few gaps): walls to a search without corner cutting, sieves to one with it."""
    blocked = rng.random((nx, ny)) < 0.08
    xs, ys = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    for _ in range(int(rng.integers(2, 6))):
        c = int(rng.integers(-ny, nx + ny))
        line = (xs + ys == c) if rng.random() < 0.5 else (xs - ys == c - ny)
        gaps = rng.random((nx, ny)) < 0.04
        blocked |= line & ~gaps
    return blocked


def test_cost_equals_reference_on_corner_cutting_traps():
    rng = np.random.default_rng(7)
    n_traps = n_found = 0
    for _ in range(40):
        nx, ny = (int(v) for v in rng.integers(8, 60, size=2))
        blocked = corner_trap_grid(rng, nx, ny)
        start = (int(rng.integers(nx)), int(rng.integers(ny)))
        goal = (int(rng.integers(nx)), int(rng.integers(ny)))
        blocked[start] = blocked[goal] = False
        ref = reference_costs(blocked, start)[goal]
        found = astar(blocked, start, goal)
        if np.isinf(ref):
            assert found is None
            continue
        assert found is not None
        assert found.cost == pytest.approx(ref, abs=1e-9)
        check_path(blocked, start, goal, found)
        n_found += 1
        if reference_costs(blocked, start, corner_cutting=True)[goal] < ref - 1e-9:
            n_traps += 1  # cutting a corner would have been shorter here
    assert n_found > 15 and n_traps > 5


def test_cost_equals_reference_on_larger_random_grids():
    rng = np.random.default_rng(11)
    for density in (0.2, 0.35):
        for _ in range(3):
            n = int(rng.integers(120, 200))
            blocked = rng.random((n, n)) < density
            start, goal = (0, 0), (n - 1, n - 1)
            blocked[start] = blocked[goal] = False
            ref = reference_costs(blocked, start)[goal]
            found = astar(blocked, start, goal)
            if np.isinf(ref):
                assert found is None
                continue
            assert found.cost == pytest.approx(ref, abs=1e-9)
            check_path(blocked, start, goal, found)
            assert len(found.cells) <= found.expanded <= int((~blocked).sum())


def test_integer_scale_certificate():
    # 3/2 ties two diagonals with three orthogonal steps (2*3 == 3*2 but 2*sqrt2 < 3)
    assert astar_module._certified(2, 3, 1.0)
    assert not astar_module._certified(2, 3, 10.0)
    assert astar_module._certified(5741, 8119, 1000.0)
    assert not astar_module._certified(5741, 8119, 20000.0)
    for k, r in astar_module._sqrt2_convergents():
        assert r * r - 2 * k * k in (-1, 1) and r <= 2**31 - 1


# A 10 x 13 grid (found by a random search) on which integer step costs 2 and 3 return a
# path 2·(3 - 2√2) longer than the optimum: 3/2 ties two diagonals with three straight steps.
COARSE_TRAP = np.array(
    [
        [1, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0],
        [0, 0, 1, 1, 1, 0, 0, 1, 0, 0, 0, 0, 0],
        [0, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0, 1, 1],
        [0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0],
        [0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1],
        [0, 0, 1, 1, 0, 0, 0, 1, 0, 0, 1, 1, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0, 0],
    ],
    dtype=bool,
)


def test_coarse_integer_costs_are_not_exact_but_astar_is():
    """Without the certificate an integer search can return a longer path; astar does not."""
    s, g = (9, 5), (1, 11)
    ref = reference_costs(COARSE_TRAP, s)[g]
    coarse, *_ = astar_module._search(~COARSE_TRAP, s, g, 2, 3)
    assert path_cost(coarse) == pytest.approx(ref + 2 * (3 - 2 * SQRT2))
    assert not astar_module._certified(2, 3, path_cost(coarse))
    found = astar(COARSE_TRAP, s, g)
    assert found.cost == pytest.approx(ref, abs=1e-9)
    check_path(COARSE_TRAP, s, g, found)


def test_long_path_on_large_grid_takes_the_finer_second_search(monkeypatch):
    """1100 x 1100: the free-cell count allows only 1393/985 up front; the path (cost about
    1800) needs the finer scale its first cost allows. A wall with a one-cell gap makes the
    optimum known: octile to the cell before the gap, 2 straight steps, octile onwards."""
    n, wall, gap = 1100, 550, 100
    blocked = np.zeros((n, n), dtype=bool)
    blocked[wall, :] = True
    blocked[wall, gap] = False
    scales = []
    search = astar_module._search

    def spy(free, s, g, k, r):
        scales.append((k, r))
        return search(free, s, g, k, r)

    monkeypatch.setattr(astar_module, "_search", spy)
    start, goal = (0, 0), (n - 1, n - 1)
    found = astar(blocked, start, goal)
    expected = float(
        octile(np.array(wall - 1), np.array(gap))
        + 2.0
        + octile(np.array(n - 1 - (wall + 1)), np.array(n - 1 - gap))
    )
    assert found.cost == pytest.approx(expected, abs=1e-9)
    check_path(blocked, start, goal, found)
    assert len(scales) == 2 and scales[1][0] > scales[0][0]
    assert scales[1][1] * (found.cost + 3.0) <= 2**31 - 1  # no 32-bit overflow possible
    assert found.cost > SQRT2 * scales[0][0]
