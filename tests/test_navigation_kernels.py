"""The compiled navigation and line-of-sight kernels against the numpy code they replaced.

Issue 23 decision 2: each numba routine (``fiasco_sim/navigation/kernels.py``,
``fiasco_sim/world/sight_kernel.py``) must compute what the numpy version did at commit
f7a1115, to ≤ 1e-9 relative on random inputs (exactly for masks and indices). The numpy
versions are kept here verbatim (as functions of the same inputs) and compared through the
public functions that call the kernels, plus the edge cases (no items or beams, one item,
zero distances, beams or segments along an axis).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.command import Observation
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.context import FIELD_SATURATION, ModeContext
from fiasco_sim.navigation.exploration import VisitMap
from fiasco_sim.navigation.geodesic import GeodesicField
from fiasco_sim.navigation.kernels import stale_fields_kernel
from fiasco_sim.navigation.path_following import PathFollower
from fiasco_sim.navigation.potential_field import (
    EPS_DISTANCE,
    ForceLookup,
    item_force,
    obstacle_force,
)
from fiasco_sim.navigation.prior_map import PriorMap, merge_scans
from fiasco_sim.world.sight import WallOcclusion

RTOL = 1e-9


def close(got: np.ndarray, want: np.ndarray, scale: float = 1.0) -> None:
    """≤ 1e-9 relative; an absolute floor of 1e-12 × ``scale`` for sums that cancel to ~0."""
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=1e-12 * scale)


# ------------------------------------------------------------------ the numpy references


def ref_virtual_scan(
    boxes: np.ndarray, pose: np.ndarray, angles: np.ndarray, max_range: float
) -> np.ndarray:
    """PriorMap.virtual_scan at f7a1115."""
    cos_all, sin_all = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
    radius = np.hypot(boxes[:, 2], boxes[:, 3])
    angles = np.asarray(angles, dtype=np.float64).ravel()
    out = np.full(angles.shape, float(max_range))
    if len(boxes) == 0 or angles.size == 0:
        return out
    x, y, yaw = (float(v) for v in pose[:3])
    near = np.hypot(boxes[:, 0] - x, boxes[:, 1] - y) - radius < max_range
    if not near.any():
        return out
    boxes, cos_b, sin_b = boxes[near], cos_all[near], sin_all[near]
    world = yaw + angles
    dx, dy = np.cos(world)[:, None], np.sin(world)[:, None]
    ox = (x - boxes[:, 0]) * cos_b + (y - boxes[:, 1]) * sin_b
    oy = -(x - boxes[:, 0]) * sin_b + (y - boxes[:, 1]) * cos_b
    lx = dx * cos_b + dy * sin_b
    ly = -dx * sin_b + dy * cos_b
    tiny = 1e-12
    lx = np.where(np.abs(lx) < tiny, tiny, lx)
    ly = np.where(np.abs(ly) < tiny, tiny, ly)
    hx, hy = boxes[:, 2], boxes[:, 3]
    t1x, t2x = (-hx - ox) / lx, (hx - ox) / lx
    t1y, t2y = (-hy - oy) / ly, (hy - oy) / ly
    tmin = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
    tmax = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
    entry = np.maximum(tmin, 0.0)
    dist = np.where(tmax >= entry, entry, np.inf).min(axis=1)
    return np.minimum(out, dist)


def ref_merge_scans(real: np.ndarray, virtual: np.ndarray) -> np.ndarray:
    """merge_scans at f7a1115."""
    real = np.asarray(real, dtype=np.float64)
    ok = np.isfinite(real) & (real >= 0)
    return np.where(ok, np.minimum(real, virtual), virtual)


def ref_item_force(
    position: np.ndarray, item_positions: np.ndarray, item_values: np.ndarray, d_far: float
) -> np.ndarray:
    """item_force at f7a1115."""
    pos = np.asarray(position, dtype=np.float64)[:2]
    pts = np.asarray(item_positions, dtype=np.float64).reshape(-1, 2)
    values = np.asarray(item_values, dtype=np.float64).ravel()
    if pts.shape[0] == 0:
        return np.zeros(2)
    delta = pts - pos
    dist = np.hypot(delta[:, 0], delta[:, 1])
    use = (dist <= d_far) & (dist > 0.0) & (values != 0.0)
    if not use.any():
        return np.zeros(2)
    dist_u = dist[use]
    unit = delta[use] / dist_u[:, None]
    magnitude = -values[use] / np.maximum(dist_u, EPS_DISTANCE)
    return magnitude @ unit


def ref_obstacle_force(
    yaw: float,
    distances: np.ndarray,
    angles: np.ndarray,
    gain: float,
    influence: float,
    offset: float = 0.0,
) -> np.ndarray:
    """obstacle_force at f7a1115."""
    d = np.asarray(distances, dtype=np.float64).ravel()
    a = np.asarray(angles, dtype=np.float64).ravel()
    if d.size == 0 or gain == 0.0:
        return np.zeros(2)
    clearance = d - offset
    valid = np.isfinite(d) & (d > 0.0) & (clearance < influence)
    if not valid.any():
        return np.zeros(2)
    spacing = 2.0 * math.pi / d.size
    c = np.maximum(clearance[valid], EPS_DISTANCE)
    magnitude = gain * (1.0 / c - 1.0 / influence) * spacing
    world = a[valid] + yaw
    return -np.array([magnitude @ np.cos(world), magnitude @ np.sin(world)])


def ref_choose_target(
    pose: np.ndarray,
    positions: np.ndarray,
    values: np.ndarray,
    ids: np.ndarray,
    d_far: float,
    last_reached: int | None,
) -> int | None:
    """ModeContext.choose_target at f7a1115: the index chosen (None: no target)."""
    if positions.shape[0] == 0:
        return None
    dist = np.hypot(*(positions - pose[:2]).T)
    score = np.where(
        (values < 0) & (dist <= d_far), -values / np.maximum(dist, EPS_DISTANCE), -np.inf
    )
    if last_reached is not None:
        score = np.where(ids == last_reached, -np.inf, score)
    k = int(np.argmax(score))
    if not np.isfinite(score[k]):
        return None
    return k


def ref_slots_stale(
    field: GeodesicField, item_ids: np.ndarray, positions: np.ndarray
) -> np.ndarray:
    """GeodesicField._slots at f7a1115: which items get their field (re)computed."""
    get = field._slot.get
    slots = np.array([get(i, -1) for i in item_ids.tolist()], dtype=np.int64)
    known = slots >= 0
    fresh = np.zeros(slots.shape, dtype=bool)
    if known.any():
        fresh[known] = (
            np.hypot(*(field._stack_pos[slots[known]] - positions[known]).T) <= 0.5 * field.cell
        )
    return ~fresh


def ref_directions(
    field: GeodesicField, robot: np.ndarray, item_ids: np.ndarray, positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """GeodesicField.directions at f7a1115 (the items' fields must be stored already)."""
    pos = np.asarray(robot, dtype=np.float64)[:2]
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    ids = np.asarray(item_ids).ravel()
    delta = pts - pos
    euclid = np.hypot(delta[:, 0], delta[:, 1])
    unit = delta / np.maximum(euclid, 1e-9)[:, None]
    dist = euclid.copy()
    nx, ny = field.free.shape
    ci = int(math.floor((pos[0] - field.origin[0]) / field.cell))
    cj = int(math.floor((pos[1] - field.origin[1]) / field.cell))
    if not (0 <= ci < nx and 0 <= cj < ny):
        return unit, dist
    far = np.flatnonzero(euclid > field.reach)
    if far.size == 0:
        return unit, dist
    wi, wj = field._win[0] + ci, field._win[1] + cj
    ok = (wi >= 0) & (wi < nx) & (wj >= 0) & (wj < ny)
    wi, wj = wi[ok], wj[ok]
    step = np.hypot(field._cx[wi, wj] - pos[0], field._cy[wi, wj] - pos[1])
    slots = np.array([field._slot[int(i)] for i in ids[far]], dtype=np.int64)
    here = field._stack[slots, ci, cj].astype(np.float64)
    keep = here > field.cell
    far, slots, here = far[keep], slots[keep], here[keep]
    if far.size == 0:
        return unit, dist
    cand = field._stack[slots[:, None], wi[None, :], wj[None, :]] + step
    j = np.argmin(cand, axis=1)
    best = cand[np.arange(far.size), j]
    finite_here = np.isfinite(here)
    lost = ~np.isfinite(best)
    dist[far[lost]] = np.where(finite_here[lost], here[lost] + field.reach, math.inf)
    go = ~lost
    k, jg = far[go], j[go]
    to = np.stack([field._cx[wi[jg], wj[jg]] - pos[0], field._cy[wi[jg], wj[jg]] - pos[1]], axis=-1)
    unit[k] = to / np.maximum(np.hypot(to[:, 0], to[:, 1]), 1e-9)[:, None]
    dist[k] = np.minimum(best[go], np.where(finite_here[go], here[go], best[go])) + field.reach
    return unit, dist


def ref_visible(walls: np.ndarray, origin: np.ndarray, points: np.ndarray) -> np.ndarray:
    """WallOcclusion.visible at f7a1115 (walls: rows cx, cy, half_x, half_y, yaw)."""
    c, h = walls[:, :2], walls[:, 2:4]
    cos, sin = np.cos(walls[:, 4]), np.sin(walls[:, 4])
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(walls) == 0 or pts.shape[0] == 0:
        return np.ones(pts.shape[0], dtype=bool)
    o = np.asarray(origin, dtype=np.float64)[:2]
    ox = (o[0] - c[:, 0]) * cos + (o[1] - c[:, 1]) * sin
    oy = -(o[0] - c[:, 0]) * sin + (o[1] - c[:, 1]) * cos
    d = pts - o
    dx = d[:, :1] * cos + d[:, 1:] * sin
    dy = -d[:, :1] * sin + d[:, 1:] * cos
    tiny = 1e-12
    dx = np.where(np.abs(dx) < tiny, tiny, dx)
    dy = np.where(np.abs(dy) < tiny, tiny, dy)
    hx, hy = h[:, 0], h[:, 1]
    t1x, t2x = (-hx - ox) / dx, (hx - ox) / dx
    t1y, t2y = (-hy - oy) / dy, (hy - oy) / dy
    tmin = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
    tmax = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
    blocked = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 1.0)
    return ~blocked.any(axis=1)


