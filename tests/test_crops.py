"""Crops from boxes, crop features, the crop feature cache and the oracle on hand-made item maps."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.crop_cache import CropFeatureCache, cache_key, pose_bucket
from fiasco_sim.perception.crops import crop_features, extract_crops, square_boxes
from fiasco_sim.perception.oracle_detector import OracleDetector, item_boxes

torch.set_num_threads(1)


def test_square_boxes_pad_shift_and_clip() -> None:
    frame = (240, 320)
    # 20x10 box, padding 0.25 of the longer side each way -> 30x30 square around the centre.
    np.testing.assert_array_equal(
        square_boxes([[100, 100, 120, 110]], frame, 0.25), [[95, 90, 125, 120]]
    )
    # Near the left border the square is shifted inside, not cut.
    np.testing.assert_array_equal(
        square_boxes([[0, 100, 20, 120]], frame, 0.25), [[0, 95, 30, 125]]
    )
    # A box taller than the frame can only be clipped.
    np.testing.assert_array_equal(
        square_boxes([[100, 0, 120, 240]], frame, 0.0), [[0, 0, 240, 240]]
    )
    with pytest.raises(FiascoError, match="padding"):
        square_boxes([[0, 0, 1, 1]], frame, -0.1)


def test_extract_crops_drops_tiny_ones() -> None:
    rgb = np.random.default_rng(0).integers(0, 255, (240, 320, 3)).astype(np.uint8)
    crops, kept = extract_crops(rgb, [[10, 10, 50, 40], [100, 100, 102, 102]], padding=0.1)
    assert kept.tolist() == [0]
    assert crops[0].shape == (48, 48, 3) and crops[0].dtype == np.uint8
    np.testing.assert_array_equal(crops[0], rgb[1:49, 6:54])  # centre (30, 25), side 48
    with pytest.raises(FiascoError, match="RGB frame"):
        extract_crops(rgb[..., 0], [[0, 0, 10, 10]])


def test_crop_features_have_backbone_dim() -> None:
    from fiasco_sim.perception.backbones import load_backbone

    backbone = load_backbone("resnet18", allow_random=True, threads=1)
    rgb = np.random.default_rng(1).integers(0, 255, (240, 320, 3)).astype(np.uint8)
    crops, _ = extract_crops(rgb, [[10, 10, 80, 60], [200, 100, 260, 200]])
    feats = crop_features(backbone, crops)
    assert feats.shape == (2, backbone.dim) and feats.dtype == np.float32
    assert np.all(np.isfinite(feats)) and not np.allclose(feats[0], feats[1])
    assert crop_features(backbone, []).shape == (0, backbone.dim)


def test_oracle_boxes_from_item_map() -> None:
    seg = -np.ones((240, 320), dtype=np.int32)
    seg[10:30, 40:45] = 4  # 100 pixels
    seg[100:102, 100:103] = 9  # 6 pixels: below the minimum
    seg[200:240, 300:320] = 2
    dets = OracleDetector(min_pixels=50).detect(None, seg)
    assert [(d.item_id, d.box) for d in dets] == [
        (2, (300.0, 200.0, 320.0, 240.0)),
        (4, (40.0, 10.0, 45.0, 30.0)),
    ]
    found = item_boxes(seg)
    assert found.ids.tolist() == [2, 4, 9] and found.pixels.tolist() == [800, 100, 6]
    with pytest.raises(FiascoError, match="segmentation"):
        OracleDetector().detect(np.zeros((240, 320, 3), np.uint8))
    with pytest.raises(FiascoError, match="item-id map"):
        OracleDetector().detect(None, seg.astype(float))


def test_pose_bucket_wraps_and_quantises() -> None:
    a = pose_bucket((1.02, -0.49, np.pi), (0.0, -0.3))
    b = pose_bucket((0.98, -0.51, -np.pi), (0.01, -0.3))
    assert a == b
    assert pose_bucket((1.2, 0, 0), (0, 0)) != pose_bucket((1.0, 0, 0), (0, 0))


def test_cache_hit_gives_identical_array_and_corrupt_file_is_rebuilt(tmp_path) -> None:
    cache = CropFeatureCache(tmp_path)
    parts = {
        "task": "lab",
        "seed": 3,
        "item": 7,
        "pose": pose_bucket((1, 2, 0), (0, 0)),
        "backbone": "x",
        "weights": "abc",
    }
    calls = []

    def compute() -> dict[str, np.ndarray]:
        calls.append(1)
        return {
            "features": np.random.default_rng(len(calls)).normal(size=(3, 16)).astype(np.float32)
        }

    first = cache.get_or_compute(parts, compute)["features"]
    second = cache.get_or_compute(parts, compute)["features"]
    assert len(calls) == 1 and cache.hits == 1 and cache.misses == 1
    np.testing.assert_array_equal(first, second)
    assert second.dtype == np.float32
    other = cache.get_or_compute({**parts, "item": 8}, compute)["features"]
    assert len(calls) == 2 and not np.array_equal(other, first)

    path = cache.path_for(cache_key(**parts))
    path.write_bytes(b"not an npz file")
    rebuilt = cache.get_or_compute(parts, compute)["features"]
    assert len(calls) == 3 and rebuilt.shape == (3, 16)
    assert cache.get_or_compute(parts, compute)["features"].tobytes() == rebuilt.tobytes()
    assert not list(tmp_path.rglob("*.tmp*"))  # atomic writes leave no temporaries
