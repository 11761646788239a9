"""Sampling-based planning with OMPL on an :class:`OccupancyGrid` (RRTConnect, RRT*, PRM*).

The state space is R² (the robot centre), not SE2: the footprint is a disc (the grid is
inflated by its radius) and the base is holonomic, so yaw changes neither validity nor
reachability; the path follower sets the heading independently. Planning in SE2 would only
add an irrelevant dimension for the samplers to cover.

OMPL checks a motion at discrete states, every ``resolution_cells`` cells (default ¼ cell,
below the required ½; set with ``setStateValidityCheckingResolution``, which OMPL takes as a
fraction of the space's maximum extent). Point checks at that spacing can step over the
corner of a blocked cell, so a state is valid iff its cell *and its 8 neighbours* are free in
the inflated grid: any segment that touches a blocked cell has a check point within ⅛ cell
of it, i.e. in that cell or a neighbour, so motion checks are conservative with respect to
the grid (the price is one cell of extra clearance). Start and goal may lie in that one-cell
band; they are then joined to the nearest strictly valid state by a straight, densely checked
segment. The returned, simplified path is re-checked densely (every 1/10 cell) against the
inflated grid; a path that fails is rejected (None), as are approximate solutions.

Determinism: :func:`seed_ompl` sets OMPL's global seed, which makes RRTConnect / RRT* runs
repeatable only if it is called before OMPL draws its first random number in the process
(OMPL's own rule); PRM* grows its roadmap in a second thread and is not repeatable.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy import ndimage

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.occupancy import OccupancyGrid

if TYPE_CHECKING:
    from types import ModuleType

PLANNERS = ("rrtconnect", "rrtstar", "prmstar")
_seeded = False


class _State(Protocol):
    """An OMPL real-vector state: its coordinates by index."""

    def __getitem__(self, i: int) -> float: ...


class _Planner(Protocol):
    """What :meth:`OMPLPlanner.plan` calls of an OMPL planner (OMPL's bindings are untyped)."""

    def setProblemDefinition(self, pdef: object) -> None: ...

    def setup(self) -> None: ...

    def solve(self, seconds: float) -> object: ...


def _ompl() -> tuple[ModuleType, ModuleType, ModuleType]:
    """OMPL's base, geometric and util modules (its log level set to errors only)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    return ob, og, ou


def seed_ompl(seed: int) -> bool:
    """Set OMPL's global RNG seed once per process; returns False if it was already set."""
    global _seeded
    if _seeded:
        return False
    _, _, ou = _ompl()
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
    _seeded = True
    return True


@dataclass(frozen=True)
class PlanResult:
    """A planned path (world points (n, 2)), its length (m) and the solve time (s)."""

    path: np.ndarray
    length: float
    solve_time: float
    raw_states: int


class OMPLPlanner:
    """Plans on one occupancy grid; build once per grid, call :meth:`plan` per query."""

    def __init__(
        self,
        grid: OccupancyGrid,
        planner: str = "rrtconnect",
        time_budget: float = 0.5,
        resolution_cells: float = 0.25,
        simplify: bool = True,
    ) -> None:
        if planner not in PLANNERS:
            raise FiascoError(f"unknown planner {planner!r} (known: {', '.join(PLANNERS)})")
        if not (time_budget > 0 and math.isfinite(time_budget)):
            raise FiascoError(
                f"planner time budget must be a positive number of seconds, got {time_budget!r}"
            )
        if not 0 < resolution_cells <= 0.5:
            raise FiascoError(
                f"motion check resolution must be in (0, 0.5] cells, got {resolution_cells}"
            )
        ob, og, _ = _ompl()
        self.grid = grid
        self.planner_name = planner
        self.time_budget = float(time_budget)
        self.simplify = simplify
        xmin, ymin, xmax, ymax = grid.extent
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, xmin)
        bounds.setLow(1, ymin)
        # keep samples strictly inside the last cell
        bounds.setHigh(0, xmax - 1e-9)
        bounds.setHigh(1, ymax - 1e-9)
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        strict = ndimage.binary_dilation(grid.blocked, structure=np.ones((3, 3), dtype=bool))
        self._strict = strict
        free = (~strict).ravel().tolist()
        ny = grid.shape[1]
        nx = grid.shape[0]
        ox, oy = float(grid.origin[0]), float(grid.origin[1])
        inv = 1.0 / grid.cell_size

        def valid(state: _State) -> bool:
            ix = int((state[0] - ox) * inv)
            iy = int((state[1] - oy) * inv)
            return 0 <= ix < nx and 0 <= iy < ny and free[ix * ny + iy]

        self._valid = valid  # keep the callback alive as long as the planner
        si.setStateValidityChecker(valid)
        extent = space.getMaximumExtent()
        si.setStateValidityCheckingResolution(resolution_cells * grid.cell_size / extent)
        si.setup()
        self._ob, self._og = ob, og
        self.space, self.si = space, si

    def _make_planner(self) -> _Planner:
        og = self._og
        if self.planner_name == "rrtconnect":
            planner = og.RRTConnect(self.si)
        elif self.planner_name == "rrtstar":
            planner = og.RRTstar(self.si)
        else:
            planner = og.PRMstar(self.si)
        return planner

    def plan(
        self, start: Vector, goal: Vector, time_budget: float | None = None
    ) -> PlanResult | None:
        """Path from world point ``start`` to ``goal``; None if unsolved or not valid."""
        ob, og = self._ob, self._og
        start = np.asarray(start, dtype=np.float64)[:2]
        goal = np.asarray(goal, dtype=np.float64)[:2]
        if not self.grid.is_free_world(np.array([start, goal])).all():
            return None
        s_pt, g_pt = self._strict_anchor(start), self._strict_anchor(goal)
        if s_pt is None or g_pt is None:
            return None
        s = self.space.allocState()
        s[0], s[1] = float(s_pt[0]), float(s_pt[1])
        g = self.space.allocState()
        g[0], g[1] = float(g_pt[0]), float(g_pt[1])
        pdef = ob.ProblemDefinition(self.si)
        pdef.setStartAndGoalStates(s, g)
        if self.planner_name != "rrtconnect":
            pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(self.si))
        planner = self._make_planner()
        planner.setProblemDefinition(pdef)
        planner.setup()
        t0 = time.perf_counter()
        status = planner.solve(self.time_budget if time_budget is None else float(time_budget))
        if not bool(status) or not pdef.hasExactSolution():
            return None
        path = og.PathGeometric(pdef.getSolutionPath())  # copy before simplifying
        raw = path.getStateCount()
        if self.simplify:
            og.PathSimplifier(self.si).simplifyMax(path)
        elapsed = time.perf_counter() - t0
        pts = np.array(
            [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
        )
        if not np.allclose(pts[0], start):
            pts = np.vstack([start, pts])
        if not np.allclose(pts[-1], goal):
            pts = np.vstack([pts, goal])
        if not self.grid.path_free(pts):
            return None
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0
        return PlanResult(pts, length, elapsed, raw)

    def _strict_anchor(self, point: np.ndarray) -> np.ndarray | None:
        """``point`` if strictly valid, else the nearest strictly valid cell centre within
        two cells that a densely checked straight segment reaches; None otherwise."""
        grid = self.grid
        cell = grid.world_to_cell(point)
        if grid.in_bounds(cell) and not self._strict[cell[0], cell[1]]:
            return point
        nx, ny = grid.shape
        lo = np.clip(cell - 2, 0, [nx, ny])
        hi = np.clip(cell + 3, 0, [nx, ny])
        ii, jj = np.nonzero(~self._strict[lo[0] : hi[0], lo[1] : hi[1]])
        if ii.size == 0:
            return None
        cand = grid.cell_to_world(np.stack([ii + lo[0], jj + lo[1]], axis=-1))
        for k in np.argsort(np.hypot(*(cand - point).T)):
            if grid.segment_free(point, cand[k]):
                return cand[k]
        return None
