"""Head camera (RGB, depth, segmentation) and top view in the calibration room."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.sim import RobotSim
from fiasco_sim.sim.calibration_scene import ROOM_HALF, TABLE_CENTER, calibration_scene


@pytest.fixture(scope="module")
def sim():
    with RobotSim(calibration_scene()) as s:
        yield s


def _project(sim: RobotSim, point: np.ndarray, width: int, height: int) -> tuple[int, int]:
    """Pixel (u, v) of a world point in the head camera (pinhole model of MuJoCo's camera)."""
    cam = sim.model.camera("robot/head_camera").id
    pos, rot = sim.data.cam_xpos[cam], sim.data.cam_xmat[cam].reshape(3, 3)
    local = rot.T @ (point - pos)  # camera frame: x right, y up, looking along -z
    f = (height / 2) / math.tan(math.radians(sim.model.cam_fovy[cam]) / 2)
    return int(round(width / 2 + f * local[0] / -local[2])), int(
        round(height / 2 - f * local[1] / -local[2])
    )


def test_head_view_is_not_blank_and_shows_items(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, math.pi)
    sim.set_head(0.0, 0.25, instant=True)
    rgb = sim.render_head(320, 240)
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 20
    seg = sim.render_head(320, 240, kind="segmentation")
    visible = sim.visible_items(seg)
    assert set(visible) == {item.id for item in sim.items}
    # Item pixels look like the item's own colour (red box 0 is red in the RGB view).
    mask = sim.item_mask(seg) == 0
    red = rgb[mask].mean(0)
    assert red[0] > 1.5 * red[1] and red[0] > 1.5 * red[2]


def test_segmentation_pixel_gives_item_and_class(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, math.pi)
    sim.set_head(0.0, 0.25, instant=True)
    seg = sim.render_head(320, 240, kind="segmentation")
    positions = sim.item_positions()
    for item, pos in zip(sim.items, positions, strict=True):
        u, v = _project(sim, pos, 320, 240)
        assert sim.item_at_pixel(seg, u, v) == (item.id, item.class_id)
    assert sim.item_at_pixel(seg, 160, 5) is None  # wall / background, no item
    classes = sim.class_mask(seg)
    assert set(np.unique(classes)) == {-1, 10, 11}
    with pytest.raises(FiascoError, match="outside"):
        sim.item_at_pixel(seg, 320, 0)


def test_depth_matches_wall_distance(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, 0.0)
    sim.set_head(0.0, 0.0, instant=True)
    depth = sim.render_head(160, 120, kind="depth")
    assert depth.dtype == np.float32
    cam_x = sim.data.cam_xpos[sim.model.camera("robot/head_camera").id][0]
    assert depth[60, 80] == pytest.approx(ROOM_HALF - cam_x, abs=0.01)


@pytest.mark.parametrize("pose, pan", [((0.0, 0.0, math.pi), 0.0), ((0.5, -0.4, 2.5), 0.6)])
def test_one_render_gives_both_views_of_two_renders(sim: RobotSim, pose, pan) -> None:
    sim.set_pose(*pose)
    sim.set_head(pan, 0.25, instant=True)
    rgb, depth = sim.render_head_rgb_depth(200, 150)
    # byte for byte the views of the two separate renders (the depth one in segmentation mode)
    np.testing.assert_array_equal(rgb, sim.render_head(200, 150, kind="rgb"))
    np.testing.assert_array_equal(depth, sim.render_head(200, 150, kind="depth"))
    assert depth.dtype == np.float32 and rgb.dtype == np.uint8 and rgb.std() > 5


@pytest.mark.parametrize("pose, pan", [((0.0, 0.0, math.pi), 0.0), ((0.5, -0.4, 2.5), 0.6)])
def test_segmentation_ids_are_mujocos(sim: RobotSim, pose, pan) -> None:
    """The segmentation decoded through one table of the scene's geoms equals MuJoCo's own
    segmentation render (object id where the object is a geom, else -1), pixel for pixel."""
    sim.set_pose(*pose)
    sim.set_head(pan, 0.25, instant=True)
    ids = sim.render_head(200, 150, kind="segmentation")
    renderer = sim._head_scene(200, 150, "fast")
    renderer.enable_segmentation_rendering()
    try:
        theirs = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    expected = np.where(theirs[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), theirs[..., 0], -1)
    assert ids.dtype == np.int32 and ids.shape == (150, 200)
    np.testing.assert_array_equal(ids, expected)
    assert len(np.unique(ids)) > 3  # walls, floor, table and items, not one id everywhere
    assert set(sim.visible_items(ids)) <= {item.id for item in sim.items}
    assert sim.visible_items(ids)


def test_top_view_shows_layout(sim: RobotSim) -> None:
    sim.set_pose(1.0, 1.5, 0.0)
    rgb = sim.render_top(200, 160)
    assert rgb.shape == (160, 200, 3) and rgb.std() > 5
    seg = sim.render_top(200, 160, kind="segmentation")
    (u0, v0), scale = sim.top_view_transform(200, 160)

    def geom_at(x: float, y: float) -> str:
        return sim.model.geom(int(seg[int(round(v0 - scale * y)), int(round(u0 + scale * x))])).name

    assert geom_at(*TABLE_CENTER) == "table_top"
    assert geom_at(1.0, 1.5).startswith("robot/")
    assert geom_at(ROOM_HALF + 0.05, 0.0) == "wall_east"


def test_renderers_fast_cached_and_closed() -> None:
    sim = RobotSim(calibration_scene(n_items=1))
    sim.render_head(64, 48)
    sim.render_head(64, 48, kind="segmentation")
    sim.render_head(80, 60, kind="depth")
    pool = sim._pool
    assert len(pool) == 2  # one per size, shared by all kinds
    fast = pool.get(64, 48)
    assert fast.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
    assert fast.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == 0
    video = sim.render_head(64, 48, quality="video")
    assert video.shape == (48, 64, 3) and len(pool) == 3
    sim.close()
    assert len(pool) == 0


def test_bad_render_requests(sim: RobotSim) -> None:
    with pytest.raises(FiascoError, match="width"):
        sim.render_head(0, 10)
    with pytest.raises(FiascoError, match="kind"):
        sim.render_head(32, 24, kind="infrared")
    with pytest.raises(FiascoError, match="segmentation"):
        sim.item_mask(np.zeros((4, 4), dtype=np.float32))
