"""Closed-loop navigation on a simulated robot: drive legs, scan turns and relocations.

Works with any :class:`~fiasco_sim.contracts.Robot` (``time``, ``true_pose()``,
``odometry_pose()``, ``range_scan()``, ``set_base_velocity``, ``step_control()``,
``collision_count()``): ``RobotSim`` or the protocols' ``SimEnvironment``, so this module
never imports MuJoCo. The
navigator only sees odometry: the pose, and the target sensed relative to the true pose but
placed in the odometry frame (:func:`items_in_odometry_frame`). The true pose only scores
the outcome.

The protocols drive the robot only through these functions: :func:`navigate_to` (one leg
to an item or an odometry point), :func:`scan_turn` (one turn in place recording scans, the
same :class:`~fiasco_sim.navigation.path_following.ScanTurn` the planned modes use) and
:func:`relocate` (scan turn, :func:`relocation_goal`, leg: the request protocol's move to a
new search spot).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.contracts import Robot
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.navigator import (
    NavCommand,
    Navigator,
    Observation,
    items_in_odometry_frame,
)
from fiasco_sim.navigation.occupancy import OccupancyGrid
from fiasco_sim.navigation.path_following import ScanTurn

#: A relocation's end point lies this far from the robot (m), inside known-free space.
RELOCATION_RANGE = (1.5, 4.0)
#: If no known-free cell lies in that ring, the nearest ring this far out (m) is used.
RELOCATION_FALLBACK = 0.5


#: Called after every control step: (observation, command, true distance moved in m); the
#: observation and command are None during a scan turn.
StepHook = Callable[[Observation | None, NavCommand | None, float], None]


@dataclass
class LegOutcome:
    """One navigation leg to a target, scored with the true pose."""

    target_id: int
    # the leg's stop rule fired: the navigator said "arrived" (or, with ``reach``, within reach)
    believed_arrival: bool
    true_distance: float  # true robot centre to target (m) at the end
    reached: bool  # true_distance <= d_close
    time: float  # simulated seconds
    distance_driven: float  # true path length (m)
    collisions: int
    escapes: int
    plans: int
    odometry_error: float  # |odometry − true| position at the end (m)


def control_step(robot: Robot, command: Sequence[float]) -> float:
    """Hold a robot-frame command ``(vx, vy, wz)`` for one control period; the true distance moved
    (m)."""
    before = robot.true_pose()
    robot.set_base_velocity(*command)
    robot.step_control()
    after = robot.true_pose()
    return float(math.hypot(after[0] - before[0], after[1] - before[1]))


def navigate_to(
    sim: Robot,
    nav: Navigator,
    target_id: int,
    target_world: Vector,
    target_class: int,
    max_time: float = 120.0,
    on_step: StepHook | None = None,
    *,
    reach: float | None = None,
    odometry_target: bool = False,
) -> LegOutcome:
    """Drive one leg towards a target until the stop rule fires or ``max_time`` runs out.

    The navigator sees only the target, as an item source of ``target_class`` (it must be
    attractive in ``nav.forces`` for the field to pull) and as its explicit target. Stop
    rule: by default the navigator's own arrival (odometry); with ``reach``, the robot's
    distance to the target checked before every step — the true distance for a world
    target, the odometry distance when ``odometry_target`` (the target is then a point in
    the odometry frame, e.g. from :func:`relocation_goal`). The navigator is not reset.
    """
    d_close = nav.config.d_close
    target = np.asarray(target_world, dtype=np.float64)[:2]
    t0 = sim.time
    deadline = t0 + max_time
    c0 = sim.collision_count()
    counters0 = dict(nav.counters)
    driven = 0.0
    believed = False
    classes = np.array([target_class], dtype=np.int64)
    ids = np.array([target_id])
    while sim.time < deadline:
        true = sim.true_pose()
        odom = sim.odometry_pose()
        if odometry_target:
            target_odom = target[None, :]
        else:
            target_odom = items_in_odometry_frame(true, odom, target[None, :])
        if reach is not None:
            here = odom if odometry_target else true
            if float(np.hypot(*(here[:2] - target))) <= reach:
                believed = True
                break
        d, a = sim.range_scan()
        obs = Observation(sim.time, odom, d, a, target_odom, classes, ids)
        cmd = nav.step(obs, target=(target_id, target_odom[0]))
        if reach is None and cmd.arrived:
            believed = True
            break
        moved = control_step(sim, (cmd.vx, cmd.vy, cmd.wz))
        driven += moved
        if on_step is not None:
            on_step(obs, cmd, moved)
    sim.set_base_velocity(0.0, 0.0, 0.0)
    true = sim.true_pose()
    odom = sim.odometry_pose()
    dist = float(np.hypot(*(true[:2] - target)))
    return LegOutcome(
        target_id=int(target_id),
        believed_arrival=believed,
        true_distance=dist,
        reached=dist <= d_close,
        time=float(sim.time - t0),
        distance_driven=driven,
        collisions=int(sim.collision_count() - c0),
        escapes=nav.counters["escapes"] - counters0["escapes"],
        plans=nav.counters["plans"] - counters0["plans"],
        odometry_error=float(np.hypot(*(true[:2] - odom[:2]))),
    )


def scan_turn(robot: Robot, speed: float, on_step: StepHook | None = None) -> ScanTurn:
    """Turn once in place at ``speed`` rad/s, recording (odometry pose, distances, angles) every
    control step, until 2π is swept or :attr:`ScanTurn.time_limit` passes; then stop."""
    turn = ScanTurn(speed)
    limit = robot.time + turn.time_limit
    while not turn.done and robot.time < limit:
        pose = robot.odometry_pose()
        d, a = robot.range_scan()
        turn.add(pose, d, a)
        moved = control_step(robot, (0.0, 0.0, turn.speed))
        if on_step is not None:
            on_step(None, None, moved)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    return turn


def relocation_goal(
    scans: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    position: Vector,
    config: NavigationConfig,
    rng: np.random.Generator,
    distance: tuple[float, float] = RELOCATION_RANGE,
) -> np.ndarray | None:
    """A random known-free point (odometry frame) ``distance`` m from ``position``.

    The grid is built from ``scans`` alone (unknown space is blocked; obstacles inflated by
    the robot radius); one free cell centre is drawn uniformly from those in the ring, or, if
    the ring holds none, from those at least :data:`RELOCATION_FALLBACK` m away. None if no
    cell qualifies.
    """
    xy = np.asarray(position, dtype=np.float64)[:2]
    grid = OccupancyGrid.from_scans(
        scans,
        config.cell_size,
        config.robot_radius,
        config.scan_max_range,
        center=xy,
        half_extent=config.scan_max_range + 1.0,
        unknown_is_free=False,
    )
    cx, cy = grid.cell_centers()
    free = (grid.state == 1) & ~grid.blocked
    dist = np.hypot(cx - xy[0], cy - xy[1])
    cand = np.flatnonzero(free & (dist >= distance[0]) & (dist <= distance[1]))
    if cand.size == 0:
        cand = np.flatnonzero(free & (dist >= RELOCATION_FALLBACK))
    if cand.size == 0:
        return None
    k = int(rng.choice(cand))
    return np.array([cx.ravel()[k], cy.ravel()[k]])


def relocate(
    robot: Robot,
    nav: Navigator,
    rng: np.random.Generator,
    pull_class: int,
    max_time: float,
    on_step: StepHook | None = None,
) -> LegOutcome | None:
    """Move to a new spot: :func:`scan_turn`, draw a :func:`relocation_goal` with ``rng``, reset the
    navigator and drive there (within ``max(arrival_tolerance, 0.3)`` m by odometry, the target
    labelled ``pull_class``). None if no goal was found (the robot only turned)."""
    cfg = nav.config
    turn = scan_turn(robot, cfg.scan_turn_speed, on_step)
    goal = relocation_goal(turn.scans, robot.odometry_pose(), cfg, rng)
    if goal is None:
        return None
    nav.reset(robot.odometry_pose(), robot.time)
    return navigate_to(
        robot,
        nav,
        -1,
        goal,
        pull_class,
        max_time,
        on_step,
        reach=max(cfg.arrival_tolerance, 0.3),
        odometry_target=True,
    )