# ------------------------------------------------------------------ random inputs


def random_boxes(rng: np.random.Generator, n: int, axis_aligned: bool = False) -> np.ndarray:
    boxes = np.column_stack(
        [
            rng.uniform(-8, 8, n),
            rng.uniform(-8, 8, n),
            rng.uniform(0.05, 1.5, n),
            rng.uniform(0.05, 1.5, n),
            np.zeros(n) if axis_aligned else rng.uniform(-math.pi, math.pi, n),
        ]
    )
    return boxes.reshape(-1, 5)


class _Box:
    def __init__(self, row: np.ndarray, z: float = 1.0, hz: float = 1.0) -> None:
        self.center = (row[0], row[1], z)
        self.half = (row[2], row[3], hz)
        self.yaw = row[4]


# ------------------------------------------------------------------ the virtual scan


@pytest.mark.parametrize("n_boxes", [0, 1, 7, 60])
@pytest.mark.parametrize("axis_aligned", [False, True])
def test_virtual_scan_matches_numpy(n_boxes: int, axis_aligned: bool) -> None:
    rng = np.random.default_rng(100 + n_boxes + 1000 * axis_aligned)
    for trial in range(25):
        boxes = random_boxes(rng, n_boxes, axis_aligned)
        prior = PriorMap(boxes)
        pose = np.array([rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-4, 4)])
        if trial % 5 == 0:  # beams exactly along the axes (the tiny-direction clamp)
            angles = np.linspace(-math.pi, math.pi, 9)
            pose[2] = 0.0
        else:
            angles = np.linspace(-math.pi, math.pi, int(rng.integers(1, 120)), endpoint=False)
        max_range = float(rng.uniform(0.5, 12.0))
        got = prior.virtual_scan(pose, angles, max_range)
        want = ref_virtual_scan(prior.boxes, pose, angles, max_range)
        assert got.shape == want.shape
        close(got, want, max_range)
    # inside a box: every beam reads 0; no beams: empty
    prior = PriorMap([(0.0, 0.0, 1.0, 1.0, 0.3)])
    assert (prior.virtual_scan((0.1, 0.1, 0.0), np.linspace(0, 6, 13), 5.0) == 0.0).all()
    assert prior.virtual_scan((0.1, 0.1, 0.0), np.zeros(0), 5.0).shape == (0,)


