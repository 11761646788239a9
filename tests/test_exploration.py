"""Exploration, the geodesic field, line of sight and the mode registry (kinematic robot on the
store's floor plan, no MuJoCo)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.exploration import Explorer, VisitMap
from fiasco_sim.navigation.geodesic import GeodesicField
from fiasco_sim.navigation.navigator import Observation
from fiasco_sim.navigation.prior_map import PriorMap
from fiasco_sim.navigation.registry import MODES, make_navigator
from fiasco_sim.world.layouts import store_plan
from fiasco_sim.world.sight import WallOcclusion

ANGLES = np.linspace(-math.pi, math.pi, 60, endpoint=False)


@pytest.fixture(scope="module")
def store():
    plan = store_plan(120)
    xmin, ymin, xmax, ymax = plan.bounds
    prior = PriorMap(list(plan.walls) + list(plan.furniture), bounds=(xmin, ymin, xmax, ymax))
    return plan, prior


def _inside(building, xy) -> bool:
    c, s = math.cos(-building.yaw), math.sin(-building.yaw)
    dx, dy = xy[0] - building.center[0], xy[1] - building.center[1]
    lx, ly = c * dx - s * dy, s * dx + c * dy
    return abs(lx) < building.half[0] and abs(ly) < building.half[1]


NO_ITEMS, NO_CLASSES = np.zeros((0, 2)), np.zeros(0, dtype=np.int64)


def _move(pose, cmd, dt):
    """Hold the robot-frame command ``cmd`` for ``dt`` on a kinematic holonomic base (in place)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    pose += np.array([(c * cmd.vx - s * cmd.vy) * dt, (s * cmd.vx + c * cmd.vy) * dt, cmd.wz * dt])


def _drive(nav, pose, seconds, items=NO_ITEMS, classes=NO_CLASSES, dt=0.1, t0=0.0):
    """Integrate the commands of ``nav`` on a kinematic holonomic robot (scan: far everywhere,
    the prior map's virtual scan supplies the walls). Returns poses, commands and states."""
    pose = np.asarray(pose, dtype=float).copy()
    poses, cmds = [], []
    t = t0
    far = np.full(ANGLES.shape, nav.config.scan_max_range)
    while t < t0 + seconds:
        cmd = nav.step(Observation(t, pose.copy(), far, ANGLES, items, classes))
        cmds.append(cmd)
        _move(pose, cmd, dt)
        t += dt
        poses.append(pose.copy())
    return np.array(poses), cmds


def test_robot_with_nothing_attracting_leaves_the_building_it_knows_for_an_unvisited_one(store):
    plan, prior = store
    nav = make_navigator(NavigationConfig(), np.random.default_rng(0), prior_map=prior)
    home = plan.buildings[0]
    start = np.array([home.center[0], home.center[1], 0.0])
    nav.reset(start, 0.0)
    # it has already spent a long time all over its own building
    cx, cy = home.center
    for x in np.linspace(cx - 5, cx + 5, 11):
        for y in np.linspace(cy - 5, cy + 5, 11):
            nav.explorer.record((x, y), 5.0)
    poses, cmds = _drive(nav, start, 150.0)
    states = {c.state for c in cmds}
    assert "explore" in states and "escape" not in states
    others = [b for b in plan.buildings if b.id != home.id]
    reached = [any(_inside(b, p[:2]) for p in poses) for b in others]
    assert any(reached), "the robot never entered another building"
    assert nav.counters["explore_goals"] >= 1
    assert nav.time_in_state["explore"] > 100.0


def test_visit_map_and_goal_choice():
    visits = VisitMap((0.0, 0.0), (20, 4), 1.0, 1.0)
    visits.add((2.5, 2.5), 3.0)
    assert visits.counts[2, 2] == 3.0 and visits.counts[3, 2] == 3.0 and visits.counts[3, 3] == 0.0
    free = np.ones((20, 4), dtype=bool)
    free[10, :3] = False  # a wall with a gap at the top
    visits = VisitMap((0.0, 0.0), (20, 4), 1.0, 3.0)
    ex = Explorer(visits, free, np.random.default_rng(0), distance_cost=0.1)
    for x in range(0, 10):
        ex.record((x + 0.5, 1.5), 10.0)  # the left part is well known
    goal = ex.choose_goal((5.0, 1.5))
    assert goal is not None and goal[0] > 10.0  # beyond the wall, through the gap
    a = Explorer(visits, free, np.random.default_rng(3), 0.1).choose_goal((5.0, 1.5))
    b = Explorer(visits, free, np.random.default_rng(3), 0.1).choose_goal((5.0, 1.5))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(FiascoError, match="free mask"):
        Explorer(visits, free[:5], np.random.default_rng(0), 0.1)


