"""Training the grid detector: auto-labelled frames rendered from the sim, loss and loop.

Frames come from randomised ``store`` and ``lab`` scenes (random robot poses and head
angles, procedural and — when the Grocery dataset is present — dataset textures); their boxes
come from the segmentation render (:mod:`fiasco_sim.perception.oracle_detector`), so no frame
is labelled by hand. The loop itself works on any ``(uint8 frames, list of boxes)`` data.

Loss per frame batch: sigmoid focal loss on every cell's objectness (normalised by the number
of positive cells) plus GIoU loss of the positive cells' boxes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NotRequired, Protocol, TypedDict

import numpy as np
import torch
from torch.nn import functional as F
from tqdm.auto import tqdm

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.detection import as_boxes
from fiasco_sim.perception.grid_detector import (
    GridConfig,
    GridDetector,
    GridNet,
    assign_targets,
    decode,
    preprocess,
    torch_threads,
)
from fiasco_sim.seeding import derive_rng

if TYPE_CHECKING:
    from fiasco_sim.perception.onnx_detector import OnnxDetector
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.config import WorldConfig
    from fiasco_sim.world.layouts import Box
    from fiasco_sim.world.scene import Scene


class TrainHistory(TypedDict):
    """What :func:`train_grid_detector` reports: per-epoch mean losses (``loss``, ``obj``,
    ``box``), the number of frames, the epoch it stopped early after (only when it did) and the
    training seconds (set when training ends)."""

    epochs: list[dict[str, float]]
    frames: int
    stopped_early: NotRequired[int]
    seconds: NotRequired[float]


class Progress(Protocol):
    """A progress bar :func:`render_frames` advances by one per frame (a ``tqdm`` bar)."""

    def update(self, n: int = 1) -> object: ...


@dataclass
class DetectorDataset:
    """Frames at the detector's input size with their boxes (input pixels) and ignore flags."""

    frames: np.ndarray  # (N, H, W, 3) uint8
    boxes: list[np.ndarray]  # per frame (n, 4)
    ignore: list[np.ndarray] = field(
        default_factory=list
    )  # per frame (n,) bool: too small to count
    sources: list[str] = field(default_factory=list)  # per frame e.g. "lab/procedural/seed3"

    def __post_init__(self) -> None:
        if self.frames.ndim != 4 or self.frames.shape[-1] != 3 or self.frames.dtype != np.uint8:
            raise FiascoError(
                "detector frames must be uint8 (N, H, W, 3), "
                f"got {self.frames.shape} {self.frames.dtype}"
            )
        if len(self.boxes) != len(self.frames):
            raise FiascoError(f"{len(self.frames)} frames but {len(self.boxes)} box lists")
        self.boxes = [as_boxes(b) for b in self.boxes]
        if not self.ignore:
            self.ignore = [np.zeros(len(b), dtype=bool) for b in self.boxes]
        if not self.sources:
            self.sources = [""] * len(self.frames)

    def __len__(self) -> int:
        return len(self.frames)

    def subset(self, idx: Sequence[int] | np.ndarray) -> DetectorDataset:
        idx = np.asarray(idx, dtype=np.int64)
        return DetectorDataset(
            self.frames[idx],
            [self.boxes[i] for i in idx],
            [self.ignore[i] for i in idx],
            [self.sources[i] for i in idx],
        )

    @staticmethod
    def concat(parts: Sequence[DetectorDataset]) -> DetectorDataset:
        return DetectorDataset(
            np.concatenate([p.frames for p in parts]),
            [b for p in parts for b in p.boxes],
            [g for p in parts for g in p.ignore],
            [s for p in parts for s in p.sources],
        )


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings of :func:`train_grid_detector`."""

    epochs: int = 12
    batch_size: int = 16
    lr: float = 3e-3
    weight_decay: float = 1e-4
    box_weight: float = 2.0
    focal_gamma: float = 2.0
    focal_alpha: float = 0.25
    flip: bool = True
    photometric: float = 0.25  # max relative brightness / contrast jitter
    seed: int = 0
    threads: int | None = None

    def validate(self) -> TrainConfig:
        if self.epochs < 1 or self.batch_size < 1:
            raise FiascoError(
                f"epochs and batch_size must be >= 1, got {self.epochs}, {self.batch_size}"
            )
        if not self.lr > 0:
            raise FiascoError(f"lr must be positive, got {self.lr}")
        return self


def giou_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 - GIoU of matching (n, 4) boxes, per pair."""
    px0, py0, px1, py1 = pred.unbind(-1)
    tx0, ty0, tx1, ty1 = target.unbind(-1)
    pa = (px1 - px0).clamp(min=0) * (py1 - py0).clamp(min=0)
    ta = (tx1 - tx0).clamp(min=0) * (ty1 - ty0).clamp(min=0)
    iw = (torch.minimum(px1, tx1) - torch.maximum(px0, tx0)).clamp(min=0)
    ih = (torch.minimum(py1, ty1) - torch.maximum(py0, ty0)).clamp(min=0)
    inter = iw * ih
    union = pa + ta - inter + 1e-6
    cw = torch.maximum(px1, tx1) - torch.minimum(px0, tx0)
    ch = torch.maximum(py1, ty1) - torch.minimum(py0, ty0)
    hull = cw * ch + 1e-6
    return 1.0 - (inter / union - (hull - union) / hull)


