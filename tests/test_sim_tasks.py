"""RobotSim on the real task scenes (``tasks/*.toml`` through the world's scene builder)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.sim import RobotSim
from fiasco_sim.task import load_task
from fiasco_sim.world import build_scene


@pytest.fixture(scope="module")
def lab():
    task = load_task("lab_procedural")
    scene = build_scene(task.world)
    with RobotSim(scene, task.sim) as sim:
        yield scene, sim


@pytest.fixture(scope="module")
def store():
    task = load_task("store_procedural")
    scene = build_scene(task.world)
    with RobotSim(scene, task.sim) as sim:
        yield scene, sim


def _ray_box(origin: np.ndarray, direction: np.ndarray, box) -> float:
    """Distance along a 2-d ray to an oriented box footprint (slab method), inf if missed."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    rot = np.array([[c, s], [-s, c]])  # world -> box frame
    o = rot @ (origin - np.array(box.center[:2]))
    d = rot @ direction
    t_near, t_far = -math.inf, math.inf
    for k in range(2):
        if abs(d[k]) < 1e-12:
            if abs(o[k]) > box.half[k]:
                return math.inf
            continue
        t1, t2 = (-box.half[k] - o[k]) / d[k], (box.half[k] - o[k]) / d[k]
        t_near, t_far = max(t_near, min(t1, t2)), min(t_far, max(t1, t2))
    return t_near if t_near <= t_far and t_near >= 0 else math.inf


def test_from_task_builds_and_steps() -> None:
    task = load_task("lab_procedural")
    with RobotSim.from_task(task) as sim:
        assert np.allclose(sim.true_pose(), task.world.start)
        sim.set_base_velocity(0.3, 0.0, 0.2)
        sim.advance(0.5)
        assert np.all(np.isfinite(sim.data.qpos)) and len(sim.items) > 100


def test_store_scene_steps(store) -> None:
    scene, sim = store
    sim.reset()
    assert np.allclose(sim.true_pose(), scene.start_pose)
    sim.set_base_velocity(0.5, 0.0, 0.0)
    sim.advance(2.0)
    assert np.linalg.norm(sim.true_pose()[:2] - scene.start_pose[:2]) == pytest.approx(1.0, rel=0.1)


def test_range_scan_equals_mujoco_rangefinders_in_the_store(store) -> None:
    """The scan is cast with one culled mj_multiRay; it must read what the model's own
    rangefinder sensors read (no hit or beyond range_max: range_max)."""
    import mujoco

    scene, sim = store
    rmax = sim.config.range_max
    adr = [
        sim.model.sensor_adr[sim.model.sensor(f"{scene.robot_prefix}range_{i:02d}").id]
        for i in range(60)
    ]
    poses = [
        (0.0, 0.0, 0.0),
        (6.5, 0.0, 0.3),
        (13.0, -2.0, 1.2),
        (0.5, 11.0, -2.0),
        (-4.0, -4.0, 0.7),
    ]
    checked = 0
    for x, y, yaw in poses:
        sim.set_pose(x, y, yaw)
        d, _ = sim.range_scan()
        data = sim.data
        flags = int(sim.model.opt.disableflags)
        sim.model.opt.disableflags = flags & ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        mujoco.mj_sensorPos(sim.model, data)
        sim.model.opt.disableflags = flags
        raw = data.sensordata[adr]
        expected = np.where((raw < 0) | (raw > rmax), rmax, raw)
        np.testing.assert_allclose(d, expected, atol=1e-9)
        checked += int(np.sum(expected < rmax))
    assert checked > 60  # the poses see walls and containers, not only open space


def test_range_readings_match_lab_walls(lab) -> None:
    scene, sim = lab
    for pose in ((0.0, 0.0, 0.0), (1.2, -0.8, 2.0)):
        sim.set_pose(*pose)
        distances, angles = sim.range_scan()
        origin = np.array(pose[:2])
        checked = 0
        for d, a in zip(distances, angles, strict=True):
            direction = np.array([math.cos(pose[2] + a), math.sin(pose[2] + a)])
            wall = min(_ray_box(origin, direction, w) for w in scene.walls)
            furniture = min(
                (_ray_box(origin, direction, f) for f in scene.furniture), default=math.inf
            )
            expected = min(wall, sim.config.range_max)
            assert d <= expected + 1e-3  # nothing is seen through a wall
            if furniture > wall:  # a clear line of sight to the wall
                assert d == pytest.approx(expected, abs=5e-3)
                checked += 1
        assert checked >= 10


def test_driving_into_lab_table_stops(lab) -> None:
    scene, sim = lab
    table = scene.furniture[1]  # against the back wall, straight ahead of the start point
    start = (table.center[0], 0.0, math.atan2(table.center[1], 0.0))
    sim.set_pose(*start)
    before = sim.collision_count()
    sim.set_base_velocity(0.8, 0.0, 0.0)
    sim.advance(6.0)
    y = sim.true_pose()[1]
    near_edge = table.center[1] - table.half[1]
    assert y < near_edge  # the base axis never gets under the table's cloth
    assert sim.collision_count() > before
    assert sim.max_penetration < 0.02


