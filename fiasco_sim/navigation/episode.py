"""Closed-loop navigation on a simulated robot: drive a :class:`Navigator` to chosen items.

Works with any object that has the ``RobotSim`` interface (``time``, ``true_pose()``,
``odometry_pose()``, ``range_scan()``, ``set_base_velocity``, ``step_control()``,
``collision_count()``), so this module never imports MuJoCo. The navigator only sees
odometry: the pose, and the target sensed relative to the true pose but placed in the
odometry frame (:func:`items_in_odometry_frame`). The true pose only scores the outcome.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.navigation.navigator import (
    NavCommand,
    Navigator,
    Observation,
    items_in_odometry_frame,
)


@dataclass
class LegOutcome:
    """One navigation leg to a target, scored with the true pose."""

    target_id: int
    believed_arrival: bool  # the navigator said "arrived" (odometry)
    true_distance: float  # true robot centre to target (m) at the end
    reached: bool  # true_distance <= d_close
    time: float  # simulated seconds
    distance_driven: float  # true path length (m)
    collisions: int
    escapes: int
    plans: int
    odometry_error: float  # |odometry − true| position at the end (m)


def navigate_to(
    sim: Any,
    nav: Navigator,
    target_id: int,
    target_world: Vector,
    target_class: int,
    max_time: float = 120.0,
    on_step: Any = None,
) -> LegOutcome:
    """Drive until the navigator believes it has arrived or ``max_time`` runs out.

    The field sees only the target as an item source (its class must be attractive in
    ``nav.forces``); the planned modes get it as their explicit target.
    """
    d_close = nav.config.d_close
    target_world = np.asarray(target_world, dtype=np.float64)[:2]
    t0 = sim.time
    c0 = sim.collision_count()
    counters0 = dict(nav.counters)
    last = sim.true_pose()[:2].copy()
    driven = 0.0
    believed = False
    cmd: NavCommand | None = None
    while sim.time - t0 < max_time:
        true = sim.true_pose()
        odom = sim.odometry_pose()
        d, a = sim.range_scan()
        target_odom = items_in_odometry_frame(true, odom, target_world[None, :])
        obs = Observation(sim.time, odom, d, a, target_odom, np.array([target_class]), np.array([target_id]))
        cmd = nav.step(obs, target=(target_id, target_odom[0]))
        if on_step is not None:
            on_step(sim, obs, cmd)
        if cmd.arrived:
            believed = True
            break
        sim.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        sim.step_control()
        now = sim.true_pose()[:2]
        driven += float(np.hypot(*(now - last)))
        last = now.copy()
    sim.set_base_velocity(0.0, 0.0, 0.0)
    true = sim.true_pose()
    odom = sim.odometry_pose()
    dist = float(np.hypot(*(true[:2] - target_world)))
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