def test_merge_scans_matches_numpy() -> None:
    rng = np.random.default_rng(7)
    for n in (0, 1, 5, 200):
        real = rng.uniform(-1, 10, n)
        real[rng.random(n) < 0.2] = np.nan
        real[rng.random(n) < 0.1] = np.inf
        real[rng.random(n) < 0.1] = 0.0
        virtual = rng.uniform(0, 10, n)
        np.testing.assert_array_equal(merge_scans(real, virtual), ref_merge_scans(real, virtual))
    # broadcasting a scalar virtual reading, as np.where did
    real = np.array([1.0, np.nan, 7.0])
    np.testing.assert_array_equal(merge_scans(real, np.array(5.0)), ref_merge_scans(real, 5.0))


# ------------------------------------------------------------------ forces and the target


@pytest.mark.parametrize("n", [0, 1, 2, 40])
def test_item_force_matches_numpy(n: int) -> None:
    rng = np.random.default_rng(20 + n)
    for trial in range(50):
        pos = rng.uniform(-3, 3, 2)
        pts = rng.uniform(-6, 6, (n, 2))
        values = rng.choice([-20.0, -10.0, 0.0, 5.0, 10.0, 20.0], n)
        if n and trial % 4 == 0:
            pts[0] = pos  # an item at the robot (zero distance: left out)
        if n > 1 and trial % 4 == 1:
            pts[1] = pos + [1e-4, 0.0]  # closer than EPS_DISTANCE
        d_far = float(rng.uniform(1.0, 8.0))
        close(item_force(pos, pts, values, d_far), ref_item_force(pos, pts, values, d_far), 1e4)
    with pytest.raises(FiascoError):
        item_force(np.zeros(2), np.zeros((2, 2)), np.zeros(3), 5.0)


