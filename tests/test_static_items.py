"""Static items cost nothing in physics, and nothing the robot senses changes.

Items are contact-free geoms (``contype = conaffinity = 0``) welded to the world, and RobotSim
turns on MuJoCo's sleeping with every moving tree set to ``never``, so the static world's
poses are computed once instead of at every step. Compared here with the same scene simulated
with sleeping off (the old behaviour): the same trajectory, geom poses, range scans and head
renders (colour and segmentation), bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from fiasco_sim.sim import RobotSim
from fiasco_sim.task import load_task
from fiasco_sim.world import build_scene

QUICK = ["world.n_classes=6", "world.n_containers=16"]
SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)


@pytest.fixture(scope="module")
def task_scene():
    task = load_task("store_procedural", QUICK)
    return task, build_scene(task.world, seed=0)


def test_items_take_part_in_no_contact_and_the_rest_still_does(task_scene) -> None:
    task, scene = task_scene
    with RobotSim(scene, task.sim) as sim:
        m = sim.model
        items = np.array([m.geom(g).id for item in scene.items for g in item.geom_names])
        assert items.size > 0
        assert not m.geom_contype[items].any() and not m.geom_conaffinity[items].any()
        walls = np.array([m.geom(w.name).id for w in scene.walls])
        assert (m.geom_contype[walls] == 1).all() and (m.geom_conaffinity[walls] == 1).all()
        assert m.opt.enableflags & SLEEP
        assert (m.tree_sleep_policy == int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)).all()


def _drive(sim: RobotSim, container) -> dict[str, list[np.ndarray]]:
    """Drive a fixed pattern; record poses, scans and head renders along the way."""
    seen: dict[str, list[np.ndarray]] = {
        "qpos": [],
        "geom_xpos": [],
        "geom_xmat": [],
        "scan": [],
        "rgb": [],
        "seg": [],
    }
    sim.reset(seed=3)
    for k in range(6):
        sim.set_base_velocity(0.4 * math.cos(k), 0.2 * math.sin(k), 0.3 * (-1) ** k)
        sim.step(40)
        seen["qpos"].append(sim.data.qpos.copy())
        seen["geom_xpos"].append(sim.data.geom_xpos.copy())
        seen["geom_xmat"].append(sim.data.geom_xmat.copy())
        seen["scan"].append(sim.range_scan()[0])
        seen["rgb"].append(sim.render_head(96, 72))
        seen["seg"].append(sim.render_head(96, 72, kind="segmentation"))
    sim.set_pose(*container.approach)  # a view full of items
    sim.set_head(0.0, 0.5, instant=True)
    seen["scan"].append(sim.range_scan()[0])
    seen["rgb"].append(sim.render_head(96, 72))
    seen["seg"].append(sim.render_head(96, 72, kind="segmentation"))
    return seen


def test_the_static_world_computed_once_reads_the_same_as_every_step(task_scene) -> None:
    task, scene = task_scene
    container = scene.containers[3]
    with RobotSim(scene, task.sim) as once:
        fast = _drive(once, container)
        item_geoms = once.segmentation.item_geom
    with RobotSim(scene, task.sim) as every_step:
        every_step.model.opt.enableflags &= ~SLEEP  # the old behaviour
        slow = _drive(every_step, container)
    assert item_geoms.any()
    assert any(
        np.isin(seg, np.flatnonzero(item_geoms)).any() for seg in fast["seg"]
    )  # items were in view
    for key in fast:
        assert len(fast[key]) == len(slow[key])
        for a, b in zip(fast[key], slow[key], strict=True):
            np.testing.assert_array_equal(a, b, err_msg=key)


def test_the_scan_skips_only_geoms_its_plane_never_meets(task_scene) -> None:
    """Geoms set apart for the scanner lie off the beams' plane, the views still draw them,
    and the scan reads what a cast against every geom reads, wherever the robot stands."""
    from fiasco_sim.sim.range_scanner import N_RANGE_BEAMS, OFF_SCAN_GROUP

    task, scene = task_scene
    with RobotSim(scene, dataclasses.replace(task.sim, range_noise=0.0)) as sim:
        scanner, m, d = sim.range_scanner, sim.model, sim.data
        items = np.zeros(m.ngeom, dtype=bool)
        items[[m.geom(g).id for item in scene.items for g in item.geom_names]] = True
        moved = scanner.off_plane
        assert moved.sum() > items.sum() // 2  # most items stand above the beams
        assert (m.geom_group[moved] == OFF_SCAN_GROUP).all()
        assert not moved[
            m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
        ].any()  # the floor is always scanned
        geomid = np.zeros(N_RANGE_BEAMS, dtype=np.int32)
        dist = np.zeros(N_RANGE_BEAMS)
        rng = np.random.default_rng(0)
        x0, y0, x1, y1 = scene.bounds
        poses = [c.approach for c in scene.containers] + [
            (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi))
            for _ in range(20)
        ]
        for pose in poses:
            sim.set_pose(*pose)
            scan, _ = sim.range_scan()
            origin = d.site_xpos[scanner.site_ids[0]].copy()
            beams = d.site_xmat[scanner.site_ids][:, 2::3].ravel()
            mujoco.mj_multiRay(
                m,
                d,
                origin,
                beams,
                None,
                1,
                scanner.body_id,
                geomid,
                dist,
                None,
                N_RANGE_BEAMS,
                task.sim.range_max,
            )
            every = np.clip(np.where(dist >= 0, dist, task.sim.range_max), 0.0, task.sim.range_max)
            np.testing.assert_array_equal(scan, every)
        # the renders draw the set-apart geoms: a segmentation view of a container shows items
        sim.set_pose(*scene.containers[3].approach)
        sim.set_head(0.0, 0.5, instant=True)
        seg = sim.render_head(96, 72, kind="segmentation")
        assert np.isin(seg, np.flatnonzero(moved & items)).any()
