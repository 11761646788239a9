"""A small single-stage grid detector (YOLO-style head) in torch, and its weights file.

The net sees the frame resized to 320×240. A tiny conv backbone goes down to stride 32, a
top-down path (nearest upsampling + 1×1 lateral convs, as in an FPN) brings context back to
stride 8, and a 1×1 head gives each cell of the 40×30 grid an objectness logit and four box
distances (left, top, right, bottom from the cell centre, as ``stride * exp(t)``). A cell is
responsible for an object when its centre lies in the central part of the object's box (the
smallest box wins where boxes overlap), which copes with items standing close together on a
shelf better than one-box-per-centre-cell. Decoding keeps cells whose objectness passes the
score threshold and runs non-maximum suppression.

Weights files are ``torch.save`` dicts ``{"format", "version", "config", "state_dict",
"meta"}``, read back with ``weights_only=True``; anything else is a one-line
:class:`~fiasco_sim.errors.MissingResourceError` naming the file.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.detection import (
    Detection,
    check_frames,
    check_rgb,
    detections_from_arrays,
    nms,
    weighted_nms,
)
from fiasco_sim.perception.frozen import Runtime, check_runtime
from fiasco_sim.threads import torch_threads  # also imported from here by the detector command

WEIGHTS_FORMAT = "fiasco-grid-detector"
WEIGHTS_VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "grid_detector.pt"


@dataclass(frozen=True)
class GridConfig:
    """Architecture of the grid detector (stored in the weights file)."""

    input_width: int = 320
    input_height: int = 240
    widths: tuple[int, ...] = (8, 16, 32, 48, 64)  # strides 2, 4, 8, 16, 32
    neck: int = 32
    center_fraction: float = (
        0.5  # cells whose centre lies in this central part of a box are positive
    )

    @property
    def stride(self) -> int:
        return 8

    @property
    def grid_size(self) -> tuple[int, int]:
        """(rows, cols) of the output grid."""
        return self.input_height // self.stride, self.input_width // self.stride

    def validate(self) -> GridConfig:
        if self.input_width % 8 or self.input_height % 8:
            raise FiascoError(
                f"grid detector input {self.input_width}x{self.input_height} "
                "must be a multiple of 8"
            )
        if len(self.widths) != 5 or any(int(w) < 1 for w in self.widths):
            raise FiascoError(f"grid detector needs 5 positive stage widths, got {self.widths}")
        if not 0.0 < self.center_fraction <= 1.0:
            raise FiascoError(f"center_fraction must be in (0, 1], got {self.center_fraction}")
        return self


def _conv(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class GridNet(nn.Module):
    """Backbone to stride 32, top-down merge to stride 8, 1×1 head: (B, 5, H/8, W/8)."""

    def __init__(self, config: GridConfig) -> None:
        super().__init__()
        w = config.widths
        self.stages = nn.ModuleList()
        cin = 3
        for cout in w:
            self.stages.append(
                nn.Sequential(_conv(cin, cout, 2), _conv(cout, cout, 1))
                if cout >= 48
                else _conv(cin, cout, 2)
            )
            cin = cout
        n = config.neck
        self.lateral = nn.ModuleList([nn.Conv2d(c, n, 1) for c in w[2:]])
        self.smooth = nn.Sequential(
            nn.Conv2d(n, n, 3, 1, 1, bias=False), nn.BatchNorm2d(n), nn.ReLU(inplace=True)
        )
        self.head = nn.Conv2d(n, 5, 1)
        assert self.head.bias is not None
        nn.init.constant_(self.head.bias, 0.0)
        with torch.no_grad():
            self.head.bias[0] = -4.0  # objectness prior ~2 %: most cells are background

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        c3, c4, c5 = feats[2], feats[3], feats[4]
        p = self.lateral[2](c5)
        p = F.interpolate(p, size=c4.shape[-2:], mode="nearest") + self.lateral[1](c4)
        p = F.interpolate(p, size=c3.shape[-2:], mode="nearest") + self.lateral[0](c3)
        return self.head(self.smooth(p))


def cell_centres(config: GridConfig) -> torch.Tensor:
    """(rows*cols, 2) pixel centres (x, y) of the grid cells, in network-input pixels."""
    rows, cols = config.grid_size
    s = config.stride
    ys, xs = torch.meshgrid(torch.arange(rows), torch.arange(cols), indexing="ij")
    return torch.stack([(xs.reshape(-1) + 0.5) * s, (ys.reshape(-1) + 0.5) * s], dim=1).float()


def decode(raw: torch.Tensor, config: GridConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Net output (B, 5, rows, cols) -> boxes (B, cells, 4) in input pixels, scores (B, cells)."""
    b = raw.shape[0]
    flat = raw.reshape(b, 5, -1).permute(0, 2, 1)
    centres = cell_centres(config).to(raw.device)
    dist = torch.exp(flat[..., 1:5].clamp(-6.0, 6.0)) * config.stride
    boxes = torch.stack(
        [
            centres[:, 0] - dist[..., 0],
            centres[:, 1] - dist[..., 1],
            centres[:, 0] + dist[..., 2],
            centres[:, 1] + dist[..., 3],
        ],
        dim=-1,
    )
    return boxes, torch.sigmoid(flat[..., 0])