def test_geodesic_source_pulls_around_a_wall_towards_the_door():
    # a wall at x = 0 from beyond the map's lower edge up to y = 3; the door is above y = 3
    prior = PriorMap([(0.0, -1.75, 0.1, 4.75)], bounds=(-6.0, -6.0, 6.0, 6.0))
    fine = prior.grid(0.1, 0.4)
    field = GeodesicField.over_area(fine.is_free_world, fine.extent, 0.25, 1.0)
    robot, item = np.array([-2.0, -2.0]), np.array([2.0, -2.0])
    unit, dist = field.directions(robot, np.array([7]), item[None, :])
    assert unit[0, 1] > 0.5  # up towards the door, not into the wall (+x)
    # around the wall's end (y = 3 + inflation) and back: far longer than the straight 4 m
    assert 10.0 < dist[0] < 14.0
    unit2, dist2 = field.directions(np.array([2.0, 0.0]), np.array([7]), item[None, :])
    assert unit2[0, 1] < -0.9 and dist2[0] == pytest.approx(2.0, abs=0.3)  # open line: straight


def test_visit_map_window_add_equals_the_per_cell_stamp():
    vm = VisitMap((-2.0, -1.0), (30, 20), 0.25, 1.1)
    ref = np.zeros(vm.shape)
    di, dj = np.meshgrid(np.arange(-5, 6), np.arange(-5, 6), indexing="ij")
    inside = np.hypot(di, dj) * 0.25 <= 1.1 + 1e-9
    rng = np.random.default_rng(1)
    for _ in range(300):  # near and past every edge
        xy, sec = rng.uniform([-4.0, -3.0], [8.5, 6.0]), float(rng.uniform(0.01, 0.3))
        vm.add(xy, sec)
        ci, cj = vm.cell_of(xy)
        i, j = di[inside] + ci, dj[inside] + cj
        ok = (i >= 0) & (i < 30) & (j >= 0) & (j < 20)
        ref[i[ok], j[ok]] += sec
    np.testing.assert_array_equal(vm.counts, ref)
    assert (ref > 0).mean() > 0.5


def _directions_one_by_one(field, robot, item_ids, positions):
    """The per-item loop :meth:`GeodesicField.directions` replaced (reference for exactness)."""
    pos = np.asarray(robot, dtype=np.float64)[:2]
    pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    delta = pts - pos
    euclid = np.hypot(delta[:, 0], delta[:, 1])
    unit, dist = delta / np.maximum(euclid, 1e-9)[:, None], euclid.copy()
    nx, ny = field.free.shape
    ci = int(math.floor((pos[0] - field.origin[0]) / field.cell))
    cj = int(math.floor((pos[1] - field.origin[1]) / field.cell))
    if not (0 <= ci < nx and 0 <= cj < ny):
        return unit, dist
    wi, wj = field._win[0] + ci, field._win[1] + cj
    ok = (wi >= 0) & (wi < nx) & (wj >= 0) & (wj < ny)
    wi, wj = wi[ok], wj[ok]
    step = np.hypot(field._cx[wi, wj] - pos[0], field._cy[wi, wj] - pos[1])
    for k, (iid, p) in enumerate(zip(item_ids, pts, strict=True)):
        if euclid[k] <= field.reach:
            continue
        f = field._field(int(iid), p)
        here = float(f[ci, cj])
        if here <= field.cell:
            continue
        cand = f[wi, wj] + step
        j = int(np.argmin(cand))
        best = float(cand[j])
        if not math.isfinite(best):
            dist[k] = math.inf if not math.isfinite(here) else here + field.reach
            continue
        to = np.array([field._cx[wi[j], wj[j]] - pos[0], field._cy[wi[j], wj[j]] - pos[1]])
        unit[k] = to / max(float(np.hypot(*to)), 1e-9)
        dist[k] = min(best, here if math.isfinite(here) else best) + field.reach
    return unit, dist


