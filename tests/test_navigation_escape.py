"""The planned local-minimum escape: back to the start around an L-shaped corner, then out
in a new direction (a kinematic disc robot driven by the Navigator, no MuJoCo)."""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.navigator import Observation
from fiasco_sim.navigation.prior_map import PriorMap
from fiasco_sim.navigation.registry import make_navigator

# An L: a wall along x = 2 (y in [-1, 3]) and one along y = 3 (x in [2, 6]); the pocket they
# form opens to the south-east. The straight line from the pocket to the start (0, 0)
# crosses the x = 2 wall, so a straight return gets stuck at the corner side of that wall.
WALLS = [(2.0, 1.0, 0.1, 2.0), (4.0, 3.0, 2.0, 0.1)]
BOUNDS = (-6.0, -6.0, 8.0, 6.0)
START = np.array([0.0, 0.0])
POCKET = np.array([3.5, 1.5])
ANGLES = np.linspace(-math.pi, math.pi, 60, endpoint=False)


def _clearance(p: np.ndarray) -> float:
    """Distance from p to the nearest wall box (negative inside)."""
    out = math.inf
    for cx, cy, hx, hy in WALLS:
        dx, dy = abs(p[0] - cx) - hx, abs(p[1] - cy) - hy
        outside = math.hypot(max(dx, 0.0), max(dy, 0.0))
        out = min(out, outside if (dx > 0 or dy > 0) else max(dx, dy))
    return out


def _drive(cfg: NavigationConfig, seconds: float, seed: int = 0):
    """Run the field with no items from the pocket; the start point is the origin."""
    prior = PriorMap(WALLS, bounds=BOUNDS)
    nav = make_navigator(cfg, np.random.default_rng(seed), prior_map=prior)
    nav.reset([START[0], START[1], 0.0], 0.0)
    x, y, yaw = POCKET[0], POCKET[1], 0.0
    dt, t = 0.1, 0.0
    trace, phases, min_clear = [], [], math.inf
    scan_far = np.full(ANGLES.shape, cfg.scan_max_range)  # the walls come from the prior map
    while t < seconds:
        cmd = nav.step(Observation(t, np.array([x, y, yaw]), scan_far, ANGLES))
        c, s = math.cos(yaw), math.sin(yaw)
        x += (c * cmd.vx - s * cmd.vy) * dt
        y += (s * cmd.vx + c * cmd.vy) * dt
        yaw += cmd.wz * dt
        t += dt
        trace.append((x, y))
        phases.append((cmd.escape_phase, nav.escape.state.heading, nav.escape.state.came_from))
        min_clear = min(min_clear, _clearance(np.array([x, y])) - 0.25)
    return nav, np.array(trace), phases, min_clear


def test_planned_escape_returns_around_the_corner_and_leaves_in_a_new_direction():
    cfg = NavigationConfig(explore=False, escape_time=5.0, escape_out_distance=4.0)
    nav, trace, phases, min_clear = _drive(cfg, 80.0)
    assert nav.counters["escapes"] >= 1 and nav.counters["escape_plans"] >= 2
    assert nav.counters["escape_plan_failures"] == 0
    assert min_clear > 0.0, "the 0.25 m robot touched a wall"
    ret = [k for k, p in enumerate(phases) if p[0] == "returning"]
    out = [k for k, p in enumerate(phases) if p[0] == "heading_out"]
    assert ret and out and ret[0] < out[0]
    first_out = [k for k in out if k < next((j for j in ret if j > out[0]), len(phases))]
    # the return ended at the start (not by its timeout)
    assert np.hypot(*(trace[out[0]] - START)) <= cfg.escape_radius + 0.1
    # heading out: away from the start, at least the exclusion angle from where it came from
    _, heading, came_from = phases[out[0]]
    assert abs(came_from - math.atan2(POCKET[1], POCKET[0])) < 0.2
    assert (
        abs(math.remainder(heading - came_from, 2 * math.pi))
        >= math.radians(cfg.escape_exclusion_deg) - 1e-9
    )
    leg_end = trace[first_out[-1]]
    assert np.hypot(*(leg_end - START)) > 2.0
    moved = math.atan2(leg_end[1], leg_end[0])
    assert abs(math.remainder(moved - came_from, 2 * math.pi)) > math.radians(30)


def test_straight_escape_is_trapped_by_the_corner():
    """The same situation with the straight-line return (the published behaviour): it never
    gets back to the start within the 60 s return cap."""
    cfg = NavigationConfig(explore=False, escape_time=5.0, escape_planned=False)
    nav, trace, phases, _ = _drive(cfg, 70.0)
    ret = [k for k, p in enumerate(phases) if p[0] == "returning"]
    assert ret, "the escape never started"
    assert np.hypot(*(trace[ret] - START).T).min() > 1.0