def detection_loss(
    raw: torch.Tensor,
    pos: torch.Tensor,
    target: torch.Tensor,
    config: GridConfig,
    train: TrainConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Focal objectness loss + weighted GIoU box loss for a batch; (loss, parts)."""
    b = raw.shape[0]
    logits = raw.reshape(b, 5, -1)[:, 0]
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, pos.float(), reduction="none")
    p_t = torch.where(pos, p, 1 - p)
    alpha = torch.where(pos, train.focal_alpha, 1 - train.focal_alpha)
    n_pos = max(1.0, float(pos.sum()))
    obj = (alpha * (1 - p_t) ** train.focal_gamma * ce).sum() / n_pos
    if pos.any():
        boxes, _ = decode(raw, config)
        box = giou_loss(boxes[pos], target[pos]).mean()
    else:
        box = raw.sum() * 0.0
    loss = obj + train.box_weight * box
    return loss, {"obj": float(obj.detach()), "box": float(box.detach())}


def _targets(dataset: DetectorDataset, config: GridConfig) -> tuple[torch.Tensor, torch.Tensor]:
    pos, tgt = zip(*(assign_targets(b, config) for b in dataset.boxes), strict=True)
    return torch.from_numpy(np.stack(pos)), torch.from_numpy(np.stack(tgt))


def _flip_targets(boxes: np.ndarray, width: int) -> np.ndarray:
    out = boxes.copy()
    out[:, 0], out[:, 2] = width - boxes[:, 2], width - boxes[:, 0]
    return out


def train_grid_detector(
    dataset: DetectorDataset,
    config: GridConfig | None = None,
    train: TrainConfig | None = None,
    *,
    progress: bool = True,
    time_limit_s: float | None = None,
) -> tuple[GridDetector, TrainHistory]:
    """Train a grid detector on ``dataset`` (frames at the config's input size).

    Seeded by ``train.seed`` (initialisation, batch order, augmentation). Stops early, after a
    completed epoch, when ``time_limit_s`` is exceeded. Returns the detector and a history
    dict (per-epoch losses, seconds).
    """
    config = (config or GridConfig()).validate()
    train = (train or TrainConfig()).validate()
    h, w = dataset.frames.shape[1:3]
    if (w, h) != (config.input_width, config.input_height):
        raise FiascoError(
            f"training frames are {w}x{h} but the detector input is "
            f"{config.input_width}x{config.input_height}"
        )
    if len(dataset) == 0:
        raise FiascoError("no training frames")
    rng = derive_rng(train.seed, "detector", "train")
    flipped = DetectorDataset(dataset.frames, [_flip_targets(b, w) for b in dataset.boxes])
    pos, tgt = _targets(dataset, config)
    pos_f, tgt_f = _targets(flipped, config) if train.flip else (pos, tgt)
    history: TrainHistory = {"epochs": [], "frames": len(dataset)}
    start = time.perf_counter()
    with torch_threads(train.threads):
        torch.manual_seed(int(rng.integers(2**31)))
        net = GridNet(config)
        opt = torch.optim.AdamW(net.parameters(), lr=train.lr, weight_decay=train.weight_decay)
        steps_per_epoch = math.ceil(len(dataset) / train.batch_size)
        total = steps_per_epoch * train.epochs
        sched = torch.optim.lr_scheduler.OneCycleLR(
            opt, max_lr=train.lr, total_steps=total, pct_start=0.15
        )
        bar = tqdm(total=total, desc="train detector", disable=not progress, unit="batch")
        for epoch in range(train.epochs):
            net.train()
            order = rng.permutation(len(dataset))
            sums = {"loss": 0.0, "obj": 0.0, "box": 0.0}
            for k in range(steps_per_epoch):
                idx = order[k * train.batch_size : (k + 1) * train.batch_size]
                x = preprocess(dataset.frames[idx], config)
                flip = rng.random(len(idx)) < 0.5 if train.flip else np.zeros(len(idx), dtype=bool)
                fl = torch.from_numpy(flip)
                if flip.any():
                    x[fl] = x[fl].flip(-1)
                p = torch.where(fl[:, None], pos_f[idx], pos[idx])
                t = torch.where(fl[:, None, None], tgt_f[idx], tgt[idx])
                if train.photometric > 0:
                    j = train.photometric
                    gain = torch.from_numpy(rng.uniform(1 - j, 1 + j, (len(idx), 1, 1, 1))).float()
                    bias = torch.from_numpy(rng.uniform(-j / 2, j / 2, (len(idx), 1, 1, 1))).float()
                    x = (x * gain + bias).clamp_(0, 1)
                loss, parts = detection_loss(net(x), p, t, config, train)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                sums["loss"] += float(loss.detach())
                sums["obj"] += parts["obj"]
                sums["box"] += parts["box"]
                bar.update(1)
                bar.set_postfix(epoch=epoch + 1, loss=f"{float(loss.detach()):.3f}")
            history["epochs"].append({k: v / steps_per_epoch for k, v in sums.items()})
            if time_limit_s is not None and time.perf_counter() - start > time_limit_s:
                history["stopped_early"] = epoch + 1
                break
        bar.close()
    history["seconds"] = time.perf_counter() - start
    net.eval()
    return GridDetector(net, config, meta={"train": history}), history


# --------------------------------------------------------------------------- auto-labelled frames

ROBOT_RADIUS = 0.4  # keep the base this far (m) from walls and furniture when placing it
MIN_COUNTED_PIXELS = 400  # items covering fewer visible pixels are "ignore" in evaluation
MIN_LABEL_PIXELS = 30  # items with fewer visible pixels are not training targets


@dataclass(frozen=True)
class SceneSpec:
    """One randomised scene to render frames from: layout, texture source, seeds."""

    layout: str  # store | lab
    texture_source: str  # procedural | grocery
    seed: int  # layout seed
    procedural_seed: int = 0  # class appearance of the procedural source

    @property
    def tag(self) -> str:
        return f"{self.layout}/{self.texture_source}/seed{self.seed}/proc{self.procedural_seed}"

    def world_config(self, grocery_root: str | None = None) -> WorldConfig:
        """The :class:`~fiasco_sim.world.config.WorldConfig` of this scene.

        Smaller than the experiments' defaults (fewer containers) so a scene builds in about
        a second; the items, textures and furniture are the same kinds.
        """
        from fiasco_sim.world.config import WorldConfig

        common: dict[str, Any] = {  # keyword arguments of WorldConfig, of several types
            "layout": self.layout,
            "texture_source": self.texture_source,
            "seed": int(self.seed),
            "items_per_container": (3, 4) if self.layout == "lab" else (3, 7),
            "textures_per_class": 2,
        }
        if self.texture_source == "grocery":
            common["grocery_root"] = grocery_root
        else:
            common["procedural_seed"] = int(self.procedural_seed)
        if self.layout == "lab":
            return WorldConfig(class_subset="produce", n_classes=41, n_tables=8, **common)
        return WorldConfig(n_containers=40, n_classes=40, **common)


def texture_sources(grocery_root: str | None = None) -> tuple[str, ...]:
    """``("procedural", "grocery")`` when the Grocery dataset is present, else
    ``("procedural",)``."""
    from fiasco_sim.settings import grocery_root as find_root

    return ("procedural", "grocery") if find_root(grocery_root, required=False) else ("procedural",)


def default_scene_specs(split: str, grocery_root: str | None = None) -> list[SceneSpec]:
    """Training (``train``), validation (``val``) or held-out (``eval``) scenes: both layouts,
    every texture source.

    Validation and held-out scenes use layout seeds and, for the procedural source, class
    appearance seeds of their own, so their frames show arrangements and item looks never
    trained on. Validation scenes pick the score threshold (frames of training scenes are
    too easy and would pick one that is too low); held-out scenes only measure.
    """
    if split not in ("train", "val", "eval"):
        raise FiascoError(f"scene split must be 'train', 'val' or 'eval', got {split!r}")
    # Procedural scenes get more training layouts, each with its own class appearance: the
    # held-out appearances are new, so the net must see many to generalise (dataset photos
    # already vary within a class).
    by_split: dict[str, dict[str, tuple[int, ...]]] = {
        "train": {"procedural": (0, 1, 2, 3, 4), "grocery": (0, 1, 2)},
        "val": {"procedural": (50, 51), "grocery": (50, 51)},
        "eval": {"procedural": (100, 101), "grocery": (100, 101)},
    }
    seeds = by_split[split]
    proc = {"train": (0, 1, 2, 3, 4), "val": (5, 6), "eval": (7, 8)}[split]
    out = []
    for source in texture_sources(grocery_root):
        for layout in ("lab", "store"):
            for k, s in enumerate(seeds[source]):
                out.append(SceneSpec(layout, source, s, proc[k] if source == "procedural" else 0))
    return out


def _point_box_distance(xy: np.ndarray, box: Box) -> float:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    d = xy - np.asarray(box.center[:2])
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    excess = np.abs(local) - np.asarray(box.half[:2])
    return float(np.linalg.norm(np.clip(excess, 0, None)) + min(0.0, float(excess.max())))


def pose_is_free(scene: Scene, xy: np.ndarray, radius: float = ROBOT_RADIUS) -> bool:
    """True when a base of ``radius`` at ``xy`` is inside the free space, clear of walls and
    furniture."""
    xmin, ymin, xmax, ymax = scene.bounds
    if not (xmin + radius <= xy[0] <= xmax - radius and ymin + radius <= xy[1] <= ymax - radius):
        return False
    return all(_point_box_distance(xy, b) >= radius for b in (*scene.walls, *scene.furniture))


def head_camera_pose(sim: RobotSim) -> tuple[np.ndarray, np.ndarray, float]:
    """World position (3,), rotation matrix (3, 3) and vertical fov (degrees) of the head camera."""
    import mujoco

    cam = next(
        (
            i
            for i in range(sim.model.ncam)
            if (mujoco.mj_id2name(sim.model, mujoco.mjtObj.mjOBJ_CAMERA, i) or "").endswith(
                "head_camera"
            )
        ),
        None,
    )
    if cam is None:
        raise FiascoError("the scene has no head camera")
    return (
        sim.data.cam_xpos[cam].copy(),
        sim.data.cam_xmat[cam].reshape(3, 3).copy(),
        float(sim.model.cam_fovy[cam]),
    )


def aim_head(
    sim: RobotSim, target: Vector, pan_offset: float = 0.0, tilt_offset: float = 0.0
) -> None:
    """Point the head camera at world point ``target`` (two fixed-point passes), plus offsets."""
    target = np.asarray(target, dtype=np.float64)
    pan, tilt = 0.0, 0.0
    x, y, yaw = sim.true_pose()
    for _ in range(2):
        sim.set_head(pan, tilt, instant=True)
        pos, _, _ = head_camera_pose(sim)
        d = target - pos
        pan = math.atan2(d[1], d[0]) - yaw
        pan = math.atan2(math.sin(pan), math.cos(pan))
        tilt = math.atan2(-d[2], math.hypot(d[0], d[1]))
    sim.set_head(pan + pan_offset, tilt + tilt_offset, instant=True)


def sample_view(
    scene: Scene, rng: np.random.Generator, max_tries: int = 50
) -> tuple[tuple[float, float, float], np.ndarray, int] | None:
    """A random free robot pose looking roughly at a random container, and the point it looks at.

    The base stands in front of the container (up to 2.2 m back from its approach point, up
    to 1.2 m sideways), turned toward it with up to ±0.5 rad of error; the head aims at a
    random item of the container. Returns ``(pose, target, item_id)``.
    """
    containers = [c for c in scene.containers if c.items]
    if not containers:
        return None
    for _ in range(max_tries):
        c = containers[int(rng.integers(len(containers)))]
        ax, ay, ayaw = c.approach
        back = 2.4 * rng.random() ** 2 - 0.2  # near views more often: items are small
        side = rng.uniform(-1.2, 1.2)
        fx, fy = math.cos(ayaw), math.sin(ayaw)
        xy = np.array([ax - back * fx - side * fy, ay - back * fy + side * fx])
        if not pose_is_free(scene, xy):
            continue
        item = scene.items[int(c.items[int(rng.integers(len(c.items)))])]
        target = np.array(item.position, dtype=np.float64) + (0, 0, rng.uniform(0.0, 0.15))
        yaw = math.atan2(target[1] - xy[1], target[0] - xy[0]) + rng.uniform(-0.5, 0.5)
        return (float(xy[0]), float(xy[1]), float(yaw)), target, int(item.id)
    return None


def render_frames(
    spec: SceneSpec,
    n_frames: int,
    seed: int,
    *,
    width: int = 320,
    height: int = 240,
    grocery_root: str | None = None,
    progress: Progress | None = None,
    min_label_pixels: int = MIN_LABEL_PIXELS,
) -> DetectorDataset:
    """``n_frames`` auto-labelled head-camera frames of one randomised scene.

    Labels are the oracle boxes of every item with ≥ ``min_label_pixels`` visible pixels;
    those under :data:`MIN_COUNTED_PIXELS` are flagged ``ignore`` (evaluation frames use
    ``min_label_pixels=1``, so a detection of a barely visible item is never a false positive).
    A view whose target item is hidden (e.g. behind a wall) is redrawn, except one in ten kept
    as a background example.
    """
    from fiasco_sim.perception.oracle_detector import item_boxes
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    rng = derive_rng(seed, "detector", "frames", spec.tag)
    scene = build_scene(spec.world_config(grocery_root), seed=spec.seed)
    frames = np.zeros((n_frames, height, width, 3), dtype=np.uint8)
    boxes: list[np.ndarray] = []
    ignore: list[np.ndarray] = []
    with RobotSim(scene) as sim:
        k = 0
        while k < n_frames:
            view = sample_view(scene, rng)
            if view is None:
                raise FiascoError(f"scene {spec.tag}: found no free robot pose facing a container")
            pose, target, item_id = view
            sim.set_pose(*pose)
            aim_head(sim, target, rng.uniform(-0.25, 0.25), rng.uniform(-0.15, 0.15))
            found = item_boxes(
                sim.item_mask(sim.render_head(width, height, "segmentation")), min_label_pixels
            )
            if item_id not in found.ids and rng.random() < 0.9:
                continue
            frames[k] = sim.render_head(width, height, "rgb")
            boxes.append(found.boxes)
            ignore.append(found.pixels < MIN_COUNTED_PIXELS)
            k += 1
            if progress is not None:
                progress.update(1)
    return DetectorDataset(frames, boxes, ignore, [spec.tag] * n_frames)


def render_dataset(
    specs: Sequence[SceneSpec],
    n_frames: int,
    seed: int,
    *,
    grocery_root: str | None = None,
    progress: bool = True,
    min_label_pixels: int = MIN_LABEL_PIXELS,
) -> DetectorDataset:
    """About ``n_frames`` frames split evenly over ``specs`` (each scene rendered in turn)."""
    if n_frames < len(specs):
        raise FiascoError(
            f"need at least one frame per scene: {n_frames} frames for {len(specs)} scenes"
        )
    per = [
        n_frames // len(specs) + (1 if i < n_frames % len(specs) else 0) for i in range(len(specs))
    ]
    bar = tqdm(total=n_frames, desc="render frames", unit="frame", disable=not progress)
    try:
        parts = [
            render_frames(
                s,
                n,
                seed,
                grocery_root=grocery_root,
                progress=bar,
                min_label_pixels=min_label_pixels,
            )
            for s, n in zip(specs, per, strict=True)
        ]
    finally:
        bar.close()
    return DetectorDataset.concat(parts)


def detector_metrics(
    detector: GridDetector | OnnxDetector,
    dataset: DetectorDataset,
    *,
    batch_size: int = 16,
    iou_threshold: float = 0.5,
    score_threshold: float | None = None,
) -> dict[str, dict[str, float | int]]:
    """Precision/recall at the detector's threshold and AP (mAP@0.5, one class) on ``dataset``,
    overall and per texture source (frames' ``sources``)."""
    from fiasco_sim.perception.detection import FrameTruth, evaluate_detections

    preds = []
    for start in range(0, len(dataset), batch_size):
        preds += detector.predict_arrays(
            dataset.frames[start : start + batch_size], score_threshold=0.01
        )
    thr = detector.score_threshold if score_threshold is None else float(score_threshold)
    truths = [FrameTruth(b, g) for b, g in zip(dataset.boxes, dataset.ignore, strict=True)]
    groups: dict[str, list[int]] = {"all": list(range(len(dataset)))}
    for i, tag in enumerate(dataset.sources):
        parts = tag.split("/")
        if len(parts) >= 2:
            groups.setdefault(parts[1], []).append(i)
            groups.setdefault(f"{parts[0]}/{parts[1]}", []).append(i)
    out: dict[str, dict[str, float | int]] = {}
    for name, idx in groups.items():
        m = evaluate_detections(
            [preds[i] for i in idx],
            [truths[i] for i in idx],
            iou_threshold,
            thr,
            min_area=MIN_COUNTED_PIXELS,
        )
        out[name] = {**m.as_dict(), "frames": len(idx)}
    return out


def choose_score_threshold(
    detector: GridDetector,
    dataset: DetectorDataset,
    *,
    min_precision: float = 0.8,
    min_recall: float = 0.9,
) -> float:
    """The score threshold (0.05 steps) with the largest worst-case margin to the targets.

    For each layout and texture source of ``dataset`` (frames' ``sources``, e.g.
    ``store/procedural``) the margin is
    ``min(precision - min_precision, recall - min_recall)``; the threshold maximising the
    smallest margin over these groups wins (ties: the lower threshold). Meant for frames of the
    validation scenes, never the held-out ones.
    """
    from fiasco_sim.perception.detection import FrameTruth, evaluate_detections

    preds = []
    for start in range(0, len(dataset), 16):
        preds += detector.predict_arrays(dataset.frames[start : start + 16], score_threshold=0.01)
    truths = [FrameTruth(b, g) for b, g in zip(dataset.boxes, dataset.ignore, strict=True)]
    groups: dict[str, list[int]] = {}
    for i, tag in enumerate(dataset.sources):
        parts = tag.split("/")
        groups.setdefault("/".join(parts[:2]) if len(parts) >= 2 else "all", []).append(i)
    best_margin, best_thr = -np.inf, 0.5
    for thr in np.round(np.arange(0.05, 0.951, 0.05), 2):
        margin = np.inf
        for idx in groups.values():
            m = evaluate_detections(
                [preds[i] for i in idx],
                [truths[i] for i in idx],
                0.5,
                float(thr),
                min_area=MIN_COUNTED_PIXELS,
            )
            margin = min(margin, m.precision - min_precision, m.recall - min_recall)
        if margin > best_margin + 1e-9:
            best_margin, best_thr = margin, round(float(thr), 2)
    return best_thr
