"""Closed-loop navigation in MuJoCo: every mode reaches chosen containers; drift hurts planning.

Slow (scene builds and simulated driving): marked ``slow``; runs in CI.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fiasco_sim.navigation.episode import navigate_to
from fiasco_sim.navigation.prior_map import PriorMap
from fiasco_sim.navigation.registry import make_navigator

MODES = ("potential_field", "astar", "ompl", "hybrid")
TASKS = ("lab_procedural", "store_procedural")
D_FAR = {"lab_procedural": 6.0, "store_procedural": 20.0}  # the store's buildings are 13 m out
MAX_PENETRATION = 0.005  # m; MuJoCo's soft contacts, never driving into furniture


@pytest.fixture(scope="module")
def worlds():
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    cache = {}

    def get(name):
        if name not in cache:
            task = load_task(name)
            scene = build_scene(task.world, seed=0)
            prior = PriorMap(list(scene.walls) + list(scene.furniture), bounds=scene.bounds)
            cache[name] = (task, scene, prior)
        return cache[name]

    return get


def choose_targets(scene, task_name: str) -> list[int]:
    """Container indices chosen from the geometry (the layout may change): in the lab, four
    containers in greedy farthest-point order from the start; in the store, the container
    nearest the start in each of the east and north buildings (seen through their doors)."""
    pos = np.array([c.position[:2] for c in scene.containers], dtype=float)
    start = np.asarray(scene.start_pose[:2], dtype=float)
    if task_name == "store_procedural":
        out = []
        for b in (0, 1):
            idx = [i for i, c in enumerate(scene.containers) if c.building == b]
            out.append(min(idx, key=lambda i: np.hypot(*(pos[i] - start))))
        return out
    order: list[int] = []
    cur = start
    for _ in range(4):
        d = np.hypot(*(pos - cur).T)
        d[order] = -1.0
        k = int(np.argmax(d))
        order.append(k)
        cur = pos[k]
    return order


def run_legs(
    task,
    scene,
    prior,
    mode,
    targets,
    translation_noise=0.0,
    heading_noise=0.0,
    max_time=150.0,
    use_prior_map=True,
):
    from fiasco_sim.sim.robot_sim import RobotSim

    sim_cfg = dataclasses.replace(
        task.sim, odometry_translation_noise=translation_noise, odometry_heading_noise=heading_noise
    )
    cfg = dataclasses.replace(
        task.navigation, mode=mode, d_far=D_FAR[task.name], use_prior_map=use_prior_map
    )
    outcomes = []
    with RobotSim(scene, sim_cfg, seed=0) as sim:
        nav = make_navigator(cfg, np.random.default_rng(0), prior_map=prior)
        nav.reset(sim.odometry_pose(), sim.time)
        for k in targets:
            c = scene.containers[k]
            nav.forces = {c.fine_id: -20.0}
            outcomes.append(
                navigate_to(sim, nav, c.id, c.position[:2], c.fine_id, max_time=max_time)
            )
        penetration = sim.max_penetration
    return outcomes, penetration


@pytest.mark.slow
@pytest.mark.parametrize("task_name", TASKS)
@pytest.mark.parametrize("mode", MODES)
def test_every_mode_reaches_containers_without_collision(worlds, task_name, mode):
    task, scene, prior = worlds(task_name)
    outcomes, penetration = run_legs(task, scene, prior, mode, choose_targets(scene, task_name))
    for out in outcomes:
        assert out.reached, f"{mode} in {task_name}: did not reach container {out.target_id}: {out}"
        assert out.true_distance <= task.navigation.d_close
        assert out.collisions == 0, (
            f"{mode} in {task_name}: {out.collisions} collisions on the way to {out.target_id}"
        )
    assert penetration <= MAX_PENETRATION


@pytest.mark.slow
def test_drift_degrades_planned_modes_but_not_the_reactive_one(worlds):
    """Odometry drift of 0.1 m and 0.1 rad per sqrt(m) in the lab, six legs.

    A planned leg (A*, on the prior map placed by odometry) ends where odometry *believes*
    the target is and steers by a map that drifts away from the furniture. The reactive field
    here uses only what it senses relative to the robot (range scan, target bearing; no prior
    map), re-sensed every step, so drift does not move its goal. Success = the navigator
    believes it arrived within the time limit and the true distance is within d_close.
    """
    task, scene, prior = worlds("lab_procedural")
    targets = choose_targets(scene, "lab_procedural")
    targets = targets + targets[:2]
    noise = dict(translation_noise=0.1, heading_noise=0.1)

    def successes(outcomes):
        return sum(1 for o in outcomes if o.believed_arrival and o.reached)

    field_clean, _ = run_legs(task, scene, prior, "potential_field", targets, use_prior_map=False)
    field_drift, _ = run_legs(
        task, scene, prior, "potential_field", targets, use_prior_map=False, **noise
    )
    plan_clean, _ = run_legs(task, scene, prior, "astar", targets)
    plan_drift, _ = run_legs(task, scene, prior, "astar", targets, **noise)
    n = len(targets)
    assert successes(field_clean) == n and successes(plan_clean) == n
    assert successes(field_drift) == n, [o.true_distance for o in field_drift]
    # How many legs drift costs depends on which of the equal-cost A* paths is driven (the
    # pure-Python A* lost 4 of 6, the tcod one loses 1): assert only that it costs some.
    assert successes(plan_drift) < n, [(o.believed_arrival, o.true_distance) for o in plan_drift]
    assert max(o.odometry_error for o in plan_drift) > 0.3  # the drift really was there