def test_geodesic_directions_of_many_items_equal_the_one_by_one_computation(store):
    plan, prior = store
    fine = prior.grid(0.1, 0.4)
    field = GeodesicField.over_area(fine.is_free_world, fine.extent, 0.25, 1.0)
    rng = np.random.default_rng(0)
    items = np.array([p.center[:2] for p in plan.places])
    xmin, xmax, ymin, ymax = plan.bounds
    unreachable = 0
    for _ in range(40):
        robot = rng.uniform([xmin, ymin], [xmax, ymax])
        pick = rng.choice(len(items), size=12, replace=False)
        pts = items[pick] + rng.normal(0.0, 0.1, (12, 2))  # believed positions move: fields rebuilt
        got = field.directions(robot, pick, pts)
        want = _directions_one_by_one(field, robot, pick, pts)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        unreachable += int(np.isinf(got[1]).sum())
    assert unreachable > 0  # robots inside shelves/walls were part of the test
    with pytest.raises(FiascoError, match="unique"):
        field.directions((0.0, 0.0), np.array([3, 3]), items[[3, 3]])


def test_line_of_sight_blocked_by_walls_not_by_lintels():
    from types import SimpleNamespace

    wall = SimpleNamespace(center=(0.0, 0.0, 1.2), half=(0.1, 2.0, 1.2), yaw=0.0)
    lintel = SimpleNamespace(center=(0.0, 5.0, 2.3), half=(0.1, 1.0, 0.2), yaw=0.0)
    occ = WallOcclusion([wall, lintel])
    assert len(occ) == 1
    seen = occ.visible((-3.0, 0.0), np.array([[3.0, 0.0], [3.0, 5.0], [-1.0, 1.0], [3.0, 6.0]]))
    assert seen.tolist() == [False, True, True, True]


@pytest.mark.parametrize("mode", ["potential_field", "astar", "ompl", "hybrid"])
def test_every_mode_through_the_one_interface(store, mode):
    _, prior = store
    assert set(MODES) == {"potential_field", "astar", "ompl", "hybrid"}
    cfg = NavigationConfig(mode=mode, planner_time=0.2)
    runs = []
    for _ in range(2):
        nav = make_navigator(cfg, np.random.default_rng(5), prior_map=prior)
        assert isinstance(nav.mode, MODES[mode])
        nav.set_ordering([0, 1, 2, 3])
        nav.reset((0.0, 0.0, 0.0), 0.0)
        items = np.array([[3.0, 0.5], [-2.0, -2.0]])
        poses, cmds = _drive(nav, (0.0, 0.0, 0.0), 30.0, items, np.array([0, 3]))
        for c in cmds:
            assert math.hypot(c.vx, c.vy) <= cfg.max_linear_speed + 1e-9
            assert abs(c.wz) <= max(cfg.max_angular_speed, cfg.scan_turn_speed) + 1e-9
        runs.append(np.array([(c.vx, c.vy, c.wz) for c in cmds]))
        arrived = [c for c in cmds if c.arrived]
        assert arrived, f"{mode} never arrived at the attracting item"
    if mode != "ompl":  # OMPL is seeded once per process: repeatable only across processes
        np.testing.assert_array_equal(runs[0], runs[1])
    # at the item: a planned mode stops (zero command)
    if mode in ("astar", "ompl"):
        stop = next(c for c in cmds if c.arrived)
        assert (stop.vx, stop.vy, stop.wz) == (0.0, 0.0, 0.0)


def test_unknown_mode_is_a_clear_error():
    cfg = NavigationConfig()
    object.__setattr__(cfg, "mode", "teleport")
    with pytest.raises(FiascoError, match="unknown navigation mode 'teleport'"):
        make_navigator(cfg, np.random.default_rng(0))