@pytest.mark.parametrize("n", [0, 1, 3, 360])
def test_obstacle_force_matches_numpy(n: int) -> None:
    rng = np.random.default_rng(30 + n)
    angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
    for _trial in range(50):
        d = rng.uniform(0.0, 1.2, n)
        d[rng.random(n) < 0.1] = np.nan
        d[rng.random(n) < 0.1] = np.inf
        d[rng.random(n) < 0.05] = 0.0
        d[rng.random(n) < 0.05] = 0.3  # clearance 0 at offset 0.3
        yaw = float(rng.uniform(-4, 4))
        args = (yaw, d, angles, float(rng.uniform(0, 5)), float(rng.uniform(0.1, 1.0)), 0.3)
        close(obstacle_force(*args), ref_obstacle_force(*args), 1e4)
    far = obstacle_force(0.0, np.full(n, 9.0), angles, 4.0, 0.45, 0.3)
    assert (far == 0.0).all() and not np.signbit(far).any()  # +0.0 as before


@pytest.mark.parametrize("n", [1, 2, 30])
def test_choose_target_matches_numpy(n: int) -> None:

    rng = np.random.default_rng(40 + n)
    config = NavigationConfig()
    for trial in range(60):
        classes = rng.integers(0, 8, n)
        forces = {c: float(rng.choice([-20.0, -10.0, 0.0, 10.0])) for c in range(8)}
        ctx = ModeContext(config, np.random.default_rng(0), forces)
        pose = np.array([*rng.uniform(-2, 2, 2), 0.0])
        pts = rng.uniform(-8, 8, (n, 2))
        if trial % 3 == 0:
            pts[0] = pose[:2]  # at the robot
        if n > 1 and trial % 3 == 1:
            pts[1] = pts[0]  # a tie: the first wins
            classes[1] = classes[0]
        ids = rng.permutation(100)[:n]
        last = int(ids[rng.integers(n)]) if trial % 2 else None
        ctx.reached(last)
        obs = Observation(0.0, pose, np.zeros(0), np.zeros(0), pts, classes, ids).checked()
        got = ctx.choose_target(obs)
        values = np.array([forces[int(c)] for c in classes])
        k = ref_choose_target(pose, pts, values, ids, config.d_far, last)
        if k is None:
            assert got is None
        else:
            assert got is not None and got[0] == int(ids[k])
            np.testing.assert_array_equal(got[1], pts[k])


