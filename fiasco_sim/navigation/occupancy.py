"""Occupancy grid from range scans (or known boxes), inflated by the robot radius.

Cells are indexed ``[ix, iy]`` with ix along world x; cell (ix, iy) covers
``[x0 + ix·c, x0 + (ix+1)·c) × [y0 + iy·c, ...)``. ``blocked`` is what planners use: occupied
cells dilated by the robot radius, the outside of the map, and — unless ``unknown_is_free`` —
cells no beam has seen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy import ndimage

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


class OccupancyGrid:
    """A 2-D grid of UNKNOWN / FREE / OCCUPIED cells plus its inflated ``blocked`` mask."""

    def __init__(
        self,
        origin: Vector,
        shape: Sequence[int],
        cell_size: float,
        robot_radius: float = 0.0,
        unknown_is_free: bool = True,
    ) -> None:
        if not (cell_size > 0 and math.isfinite(cell_size)):
            raise FiascoError(f"cell_size must be a positive number, got {cell_size!r}")
        if robot_radius < 0:
            raise FiascoError(f"robot_radius must be non-negative, got {robot_radius!r}")
        nx, ny = (int(v) for v in shape)
        if nx < 1 or ny < 1 or nx * ny > 50_000_000:
            raise FiascoError(f"grid shape must be positive and at most 5e7 cells, got {nx}x{ny}")
        self.origin = np.asarray(origin, dtype=np.float64)[:2].copy()
        self.cell_size = float(cell_size)
        self.robot_radius = float(robot_radius)
        self.unknown_is_free = bool(unknown_is_free)
        self.state = np.zeros((nx, ny), dtype=np.uint8)
        self._blocked: np.ndarray | None = None
        self._clearance: np.ndarray | None = None
        self._pending: list[np.ndarray] = []  # cells made OCCUPIED since ``_blocked`` was computed

    # ----------------------------------------------------------------- construction
    @classmethod
    def around(
        cls,
        center: Vector,
        half_extent: float,
        cell_size: float,
        robot_radius: float = 0.0,
        unknown_is_free: bool = True,
    ) -> OccupancyGrid:
        """An empty (all unknown) square grid of half-side ``half_extent`` centred on ``center``."""
        n = int(math.ceil(2.0 * half_extent / cell_size))
        origin = np.asarray(center, dtype=np.float64)[:2] - 0.5 * n * cell_size
        return cls(origin, (n, n), cell_size, robot_radius, unknown_is_free)

    @classmethod
    def from_boxes(
        cls,
        boxes: Iterable[Sequence[float]],
        bounds: Sequence[float],
        cell_size: float,
        robot_radius: float = 0.0,
    ) -> OccupancyGrid:
        """A fully known grid over ``bounds`` = (xmin, ymin, xmax, ymax) with boxes occupied.

        Each box is (cx, cy, half_x, half_y) or (cx, cy, half_x, half_y, yaw). A cell is
        occupied when its square overlaps the box (tested conservatively: the box is grown by
        half a cell), so obstacles thinner than a cell still occupy a cell.
        """
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise FiascoError(
                f"bounds must be (xmin, ymin, xmax, ymax) with max > min, got {tuple(bounds)}"
            )
        shape = (
            int(math.ceil((xmax - xmin) / cell_size)),
            int(math.ceil((ymax - ymin) / cell_size)),
        )
        grid = cls((xmin, ymin), shape, cell_size, robot_radius, unknown_is_free=True)
        grid.state[:] = FREE
        cx, cy = grid.cell_centers()
        half = 0.5 * cell_size
        nx, ny = shape
        for box in boxes:
            b = [float(v) for v in box]
            if len(b) not in (4, 5):
                raise FiascoError(f"a box is (cx, cy, half_x, half_y[, yaw]), got {len(b)} values")
            yaw = b[4] if len(b) == 5 else 0.0
            c, s = math.cos(yaw), math.sin(yaw)
            # grow by the half-cell extent of a cell square in the box frame
            grow_x = half * (abs(c) + abs(s))
            hx, hy = b[2] + grow_x, b[3] + grow_x
            # only the cells around the box's world bounding box (plus a cell) can be inside it:
            # the test below runs on that window, on the same cell centres as on the whole grid
            ex = abs(c) * hx + abs(s) * hy + cell_size
            ey = abs(s) * hx + abs(c) * hy + cell_size
            if all(math.isfinite(v) for v in (b[0], b[1], ex, ey)):
                i0 = min(max(math.floor((b[0] - ex - xmin) / cell_size), 0), nx)
                i1 = min(max(math.ceil((b[0] + ex - xmin) / cell_size) + 1, 0), nx)
                j0 = min(max(math.floor((b[1] - ey - ymin) / cell_size), 0), ny)
                j1 = min(max(math.ceil((b[1] + ey - ymin) / cell_size) + 1, 0), ny)
            else:
                i0, i1, j0, j1 = 0, nx, 0, ny
            if i0 >= i1 or j0 >= j1:
                continue
            wx, wy = cx[i0:i1, j0:j1], cy[i0:i1, j0:j1]
            lx = (wx - b[0]) * c + (wy - b[1]) * s
            ly = -(wx - b[0]) * s + (wy - b[1]) * c
            inside = (np.abs(lx) <= hx) & (np.abs(ly) <= hy)
            grid.state[i0:i1, j0:j1][inside] = OCCUPIED
        grid._invalidate()
        return grid

    @classmethod
    def from_scans(
        cls,
        scans: Iterable[tuple[Vector, np.ndarray, np.ndarray]],
        cell_size: float,
        robot_radius: float,
        max_range: float,
        center: Vector | None = None,
        half_extent: float | None = None,
        unknown_is_free: bool = True,
    ) -> OccupancyGrid:
        """Grid from a list of (pose (x, y, yaw), distances, robot-frame angles) scans.

        By default the grid is centred on the first pose and reaches ``max_range`` + 1 m.
        """
        scans = list(scans)
        if not scans:
            raise FiascoError("from_scans needs at least one scan")
        first = np.asarray(scans[0][0], dtype=np.float64)
        grid = cls.around(
            first[:2] if center is None else center,
            (max_range + 1.0) if half_extent is None else half_extent,
            cell_size,
            robot_radius,
            unknown_is_free,
        )
        for pose, d, a in scans:
            grid.integrate_scan(pose, d, a, max_range)
        return grid

    def copy(self) -> OccupancyGrid:
        """An independent copy (cell states and settings)."""
        out = OccupancyGrid(
            self.origin, self.shape, self.cell_size, self.robot_radius, self.unknown_is_free
        )
        out.state[:] = self.state
        out._clearance = self._clearance
        out._blocked = self._blocked  # shared: ``blocked`` never writes into it
        out._pending = list(self._pending)
        return out

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        nx, ny = self.state.shape
        return nx, ny

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and y of every cell centre, each of shape ``self.shape``."""
        nx, ny = self.shape
        xs = self.origin[0] + (np.arange(nx) + 0.5) * self.cell_size
        ys = self.origin[1] + (np.arange(ny) + 0.5) * self.cell_size
        return np.meshgrid(xs, ys, indexing="ij")

    def world_to_cell(self, points: np.ndarray) -> np.ndarray:
        """Integer cell indices (…, 2) of world points (…, 2); may lie outside the grid."""
        pts = np.asarray(points, dtype=np.float64)
        return np.floor((pts[..., :2] - self.origin) / self.cell_size).astype(np.int64)

    def cell_to_world(self, cells: np.ndarray) -> np.ndarray:
        """World coordinates (…, 2) of the centres of cells (…, 2)."""
        return self.origin + (np.asarray(cells, dtype=np.float64) + 0.5) * self.cell_size

    def in_bounds(self, cells: np.ndarray) -> np.ndarray:
        c = np.asarray(cells)
        nx, ny = self.shape
        return (c[..., 0] >= 0) & (c[..., 0] < nx) & (c[..., 1] >= 0) & (c[..., 1] < ny)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid in world coordinates."""
        nx, ny = self.shape
        return (
            float(self.origin[0]),
            float(self.origin[1]),
            float(self.origin[0] + nx * self.cell_size),
            float(self.origin[1] + ny * self.cell_size),
        )

    # ----------------------------------------------------------------- scans
    def integrate_scan(
        self, pose: Vector, distances: np.ndarray, angles: np.ndarray, max_range: float
    ) -> None:
        """Ray-mark one scan: cells along each beam become FREE, the hit cell OCCUPIED.

        Readings ≥ ``max_range``, non-finite or ≤ 0 count as "no hit": the beam is free up to
        ``max_range``. OCCUPIED wins over FREE (a later beam grazing a hit cell keeps it).
        """
        x, y, yaw = (float(v) for v in np.asarray(pose, dtype=np.float64)[:3])
        d = np.asarray(distances, dtype=np.float64).ravel()
        a = np.asarray(angles, dtype=np.float64).ravel()
        if d.shape != a.shape:
            raise FiascoError(f"range scan has {d.size} distances but {a.size} angles")
        hit = np.isfinite(d) & (d > 0) & (d < max_range)
        length = np.where(hit, d, max_range)
        step = 0.5 * self.cell_size
        n_samples = int(math.ceil(max_range / step)) + 1
        t = np.arange(n_samples) * step
        world = yaw + a
        px = x + np.cos(world)[:, None] * t[None, :]
        py = y + np.sin(world)[:, None] * t[None, :]
        # free strictly before the hit, leaving half a cell so the hit cell is not cleared
        free_mask = t[None, :] < (length[:, None] - step)
        cells = self.world_to_cell(np.stack([px[free_mask], py[free_mask]], axis=-1))
        cells = cells[self.in_bounds(cells)]
        free_cells = self.state[cells[:, 0], cells[:, 1]]
        self.state[cells[:, 0], cells[:, 1]] = np.where(free_cells == OCCUPIED, OCCUPIED, FREE)
        if not (self.unknown_is_free and self._blocked is not None):
            if hit.any():
                self._mark_hits(x, y, world, d, hit)
            self._invalidate()
            return
        # With unknown space free, ``blocked`` depends on the occupied cells only, and a scan
        # only adds some: the cached mask stays, the new cells are stamped in when it is read.
        if hit.any():
            fresh = self._mark_hits(x, y, world, d, hit)
            if fresh.size:
                self._pending.append(fresh)
                self._clearance = None

    def _mark_hits(
        self, x: float, y: float, world: np.ndarray, d: np.ndarray, hit: np.ndarray
    ) -> np.ndarray:
        """Mark the beams' hit cells OCCUPIED; the cells that were not before."""
        ends = np.stack([x + np.cos(world[hit]) * d[hit], y + np.sin(world[hit]) * d[hit]], axis=-1)
        ec = self.world_to_cell(ends)
        ec = ec[self.in_bounds(ec)]
        fresh = ec[self.state[ec[:, 0], ec[:, 1]] != OCCUPIED]
        self.state[ec[:, 0], ec[:, 1]] = OCCUPIED
        return fresh

    # ----------------------------------------------------------------- planning view
    def _invalidate(self) -> None:
        self._blocked = None
        self._clearance = None
        self._pending = []

    @property
    def clearance(self) -> np.ndarray:
        """Distance (m) from each cell centre to the nearest occupied cell centre."""
        if self._clearance is None:
            occ = self.state == OCCUPIED
            if not occ.any():
                self._clearance = np.full(self.shape, np.inf)
            else:
                self._clearance = ndimage.distance_transform_edt(~occ) * self.cell_size
        return self._clearance

    @property
    def blocked(self) -> np.ndarray:
        """Cells a robot centre may not occupy: within ``robot_radius`` of an obstacle cell."""
        # an obstacle cell extends half a cell beyond its centre
        limit = self.robot_radius + 0.5 * self.cell_size
        if self._blocked is None:
            blocked = self.clearance < limit
            blocked |= self.state == OCCUPIED
            if not self.unknown_is_free:
                blocked |= self.state == UNKNOWN
            self._blocked, self._pending = blocked, []
        elif self._pending:
            # cells made occupied since: block every cell whose clearance to one of them is
            # below the limit, computed as the distance transform computes it (√(di² + dj²)·cell)
            r = int(math.ceil(limit / self.cell_size)) + 1
            di, dj = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
            disc = np.sqrt((di * di + dj * dj).astype(np.float64)) * self.cell_size < limit
            cells = np.concatenate(self._pending)
            i = (cells[:, :1] + di[disc][None, :]).ravel()
            j = (cells[:, 1:] + dj[disc][None, :]).ravel()
            nx, ny = self.shape
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            blocked = self._blocked.copy()
            blocked[i[ok], j[ok]] = True
            self._blocked, self._pending = blocked, []
        return self._blocked

    def is_free_world(self, points: np.ndarray) -> np.ndarray:
        """True where world points fall in an in-bounds, non-blocked cell."""
        cells = self.world_to_cell(points)
        ok = self.in_bounds(cells)
        out = np.zeros(ok.shape, dtype=bool)
        c = cells[ok]
        out[ok] = ~self.blocked[c[..., 0], c[..., 1]]
        return out

    def nearest_free_cell(self, point: Vector, max_distance: float) -> np.ndarray | None:
        """The free cell whose centre is nearest ``point`` within ``max_distance``, or None."""
        cell = self.world_to_cell(np.asarray(point, dtype=np.float64))
        r = int(math.ceil(max_distance / self.cell_size)) + 1
        nx, ny = self.shape
        lo = np.clip(cell - r, 0, [nx, ny])
        hi = np.clip(cell + r + 1, 0, [nx, ny])
        if np.any(hi <= lo):
            return None
        window = ~self.blocked[lo[0] : hi[0], lo[1] : hi[1]]
        ii, jj = np.nonzero(window)
        if ii.size == 0:
            return None
        cand = np.stack([ii + lo[0], jj + lo[1]], axis=-1)
        dist = np.hypot(*(self.cell_to_world(cand) - np.asarray(point, dtype=np.float64)[:2]).T)
        k = int(np.argmin(dist))
        return cand[k] if dist[k] <= max_distance else None

    def segment_free(self, a: Vector, b: Vector, step: float | None = None) -> bool:
        """Dense check of the straight segment a→b (world) at ``step`` (default cell/10)."""
        a = np.asarray(a, dtype=np.float64)[:2]
        b = np.asarray(b, dtype=np.float64)[:2]
        step = 0.1 * self.cell_size if step is None else step
        n = max(2, int(math.ceil(np.hypot(*(b - a)) / step)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self.is_free_world(a + t * (b - a)).all())

    def path_free(self, path: np.ndarray, step: float | None = None) -> bool:
        """Dense check of a polyline (n, 2) of world points."""
        p = np.asarray(path, dtype=np.float64)
        if p.ndim != 2 or p.shape[0] < 1:
            return False
        if p.shape[0] == 1:
            return bool(self.is_free_world(p[:, :2]).all())
        return all(self.segment_free(p[i], p[i + 1], step) for i in range(p.shape[0] - 1))
