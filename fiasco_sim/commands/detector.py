"""``fiasco-sim detector``: train the grid detector on auto-labelled renders, evaluate detectors."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from fiasco_sim.perception.detection import Detector
    from fiasco_sim.perception.detector_training import DetectorDataset, SceneSpec
    from fiasco_sim.perception.grid_detector import GridDetector


class Calibration(TypedDict):
    """What :func:`_calibrate_on_validation` chose and measured (kept in the weights' metadata)."""

    score_threshold: float
    box_voting: bool
    nms_iou: float
    validation_scenes: list[str]
    validation_frames: int
    validation: dict[str, float]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "detector",
        help="train / evaluate the item detector (grid detector trained on auto-labelled renders)",
        description=(
            "train: render frames of randomised store and lab scenes (both texture sources when "
            "the Grocery dataset is present), label them from segmentation, train the grid "
            "detector and write its weights. eval: precision, recall and mAP@0.5 on frames of "
            "held-out scenes (other layout seeds and class appearances), for items covering >= "
            "400 pixels at 320x240. export: write the grid detector as an ONNX file for the onnx "
            "detector (onnxruntime)."
        ),
    )
    sub = p.add_subparsers(dest="detector_command", metavar="ACTION")
    t = sub.add_parser("train", help="render auto-labelled frames and train the grid detector")
    t.add_argument(
        "--frames", type=int, default=2200, help="training frames over all scenes (default 2200)"
    )
    t.add_argument("--epochs", type=int, default=24, help="training epochs (default 24)")
    t.add_argument("--batch-size", type=int, default=16, help="frames per batch (default 16)")
    t.add_argument("--lr", type=float, default=3e-3, help="peak learning rate (default 3e-3)")
    t.add_argument(
        "--seed", type=int, default=0, help="seed of frames, initialisation and batches (default 0)"
    )
    t.add_argument(
        "--out",
        default="fiasco_sim/data/grid_detector.pt",
        help="weights file to write (default: the shipped fiasco_sim/data/grid_detector.pt)",
    )
    t.add_argument(
        "--time-limit",
        type=float,
        default=900.0,
        help="stop training after the epoch that passes this many seconds (default 900)",
    )
    _common(t)
    t.set_defaults(func=run_train)
    k = sub.add_parser(
        "calibrate", help="re-pick the score threshold of a weights file on validation scenes"
    )
    k.add_argument(
        "--weights",
        default="fiasco_sim/data/grid_detector.pt",
        help="weights file to update in place (default: the shipped one)",
    )
    k.add_argument(
        "--frames",
        type=int,
        default=275,
        help="validation frames (default 275, what `train --frames 2200` renders)",
    )
    k.add_argument(
        "--seed", type=int, default=0, help="seed of the validation views (default 0, as train)"
    )
    _common(k)
    k.set_defaults(func=run_calibrate)
    e = sub.add_parser("eval", help="precision / recall / mAP@0.5 on held-out frames")
    e.add_argument(
        "--detector",
        default="grid",
        help="grid (default), onnx (an ONNX file, --onnx) or oracle (sanity check)",
    )
    e.add_argument("--weights", default=None, help="grid weights file (default: the shipped one)")
    e.add_argument(
        "--onnx",
        default=None,
        metavar="FILE.onnx",
        help="ONNX model for --detector onnx (e.g. one written by `detector export`)",
    )
    e.add_argument(
        "--frames",
        type=int,
        default=400,
        help="evaluation frames over all held-out scenes (default 400)",
    )
    e.add_argument("--seed", type=int, default=1, help="seed of the evaluation views (default 1)")
    e.add_argument(
        "--score-threshold",
        type=float,
        default=None,
        help="detection score threshold (default: the one stored with the weights)",
    )
    e.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    _common(e)
    e.set_defaults(func=run_eval)
    x = sub.add_parser(
        "export", help="export the grid detector to ONNX (run it with --detector onnx)"
    )
    x.add_argument("--out", required=True, metavar="FILE.onnx", help="ONNX file to write")
    x.add_argument("--weights", default=None, help="grid weights file (default: the shipped one)")
    x.set_defaults(func=run_export)
    c = sub.add_parser(
        "camera-svm", help="linear-SVM upper bound on camera-mode test views of a task"
    )
    c.add_argument(
        "--task",
        action="append",
        default=None,
        help="task name or file (repeatable; default: lab_grocery and store_procedural)",
    )
    c.add_argument(
        "--backbone", default=None, help="feature extractor (default: the project default)"
    )
    c.add_argument("--seed", type=int, default=0, help="seed of the views (default 0)")
    c.add_argument("--json", default=None, help="also write the results to this JSON file")
    _common(c)
    c.set_defaults(func=run_camera_svm)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--grocery-root", default=None, help="Grocery Store root (default $FIASCO_GROCERY_ROOT)"
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads (default $FIASCO_THREADS or all cores)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _threads(args: argparse.Namespace) -> int:
    from fiasco_sim.settings import default_threads

    n = args.threads if args.threads is not None else default_threads()
    if n < 1:
        raise FiascoError(f"--threads must be >= 1, got {n}")
    return int(n)


