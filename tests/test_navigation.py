"""Navigation config, occupancy grid, path following and the Navigator on a kinematic disc robot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.config import from_mapping
from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.navigator import Observation, items_in_odometry_frame
from fiasco_sim.navigation.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from fiasco_sim.navigation.path_following import PathFollower, StuckDetector
from fiasco_sim.navigation.registry import make_navigator

# ------------------------------------------------------------------ config


def test_config_defaults_and_errors():
    cfg = from_mapping(
        NavigationConfig, {"mode": "astar", "planner": "prmstar"}, prefix="navigation"
    )
    assert cfg.mode == "astar" and cfg.force_table == "attract_ignore"
    with pytest.raises(ConfigError, match="navigation.mode"):
        from_mapping(NavigationConfig, {"mode": "teleport"}, prefix="navigation")
    with pytest.raises(ConfigError, match="navigation.force_table"):
        from_mapping(NavigationConfig, {"force_table": "zeros"}, prefix="navigation")
    with pytest.raises(ConfigError, match="navigation.cell_size"):
        from_mapping(NavigationConfig, {"cell_size": 0}, prefix="navigation")
    with pytest.raises(ConfigError, match="navigation.d_close"):
        from_mapping(NavigationConfig, {"d_close": 9.0, "d_far": 5.0}, prefix="navigation")
    with pytest.raises(ConfigError, match="unknown key navigation.speed"):
        from_mapping(NavigationConfig, {"speed": 1}, prefix="navigation")


# ------------------------------------------------------------------ occupancy


def test_world_cell_round_trip():
    grid = OccupancyGrid((-1.0, 2.0), (40, 30), 0.1)
    pts = np.array([[-0.95, 2.05], [2.94, 4.99]])
    cells = grid.world_to_cell(pts)
    np.testing.assert_array_equal(cells, [[0, 0], [39, 29]])
    np.testing.assert_allclose(grid.cell_to_world(cells), [[-0.95, 2.05], [2.95, 4.95]])
    assert not grid.in_bounds(grid.world_to_cell(np.array([-1.01, 2.0])))


def test_scan_marks_free_and_occupied_and_inflates():
    grid = OccupancyGrid.around((0.0, 0.0), 3.0, 0.05, robot_radius=0.3)
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    # a wall at x = 2 (beams towards +x hit it), elsewhere no hit (max range 2.5)
    with np.errstate(divide="ignore"):
        d = np.where(np.cos(angles) > 0.8, 2.0 / np.cos(angles), 2.5)
    grid.integrate_scan((0.0, 0.0, 0.0), d, angles, max_range=2.5)
    c = grid.world_to_cell(np.array([2.0 + 1e-6, 0.0]))
    assert grid.state[c[0], c[1]] == OCCUPIED
    mid = grid.world_to_cell(np.array([1.0, 0.0]))
    assert grid.state[mid[0], mid[1]] == FREE
    far = grid.world_to_cell(np.array([-2.9, -2.9]))
    assert grid.state[far[0], far[1]] == UNKNOWN
    assert not grid.is_free_world(np.array([[1.8, 0.0]]))[0]  # within robot radius of the wall
    assert grid.is_free_world(np.array([[1.6, 0.0]]))[0]
    # a rotated pose gives the same wall in world coordinates
    g2 = OccupancyGrid.around((0.0, 0.0), 3.0, 0.05)
    g2.integrate_scan((0.0, 0.0, math.pi / 2), d, angles - math.pi / 2, max_range=2.5)
    assert g2.state[c[0], c[1]] == OCCUPIED


def test_from_boxes_thin_obstacle_and_rotation():
    grid = OccupancyGrid.from_boxes(
        [(1.0, 1.0, 0.005, 0.5), (3.0, 1.0, 0.5, 0.05, math.pi / 2)], (0, 0, 4, 2), 0.1
    )
    assert (grid.state[10, 5:15] == OCCUPIED).all() or (grid.state[9, 5:15] == OCCUPIED).all()
    assert grid.state[30, 15] == OCCUPIED and grid.state[35, 10] == FREE
    with pytest.raises(FiascoError, match="bounds"):
        OccupancyGrid.from_boxes([], (0, 0, 0, 1), 0.1)


# ------------------------------------------------------------------ path following


def test_path_follower_reaches_end_of_l_path():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    f = PathFollower(path, 0.5, 1.5, 0.3, 0.05)
    pose = np.array([0.0, 0.1, 0.0])
    for _ in range(2000):
        cmd = f.command(pose)
        if cmd.arrived:
            break
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pose = pose + 0.05 * np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy, cmd.wz])
        assert np.hypot(cmd.vx, cmd.vy) <= 0.5 + 1e-9
    assert cmd.arrived and np.hypot(*(pose[:2] - [2.0, 2.0])) <= 0.05


def test_stuck_detector():
    det = StuckDetector(window=2.0, min_distance=0.1)
    t = 0.0
    assert not any(det.update(t + 0.1 * k, (0.01 * k, 0.0), True) for k in range(15))
    assert any(det.update(1.5 + 0.1 * k, (0.15, 0.0), True) for k in range(30))
    det.reset()
    assert not any(det.update(10 + 0.1 * k, (0.0, 0.0), False) for k in range(40))
    moving = [det.update(20 + 0.1 * k, (0.05 * k, 0.0), True) for k in range(60)]
    assert not any(moving)


# ------------------------------------------------------------------ kinematic disc robot


class DiscWorld:
    """A disc robot among boxes: integrates commands, ray-casts a 360° scan, no penetration."""

    def __init__(self, boxes, bounds, radius=0.25, n_beams=60, max_range=8.0, dt=0.05):
        self.truth = OccupancyGrid.from_boxes(boxes, bounds, 0.02, robot_radius=0.0)
        self.radius, self.max_range, self.dt = radius, max_range, dt
        self.angles = np.linspace(-math.pi, math.pi, n_beams, endpoint=False)
        self.collisions = 0

    def occupied(self, pts):
        c = self.truth.world_to_cell(pts)
        ok = self.truth.in_bounds(c)
        out = np.ones(ok.shape, dtype=bool)
        out[ok] = self.truth.state[c[ok][:, 0], c[ok][:, 1]] == OCCUPIED
        return out

    def scan(self, pose):
        t = np.arange(0.0, self.max_range, 0.02)
        w = pose[2] + self.angles
        pts = pose[:2] + np.stack([np.cos(w)[:, None] * t, np.sin(w)[:, None] * t], axis=-1)
        hit = self.occupied(pts.reshape(-1, 2)).reshape(pts.shape[:2])
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
        return np.where(first >= 0, t[np.maximum(first, 0)], self.max_range)

    def footprint_clear(self, xy):
        a = np.linspace(0, 2 * math.pi, 24, endpoint=False)
        ring = xy + self.radius * np.stack([np.cos(a), np.sin(a)], axis=-1)
        return not self.occupied(np.vstack([ring, xy[None]])).any()

    def move(self, pose, cmd):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        v = np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy])
        new_xy = pose[:2] + v * self.dt
        if not self.footprint_clear(new_xy):
            self.collisions += 1
            new_xy = pose[:2]
        return np.array([new_xy[0], new_xy[1], pose[2] + cmd.wz * self.dt])


def run_to_item(mode, boxes, bounds, start, items, classes, ordering, steps=4000, **cfg_kw):
    cfg = NavigationConfig(mode=mode, robot_radius=0.25, d_far=12.0, cell_size=0.05, **cfg_kw)
    world = DiscWorld(boxes, bounds, radius=0.25)
    nav = make_navigator(cfg, np.random.default_rng(0))
    nav.set_ordering(ordering)
    pose = np.array(start, dtype=float)
    nav.reset(pose, 0.0)
    for k in range(steps):
        obs = Observation(k * world.dt, pose.copy(), world.scan(pose), world.angles, items, classes)
        cmd = nav.step(obs)
        assert np.isfinite([cmd.vx, cmd.vy, cmd.wz]).all()
        if cmd.arrived:
            return True, pose, world.collisions, nav
        pose = world.move(pose, cmd)
    return False, pose, world.collisions, nav


ROOM = [
    (0.0, 3.0, 3.0, 0.05),
    (0.0, -3.0, 3.0, 0.05),
    (3.0, 0.0, 0.05, 3.0),
    (-3.0, 0.0, 0.05, 3.0),
]
TABLE = [(0.5, 0.0, 0.3, 1.2)]  # a table between start and the wanted item


@pytest.mark.parametrize("mode", ["potential_field", "astar", "ompl", "hybrid"])
def test_navigator_reaches_item_behind_table(mode):
    items = np.array([[2.2, 0.2], [-2.0, 2.0]])
    classes = np.array([0, 3])
    ok, pose, collisions, nav = run_to_item(
        mode,
        ROOM + TABLE,
        (-3.2, -3.2, 3.2, 3.2),
        (-1.5, 0.0, 0.0),
        items,
        classes,
        ordering=[0, 1, 2, 3],
    )
    assert ok, f"{mode} did not arrive; ended at {pose}"
    assert np.hypot(*(pose[:2] - items[0])) <= 1.0
    assert collisions == 0
    if mode == "hybrid":
        assert nav.counters["plans"] >= 1  # the target was behind the table: it planned
    if mode in ("astar", "ompl"):
        assert nav.counters["plans"] >= 1 and nav.grid is not None


@pytest.mark.parametrize("mode", ["astar", "ompl"])
def test_planned_mode_at_target_arrives_without_scanning(mode):
    nav = make_navigator(NavigationConfig(mode=mode), np.random.default_rng(0))
    nav.set_ordering([0, 1, 2, 3])
    obs = Observation(
        0.0,
        np.zeros(3),
        np.full(8, 8.0),
        np.linspace(-math.pi, math.pi, 8, endpoint=False),
        np.array([[0.5, 0.0]]),
        np.array([0]),
    )
    cmd = nav.step(obs)
    assert cmd.arrived and cmd.target_id == 0 and (cmd.vx, cmd.vy, cmd.wz) == (0.0, 0.0, 0.0)
    obs.item_positions = np.array([[3.0, 0.0]])
    cmd = nav.step(obs)
    assert cmd.state == "scan" and cmd.wz > 0  # a new leg starts with the turn in place


def test_items_in_odometry_frame():
    world = np.array([[2.0, 1.0]])
    same = items_in_odometry_frame((0.0, 0.0, 0.3), (0.0, 0.0, 0.3), world)
    np.testing.assert_allclose(same, world)
    shifted = items_in_odometry_frame((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), world)
    np.testing.assert_allclose(shifted, [[3.0, 1.0]])
    rotated = items_in_odometry_frame((0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), world)
    np.testing.assert_allclose(rotated, [[-1.0, 2.0]], atol=1e-12)


def test_observation_validation():
    nav = make_navigator(NavigationConfig(), np.random.default_rng(0))
    with pytest.raises(FiascoError, match="classes"):
        nav.step(
            Observation(0.0, np.zeros(3), np.ones(4), np.zeros(4), np.zeros((2, 2)), np.zeros(3))
        )
    with pytest.raises(FiascoError, match="pose"):
        nav.step(Observation(0.0, np.array([np.nan, 0, 0]), np.ones(4), np.zeros(4)))


# ------------------------------------------------------------------ prior map


def test_prior_map_virtual_scan_matches_ray_cast():
    from fiasco_sim.navigation.prior_map import PriorMap, merge_scans

    boxes = [(2.0, 0.0, 0.5, 0.5), (0.0, 3.0, 1.0, 0.2, math.pi / 4)]
    prior = PriorMap(boxes, bounds=(-5, -5, 5, 5))
    world = DiscWorld(boxes, (-9, -9, 9, 9))
    pose = np.array([0.0, 0.0, 0.3])
    virtual = prior.virtual_scan(pose, world.angles, 8.0)
    agree = np.abs(virtual - world.scan(pose)) <= 0.05
    assert (
        agree.mean() >= 0.95
    )  # grazing beams may differ: the reference grows boxes by half a cell
    assert (virtual < 8.0).sum() >= 10
    assert prior.virtual_scan(pose, np.array([-0.3]), 8.0)[0] == pytest.approx(
        1.5, abs=1e-9
    )  # along +x
    assert prior.virtual_scan((2.0, 0.0, 0.0), world.angles, 8.0).max() == 0.0  # inside a box
    real = np.full(world.angles.shape, 3.0)
    real[0] = np.nan  # an invalid reading defers to the map
    merged = merge_scans(real, virtual)
    np.testing.assert_array_equal(merged[1:], np.minimum(3.0, virtual[1:]))
    assert merged[0] == virtual[0]


def test_prior_map_skips_boxes_above_the_robot_and_builds_a_grid():
    from types import SimpleNamespace

    from fiasco_sim.navigation.prior_map import PriorMap

    lintel = SimpleNamespace(center=(0.0, 0.0, 2.3), half=(1.0, 0.1, 0.2), yaw=0.0)
    wall = SimpleNamespace(center=(0.0, 2.0, 1.2), half=(3.0, 0.1, 1.2), yaw=0.0)
    prior = PriorMap([lintel, wall], bounds=(-3, -3, 3, 3))
    assert len(prior) == 1
    grid = prior.grid(0.1, 0.2)
    assert grid.is_free_world(np.array([[0.0, 0.0]]))[0]
    assert not grid.is_free_world(np.array([[0.0, 2.0], [0.0, 1.75]])).any()
    grid.state[:] = 0  # callers get a copy
    assert prior.grid(0.1, 0.2).is_free_world(np.array([[0.0, 0.0]]))[0]
    with pytest.raises(FiascoError, match="bounds"):
        PriorMap([], bounds=(1, 1, 0, 0))


# ------------------------------------------------------ closed loop (navigation.episode)


class DiscRobot:
    """A :class:`DiscWorld` behind navigation's ``LegRobot`` interface (odometry = truth +
    ``offset``)."""

    def __init__(self, world, pose, offset=(0.0, 0.0)):
        self.world, self.pose, self.offset = (
            world,
            np.array(pose, dtype=float),
            np.array(offset, dtype=float),
        )
        self.time, self.command, self.scans = 0.0, (0.0, 0.0, 0.0), 0

    def true_pose(self):
        return self.pose.copy()

    def odometry_pose(self):
        return self.pose + [self.offset[0], self.offset[1], 0.0]

    def range_scan(self):
        self.scans += 1
        return self.world.scan(self.pose), self.world.angles.copy()

    def set_base_velocity(self, vx, vy, wz):
        self.command = (vx, vy, wz)

    def step_control(self):
        from types import SimpleNamespace

        self.pose = self.world.move(
            self.pose, SimpleNamespace(vx=self.command[0], vy=self.command[1], wz=self.command[2])
        )
        self.time += self.world.dt

    def collision_count(self):
        return self.world.collisions


def test_scan_turn_sweeps_once_in_place_and_the_planned_modes_use_it():
    from fiasco_sim.navigation.episode import scan_turn
    from fiasco_sim.navigation.path_following import ScanTurn

    robot = DiscRobot(DiscWorld(ROOM, (-3.2, -3.2, 3.2, 3.2)), (0.5, -0.5, 0.3))
    moved = []
    turn = scan_turn(robot, 1.2, on_step=lambda obs, cmd, m: moved.append((obs, cmd, m)))
    assert turn.done and 2 * math.pi <= turn.turned < 2 * math.pi + 1.2 * robot.world.dt + 1e-9
    # one scan per control step, the last one recorded before the final step
    assert (
        len(turn.scans)
        == len(moved)
        == robot.scans
        == math.ceil(2 * math.pi / (1.2 * robot.world.dt)) + 1
    )
    assert all(obs is None and cmd is None and m == 0.0 for obs, cmd, m in moved)
    assert np.allclose(robot.pose[:2], (0.5, -0.5)) and robot.command == (0.0, 0.0, 0.0)
    # a pinned base gives up after 2.5 turns' worth of time
    pinned = DiscRobot(DiscWorld(ROOM, (-3.2, -3.2, 3.2, 3.2)), (0.0, 0.0, 0.0))
    pinned.step_control = lambda: setattr(pinned, "time", pinned.time + pinned.world.dt)
    turn = scan_turn(pinned, 1.2)
    assert not turn.done and turn.turned == 0.0
    assert pinned.time == pytest.approx(ScanTurn(1.2).time_limit, abs=pinned.world.dt)
    with pytest.raises(FiascoError, match="scan turn speed"):
        ScanTurn(0.0)
    # the planned navigator scans with the same ScanTurn: "scan" until 2π is swept
    nav = make_navigator(NavigationConfig(mode="astar"), np.random.default_rng(0))
    nav.set_ordering([0])
    states, yaw = [], 0.0
    while True:
        obs = Observation(
            len(states) * 0.1,
            np.array([0.0, 0.0, yaw]),
            np.full(8, 5.0),
            np.linspace(-math.pi, math.pi, 8, endpoint=False),
            np.array([[3.0, 0.0]]),
            np.array([0]),
        )
        cmd = nav.step(obs)
        states.append(cmd.state)
        if cmd.state != "scan":
            break
        yaw += cmd.wz * 0.1
    assert states.count("scan") == math.ceil(2 * math.pi / (1.2 * 0.1))


def test_relocation_goal_is_seeded_known_free_and_in_the_ring():
    from fiasco_sim.navigation.episode import RELOCATION_RANGE, relocation_goal, scan_turn

    cfg = NavigationConfig(robot_radius=0.25)
    robot = DiscRobot(DiscWorld(ROOM + TABLE, (-3.2, -3.2, 3.2, 3.2)), (-1.5, 0.0, 0.0))
    turn = scan_turn(robot, cfg.scan_turn_speed)
    here = robot.odometry_pose()
    goals = [relocation_goal(turn.scans, here, cfg, np.random.default_rng(s)) for s in range(12)]
    again = relocation_goal(turn.scans, here, cfg, np.random.default_rng(3))
    assert np.array_equal(goals[3], again)
    assert len({tuple(g) for g in goals}) > 6  # drawn, not one fixed point
    lo, hi = RELOCATION_RANGE
    for g in goals:
        d = float(np.hypot(*(g - here[:2])))
        assert lo - 1e-9 <= d <= hi + 1e-9
        assert robot.world.footprint_clear(g)  # scan-known free space, clear of walls and table
    # a 2 m room holds nothing 1.5 m away: the fallback ring (>= 0.5 m)
    small = [
        (0.0, 1.0, 1.0, 0.05),
        (0.0, -1.0, 1.0, 0.05),
        (1.0, 0.0, 0.05, 1.0),
        (-1.0, 0.0, 0.05, 1.0),
    ]
    robot = DiscRobot(DiscWorld(small, (-1.2, -1.2, 1.2, 1.2)), (0.0, 0.0, 0.0))
    turn = scan_turn(robot, cfg.scan_turn_speed)
    g = relocation_goal(turn.scans, robot.odometry_pose(), cfg, np.random.default_rng(0))
    assert g is not None and 0.5 <= np.hypot(*g) < 1.5


@pytest.mark.parametrize("mode", ["potential_field", "astar"])
def test_relocate_and_navigate_to_stop_within_reach(mode):
    from fiasco_sim.navigation.episode import navigate_to, relocate

    cfg = NavigationConfig(mode=mode, robot_radius=0.25, d_far=12.0, cell_size=0.05)
    # odometry is off by a fixed 0.3 m: an odometry goal is reached by odometry, a world target by
    # truth
    robot = DiscRobot(DiscWorld(ROOM, (-3.2, -3.2, 3.2, 3.2)), (-1.0, 0.0, 0.0), offset=(0.3, 0.0))
    nav = make_navigator(cfg, np.random.default_rng(0))
    nav.set_ordering([0, 1])
    driven = []
    start = robot.odometry_pose()[:2]
    leg = relocate(
        robot, nav, np.random.default_rng(1), 0, 60.0, on_step=lambda o, c, m: driven.append(m)
    )
    assert leg is not None and leg.believed_arrival and leg.collisions == 0
    assert sum(driven) == pytest.approx(leg.distance_driven)  # the turn in place drove nothing
    reach = max(cfg.arrival_tolerance, 0.3)
    moved = float(np.hypot(*(robot.odometry_pose()[:2] - start)))
    assert 1.5 - reach <= moved <= 4.0 + reach  # it went to a spot in the relocation ring
    nav.reset(robot.odometry_pose(), robot.time)
    target = np.array([2.0, 1.5])
    leg = navigate_to(robot, nav, 7, target, 0, 60.0, reach=cfg.d_close)
    assert leg.believed_arrival and leg.reached and leg.target_id == 7
    assert leg.true_distance <= cfg.d_close and robot.command == (0.0, 0.0, 0.0)
    assert leg.odometry_error == pytest.approx(0.3)


def _from_boxes_whole_grid(boxes, bounds, cell):
    """The per-box test on every cell of the grid (reference for the windowed one)."""
    grid = OccupancyGrid.from_boxes([], bounds, cell)
    cx, cy = grid.cell_centers()
    for b in boxes:
        yaw = b[4] if len(b) == 5 else 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        lx = (cx - b[0]) * c + (cy - b[1]) * s
        ly = -(cx - b[0]) * s + (cy - b[1]) * c
        grow = 0.5 * cell * (abs(c) + abs(s))
        grid.state[(np.abs(lx) <= b[2] + grow) & (np.abs(ly) <= b[3] + grow)] = OCCUPIED
    return grid.state


def test_from_boxes_windows_equal_the_whole_grid_test():
    rng = np.random.default_rng(4)
    bounds = (-3.0, -2.0, 4.0, 5.0)
    for cell in (0.05, 0.1, 0.25):
        boxes = [
            (*rng.uniform(-4.0, 6.0, 2), *rng.uniform(0.0, 0.8, 2), float(rng.uniform(-3.2, 3.2)))
            for _ in range(40)
        ]
        boxes += [(0.0, 0.0, 0.01, 2.0), (1.0, 1.0, 0.3, 0.2)]  # thinner than a cell; no yaw
        got = OccupancyGrid.from_boxes(boxes, bounds, cell).state
        np.testing.assert_array_equal(got, _from_boxes_whole_grid(boxes, bounds, cell))
        assert (got == OCCUPIED).any() and (got == FREE).any()


def test_goal_near_is_the_nearest_free_cell_of_the_whole_grid():
    nav = make_navigator(NavigationConfig(mode="astar"), np.random.default_rng(0))
    rng = np.random.default_rng(2)
    for trial in range(30):
        grid = OccupancyGrid((-2.0, -1.0), (60, 45), 0.1, robot_radius=0.0)
        grid.state[:] = OCCUPIED
        if trial % 3:  # a few free cells, far apart (the search has to grow), ties on a lattice
            grid.state[rng.integers(0, 60, 6), rng.integers(0, 45, 6)] = FREE
        target = rng.uniform([-5.0, -4.0], [7.0, 6.0])  # also outside the grid
        robot = np.array([100.0, 100.0])
        got = nav.context.goal_near(grid, target, robot)
        cx, cy = grid.cell_centers()
        dist = np.hypot(cx - target[0], cy - target[1]).ravel()
        idx = np.flatnonzero(~grid.blocked.ravel())
        if idx.size == 0:
            assert got is None
            continue
        k = idx[int(np.argmin(dist[idx]))]
        np.testing.assert_array_equal(got, [cx.ravel()[k], cy.ravel()[k]])


def test_path_follower_projection_on_a_window_equals_the_whole_path():
    """The follower projects onto the segments near its progress only; the progress it finds
    equals the projection onto every segment with the forward window mask (long A* paths)."""

    def whole(f, p):
        a, d = f.path[:-1], f.path[1:] - f.path[:-1]
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.maximum(f.seg_len**2, 1e-18), 0.0, 1.0)
        dist = np.hypot(*(a + t[:, None] * d - p).T)
        s = f.cum[:-1] + t * f.seg_len
        window = (s >= f.progress - 1e-9) & (s <= f.progress + 2.0 * f.lookahead + 1.0)
        return (
            f.progress
            if not window.any()
            else max(f.progress, float(s[int(np.argmin(np.where(window, dist, np.inf)))]))
        )

    rng = np.random.default_rng(3)
    for _ in range(20):
        path = np.cumsum(
            rng.normal(0.0, 0.08, (400, 2)), axis=0
        )  # a long wiggly path, doubling back
        f = PathFollower(path, 0.5, 1.0, 0.35, 0.1)
        pose = np.array([*path[0], 0.0])
        for _ in range(150):
            p = pose[:2] + rng.normal(0.0, 0.05, 2)
            want = whole(f, p)
            assert f._project(p) == want
            cmd = f.command((p[0], p[1], pose[2]))
            assert f.progress == want
            if cmd.arrived:
                break
            pose = np.array([*(p + 0.1 * np.array([cmd.vx, cmd.vy])), pose[2]])
        assert f.progress > 0.5


def test_blocked_after_scans_on_a_known_grid_equals_the_distance_transform():
    """A known grid (the prior map's) keeps its inflated mask while scans only add obstacle
    cells; the cells they add are stamped in. The mask equals a fresh distance transform."""
    rng = np.random.default_rng(6)
    for cell, radius in ((0.05, 0.42), (0.1, 0.35), (0.25, 0.0)):
        boxes = [
            (*rng.uniform(-3.0, 3.0, 2), *rng.uniform(0.05, 0.5, 2), float(rng.uniform(-3, 3)))
            for _ in range(12)
        ]
        base = OccupancyGrid.from_boxes(boxes, (-4.0, -4.0, 4.0, 4.0), cell, robot_radius=radius)
        base.blocked  # noqa: B018  (cached, as PriorMap.grid does)
        grid = base.copy()
        for k in range(6):
            pose = (*rng.uniform(-3.0, 3.0, 2), float(rng.uniform(-3, 3)))
            d = rng.uniform(0.2, 9.0, 60)
            grid.integrate_scan(pose, d, np.linspace(-math.pi, math.pi, 60, endpoint=False), 8.0)
            if k % 2:
                fresh = OccupancyGrid(grid.origin, grid.shape, cell, radius)
                fresh.state[:] = grid.state
                np.testing.assert_array_equal(grid.blocked, fresh.blocked)
                np.testing.assert_array_equal(grid.clearance, fresh.clearance)
        assert (grid.state == OCCUPIED).sum() > (base.state == OCCUPIED).sum()
        assert (
            not base._pending and base.blocked.sum() < grid.blocked.sum()
        )  # the base is untouched
