"""Perception in the simulation: oracle boxes vs projected geometry, shipped detector on a rendered
frame, approach crops and test views."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from fiasco_sim.perception.crops import ApproachConfig, approach_crops, crop_features
from fiasco_sim.perception.detection import box_iou
from fiasco_sim.perception.detector_training import SceneSpec, aim_head, head_camera_pose
from fiasco_sim.perception.detectors import make_detector
from fiasco_sim.perception.oracle_detector import OracleDetector

torch.set_num_threads(1)


def projected_box(sim, item_id: int, width: int, height: int) -> np.ndarray:
    """The item's geoms' AABB corners through the head camera's pinhole model -> pixel box."""
    pos, rot, fovy = head_camera_pose(sim)
    f = (height / 2) / math.tan(math.radians(fovy) / 2)
    uv = []
    for g in sim.item(item_id).geom_ids:
        centre, half = sim.model.geom_aabb[g][:3], sim.model.geom_aabb[g][3:]
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = centre + signs * half
        world = sim.data.geom_xpos[g] + local @ sim.data.geom_xmat[g].reshape(3, 3).T
        cam = (world - pos) @ rot  # camera frame: x right, y up, looking along -z
        assert np.all(cam[:, 2] < 0), "item behind the camera"
        uv.append(
            np.stack(
                [width / 2 + f * cam[:, 0] / -cam[:, 2], height / 2 - f * cam[:, 1] / -cam[:, 2]], 1
            )
        )
    uv = np.concatenate(uv)
    return np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()])


@pytest.fixture(scope="module")
def calibration_sim():
    from fiasco_sim.sim.calibration_scene import calibration_scene
    from fiasco_sim.sim.robot_sim import RobotSim

    with RobotSim(calibration_scene(4)) as sim:
        yield sim


def test_oracle_boxes_match_projected_item_boxes(calibration_sim) -> None:
    sim = calibration_sim
    w, h = 320, 240
    sim.set_pose(-0.8, 0.1, math.pi)
    aim_head(sim, (-1.8, 0.0, 0.8))
    seg = sim.item_mask(sim.render_head(w, h, "segmentation"))
    dets = {d.item_id: d for d in OracleDetector(min_pixels=20).detect(None, seg)}
    assert set(dets) == {0, 1, 2, 3}
    for item_id, det in dets.items():
        proj = projected_box(sim, item_id, w, h)
        iou = box_iou([det.box], [proj])[0, 0]
        # Boxes seen from above a table: the AABB silhouette is the cube's silhouette.
        assert iou > 0.85, (item_id, det.box, proj, iou)


def test_oracle_boxes_lie_inside_projected_boxes_in_a_store_scene() -> None:
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    scene = build_scene(SceneSpec("store", "procedural", 5).world_config(), seed=5)
    w, h = 320, 240
    with RobotSim(scene) as sim:
        c = scene.containers[0]
        sim.set_pose(*c.approach)
        target = scene.items[c.items[0]]
        aim_head(sim, np.array(target.position) + (0, 0, 0.05))
        seg = sim.item_mask(sim.render_head(w, h, "segmentation"))
        dets = OracleDetector(min_pixels=50).detect(None, seg)
        assert len(dets) >= 2
        frame = np.array([0, 0, w, h])
        for det in dets:
            proj = projected_box(sim, det.item_id, w, h)
            clipped = np.concatenate(
                [np.maximum(proj[:2], frame[:2]), np.minimum(proj[2:], frame[2:])]
            )
            # Visible pixels never fall outside the projected bounding box (1 px rasterisation
            # slack).
            assert np.all(np.asarray(det.box[:2]) >= clipped[:2] - 1.5), (det, clipped)
            assert np.all(np.asarray(det.box[2:]) <= clipped[2:] + 1.5), (det, clipped)
        best = max(box_iou([d.box], [projected_box(sim, d.item_id, w, h)])[0, 0] for d in dets)
        assert best > 0.5


def _held_out_head_views(n: int = 3):
    """``(sim, rgb)`` of ``n`` random 320 x 240 head views of a held-out store scene (layout seed
    and class appearances never trained on); the sim is posed for the view."""
    from fiasco_sim.perception.detector_training import sample_view
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    scene = build_scene(SceneSpec("store", "procedural", 100, 7).world_config(), seed=100)
    rng = np.random.default_rng(5)
    with RobotSim(scene) as sim:
        for _ in range(n):
            pose, target, _ = sample_view(scene, rng)
            sim.set_pose(*pose)
            aim_head(sim, target)
            yield sim, sim.render_head(320, 240, "rgb")


