"""Detector interface, NMS, box IoU, metrics, the grid detector's training loop, weights files."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.detection import (
    Detection,
    FrameTruth,
    average_precision,
    box_iou,
    evaluate_detections,
    item_in_box,
    nms,
    weighted_nms,
)
from fiasco_sim.perception.detectors import make_detector
from fiasco_sim.perception.grid_detector import (
    DEFAULT_WEIGHTS,
    GridConfig,
    GridDetector,
    GridNet,
    assign_targets,
    load_weights,
    save_weights,
)
from fiasco_sim.perception.onnx_detector import decode_yolo_output

torch.set_num_threads(1)


def test_box_iou_hand_cases() -> None:
    a = [[0, 0, 10, 10]]
    b = [[0, 0, 10, 10], [5, 0, 15, 10], [10, 10, 20, 20], [2, 2, 4, 4]]
    np.testing.assert_allclose(box_iou(a, b)[0], [1.0, 50 / 150, 0.0, 4 / 100])
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 4)


def test_box_validation() -> None:
    with pytest.raises(FiascoError, match="x1 >= x0"):
        box_iou([[10, 0, 0, 10]], [[0, 0, 1, 1]])
    with pytest.raises(FiascoError, match=r"shape \(n, 4\)"):
        box_iou([[0, 0, 1]], [[0, 0, 1, 1]])


def test_nms_hand_cases() -> None:
    boxes = [[0, 0, 10, 10], [1, 0, 11, 10], [20, 20, 30, 30], [0, 0, 10, 10.5]]
    scores = [0.8, 0.9, 0.5, 0.7]
    # Box 1 (best) suppresses 0 (IoU 0.82) and 3; box 2 is far away and stays.
    assert nms(boxes, scores, 0.5).tolist() == [1, 2]
    # With a threshold above every overlap, nothing is suppressed; order is by score.
    assert nms(boxes, scores, 0.99).tolist() == [1, 0, 3, 2]
    # IoU exactly at the threshold is kept (suppression needs IoU > threshold).
    assert nms([[0, 0, 10, 10], [5, 0, 15, 10]], [0.9, 0.8], 50 / 150).tolist() == [0, 1]
    assert nms(np.zeros((0, 4)), [], 0.5).tolist() == []
    with pytest.raises(FiascoError, match="scores"):
        nms(boxes, [0.1], 0.5)


def test_metrics_hand_cases() -> None:
    truth = [
        FrameTruth(
            [[0, 0, 10, 10], [20, 20, 40, 40], [50, 50, 52, 52]], ignore=[False, False, True]
        )
    ]
    preds = [
        (
            np.array(
                [
                    [0, 0, 10, 10],
                    [0, 0, 9, 10],
                    [60, 60, 70, 70],
                    [50, 50, 52, 52],
                    [20, 20, 40, 41],
                ]
            ),
            np.array([0.9, 0.8, 0.7, 0.6, 0.4]),
        )
    ]
    m = evaluate_detections(preds, truth, iou_threshold=0.5, score_threshold=0.5)
    # Above 0.5: TP (first), FP (duplicate), FP (nothing there), ignored (hits ignored truth).
    assert (m.true_positives, m.false_positives, m.n_detections, m.n_truth) == (1, 2, 3, 2)
    assert m.precision == pytest.approx(1 / 3)
    assert m.recall == pytest.approx(0.5)
    # Ranked TP, FP, FP, TP over 2 truths: AP = 0.5*1 + 0.5*(2/4).
    assert m.ap == pytest.approx(0.75)
    assert average_precision(np.array([1.0, 1.0]), 2) == pytest.approx(1.0)
    assert average_precision(np.array([0.0, 1.0]), 1) == pytest.approx(0.5)
    # COCO area rule: unmatched boxes under min_area (the 9x10 duplicate, the 10x10 one at
    # (60, 60)) are ignored; an unmatched 30x30 box is still a false positive.
    m = evaluate_detections(preds, truth, iou_threshold=0.5, score_threshold=0.5, min_area=400)
    assert (m.true_positives, m.false_positives) == (1, 0)
    big = [(np.array([[100, 100, 130, 130]]), np.array([0.9]))]
    assert (
        evaluate_detections(big, [FrameTruth(np.zeros((0, 4)))], min_area=400).false_positives == 1
    )
    empty = evaluate_detections([(np.zeros((0, 4)), np.zeros(0))], [FrameTruth(np.zeros((0, 4)))])
    assert empty.precision == 1.0 and empty.recall == 1.0


def test_item_in_box() -> None:
    seg = -np.ones((20, 20), dtype=np.int32)
    seg[2:8, 2:8] = 7
    seg[10:20, 10:20] = 3
    assert item_in_box(seg, (2, 2, 8, 8)) == 7
    assert item_in_box(seg, (9, 9, 20, 20)) == 3
    assert item_in_box(seg, (0, 10, 8, 20)) is None


def test_make_detector_unknown_name_and_onnx() -> None:
    with pytest.raises(FiascoError, match="unknown detector 'yolo9'.*oracle, grid, onnx"):
        make_detector("yolo9")
    with pytest.raises(FiascoError, match="model file|onnxruntime"):
        make_detector("onnx")


def test_onnx_output_decoding() -> None:
    # Two classes, three candidates: two overlapping (NMS keeps the best), one below threshold.
    out = np.array(
        [
            [
                [50, 52, 200],
                [50, 50, 200],
                [20, 20, 10],
                [20, 20, 10],
                [0.9, 0.1, 0.05],
                [0.2, 0.85, 0.1],
            ]
        ],
        dtype=np.float32,
    )
    boxes, scores = decode_yolo_output(out, 0.25, 0.45, 10)
    assert scores.tolist() == pytest.approx([0.9])
    np.testing.assert_allclose(boxes[0], [40, 40, 60, 60])
    with pytest.raises(FiascoError, match="4\\+nc"):
        decode_yolo_output(np.zeros((1, 3, 5)), 0.25, 0.45, 10)


def test_assign_targets_marks_centre_cells() -> None:
    cfg = GridConfig()
    pos, target = assign_targets(np.array([[100, 100, 140, 140], [0, 0, 3, 3]]), cfg)
    rows, cols = cfg.grid_size
    grid = pos.reshape(rows, cols)
    assert grid[15, 15] and grid[14, 14] and not grid[11, 11]  # 120/8 = 15 is the centre cell
    assert grid[0, 0]  # a tiny box still gets the cell holding its centre
    np.testing.assert_allclose(target[15 * cols + 15], [100, 100, 140, 140])


def _synthetic(n: int, seed: int) -> tuple[np.ndarray, list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 60, (n, 240, 320, 3)).astype(np.uint8)
    boxes = []
    for f in frames:
        bs = []
        for _ in range(rng.integers(1, 3)):
            w, h = rng.integers(30, 80, 2)
            x0, y0 = rng.integers(0, 320 - w), rng.integers(0, 240 - h)
            f[y0 : y0 + h, x0 : x0 + w] = rng.integers(120, 255, 3)
            bs.append((x0, y0, x0 + w, y0 + h))
        boxes.append(np.array(bs, float))
    return frames, boxes


def test_weighted_nms_averages_offset_duplicates() -> None:
    # Two boxes shifted left/right of one item (IoU 0.6) merge into their score-weighted mean;
    # a far box is untouched. Order is by score; the kept score is the cluster's best.
    boxes = [[0, 0, 20, 10], [5, 0, 25, 10], [50, 50, 60, 60]]
    b, s = weighted_nms(boxes, [0.6, 0.4, 0.9], 0.45)
    np.testing.assert_allclose(s, [0.9, 0.6])
    np.testing.assert_allclose(b, [[50, 50, 60, 60], [2, 0, 22, 10]])
    # Below the threshold nothing merges: the same boxes as plain NMS keeps.
    b, _ = weighted_nms(boxes, [0.6, 0.4, 0.9], 0.7)
    np.testing.assert_allclose(b, np.asarray(boxes, float)[nms(boxes, [0.6, 0.4, 0.9], 0.7)])
    assert weighted_nms(np.zeros((0, 4)), [], 0.5)[0].shape == (0, 4)
    with pytest.raises(FiascoError, match="scores"):
        weighted_nms(boxes, [0.1], 0.5)


def test_training_loop_learns_rectangles() -> None:
    from fiasco_sim.perception.detector_training import (
        DetectorDataset,
        TrainConfig,
        train_grid_detector,
    )

    frames, boxes = _synthetic(96, 0)
    det, hist = train_grid_detector(
        DetectorDataset(frames, boxes),
        GridConfig(widths=(8, 16, 24, 32, 32), neck=24),
        TrainConfig(epochs=10, batch_size=16, lr=1e-2, threads=1),
        progress=False,
    )
    assert hist["epochs"][-1]["loss"] < hist["epochs"][0]["loss"]
    test_frames, test_boxes = _synthetic(16, 1)
    preds = det.predict_arrays(test_frames, score_threshold=0.05)
    m = evaluate_detections(preds, [FrameTruth(b) for b in test_boxes])
    assert m.ap > 0.5


def test_weights_round_trip_and_clear_errors(tmp_path) -> None:
    cfg = GridConfig(widths=(8, 8, 8, 8, 8), neck=8)
    torch.manual_seed(0)
    net = GridNet(cfg)
    path = tmp_path / "w.pt"
    save_weights(path, net, cfg, meta={"score_threshold": 0.3})
    det = GridDetector.load(path)
    assert det.config == cfg and det.meta["score_threshold"] == 0.3
    frame = np.zeros((240, 320, 3), np.uint8)
    with torch.inference_mode():
        np.testing.assert_allclose(
            det.net(torch.zeros(1, 3, 240, 320)), net.eval()(torch.zeros(1, 3, 240, 320))
        )
    assert isinstance(det.detect(frame), list)

    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(path.read_bytes()[:200])
    with pytest.raises(MissingResourceError, match="corrupt.pt.*corrupt"):
        load_weights(corrupt)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(
        MissingResourceError, match="foreign.pt is not a grid detector weights file"
    ):
        load_weights(foreign)
    with pytest.raises(MissingResourceError, match="not found.*nope.pt"):
        make_detector("grid", weights=tmp_path / "nope.pt")
    wrong = tmp_path / "wrong.pt"
    save_weights(wrong, GridNet(GridConfig(widths=(8, 8, 8, 8, 16), neck=8)), cfg)
    with pytest.raises(MissingResourceError, match="wrong.pt do not match the model"):
        load_weights(wrong)


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="shipped weights not built yet")
def test_shipped_weights_load() -> None:
    det = make_detector("grid")
    assert det.weights_hash != "untrained"
    out = det.detect(np.full((240, 320, 3), 90, np.uint8))
    assert all(isinstance(d, Detection) for d in out)


def test_make_detector_bad_option_is_clear() -> None:
    with pytest.raises(FiascoError, match="bad options for detector 'oracle'"):
        make_detector("oracle", min_pixel=3)
    assert make_detector("oracle", min_pixels=3).min_pixels == 3
    with pytest.raises(FiascoError, match="bad options for detector 'grid'"):
        make_detector("grid", score=0.3)


def test_eval_scenes_are_held_out() -> None:
    from fiasco_sim.perception.detector_training import default_scene_specs

    train = default_scene_specs("train")
    held_out = default_scene_specs("eval")
    assert {s.layout for s in held_out} == {"lab", "store"}
    assert not {s.seed for s in train} & {s.seed for s in held_out}
    val = default_scene_specs("val")
    proc = lambda specs: {s.procedural_seed for s in specs if s.texture_source == "procedural"}  # noqa: E731
    assert not proc(train) & proc(held_out)
    # Validation scenes (threshold choice) share nothing with training or held-out scenes.
    assert {s.layout for s in val} == {"lab", "store"}
    assert not {s.seed for s in val} & ({s.seed for s in train} | {s.seed for s in held_out})
    assert not proc(val) & (proc(train) | proc(held_out))
    with pytest.raises(FiascoError, match="split"):
        default_scene_specs("test")


def test_score_threshold_maximises_worst_group_margin() -> None:
    from fiasco_sim.perception.detector_training import DetectorDataset, choose_score_threshold

    class Fixed:
        """Every frame: the true box at score 0.9, a false one at 0.3 (lab) or 0.6 (store)."""

        def predict_arrays(self, frames, score_threshold=None):
            return [
                (np.array([[0, 0, 40, 40], [100, 100, 140, 140]], float), np.array([0.9, fp]))
                for fp in fps[: len(frames)]
            ]

    truth = [np.array([[0, 0, 40, 40]], float)] * 4
    fps = [0.3, 0.3, 0.6, 0.6]
    data = DetectorDataset(
        np.zeros((4, 8, 8, 3), np.uint8),
        truth,
        sources=[
            "lab/procedural/a",
            "lab/procedural/a",
            "store/procedural/b",
            "store/procedural/b",
        ],
    )
    # Precision is 0.5 in store/procedural until the threshold passes 0.6: the lowest threshold
    # clearing every group's false box wins, not the lowest one that suits the pooled frames.
    assert choose_score_threshold(Fixed(), data) == 0.65
    fps = [0.3, 0.3, 0.3, 0.3]
    assert choose_score_threshold(Fixed(), data) == 0.35