# ------------------------------------------------------------------ the geodesic field


def _field(rng: np.random.Generator) -> GeodesicField:
    free = rng.random((30, 24)) > 0.25
    free[rng.integers(30), :] = False  # a wall row: unreachable parts
    return GeodesicField(free, (-3.0, -2.0), 0.25, 0.5)


def test_geodesic_directions_match_numpy() -> None:
    rng = np.random.default_rng(50)
    for _trial in range(40):
        field = _field(rng)
        n = int(rng.integers(0, 25))
        ids = rng.permutation(1000)[:n]
        pts = np.column_stack([rng.uniform(-3.5, 5, n), rng.uniform(-2.5, 4.5, n)])
        for robot in (
            rng.uniform([-3, -2], [4.5, 4]),
            np.array([-9.0, 0.0]),
            pts[0] if n else None,
        ):
            if robot is None:
                continue
            got = field.directions(robot, ids, pts)  # stores the fields it needs
            want = ref_directions(field, robot, ids, pts)
            close(got[0], want[0])
            close(got[1], want[1])
            assert np.array_equal(np.isinf(got[1]), np.isinf(want[1]))


def test_geodesic_stale_fields_match_numpy() -> None:
    rng = np.random.default_rng(60)
    field = _field(rng)
    ids = np.arange(12)
    pts = np.column_stack([rng.uniform(-3, 4, 12), rng.uniform(-2, 4, 12)])
    field._slots(ids[:6], pts[:6])
    moved = pts.copy()
    moved[::2] += rng.normal(0, 0.2, (6, 2))  # some drift past half a cell, some not
    moved[1] = field._stack_pos[field._slot[1]] + [0.5 * field.cell, 0.0]  # exactly at the edge
    want = ref_slots_stale(field, ids, moved)
    slots = np.array([field._slot.get(int(i), -1) for i in ids], dtype=np.int64)
    got = stale_fields_kernel(slots, field._stack_pos, moved, 0.5 * field.cell)
    np.testing.assert_array_equal(got, want)
    assert got.any() and not got.all()
    empty = stale_fields_kernel(np.zeros(0, np.int64), field._stack_pos, np.zeros((0, 2)), 0.1)
    assert empty.shape == (0,)


# ------------------------------------------------------------------ the line of sight


@pytest.mark.parametrize("n_walls", [0, 1, 5, 40])
def test_visible_matches_numpy(n_walls: int) -> None:
    rng = np.random.default_rng(70 + n_walls)
    for trial in range(30):
        walls = random_boxes(rng, n_walls, axis_aligned=trial % 3 == 0)
        occ = WallOcclusion([_Box(r) for r in walls])
        origin = rng.uniform(-9, 9, 2)
        n = int(rng.integers(0, 80))
        pts = rng.uniform(-9, 9, (n, 2))
        if n > 2:
            pts[0] = origin  # zero-length segment
            pts[1] = origin + [3.0, 0.0]  # along an axis
            pts[2] = origin + [0.0, -2.0]
        got = occ.visible(origin, pts)
        assert got.dtype == bool
        np.testing.assert_array_equal(got, ref_visible(walls, origin, pts))
    lintel = WallOcclusion([_Box(np.array([0.0, 0.0, 1.0, 1.0, 0.0]), z=2.0, hz=0.5)])
    assert len(lintel) == 0 and lintel.visible((-3.0, 0.0), np.array([[3.0, 0.0]])).all()