def run_train(args: argparse.Namespace) -> int:
    import time

    from fiasco_sim.perception.detector_training import (
        TrainConfig,
        default_scene_specs,
        render_dataset,
        train_grid_detector,
    )
    from fiasco_sim.perception.grid_detector import save_weights
    from fiasco_sim.storage import check_output_file

    if args.frames < 20 or args.epochs < 1:
        raise FiascoError(
            f"need --frames >= 20 and --epochs >= 1, got {args.frames}, {args.epochs}"
        )
    out = check_output_file(args.out, "--out")
    threads = _threads(args)
    start = time.perf_counter()
    specs = default_scene_specs("train", args.grocery_root)
    data = render_dataset(
        specs, args.frames, args.seed, grocery_root=args.grocery_root, progress=not args.no_progress
    )
    # The score threshold is picked on frames of separate validation scenes (unseen layouts
    # and class appearances, like the held-out ones; never the held-out scenes themselves).
    val_specs = default_scene_specs("val", args.grocery_root)
    val = render_dataset(
        val_specs,
        max(len(val_specs), args.frames // 8),
        args.seed,
        grocery_root=args.grocery_root,
        progress=not args.no_progress,
        min_label_pixels=1,
    )
    render_s = time.perf_counter() - start
    cfg = TrainConfig(
        epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed, threads=threads
    )
    det, history = train_grid_detector(
        data, train=cfg, progress=not args.no_progress, time_limit_s=args.time_limit
    )
    calibration = _calibrate_on_validation(det, val, val_specs, threads)
    meta = {
        **calibration,
        "scenes": [s.tag for s in specs],
        "frames": len(data),
        "seed": args.seed,
        "train": {**cfg.__dict__, "threads": threads},
        "epochs_run": len(history["epochs"]),
        "final_loss": history["epochs"][-1]["loss"],
        "render_seconds": round(render_s, 1),
        "train_seconds": round(history["seconds"], 1),
    }
    digest = save_weights(out, det.net, det.config, meta)
    m = calibration["validation"]
    print(
        f"rendered {len(data)} frames of {len(specs)} scenes in {render_s:.0f} s; trained "
        f"{len(history['epochs'])} epochs in {history['seconds']:.0f} s"
    )
    print(
        f"score threshold {det.score_threshold:.2f}; validation (validation scenes): precision "
        f"{m['precision']:.3f} recall {m['recall']:.3f} AP@0.5 {m['ap']:.3f}"
    )
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, sha256 {digest[:12]})")
    return 0


def _calibrate_on_validation(
    det: GridDetector, val: DetectorDataset, val_specs: Sequence[SceneSpec], threads: int
) -> Calibration:
    """Turn on box voting, pick the score threshold on the validation frames and measure
    there; returns the weights-file metadata that records it (shared by train and calibrate)."""
    from fiasco_sim.perception.detector_training import choose_score_threshold, detector_metrics
    from fiasco_sim.perception.grid_detector import torch_threads

    det.box_voting = True
    with torch_threads(threads):
        det.score_threshold = choose_score_threshold(det, val)
        m = detector_metrics(det, val)["all"]
    return {
        "score_threshold": det.score_threshold,
        "box_voting": True,
        "nms_iou": det.iou_threshold,
        "validation_scenes": [s.tag for s in val_specs],
        "validation_frames": len(val),
        "validation": {k: m[k] for k in ("precision", "recall", "ap")},
    }


