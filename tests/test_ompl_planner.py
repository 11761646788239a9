"""OMPL planning on occupancy grids: paths valid when densely re-checked, thin walls respected."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.occupancy import OccupancyGrid
from fiasco_sim.navigation.ompl_planner import PLANNERS, OMPLPlanner, seed_ompl


def dense_ok(grid: OccupancyGrid, path: np.ndarray) -> bool:
    """Independent re-check: sample every 1/20 cell and look up the blocked mask."""
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = int(np.ceil(np.linalg.norm(b - a) / (grid.cell_size / 20))) + 2
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        cells = np.floor((pts - grid.origin) / grid.cell_size).astype(int)
        if (cells < 0).any() or (cells >= grid.shape).any():
            return False
        if grid.blocked[cells[:, 0], cells[:, 1]].any():
            return False
    return True


@pytest.fixture(scope="module", autouse=True)
def _seed():
    seed_ompl(1)


def thin_wall_grid() -> OccupancyGrid:
    """A one-cell-wide wall with a single gap near the top; no inflation."""
    grid = OccupancyGrid.from_boxes([], (0, 0, 4, 4), 0.1, robot_radius=0.0)
    grid.state[20, :35] = 2
    grid._invalidate()
    return grid


@pytest.mark.parametrize("planner", PLANNERS)
def test_paths_pass_dense_recheck_and_respect_thin_wall(planner):
    grid = thin_wall_grid()
    p = OMPLPlanner(grid, planner, time_budget=0.3)
    for k in range(3):
        res = p.plan((0.5, 0.5 + 0.3 * k), (3.5, 0.5))
        assert res is not None, f"{planner} found no path"
        assert dense_ok(grid, res.path)
        # the only way across x=2 is through the gap at y >= 3.5
        crossings = [
            i
            for i in range(len(res.path) - 1)
            if (res.path[i, 0] - 2.05) * (res.path[i + 1, 0] - 2.05) <= 0
        ]
        assert crossings
        for i in crossings:
            a, b = res.path[i], res.path[i + 1]
            t = (2.05 - a[0]) / (b[0] - a[0]) if b[0] != a[0] else 0.0
            assert a[1] + t * (b[1] - a[1]) >= 3.5 - 1e-6
        np.testing.assert_allclose(res.path[0], [0.5, 0.5 + 0.3 * k])
        np.testing.assert_allclose(res.path[-1], [3.5, 0.5])


def test_inflated_table_legs_are_not_clipped():
    legs = [(x, y, 0.025, 0.025) for x in (1.0, 1.6) for y in (1.0, 1.6)]
    grid = OccupancyGrid.from_boxes(legs, (0, 0, 3, 3), 0.05, robot_radius=0.2)
    p = OMPLPlanner(grid, "rrtconnect", time_budget=0.5)
    for _ in range(5):
        res = p.plan((0.3, 0.3), (2.7, 2.7))
        assert res is not None and dense_ok(grid, res.path)
        # no waypoint segment comes within robot radius of a leg (up to discretisation)
        for a, b in zip(res.path[:-1], res.path[1:], strict=True):
            t = np.linspace(0, 1, 200)[:, None]
            pts = a + t * (b - a)
            for lx, ly, _, _ in legs:
                assert np.min(np.hypot(pts[:, 0] - lx, pts[:, 1] - ly)) > 0.2


def test_unsolvable_and_blocked_queries_return_none():
    grid = OccupancyGrid.from_boxes([(2.0, 2.0, 0.05, 3.0)], (0, 0, 4, 4), 0.1, robot_radius=0.0)
    p = OMPLPlanner(grid, "rrtconnect", time_budget=0.05)
    assert p.plan((0.5, 0.5), (3.5, 0.5)) is None
    assert p.plan((2.0, 2.0), (3.5, 0.5)) is None


def test_bad_planner_name():
    grid = OccupancyGrid.from_boxes([], (0, 0, 1, 1), 0.1)
    with pytest.raises(FiascoError, match="unknown planner"):
        OMPLPlanner(grid, "rrt_fast")
    with pytest.raises(FiascoError, match="time budget"):
        OMPLPlanner(grid, "rrtconnect", time_budget=0)
