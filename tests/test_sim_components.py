"""RobotSim's components: references, range scanner, head camera, segmentation index, top view."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.sim import RobotSim, SimConfig
from fiasco_sim.sim.calibration_scene import ROOM_HALF, TABLE_CENTER, calibration_scene
from fiasco_sim.sim.range_scanner import RangeScanner
from fiasco_sim.sim.references import RobotReferences
from fiasco_sim.sim.segmentation import SegmentationIndex


@pytest.fixture(scope="module")
def scene():
    return calibration_scene()


@pytest.fixture
def sim(scene):
    with RobotSim(scene) as s:
        yield s


def test_references_name_the_robot_parts(sim: RobotSim) -> None:
    refs = sim.references
    assert sim.prefix == refs.prefix and refs.prefix.endswith("/")
    assert sim.model.body(refs.base_body).name == refs.prefix + "base"
    assert sim.model.body(refs.body_id("head")).name == refs.prefix + "head"
    assert refs.robot_geom.sum() > 0 and not (refs.robot_geom & refs.obstacle_geom).any()
    with pytest.raises(FiascoError, match=r"no robot body named '.*wing'"):
        refs.body_id("wing")


def test_body_position_follows_the_robot(sim: RobotSim) -> None:
    sim.set_pose(1.0, -0.5, 0.0)
    head = sim.body_position("head")
    assert head[:2] == pytest.approx([1.0, -0.5], abs=0.2)
    assert 1.0 < head[2] < 1.4  # the head pivots about 1.13 m above the floor
    sim.set_base_velocity(0.5, 0.0, 0.0)
    sim.advance(1.0)
    assert sim.body_position("head")[0] > head[0] + 0.3  # current after stepping


def test_range_scanner_is_what_range_scan_reads(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, 0.0)
    d, a = sim.range_scan()
    d2, a2 = sim.range_scanner.scan(sim.data)
    assert np.array_equal(d, d2) and np.array_equal(a, a2)
    assert sim.range_scanner.n_beams == len(a) == 60
    with pytest.raises(ValueError):
        sim.range_scanner.angles[0] = 1.0  # read-only handle
    a[0] = 99.0  # the returned copy is the caller's
    assert sim.range_scanner.angles[0] != 99.0
    forward = int(np.argmin(np.abs(a2)))
    assert d[forward] == pytest.approx(ROOM_HALF, abs=0.1)  # +x wall (the table is at -x)


def test_range_scanner_noise_needs_a_stream(scene) -> None:
    model = scene.compile()
    scanner = RangeScanner(RobotReferences.resolve(model), SimConfig(range_noise=0.05))
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with pytest.raises(FiascoError, match="no noise stream"):
        scanner.scan(data)
    scanner.reseed(np.random.default_rng(0))
    first = scanner.scan(data)[0]
    scanner.reseed(np.random.default_rng(0))
    assert np.array_equal(first, scanner.scan(data)[0])


def test_head_camera_culls_what_it_cannot_see(sim: RobotSim) -> None:
    sim.set_pose(0.0, 0.0, 0.0)  # the table (at -x) is behind the camera
    hidden = sim.head_camera.hidden_geoms(sim.data, 160, 120)
    table_items = [g for item in sim.items for g in item.geom_ids]
    assert hidden[table_items].all()
    sim.set_pose(0.0, 0.0, math.pi)
    assert not sim.head_camera.hidden_geoms(sim.data, 160, 120)[table_items].any()
    sim.frustum_culling = False
    assert sim.head_camera.frustum_culling is False
    sim.frustum_culling = True


def test_segmentation_index_maps_geoms_to_items(sim: RobotSim) -> None:
    index = sim.segmentation
    assert index.items is sim.items and len(index.items) == 4
    for item, main in zip(index.items, index.main_geoms, strict=True):
        assert index.item_of_geom[main] == item.id and index.class_of_geom[main] == item.class_id
    assert index.item_geom.sum() == sum(len(i.geom_ids) for i in index.items)
    assert index.item_of_geom[-1] == -1  # the background index
    with pytest.raises(ValueError):
        index.item_of_geom[0] = 3
    sim.set_pose(TABLE_CENTER[0] + 1.2, TABLE_CENTER[1], math.pi)
    sim.set_head(0.0, 0.5, instant=True)
    seg = sim.render_head(160, 120, kind="segmentation")
    assert sim.visible_items(seg) == index.visible_items(seg) and len(index.visible_items(seg)) >= 2
    # Standalone, from the metadata alone:
    again = SegmentationIndex(sim.model, calibration_scene().items)
    assert np.array_equal(again.item_mask(seg), sim.item_mask(seg))


def test_top_view_frames_the_layout_bounds(sim: RobotSim) -> None:
    assert np.allclose(sim.top_view.bounds, calibration_scene().bounds)
    origin, scale = sim.top_view_transform(200, 200, margin=0.0)
    xmin, ymin, xmax, ymax = sim.top_view.bounds
    assert origin[0] + scale * xmin == pytest.approx(0.0) and origin[
        1
    ] - scale * ymin == pytest.approx(200.0)


def test_no_command_reads_a_private_sim_attribute() -> None:
    commands = Path(__file__).resolve().parent.parent / "fiasco_sim" / "commands"
    for path in commands.glob("*.py"):
        assert not re.search(r"\bsim\._[a-z]", path.read_text(encoding="utf-8")), path.name