def test_same_seed_same_store_trajectory(store) -> None:
    scene, sim = store
    task = load_task(
        "store_procedural", ["sim.odometry_translation_noise=0.02", "sim.range_noise=0.02"]
    )

    def drive(s: RobotSim) -> np.ndarray:
        out = []
        for k in range(20):
            s.set_base_velocity(0.6, 0.1, 0.4 * math.sin(k / 4))
            s.step_control()
            out.append(np.concatenate([s.true_pose(), s.odometry_pose(), s.range_scan()[0]]))
        return np.array(out)

    with RobotSim(scene, task.sim, seed=4) as a, RobotSim(scene, task.sim, seed=4) as b:
        assert np.array_equal(drive(a), drive(b))


def test_store_head_view_shows_items_and_pixels_map_to_them(store) -> None:
    from fiasco_sim.commands.scene import look_down_tilt

    scene, sim = store
    container = scene.containers[7]
    sim.set_pose(*container.approach)
    sim.set_head(0.0, look_down_tilt(sim, container.position), instant=True)
    rgb = sim.render_head(320, 240)
    assert rgb.std() > 20
    seg = sim.render_head(320, 240, kind="segmentation")
    visible = sim.visible_items(seg, min_pixels=20)
    assert set(container.items) <= set(visible)
    cam = sim.model.camera("robot/head_camera").id
    pos, rot = sim.data.cam_xpos[cam], sim.data.cam_xmat[cam].reshape(3, 3)
    f = 120 / math.tan(math.radians(sim.model.cam_fovy[cam]) / 2)
    for item_id in container.items:
        geom = sim.model.geom(scene.items[item_id].geom_names[0]).id
        local = rot.T @ (sim.data.geom_xpos[geom] - pos)
        u, v = (
            int(round(160 + f * local[0] / -local[2])),
            int(round(120 - f * local[1] / -local[2])),
        )
        hit = sim.item_at_pixel(seg, u, v)
        assert (
            hit is not None and hit[1] == container.fine_id
        )  # this item, or a neighbour of its class
    assert sim.item(container.items[0]).class_id == container.fine_id


def test_every_lab_item_seen_from_start(lab) -> None:
    scene, sim = lab
    seen: set[int] = set()
    for yaw in np.arange(0, 2 * math.pi, math.pi / 4):
        sim.set_pose(*scene.start_pose[:2], yaw)
        for tilt in (0.15, 0.3, 0.45):
            sim.set_head(0.0, tilt, instant=True)
            seen |= set(sim.visible_items(sim.render_head(640, 480, kind="segmentation")))
    missing = sorted({item.id for item in sim.items} - seen)
    assert not missing, f"{len(missing)} of {len(sim.items)} items never seen: {missing[:10]}"


def test_every_lab_class_patch_seen_from_start(lab) -> None:
    scene, sim = lab
    seen: set[int] = set()
    for yaw in np.arange(0, 2 * math.pi, math.pi / 4):
        sim.set_pose(*scene.start_pose[:2], yaw)
        for tilt in (0.15, 0.35):
            sim.set_head(0.0, tilt, instant=True)
            seen |= set(sim.visible_items(sim.render_head(320, 240, kind="segmentation")))
    seen_classes = {sim.item(i).class_id for i in seen}
    assert seen_classes == {c.fine_id for c in scene.classes}
    assert len(seen) >= 0.9 * len(sim.items)  # at two tilts and 320x240 already


@pytest.mark.parametrize(
    "pose",
    [
        (0.0, 0.0, 0.0, 0.2),
        (6.5, 0.5, 0.2, 0.3),
        (13.0, 0.0, 0.0, 0.3),
        (13.0, 20.0, -1.57, 0.2),
        (0.0, 9.0, 1.57, 0.2),
        (9.0, 0.0, math.pi, 0.05),  # inside building 0, out through two doors
        (6.925, 0.0, math.pi, 0.05),
    ],
)  # standing in a doorway
def test_culling_skips_geoms_but_no_pixels(store, pose) -> None:
    """Frustum and doorway culling draw fewer geoms and exactly the same images."""
    _scene, sim = store
    x, y, yaw, tilt = pose
    sim.set_pose(x, y, yaw)
    sim.set_head(0.0, tilt, instant=True)
    assert sim.head_camera.hidden_geoms(sim.data, 160, 120).sum() > 0.3 * sim.model.ngeom
    images = {}
    for culling in (True, False):
        sim.frustum_culling = culling
        images[culling] = [sim.render_head(160, 120, kind=k) for k in ("rgb", "segmentation")]
    sim.frustum_culling = True
    for culled, full in zip(images[True], images[False], strict=True):
        assert np.array_equal(culled, full)


@pytest.mark.grocery
def test_lab_grocery_head_view_shows_photo_textured_items(grocery_path) -> None:
    task = load_task("lab_grocery")
    scene = build_scene(task.world)
    with RobotSim(scene, task.sim) as sim:
        container = scene.containers[2]
        sim.set_pose(*container.approach)
        sim.set_head(0.0, 0.6, instant=True)
        rgb = sim.render_head(160, 120)
        seg = sim.render_head(160, 120, kind="segmentation")
        visible = sim.visible_items(seg)
        assert set(container.items) & set(visible)
        mask = sim.item_mask(seg) >= 0
        assert rgb[mask].std() > 10  # photo textures, not flat colours
        sim.set_base_velocity(0.3, 0.0, 0.0)
        sim.advance(0.5)
        assert np.all(np.isfinite(sim.true_pose()))
