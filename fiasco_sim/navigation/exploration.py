"""Exploration with purpose: when nothing attracts the robot, go where it has been least.

The published agent never idles: with nothing attractive in view it "scatters" from the start
into the next building. A potential field alone sits still when no source attracts (every
item in view is in Q3/Q4 or already emptied) and waits for the local-minimum escape. The
:class:`Explorer` replaces that wait: it keeps a :class:`VisitMap` — seconds the robot has
spent within ``radius`` of each cell of a coarse grid over the mapped area — and, when asked,
chooses the reachable cell that minimises

    visits(cell) + distance_cost · path_distance(robot → cell)

(cells closer than ``radius`` excluded; exact ties broken by the seeded generator). The
robot then follows a planned path there, and the navigator drops the goal as soon as an item
attracts again. With no visits anywhere this is the nearest unvisited place; once the robot
has stayed in one building for a while, the other buildings (never visited, zero count) win,
so it tours the map instead of circling one room. Path distances come from Dijkstra on the
coarse grid's free cells (8-connected, no corner cutting), so a goal behind a wall counts the
detour through the door, and cells not connected to the robot are never chosen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse.csgraph import dijkstra

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.geodesic import cell_centers, free_cells, grid_graph
from fiasco_sim.navigation.kernels import visit_add_kernel

if TYPE_CHECKING:
    from fiasco_sim.navigation.path_following import PathFollower

#: Plans a world path (n, 2) from a start to (near) a goal, or returns None.
PathPlanner = Callable[[np.ndarray, np.ndarray], "np.ndarray | None"]


class VisitMap:
    """Seconds the robot spent within ``radius`` of each cell of a coarse grid.

    ``origin`` is the lower-left corner of cell (0, 0); cells are ``[ix, iy]`` as in
    :class:`~fiasco_sim.navigation.occupancy.OccupancyGrid`.
    """

    def __init__(self, origin: Vector, shape: Sequence[int], cell: float, radius: float) -> None:
        if not (cell > 0 and radius >= 0):
            raise FiascoError(f"visit map needs cell > 0 and radius >= 0, got {cell}, {radius}")
        self.origin = np.asarray(origin, dtype=np.float64)[:2].copy()
        self.cell = float(cell)
        self.radius = float(radius)
        self.counts = np.zeros(tuple(int(v) for v in shape), dtype=np.float64)
        r = int(math.ceil(radius / cell))
        di, dj = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
        inside = np.hypot(di, dj) * cell <= radius + 1e-9
        self._r = r
        self._disc = inside.astype(np.float64)  # 1 inside the radius, 0 outside

    @property
    def shape(self) -> tuple[int, int]:
        return self.counts.shape  # type: ignore[return-value]

    def cell_of(self, xy: Vector) -> tuple[int, int]:
        """The (possibly out-of-bounds) cell holding world point ``xy``."""
        c = np.floor((np.asarray(xy, dtype=np.float64)[:2] - self.origin) / self.cell).astype(
            np.int64
        )
        return int(c[0]), int(c[1])

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        return cell_centers(self.origin, self.shape, self.cell)

    def add(self, xy: Vector, seconds: float) -> None:
        """Count ``seconds`` for every cell within ``radius`` of ``xy``."""
        ci, cj = self.cell_of(xy)
        # one window add: cells outside the disc get + 0.0, which leaves them unchanged
        visit_add_kernel(self.counts, self._disc, ci, cj, self._r, float(seconds))


class Explorer:
    """Chooses and drives to exploration goals from a :class:`VisitMap` (module docstring).

    ``free`` marks the coarse cells a robot centre may occupy (from the prior map, sampled at
    the coarse cell centres); ``planner`` turns a goal into a path on the fine planning grid
    (None: drive straight, the navigator's obstacle repulsion keeps it off walls).
    """

    def __init__(
        self,
        visits: VisitMap,
        free: np.ndarray,
        rng: np.random.Generator,
        distance_cost: float,
        planner: PathPlanner | None = None,
        speed: float = 0.5,
        lookahead: float = 0.35,
        arrival: float = 1.0,
    ) -> None:
        if free.shape != visits.shape:
            raise FiascoError(f"free mask {free.shape} does not match the visit map {visits.shape}")
        self.visits = visits
        self.free = np.asarray(free, dtype=bool)
        self.rng = rng
        self.distance_cost = float(distance_cost)
        self.planner = planner
        self.speed = float(speed)
        self.lookahead = float(lookahead)
        self.arrival = float(arrival)
        self._graph = grid_graph(self.free)
        self._failed = np.zeros(self.free.shape, dtype=bool)
        self.goal: np.ndarray | None = None
        self.path: np.ndarray | None = None
        self._follower: PathFollower | None = None
        self._deadline = math.inf

    @classmethod
    def over_area(
        cls,
        area_free: Callable[[np.ndarray], np.ndarray],
        bounds: Sequence[float],
        cell: float,
        radius: float,
        rng: np.random.Generator,
        distance_cost: float,
        planner: PathPlanner | None = None,
        speed: float = 0.5,
        lookahead: float = 0.35,
        arrival: float = 1.0,
    ) -> Explorer:
        """An explorer over ``bounds`` = (xmin, ymin, xmax, ymax); ``area_free`` maps world points
        (n, 2) to whether a robot centre may stand there (e.g. the prior map's planning grid)."""
        free = free_cells(area_free, bounds, cell)
        return cls(
            VisitMap(bounds[:2], free.shape, cell, radius),
            free,
            rng,
            distance_cost,
            planner=planner,
            speed=speed,
            lookahead=lookahead,
            arrival=arrival,
        )

    # ------------------------------------------------------------------ state
    def record(self, xy: Vector, seconds: float) -> None:
        """The robot spent ``seconds`` at ``xy``."""
        if seconds > 0:
            self.visits.add(xy, seconds)

    def stop(self) -> None:
        """Forget the current goal (an item attracts the robot again)."""
        self.goal, self.path, self._follower, self._deadline = None, None, None, math.inf

    def _nearest_free_cell(self, xy: np.ndarray) -> int | None:
        ci, cj = self.visits.cell_of(xy)
        nx, ny = self.free.shape
        if 0 <= ci < nx and 0 <= cj < ny and self.free[ci, cj]:
            return ci * ny + cj
        ii, jj = np.nonzero(self.free)
        if ii.size == 0:
            return None
        cx, cy = self.visits.cell_centers()
        d = np.hypot(cx[ii, jj] - xy[0], cy[ii, jj] - xy[1])
        k = int(np.argmin(d))
        return (
            int(ii[k]) * ny + int(jj[k])
            if d[k] <= 2.0 * self.visits.cell + self.visits.radius
            else None
        )

    def choose_goal(self, position: Vector) -> np.ndarray | None:
        """The least-visited reachable place (module docstring), or None if there is none."""
        pos = np.asarray(position, dtype=np.float64)[:2]
        src = self._nearest_free_cell(pos)
        if src is None:
            return None
        dist = dijkstra(self._graph, indices=src).reshape(self.free.shape) * self.visits.cell
        cx, cy = self.visits.cell_centers()
        near = np.hypot(cx - pos[0], cy - pos[1]) < self.visits.radius
        score = self.visits.counts + self.distance_cost * dist
        score[~np.isfinite(dist) | near | self._failed | ~self.free] = np.inf
        best = float(score.min())
        if not np.isfinite(best):
            self._failed[:] = False  # every reachable goal failed once: allow them again
            return None
        ties = np.flatnonzero(score.ravel() <= best + 1e-9)
        k = int(ties[0] if ties.size == 1 else self.rng.choice(ties))
        return np.array([cx.ravel()[k], cy.ravel()[k]])

    def _mark_failed(self, goal: np.ndarray) -> None:
        ci, cj = self.visits.cell_of(goal)
        nx, ny = self.free.shape
        if 0 <= ci < nx and 0 <= cj < ny:
            self._failed[ci, cj] = True

    def direction(self, position: Vector, time: float, tries: int = 3) -> np.ndarray | None:
        """Unit direction to drive in towards the current goal (choosing one when needed)."""
        from fiasco_sim.navigation.path_following import PathFollower

        pos = np.asarray(position, dtype=np.float64)[:2]
        if self.goal is not None and (
            time > self._deadline or np.hypot(*(self.goal - pos)) <= self.arrival
        ):
            self.stop()
        for _ in range(tries):
            if self.goal is not None:
                break
            goal = self.choose_goal(pos)
            if goal is None:
                return None
            path = np.array([pos, goal]) if self.planner is None else self.planner(pos, goal)
            if path is None or len(path) < 2:
                self._mark_failed(goal)
                continue
            self.goal, self.path = goal, np.asarray(path, dtype=np.float64)
            self._follower = PathFollower(self.path, self.speed, 1.0, self.lookahead, self.arrival)
            self._deadline = time + 2.0 * self._follower.length / max(self.speed, 1e-6) + 10.0
        if self.goal is None:
            return None
        assert self._follower is not None  # set with the goal
        fc = self._follower.command((pos[0], pos[1], 0.0))
        if fc.arrived:
            self.stop()
            return None
        to = fc.lookahead_point - pos
        norm = float(np.hypot(*to))
        return None if norm < 1e-9 else to / norm