def run_calibrate(args: argparse.Namespace) -> int:
    """Pick the score threshold of existing weights on validation-scene frames, as `train` does."""
    from fiasco_sim.perception.detector_training import (
        default_scene_specs,
        render_dataset,
    )
    from fiasco_sim.perception.grid_detector import GridDetector, save_weights
    from fiasco_sim.storage import check_output_file

    check_output_file(args.weights, "--weights")  # rewritten in place at the end
    threads = _threads(args)
    det = GridDetector.load(args.weights, threads=threads, box_voting=True)
    val_specs = default_scene_specs("val", args.grocery_root)
    if args.frames < len(val_specs):
        raise FiascoError(
            f"need --frames >= {len(val_specs)} (one per validation scene), got {args.frames}"
        )
    val = render_dataset(
        val_specs,
        args.frames,
        args.seed,
        grocery_root=args.grocery_root,
        progress=not args.no_progress,
        min_label_pixels=1,
    )
    old = float(det.meta.get("score_threshold", 0.5))
    calibration = _calibrate_on_validation(det, val, val_specs, threads)
    digest = save_weights(args.weights, det.net, det.config, {**det.meta, **calibration})
    m = calibration["validation"]
    print(
        f"score threshold {old:.2f} -> {det.score_threshold:.2f}; validation scenes: precision "
        f"{m['precision']:.3f} recall {m['recall']:.3f} AP@0.5 {m['ap']:.3f}"
    )
    print(f"wrote {args.weights} (sha256 {digest[:12]})")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    from fiasco_sim.perception.detector_training import (
        default_scene_specs,
        detector_metrics,
        render_dataset,
    )
    from fiasco_sim.perception.grid_detector import GridDetector, torch_threads
    from fiasco_sim.storage import check_output_file, write_json

    if args.json:
        check_output_file(args.json, "--json")
    threads = _threads(args)
    specs = default_scene_specs("eval", args.grocery_root)
    if args.onnx is not None and args.detector != "onnx":
        raise FiascoError(f"--onnx needs --detector onnx, got --detector {args.detector}")
    det: Detector | None
    if args.detector == "grid":
        det = GridDetector.load(args.weights, score_threshold=args.score_threshold, threads=threads)
    elif args.detector == "onnx":
        from fiasco_sim.perception.onnx_detector import OnnxDetector

        if args.onnx is None:
            raise FiascoError(
                "--detector onnx needs --onnx FILE.onnx (write one with `fiasco-sim detector "
                "export`)"
            )
        det = OnnxDetector(args.onnx, score_threshold=args.score_threshold, threads=threads)
    elif args.detector == "oracle":
        det = None
    else:
        raise FiascoError(f"--detector must be grid, onnx or oracle, got {args.detector!r}")
    data = render_dataset(
        specs,
        args.frames,
        args.seed,
        grocery_root=args.grocery_root,
        progress=not args.no_progress,
        min_label_pixels=1,
    )
    if det is None:
        from fiasco_sim.perception.detection import FrameTruth, evaluate_detections

        m = evaluate_detections(
            [(b, np.ones(len(b))) for b in data.boxes],
            [FrameTruth(b, g) for b, g in zip(data.boxes, data.ignore, strict=True)],
        )
        results: dict[str, dict[str, float]] = {"all": {**m.as_dict(), "frames": len(data)}}
    else:
        with torch_threads(threads):
            results = detector_metrics(det, data)
    print(f"held-out scenes: {', '.join(s.tag for s in specs)}")
    print(f"{'frames':<22} {'n':>5} {'items':>6} {'precision':>9} {'recall':>7} {'mAP@0.5':>8}")
    for name, row in results.items():
        print(
            f"{name:<22} {row['frames']:>5} {row['n_truth']:>6} {row['precision']:>9.3f} "
            f"{row['recall']:>7.3f} {row['ap']:>8.3f}"
        )
    if args.json:
        write_json(
            args.json,
            {
                "detector": args.detector,
                "weights": args.weights,
                "onnx": args.onnx,
                "scenes": [s.tag for s in specs],
                "frames": args.frames,
                "seed": args.seed,
                "metrics": results,
            },
        )
    return 0


def run_export(args: argparse.Namespace) -> int:
    """Export the grid detector (shipped or --weights) to an ONNX file, checked and atomic."""
    from pathlib import Path

    from fiasco_sim.perception.grid_detector import load_weights
    from fiasco_sim.perception.onnx_export import export_grid_onnx
    from fiasco_sim.storage import check_output_file

    out = check_output_file(args.out, "--out")
    if out.suffix.lower() != ".onnx":
        raise FiascoError(f"--out {str(out)!r} must end in .onnx")
    if args.weights is not None:
        load_weights(Path(args.weights))  # a bad weights file fails before the export starts
    info = export_grid_onnx(out, args.weights)
    check = (
        ""
        if info["max_abs_diff"] is None
        else f"; onnxruntime vs torch max |diff| {info['max_abs_diff']:.2g}"
    )
    print(
        f"wrote {info['path']} ({info['bytes'] / 1e6:.2f} MB, sha256 {info['sha256'][:12]}; opset "
        f"{info['opset']}, input {tuple(info['input'])}, output {tuple(info['output'])}; from "
        f"weights {info['weights_sha256'][:12]}{check})"
    )
    return 0


def run_camera_svm(args: argparse.Namespace) -> int:
    from fiasco_sim.experiment.task import load_task
    from fiasco_sim.perception.backbones import DEFAULT_BACKBONE, load_backbone
    from fiasco_sim.perception.test_views import camera_svm_upper_bound
    from fiasco_sim.storage import check_output_file, write_json

    if args.json:
        check_output_file(args.json, "--json")
    backbone = load_backbone(args.backbone or DEFAULT_BACKBONE, threads=_threads(args))
    results = []
    for name in args.task or ["lab_grocery", "store_procedural"]:
        task = load_task(name)
        if args.grocery_root and task.world.texture_source == "grocery":
            import dataclasses

            task = task.replace(
                world=dataclasses.replace(task.world, grocery_root=args.grocery_root)
            )
        r = camera_svm_upper_bound(task, backbone, seed=args.seed, progress=not args.no_progress)
        results.append(r)
        print(
            f"{r['task']:<18} {r['backbone']:<18} classes {r['classes']:>3}  train crops "
            f"{r['train_crops']:>5}  test views {r['test_views']:>4} ({r['test_items']} items)  "
            f"accuracy {r['accuracy']:.3f}  median crop pixels train/test "
            f"{r['median_train_pixels']:.0f}/{r['median_test_pixels']:.0f}"
        )
    if args.json:
        write_json(args.json, {"seed": args.seed, "results": results})
    return 0
