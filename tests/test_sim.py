"""RobotSim physics and sensors in the calibration room (known geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.sim import RobotSim, SimConfig
from fiasco_sim.sim.calibration_scene import ROOM_HALF, TABLE_CENTER, TABLE_HALF, calibration_scene


@pytest.fixture(scope="module")
def scene():
    return calibration_scene()


@pytest.fixture
def sim(scene):
    with RobotSim(scene) as s:
        yield s


def test_forward_command_moves_commanded_distance(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, 0.3)
    sim.set_base_velocity(0.5, 0.0, 0.0)
    sim.advance(2.0)
    x, y, yaw = sim.true_pose()
    assert sim.time == pytest.approx(2.0)
    assert math.hypot(x, y) == pytest.approx(1.0, rel=0.1)
    assert math.atan2(y, x) == pytest.approx(0.3, abs=1e-3)  # along the robot's heading
    assert yaw == pytest.approx(0.3, abs=1e-6)


def test_sideways_and_turning_commands(sim: RobotSim) -> None:
    sim.set_base_velocity(0.0, 0.4, 0.0)  # robot frame: +y is left
    sim.advance(1.0)
    x, y, _ = sim.true_pose()
    assert y == pytest.approx(0.4, rel=0.1) and abs(x) < 1e-6
    sim.set_base_velocity(0.0, 0.0, 1.0)
    sim.advance(1.0)
    assert sim.true_pose()[2] == pytest.approx(1.0, rel=0.1)
    assert np.allclose(sim.base_velocity(), [0, 0, 1.0], atol=0.02)


def test_speed_limits_clip_commands(sim: RobotSim) -> None:
    sim.set_base_velocity(5.0, 0.0, 9.0)
    sim.advance(1.0)
    v = sim.base_velocity()
    assert v[0] == pytest.approx(
        sim.config.max_linear_speed, rel=0.05
    )  # lags a little while turning
    assert v[2] == pytest.approx(sim.config.max_angular_speed, rel=0.02)


def test_driving_into_table_stops_and_counts_collision(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, math.pi)  # facing the table at x = -2
    assert sim.collision_count() == 0
    sim.set_base_velocity(0.6, 0.0, 0.0)
    sim.advance(6.0)  # enough to pass the table twice over if nothing stopped it
    x = sim.true_pose()[0]
    table_edge = TABLE_CENTER[0] + TABLE_HALF[0]
    assert x > table_edge - 0.3  # at most the torso's half depth under the table top
    assert sim.collision_count() >= 1
    assert sim.in_collision()
    assert sim.max_penetration < 0.02
    assert np.linalg.norm(sim.base_velocity()[:2]) < 0.05
    # Backing off ends the contact; driving in again is a new event.
    sim.set_base_velocity(-0.5, 0.0, 0.0)
    sim.advance(1.0)
    assert not sim.in_collision()
    events = sim.collision_count()
    sim.set_base_velocity(0.6, 0.0, 0.0)
    sim.advance(2.0)
    assert sim.collision_count() > events


def test_range_scan_matches_wall_distances(sim: RobotSim) -> None:
    x0, y0, yaw = 0.7, 1.1, 0.4
    sim.set_pose(x0, y0, yaw)
    distances, angles = sim.range_scan()
    assert distances.shape == angles.shape == (60,)
    for d, a in zip(distances, angles, strict=True):
        theta = yaw + a
        c, s = math.cos(theta), math.sin(theta)
        # Distance to the square room's walls along the beam.
        tx = (ROOM_HALF - x0) / c if c > 1e-9 else (-ROOM_HALF - x0) / c if c < -1e-9 else math.inf
        ty = (ROOM_HALF - y0) / s if s > 1e-9 else (-ROOM_HALF - y0) / s if s < -1e-9 else math.inf
        expected = min(tx, ty)
        # Beams crossing the table's leg region may stop earlier; every beam ends at or before its
        # wall.
        assert d <= min(expected, sim.config.range_max) + 1e-6
        hits_table_region = (
            abs(math.atan2(TABLE_CENTER[1] - y0, TABLE_CENTER[0] - x0) - theta) % (2 * math.pi)
            < 0.5
        )
        if not hits_table_region:
            assert d == pytest.approx(min(expected, sim.config.range_max), abs=1e-3)


def test_range_max_and_noise() -> None:
    scene = calibration_scene()
    with RobotSim(scene, SimConfig(range_max=2.0)) as short:
        d, a = short.range_scan()
        towards_table = np.abs(np.abs(a) - math.pi) < 0.5
        assert np.all(d[~towards_table] == 2.0)  # every wall is 4 m away
        assert np.all(d <= 2.0) and np.any(d[towards_table] < 2.0)  # the table's legs at 1.7 m
    with RobotSim(scene, SimConfig(range_noise=0.05), seed=3) as noisy, RobotSim(scene) as clean:
        dn, _ = noisy.range_scan()
        dc, _ = clean.range_scan()
        assert 0.01 < np.std(dn - dc) < 0.1


def test_range_scan_is_current_after_stepping(sim: RobotSim) -> None:
    sim.set_base_velocity(1.0, 0.0, 0.0)
    sim.advance(1.0)
    d, _ = sim.range_scan()
    x = sim.true_pose()[0]
    assert d[0] == pytest.approx(ROOM_HALF - x, abs=1e-4)


def _drive(sim: RobotSim) -> np.ndarray:
    trace = []
    for k in range(60):
        sim.set_base_velocity(0.5, 0.2 * math.sin(k / 7), 0.6 * math.cos(k / 5))
        sim.step_control()
        trace.append(np.concatenate([sim.true_pose(), sim.odometry_pose(), sim.range_scan()[0]]))
    return np.array(trace)


def test_same_seed_same_trajectory(scene) -> None:
    cfg = SimConfig(odometry_translation_noise=0.02, odometry_rotation_noise=0.02, range_noise=0.01)
    with (
        RobotSim(scene, cfg, seed=5) as a,
        RobotSim(scene, cfg, seed=5) as b,
        RobotSim(scene, cfg, seed=6) as c,
    ):
        ta, tb, tc = _drive(a), _drive(b), _drive(c)
        assert np.array_equal(ta, tb)
        assert np.array_equal(ta[:, :3], tc[:, :3])  # physics is noise-free
        assert not np.array_equal(ta[:, 3:], tc[:, 3:])  # odometry / range noise differs
        a.reset()
        assert np.array_equal(_drive(a), ta)  # reset replays exactly


def test_odometry_exact_without_drift(sim: RobotSim) -> None:
    trace = _drive(sim)
    true, odo = trace[:, :3], trace[:, 3:6]
    assert np.abs(true[-1, :2]).max() > 0.3  # it did move
    assert np.allclose(true, odo, atol=1e-9)


def test_odometry_drifts_with_noise(scene) -> None:
    cfg = SimConfig(
        odometry_translation_noise=0.05, odometry_heading_noise=0.05, odometry_rotation_noise=0.05
    )
    errors = []
    for seed in range(4):
        with RobotSim(scene, cfg, seed=seed) as s:
            trace = _drive(s)
        errors.append(np.linalg.norm(trace[-1, :2] - trace[-1, 3:5]))
    errors = np.array(errors)
    assert np.all(errors > 1e-4) and errors.mean() < 0.5


def test_head_and_arm(sim: RobotSim) -> None:
    sim.set_head(0.5, 0.3)
    sim.advance(1.0)
    assert np.allclose(sim.head(), [0.5, 0.3], atol=0.02)
    sim.set_head(9.0, -9.0, instant=True)  # clipped to the joint ranges
    assert sim.head()[0] == pytest.approx(2.0) and sim.head()[1] == pytest.approx(-0.6)
    target = np.array([1.5, 1.0, 0.8])
    side = sim.point_at(target, instant=True)
    assert side == "left"
    shoulder = sim.data.xpos[sim.model.body("robot/left_upper_arm").id]
    hand = sim.hand_position("left")
    direction = (hand - shoulder) / np.linalg.norm(hand - shoulder)
    wanted = (target - shoulder) / np.linalg.norm(target - shoulder)
    assert np.degrees(np.arccos(np.clip(direction @ wanted, -1, 1))) < 3.0
    assert sim.point_at([1.0, -2.0, 0.5], instant=True) == "right"


def test_bad_input_is_one_line_error(sim: RobotSim) -> None:
    with pytest.raises(FiascoError, match="finite"):
        sim.set_base_velocity(float("nan"), 0, 0)
    with pytest.raises(FiascoError, match="non-negative"):
        sim.step(-1)
    with pytest.raises(ConfigError, match="sim.timestep"):
        SimConfig(timestep=-1.0).validate("sim")
    with pytest.raises(FiascoError, match="mujoco.MjModel"):
        RobotSim("not a scene")


def test_sim_config_from_mapping() -> None:
    from fiasco_sim.config import from_mapping

    cfg = from_mapping(SimConfig, {"range_noise": 0.1, "camera_width": 160}, prefix="sim")
    assert cfg.range_noise == 0.1 and cfg.camera_width == 160
    with pytest.raises(ConfigError, match="sim.range_nois"):
        from_mapping(SimConfig, {"range_nois": 0.1}, prefix="sim")
    with pytest.raises(ConfigError, match="sim.control_period"):
        from_mapping(SimConfig, {"control_period": 0.001}, prefix="sim")
    with pytest.raises(ConfigError, match="sim.camera_width"):
        from_mapping(SimConfig, {"camera_width": "big"}, prefix="sim")


def test_closed_sim_refuses_work(scene) -> None:
    sim = RobotSim(scene)
    sim.render_head(32, 24)
    sim.close()
    sim.close()
    with pytest.raises(FiascoError, match="closed"):
        sim.step()


def test_item_poses_and_metadata(sim: RobotSim) -> None:
    from fiasco_sim.sim.calibration_scene import ITEM_HALF, TABLE_HEIGHT

    poses = sim.item_poses()
    assert poses.shape == (len(sim.items), 7)
    assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0)
    assert np.allclose(
        poses[:, 2], TABLE_HEIGHT + ITEM_HALF, atol=0.01
    )  # boxes resting on the table
    assert np.allclose(sim.item_positions(), poses[:, :3])
    assert [item.class_id for item in sim.items] == [10, 11, 10, 11]
    assert sim.item(2).container == "table"
    with pytest.raises(FiascoError, match="no item with id 99"):
        sim.item(99)


def test_robot_sim_takes_a_typed_scene(scene) -> None:
    """RobotSim reads a SimScene (no attribute probing): the calibration scene and a world scene
    are ones, and their metadata reaches the sim's components."""
    from fiasco_sim.sim.robot_sim import SimScene
    from fiasco_sim.world import WorldConfig, build_scene

    world = build_scene(WorldConfig(layout="lab", n_classes=4))
    assert isinstance(scene, SimScene) and isinstance(world, SimScene)
    assert not isinstance("not a scene", SimScene)
    with RobotSim(world) as sim:
        assert len(sim.items) == len(world.items) > 0
        np.testing.assert_allclose(sim.top_view.bounds, world.bounds)