def assign_targets(boxes: np.ndarray, config: GridConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: positive flag and the (x0, y0, x1, y1) target box (input pixels) it regresses.

    A cell is positive for a box when its centre lies inside the central ``center_fraction``
    of the box (always at least the cell holding the box centre); the smallest box wins.
    """
    centres = cell_centres(config).numpy()
    n_cells = len(centres)
    pos = np.zeros(n_cells, dtype=bool)
    target = np.zeros((n_cells, 4), dtype=np.float32)
    best_area = np.full(n_cells, np.inf)
    cols = config.grid_size[1]
    rows = config.grid_size[0]
    f = config.center_fraction
    for box in np.asarray(boxes, dtype=np.float64).reshape(-1, 4):
        x0, y0, x1, y1 = box
        area = (x1 - x0) * (y1 - y0)
        if area <= 0:
            continue
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        hw, hh = (x1 - x0) * f / 2, (y1 - y0) * f / 2
        inside = (
            (np.abs(centres[:, 0] - cx) <= hw)
            & (np.abs(centres[:, 1] - cy) <= hh)
            & (centres[:, 0] > x0)
            & (centres[:, 0] < x1)
            & (centres[:, 1] > y0)
            & (centres[:, 1] < y1)
        )
        ci = min(cols - 1, max(0, int(cx // config.stride)))
        ri = min(rows - 1, max(0, int(cy // config.stride)))
        inside[ri * cols + ci] = True
        win = inside & (area < best_area)
        pos[win] = True
        best_area[win] = area
        target[win] = box
    return pos, target


def preprocess(frames: list[np.ndarray] | np.ndarray, config: GridConfig) -> torch.Tensor:
    """uint8 (B,)HxWx3 frames -> float (B, 3, H_in, W_in) in [0, 1], resized when needed."""
    return resize_frames(frames, config.input_height, config.input_width)


def resize_frames(frames: list[np.ndarray] | np.ndarray, height: int, width: int) -> torch.Tensor:
    """uint8 (B,)HxWx3 frames -> float (B, 3, height, width) in [0, 1]: the grid detector's
    input (antialiased bilinear resize when the size differs; shared with its ONNX export)."""
    arr = np.asarray(frames) if not isinstance(frames, np.ndarray) else frames
    if arr.ndim == 3:
        arr = arr[None]
    x = torch.from_numpy(np.ascontiguousarray(arr)).permute(0, 3, 1, 2).float().div_(255.0)
    if x.shape[-2:] != (height, width):
        x = F.interpolate(
            x, size=(height, width), mode="bilinear", align_corners=False, antialias=True
        )
    return x


def finish_boxes(
    boxes: np.ndarray,
    scores: np.ndarray,
    scale_xy: tuple[float, float],
    frame_hw: tuple[int, int],
    score_threshold: float,
    iou_threshold: float,
    box_voting: bool,
    max_detections: int,
) -> tuple[np.ndarray, np.ndarray]:
    """One frame's candidate boxes (cells, 4) in network-input pixels and scores (cells,) ->
    the kept boxes in frame pixels and their scores: threshold, scale, clip to the frame, drop
    boxes under 1 px, then NMS (with box voting when ``box_voting``), best ``max_detections``.
    Shared by the torch detector and its ONNX export, so both decode the same way."""
    sx, sy = scale_xy
    h, w = frame_hw
    keep = scores >= score_threshold
    b, s = boxes[keep].astype(np.float64), scores[keep].astype(np.float64)
    b *= (sx, sy, sx, sy)
    b[:, [0, 2]] = np.clip(b[:, [0, 2]], 0, w)
    b[:, [1, 3]] = np.clip(b[:, [1, 3]], 0, h)
    ok = (b[:, 2] - b[:, 0] >= 1) & (b[:, 3] - b[:, 1] >= 1)
    b, s = b[ok], s[ok]
    if box_voting:
        b, s = weighted_nms(b, s, iou_threshold)
        return b[:max_detections], s[:max_detections]
    idx = nms(b, s, iou_threshold)[:max_detections]
    return b[idx], s[idx]


class GridDetector:
    """The trained grid detector: ``detect(rgb, seg=None) -> list[Detection]``."""

    name = "grid"

    def __init__(
        self,
        net: GridNet,
        config: GridConfig,
        *,
        score_threshold: float | None = None,
        iou_threshold: float = 0.45,
        max_detections: int = 50,
        threads: int | None = None,
        box_voting: bool | None = None,
        # the weights file's metadata: plain JSON-like values, read back with float() / bool()
        meta: dict[str, Any] | None = None,
        weights_hash: str = "untrained",
        runtime: Runtime = "eager",
    ) -> None:
        meta = dict(meta or {})
        runtime = check_runtime(runtime)
        if score_threshold is None:
            # The threshold picked on training-scene frames when the weights were made.
            score_threshold = float(meta.get("score_threshold", 0.5))
        if not 0.0 <= score_threshold <= 1.0:
            raise FiascoError(f"score_threshold must be in [0, 1], got {score_threshold}")
        if max_detections < 1:
            raise FiascoError(f"max_detections must be >= 1, got {max_detections}")
        self.net = net.eval()
        self.runtime = runtime
        #: what runs a batch: the net, or its frozen graph (:mod:`fiasco_sim.perception.frozen`)
        self._forward: Callable[[torch.Tensor], torch.Tensor] = self.net
        if runtime == "frozen":
            from fiasco_sim.perception.frozen import freeze

            example = torch.zeros(1, 3, config.input_height, config.input_width)
            with torch_threads(threads):
                self._forward = freeze(self.net, example)
        self.config = config
        self.score_threshold = float(score_threshold)
        self.iou_threshold = float(iou_threshold)
        self.max_detections = int(max_detections)
        self.threads = threads
        # Box voting (weighted NMS) is the default of weights trained with it in mind.
        self.box_voting = (
            bool(meta.get("box_voting", False)) if box_voting is None else bool(box_voting)
        )
        self.meta = meta
        self.weights_hash = weights_hash

    @classmethod
    def load(
        cls,
        weights: str | Path | None = None,
        *,
        score_threshold: float | None = None,
        iou_threshold: float | None = None,
        max_detections: int = 50,
        threads: int | None = None,
        box_voting: bool | None = None,
        runtime: Runtime = "eager",
    ) -> GridDetector:
        """The detector from a weights file (default: the one shipped in ``fiasco_sim/data``),
        its net run ``eager`` or ``frozen`` (:mod:`fiasco_sim.perception.frozen`)."""
        path = Path(weights) if weights is not None else DEFAULT_WEIGHTS
        net, config, meta, digest = load_weights(path)
        if iou_threshold is None:
            iou_threshold = float(meta.get("nms_iou", 0.45))
        return cls(
            net,
            config,
            meta=meta,
            weights_hash=digest,
            score_threshold=score_threshold,
            iou_threshold=iou_threshold,
            max_detections=max_detections,
            threads=threads,
            box_voting=box_voting,
            runtime=runtime,
        )

    def predict_arrays(
        self, frames: list[np.ndarray] | np.ndarray, score_threshold: float | None = None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Boxes (n, 4) in frame pixels and scores (n,) per frame, after thresholding and NMS."""
        thr = self.score_threshold if score_threshold is None else float(score_threshold)
        arr = check_frames(frames)
        h, w = arr.shape[1:3]
        sx, sy = w / self.config.input_width, h / self.config.input_height
        with torch_threads(self.threads), torch.inference_mode():
            boxes, scores = decode(self._forward(preprocess(arr, self.config)), self.config)
        return [
            finish_boxes(
                b,
                s,
                (sx, sy),
                (h, w),
                thr,
                self.iou_threshold,
                self.box_voting,
                self.max_detections,
            )
            for b, s in zip(boxes.numpy(), scores.numpy(), strict=True)
        ]

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list[Detection]:
        """Class-agnostic detections in ``rgb``; with ``seg`` (item-id map) each names its item."""
        rgb = check_rgb(rgb)
        boxes, scores = self.predict_arrays(rgb)[0]
        return detections_from_arrays(boxes, scores, seg)


def save_weights(
    path: str | Path,
    net: GridNet,
    config: GridConfig,
    meta: Mapping[str, object] | None = None,
) -> str:
    """Write a weights file atomically; returns its sha256."""
    from fiasco_sim.storage import atomic_path

    payload = {
        "format": WEIGHTS_FORMAT,
        "version": WEIGHTS_VERSION,
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(config).items()},
        "state_dict": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()},
        "meta": _plain(meta or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _plain(obj: object) -> object:
    """Meta data as plain str/int/float/bool/list/dict (what ``weights_only`` loading accepts)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    return str(obj)


def load_weights(path: str | Path) -> tuple[GridNet, GridConfig, dict[str, Any], str]:
    """Read and validate a grid-detector weights file: (net, config, meta, sha256).

    Missing, unreadable, corrupt or foreign files raise :class:`MissingResourceError` naming
    the file and the problem.
    """
    path = Path(path)
    hint = "train one with `fiasco-sim detector train --out FILE`"
    if not path.is_file():
        raise MissingResourceError(f"grid detector weights not found: {path} ({hint})")
    try:
        raw = path.read_bytes()
        import io

        payload = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:
        raise MissingResourceError(
            f"grid detector weights file {path} is unreadable or corrupt "
            f"({type(exc).__name__}); {hint}"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != WEIGHTS_FORMAT:
        raise MissingResourceError(
            f"{path} is not a grid detector weights file (format tag missing); {hint}"
        )
    if payload.get("version") != WEIGHTS_VERSION:
        raise MissingResourceError(
            f"grid detector weights {path} have version {payload.get('version')!r}, "
            f"expected {WEIGHTS_VERSION}; {hint}"
        )
    try:
        cfg = dict(payload["config"])
        cfg["widths"] = tuple(int(w) for w in cfg["widths"])
        config = GridConfig(**cfg).validate()
        net = GridNet(config)
        net.load_state_dict(payload["state_dict"], strict=True)
    except (KeyError, TypeError, RuntimeError, FiascoError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise MissingResourceError(
            f"grid detector weights {path} do not match the model: {first[:200]}"
        ) from None
    return net.eval(), config, dict(payload.get("meta") or {}), hashlib.sha256(raw).hexdigest()