def ref_geodesic_item_force(ctx: ModeContext, obs: Observation, values: np.ndarray) -> np.ndarray:
    """ModeContext._geodesic_item_force at f7a1115 (through the field's directions, compared
    with their own reference above)."""
    cfg = ctx.config
    geodesic = ctx.geodesic
    assert geodesic is not None and obs.item_ids is not None
    pull = values < 0.0
    force = ref_item_force(obs.pose, obs.item_positions[~pull], values[~pull], cfg.d_far)
    euclid = np.hypot(*(obs.item_positions - obs.pose[:2]).T) if len(values) else np.zeros(0)
    use = np.flatnonzero(pull & (euclid <= cfg.d_far))
    if use.size == 0:
        return force
    unit, dist = geodesic.directions(obs.pose[:2], obs.item_ids[use], obs.item_positions[use])
    ok = np.isfinite(dist)
    strength = -values[use][ok] / np.maximum(dist[ok], EPS_DISTANCE)
    if strength.size and cfg.field_attraction == "strongest":
        k = int(np.argmax(strength))
        pull = strength[k] * unit[ok][k]
    else:
        pull = strength @ unit[ok]
    norm = float(np.hypot(*pull))
    if 1e-9 < norm < FIELD_SATURATION:
        pull *= FIELD_SATURATION / norm
    if cfg.field_attraction == "strongest" and strength.size and np.any(force):
        force = force * (max(norm, FIELD_SATURATION) / float(strength.sum()))
    return force + pull


@pytest.mark.parametrize("attraction", ["strongest", "sum"])
def test_geodesic_item_force_matches_numpy(attraction: str) -> None:
    rng = np.random.default_rng(80)
    config = dataclasses.replace(NavigationConfig(), field_attraction=attraction)
    checked = 0
    for trial in range(60):
        ctx = ModeContext(config, np.random.default_rng(0), {})
        ctx.geodesic = _field(rng)
        n = int(rng.integers(0, 20))
        pts = np.column_stack([rng.uniform(-3.5, 5, n), rng.uniform(-2.5, 4.5, n)])
        values = rng.choice([-20.0, -10.0, 0.0, 5.0, 10.0], n)
        if trial % 4 == 0:
            values = -np.abs(values)  # only attracting ones (the unscaled branch)
        pose = np.array([*rng.uniform([-3, -2], [4.5, 4]), 0.3])
        if n and trial % 5 == 0:
            pts[0] = pose[:2]  # a source at the robot
        ids = rng.permutation(500)[:n]
        obs = Observation(0.0, pose, np.zeros(0), np.zeros(0), pts, np.zeros(n, int), ids)
        obs = obs.checked()
        want = ref_geodesic_item_force(ctx, obs, values)
        got = ctx._geodesic_item_force(obs, values)
        close(got, want, 1e3)
        checked += bool(np.any(want))
    assert checked > 20


def ref_force_lookup(
    keys: np.ndarray, vals: np.ndarray, classes: np.ndarray, default: float
) -> np.ndarray:
    """ForceLookup.__call__ at f7a1115 (keys sorted)."""
    classes = np.asarray(classes).ravel().astype(np.int64)
    out = np.full(classes.shape, float(default))
    if keys.size == 0 or classes.size == 0:
        return out
    pos = np.minimum(np.searchsorted(keys, classes), keys.size - 1)
    found = keys[pos] == classes
    out[found] = vals[pos[found]]
    return out


def test_force_lookup_matches_numpy() -> None:
    rng = np.random.default_rng(90)
    for n_keys in (0, 1, 5, 81):
        keys = rng.choice(np.arange(-5, 120), n_keys, replace=False)
        forces = {int(k): float(rng.choice([-20.0, -10.0, 10.0, 20.0])) for k in keys}
        lookup = ForceLookup(forces)
        for n in (0, 1, 50):
            classes = rng.integers(-10, 130, n)
            for default in (0.0, -3.5):
                np.testing.assert_array_equal(
                    lookup(classes, default),
                    ref_force_lookup(lookup._keys, lookup._vals, classes, default),
                )


