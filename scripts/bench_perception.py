"""Benchmark perception: detector ms/frame at 320x240, backbone ms/crop, end-to-end crops/s.

Prints one table of medians over ``--repeats`` runs. End to end = render RGB + segmentation
of a head-camera frame, detect (grid detector), crop the detections, extract backbone
features of every crop (one batch per frame). Torch, onnxruntime and llvmpipe run on
``--threads`` threads (default 2: the target machine has 2 cores). The grid detector is also
timed as its ONNX export run by onnxruntime (the ``onnx`` detector) on the same frames: the
shipped weights exported into a temporary folder, or ``--onnx FILE``; ``--no-onnx`` skips it
(it needs the ``onnx`` extra). Usage::

    .venv/bin/python scripts/bench_perception.py [--threads 2] [--repeats 5] [--frames 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs; the median is reported")
    parser.add_argument("--frames", type=int, default=30, help="frames per run")
    parser.add_argument("--backbone", default=None, help="default: the project's default backbone")
    parser.add_argument("--weights", default=None, help="grid detector weights (default: shipped)")
    parser.add_argument("--task", default="lab_procedural", help="scene for the end-to-end runs")
    parser.add_argument(
        "--onnx", default=None, help="ONNX model to time (default: export --weights to a temp dir)"
    )
    parser.add_argument("--no-onnx", action="store_true", help="do not time the onnx detector")
    args = parser.parse_args(argv)
    os.environ.setdefault("LP_NUM_THREADS", str(args.threads))
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))

    import numpy as np
    import torch

    from fiasco_sim.perception.backbones import DEFAULT_BACKBONE, load_backbone
    from fiasco_sim.perception.crops import extract_crops
    from fiasco_sim.perception.detector_training import SceneSpec, render_frames
    from fiasco_sim.perception.grid_detector import GridDetector

    torch.set_num_threads(args.threads)
    detector = GridDetector.load(args.weights, threads=args.threads)
    backbone = load_backbone(args.backbone or DEFAULT_BACKBONE, threads=args.threads)

    layout, source = args.task.split("_", 1)
    data = render_frames(SceneSpec(layout, source, 11, 11), args.frames, 0)
    frames = list(data.frames)
    boxes_per_frame = [len(detector.detect(f)) for f in frames]
    onnx_det = None if args.no_onnx else _onnx_detector(args)
    onnx_diff = None
    if onnx_det is not None:  # same boxes as torch (the tests hold this on 400 held-out frames)
        diffs = []
        for f in frames:
            a, b = detector.detect(f), onnx_det.detect(f)
            if len(a) != len(b):
                diffs.append(float("inf"))
            elif a:
                diffs.append(
                    float(np.abs(np.array([d.box for d in a]) - np.array([d.box for d in b])).max())
                )
        onnx_diff = max(diffs, default=0.0)

    cpu: dict[str, list[float]] = {"detector": [], "backbone": [], "onnx": []}

    def time_detector(det=detector, key="detector") -> float:
        t, c = time.perf_counter(), time.process_time()
        for f in frames:
            det.detect(f)
        cpu[key].append((time.process_time() - c) / len(frames) * 1000)
        return (time.perf_counter() - t) / len(frames) * 1000

    crops_pool = []
    for f in frames:
        crops_pool += extract_crops(f, [d.box for d in detector.detect(f)])[0]
    crops_pool = (crops_pool * 4)[:64] if crops_pool else [np.zeros((40, 40, 3), np.uint8)] * 64

    def time_backbone() -> float:
        t, c = time.perf_counter(), time.process_time()
        backbone.extract(crops_pool, batch_size=32)
        cpu["backbone"].append((time.process_time() - c) / len(crops_pool) * 1000)
        return (time.perf_counter() - t) / len(crops_pool) * 1000

    from fiasco_sim.perception.detector_training import aim_head, sample_view
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    scene = build_scene(SceneSpec(layout, source, 11, 11).world_config(), seed=11)
    sim = RobotSim(scene)
    rng = np.random.default_rng(0)
    views = [sample_view(scene, rng) for _ in range(args.frames)]
    views = [v for v in views if v is not None]

    def time_end_to_end() -> tuple[float, float]:
        n_crops = 0
        t = time.perf_counter()
        for pose, target, _ in views:
            sim.set_pose(*pose)
            aim_head(sim, target)
            rgb = sim.render_head(320, 240, "rgb")
            sim.render_head(320, 240, "segmentation")
            dets = detector.detect(rgb)
            crops, _ = extract_crops(rgb, [d.box for d in dets])
            if crops:
                backbone.extract(crops, batch_size=64)
            n_crops += len(crops)
        dt = time.perf_counter() - t
        return n_crops / dt, len(views) / dt

    def time_render() -> float:
        t = time.perf_counter()
        for pose, target, _ in views:
            sim.set_pose(*pose)
            aim_head(sim, target)
            sim.render_head(320, 240, "rgb")
        return (time.perf_counter() - t) / len(views) * 1000

    time_detector(), time_backbone()  # warm-up
    if onnx_det is not None:
        time_detector(onnx_det, "onnx")
    for v in cpu.values():
        v.clear()
    det_ms = [time_detector() for _ in range(args.repeats)]
    onnx_ms = (
        [time_detector(onnx_det, "onnx") for _ in range(args.repeats)]
        if onnx_det is not None
        else []
    )
    bb_ms = [time_backbone() for _ in range(args.repeats)]
    render_ms = [time_render() for _ in range(args.repeats)]
    e2e = [time_end_to_end() for _ in range(args.repeats)]
    sim.close()
    med = statistics.median
    print(
        f"threads {args.threads}; backbone {backbone.name} (input {backbone.input_size}); "
        f"detector weights {detector.weights_hash[:12]}; "
        f"median of {args.repeats} runs of {args.frames} frames"
    )
    print(f"{'measure':<36} {'median':>10} {'min':>10} {'max':>10}")
    rows = [
        ("grid detector ms/frame (320x240)", det_ms),
        ("  detector CPU ms/frame (all threads)", cpu["detector"]),
        ("onnx detector ms/frame (onnxruntime)", onnx_ms),
        ("  onnx detector CPU ms/frame", cpu["onnx"]),
        (f"backbone ms/crop (batch 32, {backbone.input_size}px)", bb_ms),
        ("  backbone CPU ms/crop (all threads)", cpu["backbone"]),
        ("render rgb ms/frame (320x240)", render_ms),
        ("end to end crops/s", [c for c, _ in e2e]),
        ("end to end frames/s", [f for _, f in e2e]),
    ]
    for name, vals in rows:
        if vals:
            print(f"{name:<36} {med(vals):>10.2f} {min(vals):>10.2f} {max(vals):>10.2f}")
    print(f"detections per frame: mean {np.mean(boxes_per_frame):.1f}")
    if onnx_det is not None:
        import onnxruntime

        print(
            f"onnx detector: {onnx_det.path} (onnxruntime {onnxruntime.__version__}, "
            f"{onnx_det.threads} intra-op threads); "
            f"largest box difference to torch on these frames {onnx_diff:.2g} px"
        )
    print(f"load average at the end: {os.getloadavg()[0]:.1f} (machine shared: figures are noisy)")
    return 0


def _onnx_detector(args: argparse.Namespace):
    """The onnx detector on ``--onnx``, or on the grid weights exported to a temporary folder."""
    import tempfile
    from pathlib import Path

    from fiasco_sim.perception.onnx_detector import OnnxDetector

    if args.onnx is not None:
        return OnnxDetector(args.onnx, threads=args.threads)
    from fiasco_sim.perception.onnx_export import export_grid_onnx

    with tempfile.TemporaryDirectory(prefix="bench-onnx-") as tmp:  # the session holds the model
        path = Path(tmp) / "grid_detector.onnx"
        export_grid_onnx(path, args.weights)
        return OnnxDetector(path, threads=args.threads)


if __name__ == "__main__":
    sys.exit(main())