def test_shipped_detector_finds_items_in_a_rendered_frame() -> None:
    detector = make_detector("grid", threads=1)
    n_hits = n_dets = n_big = 0
    for sim, rgb in _held_out_head_views():
        seg = sim.item_mask(sim.render_head(320, 240, "segmentation"))
        dets = detector.detect(rgb, seg)
        truth = {d.item_id: d.box for d in OracleDetector(min_pixels=400).detect(None, seg)}
        n_big += len(truth)
        n_dets += len(dets)
        n_hits += sum(
            1
            for d in dets
            if d.item_id in truth and box_iou([d.box], [truth[d.item_id]])[0, 0] >= 0.5
        )
    assert n_big >= 3
    assert n_hits >= 0.6 * n_big, (n_hits, n_big, n_dets)


def test_frozen_grid_detector_finds_the_eager_boxes() -> None:
    eager = make_detector("grid", threads=1)
    frozen = make_detector("grid", threads=1, runtime="frozen")
    assert frozen.runtime == "frozen" and frozen.net is not frozen._forward
    found = 0
    for _, rgb in _held_out_head_views():
        a, b = eager.predict_arrays(rgb)[0], frozen.predict_arrays(rgb)[0]
        assert a[0].shape == b[0].shape
        np.testing.assert_allclose(b[0], a[0], atol=1e-3)
        np.testing.assert_allclose(b[1], a[1], atol=1e-5)
        found += len(a[0])
    assert found >= 3


def test_approach_crops_are_nonempty_and_features_have_backbone_dim(calibration_sim) -> None:
    from fiasco_sim.perception.backbones import load_backbone

    sim = calibration_sim
    views = approach_crops(
        sim, 2, ApproachConfig(distances=(2.0, 1.4, 1.0)), seed=0, start=(1.0, 0.0, math.pi)
    )
    assert len(views) == 3
    assert all(c.ndim == 3 and min(c.shape[:2]) >= 8 and c.std() > 0 for c in views.crops)
    assert set(views.labels.tolist()) == {sim.item(2).class_id}
    # Nearer views see the item bigger.
    assert views.pixels[-1] > views.pixels[0]
    backbone = load_backbone("resnet18", allow_random=True, threads=1)
    feats = crop_features(backbone, views.crops)
    assert feats.shape == (3, backbone.dim) and np.all(np.isfinite(feats))
    again = approach_crops(
        sim, 2, ApproachConfig(distances=(2.0, 1.4, 1.0)), seed=0, start=(1.0, 0.0, math.pi)
    )
    np.testing.assert_array_equal(again.crops[1], views.crops[1])


def test_camera_test_views_are_seeded_and_of_test_items(tmp_path) -> None:
    from fiasco_sim.perception.backbones import load_backbone
    from fiasco_sim.perception.crop_cache import CropFeatureCache
    from fiasco_sim.perception.test_views import (
        TestViewConfig,
        cached_view_features,
        camera_test_views,
    )
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    spec = SceneSpec("lab", "procedural", 3)
    scene = build_scene(spec.world_config(), seed=3)
    test_ids = {it.id for it in scene.items if it.test}
    cfg = TestViewConfig(views_per_item=1)
    with RobotSim(scene) as sim:
        sub = type(scene)(
            **{
                **scene.__dict__,
                "items": tuple(
                    it for it in scene.items if it.id in sorted(test_ids)[:6] or not it.test
                ),
            }
        )
        a = camera_test_views(sub, sim, cfg, seed=4)
        b = camera_test_views(sub, sim, cfg, seed=4)
        assert len(a) >= 4 and set(a.item_ids.tolist()) <= test_ids
        assert all(np.array_equal(x, y) for x, y in zip(a.crops, b.crops, strict=True))
        backbone = load_backbone("resnet18", allow_random=True, threads=1)
        cache = CropFeatureCache(tmp_path)
        first = cached_view_features(
            "test", sub, sim, "lab/seed3", backbone, seed=4, config=cfg, cache=cache
        )
        second = cached_view_features(
            "test", sub, sim, "lab/seed3", backbone, seed=4, config=cfg, cache=cache
        )
    assert cache.misses == 1 and cache.hits == 1
    np.testing.assert_array_equal(first["features"], second["features"])
    assert first["features"].shape == (len(a), backbone.dim)
    np.testing.assert_array_equal(first["labels"], a.labels)