def test_visit_map_add_matches_numpy() -> None:
    rng = np.random.default_rng(100)
    vm = VisitMap((-2.0, -1.0), (17, 11), 0.5, 1.3)
    want = vm.counts.copy()
    for _ in range(300):
        xy = rng.uniform([-5, -4], [9, 7])  # partly off the grid (clipped or no window)
        seconds = float(rng.uniform(0, 0.3))
        # VisitMap.add at f7a1115
        ci, cj = vm.cell_of(xy)
        r, (nx, ny) = vm._r, vm.shape
        i0, i1, j0, j1 = max(ci - r, 0), min(ci + r + 1, nx), max(cj - r, 0), min(cj + r + 1, ny)
        if i0 < i1 and j0 < j1:
            disc = vm._disc[i0 - (ci - r) : i1 - (ci - r), j0 - (cj - r) : j1 - (cj - r)]
            want[i0:i1, j0:j1] += disc * seconds
        vm.add(xy, seconds)
    np.testing.assert_array_equal(vm.counts, want)
    assert want.max() > 0


def ref_project(f: PathFollower, p: np.ndarray) -> float:
    """PathFollower._project at f7a1115."""
    if f.length == 0.0:
        return 0.0
    lo, hi = f.progress - 1e-9, f.progress + 2.0 * f.lookahead + 1.0
    k0 = int(np.searchsorted(f.cum[1:], lo, side="left"))
    k1 = int(np.searchsorted(f.cum[:-1], hi, side="right"))
    if k1 <= k0:
        return f.progress
    a = f.path[k0:k1]
    d = f.path[k0 + 1 : k1 + 1] - a
    seg_len = f.seg_len[k0:k1]
    t = np.minimum(
        np.maximum(np.einsum("ij,ij->i", p - a, d) / np.maximum(seg_len**2, 1e-18), 0.0), 1.0
    )
    closest = a + t[:, None] * d
    dist = np.hypot(*(closest - p).T)
    s = f.cum[k0:k1] + t * seg_len
    window = (s >= lo) & (s <= hi)
    if not window.any():
        return f.progress
    k = int(np.argmin(np.where(window, dist, np.inf)))
    return max(f.progress, float(s[k]))


def test_path_projection_matches_numpy() -> None:
    rng = np.random.default_rng(110)
    for n in (1, 2, 3, 30):
        for _ in range(20):
            path = np.cumsum(rng.normal(0, 0.4, (n, 2)), axis=0)
            if n > 2:
                path[2] = path[1]  # a repeated point (dropped by the follower)
            f = PathFollower(path, 0.5, 1.0, 0.35, 0.2)
            for _step in range(30):
                p = f.path[rng.integers(len(f.path))] + rng.normal(0, 0.3, 2)
                f.progress = float(rng.uniform(0, f.length + 0.5)) if _step % 3 == 0 else f.progress
                want = ref_project(f, p)
                got = f._project(p)
                assert got == pytest.approx(want, rel=RTOL, abs=1e-12)
                f.progress = got


def test_items_in_odometry_frame_matches_numpy() -> None:
    from fiasco_sim.navigation.command import items_in_odometry_frame

    rng = np.random.default_rng(120)
    for n in (0, 1, 40):
        for _ in range(30):
            true = rng.uniform([-9, -9, -4], [9, 9, 4])
            odom = true + rng.normal(0, 0.2, 3)
            pts = rng.uniform(-10, 10, (n, 2))
            # items_in_odometry_frame at f7a1115
            rel = pts - true[:2]
            c, s = math.cos(-true[2]), math.sin(-true[2])
            local = rel @ np.array([[c, s], [-s, c]])
            c, s = math.cos(odom[2]), math.sin(odom[2])
            want = local @ np.array([[c, s], [-s, c]]) + odom[:2]
            got = items_in_odometry_frame(true, odom, pts)
            assert got.shape == (n, 2)
            close(got, want, 10.0)
    same = np.array([1.0, 2.0, 0.7])
    pts = rng.uniform(-5, 5, (6, 2))
    close(items_in_odometry_frame(same, same, pts), pts, 10.0)  # no drift: where they are


