"""Potential field: quartile tables, forces well defined everywhere, attraction, escape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.potential_field import (
    FORCE_TABLES,
    LocalMinimumEscape,
    item_force,
    obstacle_force,
    quartile_forces,
    quartile_of_rank,
)


def test_tables_match_design():
    assert FORCE_TABLES == {
        "attract_repulse": (-20, -10, 10, 20),
        "attract_ignore": (-20, -10, 0, 0),
        "mod1": (-20, -10, 5, 5),
        "mod2": (-20, -10, -5, -5),
        "mod3": (-20, -10, -10, -10),
        "attract_only": (-20, -20, -20, -20),
    }


@pytest.mark.parametrize(
    "n, sizes", [(4, [1, 1, 1, 1]), (41, [11, 10, 10, 10]), (81, [21, 20, 20, 20])]
)
@pytest.mark.parametrize("table", sorted(FORCE_TABLES))
def test_quartile_assignment(n, sizes, table):
    rng = np.random.default_rng(n)
    ordering = rng.permutation(np.arange(100, 100 + n))
    forces = quartile_forces(ordering, table)
    assert set(forces) == set(int(c) for c in ordering)
    values = FORCE_TABLES[table]
    start = 0
    for q, size in enumerate(sizes):
        for c in ordering[start : start + size]:
            assert forces[int(c)] == values[q]
        start += size
    # the middle class (rank n // 2) of an odd count is the last class of Q2
    if n % 2:
        assert quartile_of_rank(n)[n // 2] == 1
        assert forces[int(ordering[n // 2])] == values[1]


def test_quartile_bad_input():
    with pytest.raises(FiascoError, match="more than once"):
        quartile_forces([1, 2, 2, 3], "mod1")
    with pytest.raises(FiascoError, match="unknown force table"):
        quartile_forces([1, 2, 3, 4], "nope")
    assert list(quartile_of_rank(3)) == [0, 1, 2]


def test_item_force_direction_and_magnitude():
    robot = np.array([0.0, 0.0])
    f = item_force(robot, [[2.0, 0.0]], [-20.0], d_far=5.0)
    np.testing.assert_allclose(f, [10.0, 0.0])  # |f|/d towards the item
    f = item_force(robot, [[0.0, 4.0]], [10.0], d_far=5.0)
    np.testing.assert_allclose(f, [0.0, -2.5])  # repulsive: away
    f = item_force(robot, [[6.0, 0.0]], [-20.0], d_far=5.0)
    np.testing.assert_allclose(f, [0.0, 0.0])  # beyond d_far: ignored


def test_force_finite_at_zero_distance():
    f = item_force(
        [1.0, 1.0], [[1.0, 1.0], [1.0 + 1e-12, 1.0], [3.0, 1.0]], [-20.0, -20.0, -20.0], d_far=5.0
    )
    assert np.isfinite(f).all()
    assert np.linalg.norm(f) <= 20.0 / 1e-3 + 10.0
    o = obstacle_force(
        0.0, [0.0, 0.3, np.inf, np.nan, 0.1], [0.0, 1.0, 2.0, 3.0, 0.0], 1.0, 0.5, offset=0.3
    )
    assert np.isfinite(o).all()


def test_obstacle_force_pushes_away_and_independent_of_beam_count():
    for n in (36, 360):
        angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
        # a wall 0.5 m ahead (+x), nothing elsewhere
        d = np.where(np.abs(angles) < 0.3, 0.5 / np.cos(angles), 8.0)
        f = obstacle_force(0.0, d, angles, gain=1.0, influence=1.0)
        assert f[0] < 0 and abs(f[1]) < 1e-9 * max(1.0, abs(f[0])) + 1e-9
        if n == 36:
            f36 = f
    assert abs(f[0] - f36[0]) / abs(f36[0]) < 0.25


def drive_point(pos, velocity, dt):
    return pos + velocity * dt


def test_field_moves_point_robot_to_attractive_item():
    items = np.array([[4.0, 3.0], [-3.0, -2.0], [2.0, -4.0]])
    values = np.array([-20.0, 5.0, 5.0])
    pos = np.zeros(2)
    for _ in range(400):
        f = item_force(pos, items, values, d_far=10.0)
        v = f * (0.5 / max(np.linalg.norm(f), 1.0))
        pos = drive_point(pos, v, 0.05)
        if np.linalg.norm(pos - items[0]) < 0.3:
            break
    assert np.linalg.norm(pos - items[0]) < 0.3


def u_trap_distances(pos, angles):
    """Ray-cast a U-shaped wall open towards -x: walls x=1 (|y|<1), y=±1 (0<x<1)."""
    out = np.full(angles.shape, 8.0)
    for k, a in enumerate(angles):
        c, s = math.cos(a), math.sin(a)
        best = 8.0
        if abs(c) > 1e-12:
            t = (1.0 - pos[0]) / c
            if t > 0 and abs(pos[1] + t * s) <= 1.0:
                best = min(best, t)
        if abs(s) > 1e-12:
            for wy in (-1.0, 1.0):
                t = (wy - pos[1]) / s
                if t > 0 and 0.0 <= pos[0] + t * c <= 1.0:
                    best = min(best, t)
        out[k] = best
    return out


def test_escape_gets_point_robot_out_of_u_trap():
    goal = np.array([4.0, 0.0])  # behind the bottom of the U
    start = np.array([-2.0, 0.0])
    rng = np.random.default_rng(3)
    escape = LocalMinimumEscape(
        radius=0.3, limit=5.0, out_time=6.0, exclusion=math.radians(60), rng=rng
    )
    escape.reset(start, 0.0)
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    pos = start.copy()
    dt, t = 0.05, 0.0
    reached = False
    was_trapped = False
    for _ in range(6000):
        d = u_trap_distances(pos, angles)
        f_obs = obstacle_force(0.0, d, angles, gain=4.0, influence=0.45, offset=0.15)
        direction = escape.update(pos, t)
        f = (
            (direction + f_obs)
            if direction is not None
            else item_force(pos, [goal], [-20.0], 20.0) + f_obs
        )
        v = f * (0.5 / max(np.linalg.norm(f), 1.0))
        pos = pos + v * dt
        t += dt
        if 0.0 < pos[0] < 1.0 and abs(pos[1]) < 1.0:
            was_trapped = True
        assert not (0.95 <= pos[0] <= 1.05 and abs(pos[1]) <= 1.0), "drove through the wall"
        if np.linalg.norm(pos - goal) < 0.3:
            reached = True
            break
    assert was_trapped, "the field should first lead into the U"
    assert escape.state.count >= 1
    assert reached, f"never reached the goal; ended at {pos}"


def test_escape_new_direction_differs_from_the_one_it_came_from():
    rng = np.random.default_rng(0)
    escape = LocalMinimumEscape(
        radius=0.2, limit=1.0, out_time=1.0, exclusion=math.radians(60), rng=rng
    )
    for _ in range(50):
        escape.reset([0.0, 0.0], 0.0)
        stuck = np.array([3.0, 0.0])
        escape.update(stuck, 0.0)
        escape.update(stuck, 1.5)  # -> returning
        assert escape.state.phase == "returning"
        escape.update(np.array([0.0, 0.0]), 2.0)  # at start -> heading out
        assert escape.state.phase == "heading_out"
        diff = abs(math.remainder(escape.state.heading - 0.0, 2 * math.pi))
        assert diff >= math.radians(60) - 1e-9


def test_field_step_cost_is_small():
    import time

    rng = np.random.default_rng(0)
    items = rng.uniform(-10, 10, (120, 2))
    values = rng.choice([-20.0, -10.0, 5.0], 120)
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    d = rng.uniform(0.2, 8.0, 72)
    reps = 300
    t0 = time.perf_counter()
    for _ in range(reps):
        item_force([0.1, 0.2], items, values, 6.0)
        obstacle_force(0.3, d, angles, 4.0, 0.45, 0.3)
    per = (time.perf_counter() - t0) / reps
    assert per < 2e-3  # loose bound for a shared machine; the benchmark records the real figure


def test_class_force_values_lookup():
    from fiasco_sim.navigation.potential_field import class_force_values

    np.testing.assert_array_equal(
        class_force_values([3, 1, 7, 1], {1: -20.0, 3: 5.0}), [5.0, -20.0, 0.0, -20.0]
    )
    assert class_force_values([], {1: 2.0}).size == 0
    np.testing.assert_array_equal(class_force_values([2], {}, default=-1.0), [-1.0])
