"""Path distances on the prior map: the field's geodesic sources (a navigation function).

The paper's field pulls along the straight line to each item. In a store that line often
runs through a shelf row or a wall: the item behind it pulls the robot against the obstacle,
the range-scan repulsion balances the pull, and the robot sits in a local minimum until the
escape fires (most of an episode's time before this module). With ``navigation.field_distance
= "geodesic"`` each item instead pulls along the first step of the shortest free path from the
robot to the place from which it can be collected (free cells within ``reach`` of it), with
magnitude |fᵢ| / (path length + reach): the same sources, quartile table and 1/d fall-off,
measured along the floor the robot can drive on. A single source then has no local minimum
(path distance decreases along the path); the sum of several can still balance (their paths
leave around different ends of a cabinet), so by default the navigator follows only the
strongest source's path (``navigation.field_attraction``, docs/navigation.md).

The distances come from Dijkstra on a coarse grid (``cell``) of the prior map's free space
(8-connected, no corner cutting), computed once per item the first time it is seen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.kernels import (
    geodesic_steps_kernel,
    stale_fields_kernel,
    straight_directions_kernel,
)

_SQRT2 = math.sqrt(2.0)


def cell_centers(
    origin: Vector, shape: Sequence[int], cell: float
) -> tuple[np.ndarray, np.ndarray]:
    """World x and y of every cell centre of a grid ([ix, iy]) whose cell (0, 0) starts at
    ``origin``."""
    xs = float(origin[0]) + (np.arange(int(shape[0])) + 0.5) * cell
    ys = float(origin[1]) + (np.arange(int(shape[1])) + 0.5) * cell
    return np.meshgrid(xs, ys, indexing="ij")


def free_cells(
    area_free: Callable[[np.ndarray], np.ndarray], bounds: Sequence[float], cell: float
) -> np.ndarray:
    """A coarse grid over ``bounds`` (xmin, ymin, xmax, ymax): True where ``area_free`` (world
    points (n, 2) → bool) says a robot centre may stand at the cell centre."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    shape = (
        max(1, int(math.ceil((xmax - xmin) / cell))),
        max(1, int(math.ceil((ymax - ymin) / cell))),
    )
    cx, cy = cell_centers((xmin, ymin), shape, cell)
    return np.asarray(area_free(np.stack([cx.ravel(), cy.ravel()], axis=-1)), dtype=bool).reshape(
        shape
    )