def _corners(box: np.ndarray) -> np.ndarray:
    """The four corners (4, 2) of a footprint row (cx, cy, half_x, half_y, yaw)."""
    c, s = math.cos(box[4]), math.sin(box[4])
    local = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * box[2:4]
    return box[:2] + local @ np.array([[c, s], [-s, c]])


def test_grazing_beams_and_segments_match_numpy() -> None:
    """Beams aimed at the footprints' corners and segments ending on them (where the kernels'
    bounding-circle pre-tests sit closest to the slab test's own edge) give what numpy gave."""
    rng = np.random.default_rng(130)
    for trial in range(200):
        boxes = random_boxes(rng, int(rng.integers(1, 12)), axis_aligned=trial % 4 == 0)
        pose = np.array([*rng.uniform(-9, 9, 2), float(rng.uniform(-7, 7))])
        corners = np.vstack([_corners(b) for b in boxes])
        to = corners - pose[:2]
        aim = np.arctan2(to[:, 1], to[:, 0]) - pose[2]
        angles = np.concatenate([aim, aim + 1e-13, aim - 1e-13, aim + 1e-7, aim - 1e-7])
        prior = PriorMap(boxes)
        got = prior.virtual_scan(pose, angles, 30.0)
        close(got, ref_virtual_scan(prior.boxes, pose, angles, 30.0), 30.0)
        occ = WallOcclusion([_Box(r) for r in boxes])
        ends = np.vstack([corners, corners + 1e-12, corners - 1e-9])
        np.testing.assert_array_equal(
            occ.visible(pose[:2], ends), ref_visible(boxes, pose[:2], ends)
        )


def test_tangent_beams_and_segments_match_numpy() -> None:
    """Beams and segments tangent to a footprint's bounding circle at one of its corners (so
    they graze the footprint exactly where the kernels' bounding pre-tests have their edge:
    the cone of the virtual scan, the box of the line of sight) give what numpy gave."""
    rng = np.random.default_rng(140)
    for _trial in range(300):
        box = random_boxes(rng, 1)[0]
        corner = _corners(box)[int(rng.integers(4))]
        radial = corner - box[:2]
        tangent = np.array([-radial[1], radial[0]]) / np.hypot(*radial)
        robot = corner + float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 5.0)) * tangent
        yaw = float(rng.uniform(-4, 4))
        to = corner - robot
        aim = math.atan2(to[1], to[0]) - yaw
        angles = aim + np.array([0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-8, -1e-8])
        prior = PriorMap(box[None, :])
        pose = np.array([*robot, yaw])
        got = prior.virtual_scan(pose, angles, 30.0)
        close(got, ref_virtual_scan(prior.boxes, pose, angles, 30.0), 30.0)
        # a segment along an axis, tangent to the bounding circle at a corner: the box rotated
        # so that a corner lies straight along +x (or +y) from its centre
        h = box[2:4]
        along_x = bool(rng.integers(2))
        wall = box.copy()
        wall[4] = -math.atan2(h[1], h[0]) + (0.0 if along_x else math.pi / 2)
        tip = _corners(wall)
        c = tip[np.argmax(tip[:, 0] if along_x else tip[:, 1])]
        a, b = float(rng.uniform(0.2, 3)), float(rng.uniform(0.2, 3))
        along = np.array([0.0, 1.0]) if along_x else np.array([1.0, 0.0])
        origin = c - a * along
        ends = c + np.outer([b, b + 1e-12, 0.0], along)
        shifted = np.vstack([ends, ends + 1e-13, ends - 1e-13])
        occ = WallOcclusion([_Box(wall)])
        np.testing.assert_array_equal(
            occ.visible(origin, shifted), ref_visible(wall[None, :], origin, shifted)
        )
        np.testing.assert_array_equal(
            occ.visible(origin + 1e-13, shifted),
            ref_visible(wall[None, :], origin + 1e-13, shifted),
        )