def _collect(nav, pose, seconds, items, classes, dt=0.1):
    """Drive ``nav`` kinematically (as :func:`_drive`) among attracting ``items``; an item within
    d_close is collected and leaves the observation, as in the interval protocol. Returns the
    number collected and the seconds spent escaping."""
    pose = np.asarray(pose, dtype=float).copy()
    left = np.ones(len(items), dtype=bool)
    far = np.full(ANGLES.shape, nav.config.scan_max_range)
    t, escaping = 0.0, 0.0
    while t < seconds and left.any():
        ids = np.flatnonzero(left)
        cmd = nav.step(Observation(t, pose.copy(), far, ANGLES, items[ids], classes[ids], ids))
        escaping += dt if cmd.state == "escape" else 0.0
        _move(pose, cmd, dt)
        t += dt
        left &= np.hypot(*(items - pose[:2]).T) > nav.config.d_close
    return int((~left).sum()), escaping


def test_strongest_source_field_collects_without_the_stalls_of_the_summed_pulls(
    store,
):
    # from a container's approach point, six other containers of its building attract; summed,
    # their path pulls can point into a cabinet and balance the scan's repulsion (a local
    # minimum the escape must break); the strongest source's free path has no minimum
    plan, prior = store
    centers = np.array([p.center[:2] for p in plan.places])
    approach = np.array([p.approach[:2] for p in plan.places])
    building = np.arange(len(plan.places)) * 4 // len(plan.places)
    rng = np.random.default_rng(0)
    escaping: dict[str, list[float]] = {"sum": [], "strongest": []}
    for _ in range(8):
        members = np.flatnonzero(building == rng.integers(4))
        here = members[rng.integers(len(members))]
        pick = rng.choice(np.setdiff1d(members, [here]), size=6, replace=False)
        values = rng.choice([-20.0, -10.0], size=6)
        collected = {}
        for attraction in escaping:
            cfg = NavigationConfig(field_attraction=attraction, d_far=12.0)
            nav = make_navigator(
                cfg,
                np.random.default_rng(0),
                prior_map=prior,
                forces={int(c): v for c, v in zip(pick, values, strict=True)},
            )
            collected[attraction], esc = _collect(
                nav, (*approach[here], 0.0), 90.0, centers[pick], pick
            )
            escaping[attraction].append(esc)
        assert collected["strongest"] >= 5 and collected["strongest"] >= collected["sum"] - 1
    assert max(escaping["strongest"]) == 0.0
    assert sum(e > 0 for e in escaping["sum"]) >= 1  # the stalls this setting removes


def test_strongest_source_field_weighs_repulsion_against_the_summed_attraction():
    # six wanted containers 5 m ahead, five repelling ones (mod1's +5) 4 m ahead in an open
    # room: the summed pull (6 × 20/5) beats the repulsion (5 × 5/4), the one strongest pull
    # (20/5) alone would not; following the strongest source must keep the table's balance
    prior = PriorMap([], bounds=(-12.0, -12.0, 12.0, 12.0))
    wanted = np.array([[5.0, y] for y in np.linspace(-1.0, 1.0, 6)])
    unwanted = np.array([[4.0, y] for y in np.linspace(-0.8, 0.8, 5)])
    items = np.vstack([wanted, unwanted])
    ids = np.arange(len(items))
    forces = {int(i): (-20.0 if i < len(wanted) else 5.0) for i in ids}
    far = np.full(ANGLES.shape, 10.0)
    obs = Observation(0.0, np.zeros(3), far, ANGLES, items, ids, ids)
    for attraction in ("strongest", "sum"):
        nav = make_navigator(
            NavigationConfig(force_table="mod1", field_attraction=attraction),
            np.random.default_rng(0),
            prior_map=prior,
            forces=forces,
        )
        cmd = nav.step(obs)
        assert cmd.state == "field" and cmd.item_force[0] > 0.0 and cmd.vx > 0.0, attraction


def test_field_attraction_is_validated():
    from fiasco_sim.experiment.runner import resolve

    with pytest.raises(
        ConfigError, match="navigation.field_attraction: must be one of 'strongest', 'sum'"
    ):
        resolve("store_procedural", ["navigation.field_attraction=mean"])