def grid_graph(free: np.ndarray) -> csr_matrix:
    """8-connected graph over the free cells of ``free`` ([ix, iy]); costs 1 and √2 (cell
    units); a diagonal edge only where both orthogonal neighbours are free (no corner cutting)."""
    nx, ny = free.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, costs = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        si, sj = max(0, -di), max(0, -dj)
        ni, nj = nx - abs(di), ny - abs(dj)
        src = (slice(si, si + ni), slice(sj, sj + nj))
        dst = (slice(si + di, si + di + ni), slice(sj + dj, sj + dj + nj))
        ok = free[src] & free[dst]
        if di and dj:
            ok &= (
                free[si + di : si + di + ni, sj : sj + nj]
                & free[si : si + ni, sj + dj : sj + dj + nj]
            )
        s, d = index[src][ok], index[dst][ok]
        w = np.full(s.size, _SQRT2 if (di and dj) else 1.0)
        rows += [s, d]
        cols += [d, s]
        costs += [w, w]
    n = nx * ny
    return coo_matrix(
        (np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()


class GeodesicField:
    """Path-distance fields to items over a coarse free-space grid (module docstring)."""

    def __init__(self, free: np.ndarray, origin: Vector, cell: float, reach: float) -> None:
        if free.ndim != 2 or free.size == 0:
            raise FiascoError(
                f"geodesic field needs a non-empty 2-D free mask, got shape {free.shape}"
            )
        self.free = np.asarray(free, dtype=bool)
        self.origin = np.asarray(origin, dtype=np.float64)[:2].copy()
        self.cell = float(cell)
        self.reach = float(reach)
        self._graph = grid_graph(self.free)
        self._cx, self._cy = cell_centers(self.origin, self.free.shape, self.cell)
        # the items' fields, stacked so that one step looks all of them up at once: item id →
        # slot in ``_stack`` (float32 distances) and the item position the field was built for
        self._slot: dict[int, int] = {}
        self._stack = np.empty((0, *self.free.shape), dtype=np.float32)
        self._stack_pos = np.empty((0, 2))
        r = 2
        di, dj = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
        keep = (di != 0) | (dj != 0)
        self._win = (di[keep], dj[keep])

    @classmethod
    def over_area(
        cls,
        area_free: Callable[[np.ndarray], np.ndarray],
        bounds: Sequence[float],
        cell: float,
        reach: float,
    ) -> GeodesicField:
        """A field over ``bounds`` (xmin, ymin, xmax, ymax), free where ``area_free`` says so at
        the coarse cell centres."""
        return cls(free_cells(area_free, bounds, cell), bounds[:2], cell, reach)

    def _compute(self, position: np.ndarray) -> np.ndarray:
        """Path distance (m, float32) from every cell to the reach region around ``position``."""
        around = np.hypot(self._cx - position[0], self._cy - position[1])
        sources = np.flatnonzero((self.free & (around <= self.reach)).ravel())
        if sources.size == 0:  # the coarse grid shows no free cell within reach: the nearest ones
            free_d = np.where(self.free, around, np.inf).ravel()
            sources = np.flatnonzero(
                free_d <= min(float(free_d.min()) + self.cell, 3.0 * self.reach)
            )
        if sources.size == 0:
            return np.full(self.free.shape, np.inf, dtype=np.float32)
        dist = dijkstra(self._graph, indices=sources, min_only=True).reshape(self.free.shape)
        return (dist * self.cell).astype(np.float32)

    def _store(self, item_id: int, position: np.ndarray) -> int:
        """Compute and keep the item's field for ``position``; its slot."""
        slot = self._slot.get(item_id)
        if slot is None:
            slot = len(self._slot)
            if slot == self._stack.shape[0]:  # grow by doubling
                grow = max(8, slot)
                self._stack = np.concatenate(
                    [self._stack, np.empty((grow, *self.free.shape), np.float32)]
                )
                self._stack_pos = np.concatenate([self._stack_pos, np.zeros((grow, 2))])
            self._slot[item_id] = slot
        self._stack[slot] = self._compute(position)
        self._stack_pos[slot] = position
        return slot

    def _slots(self, item_ids: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """The slots of the items' fields, computing those never seen or seen more than half a
        cell away from where their field was built (odometry drift moves what the robot
        believes)."""
        get = self._slot.get
        slots = np.array([get(i, -1) for i in item_ids.tolist()], dtype=np.int64)
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        stale = stale_fields_kernel(slots, self._stack_pos, positions, 0.5 * self.cell)
        for k in np.flatnonzero(stale):
            slots[k] = self._store(int(item_ids[k]), positions[k])
        return slots

    def _field(self, item_id: int, position: np.ndarray) -> np.ndarray:
        """Path distance (m) from every cell to the reach region of the item (inf: unreachable)."""
        slot = self._slots(
            np.array([int(item_id)]), np.asarray(position, dtype=np.float64).reshape(1, 2)
        )[0]
        return self._stack[slot]

    def directions(
        self, robot: Vector, item_ids: np.ndarray, positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per item: the unit direction (n, 2) of the first path step from ``robot`` and the
        path length to the item (path to its reach region + ``reach``; inf if unreachable).

        Within the reach region (or off the grid) the direction is the straight line and the
        distance Euclidean, as in the paper's field. Item ids must be unique."""
        pos = np.asarray(robot, dtype=np.float64)[:2]
        pts = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).reshape(-1, 2))
        ids = np.asarray(item_ids).ravel()
        if ids.size != pts.shape[0]:
            raise FiascoError(f"{ids.size} item ids but {pts.shape[0]} positions")
        unit, dist = straight_directions_kernel(float(pos[0]), float(pos[1]), pts)
        nx, ny = self.free.shape
        ci = int(math.floor((pos[0] - self.origin[0]) / self.cell))
        cj = int(math.floor((pos[1] - self.origin[1]) / self.cell))
        if not (0 <= ci < nx and 0 <= cj < ny):
            return unit, dist
        far = np.flatnonzero(dist > self.reach)
        if far.size == 0:
            return unit, dist
        if far.size > 1 and len(set(ids[far].tolist())) < far.size:
            raise FiascoError("geodesic field: item ids must be unique")
        slots = self._slots(ids[far], pts[far])
        # per far item: path length via each nearby cell, the shortest one's direction
        # (at the reach region's edge the straight line finishes the approach)
        geodesic_steps_kernel(
            float(pos[0]),
            float(pos[1]),
            far,
            slots,
            self._stack,
            ci,
            cj,
            self._win[0],
            self._win[1],
            self._cx,
            self._cy,
            self.cell,
            self.reach,
            unit,
            dist,
        )
        return unit, dist
