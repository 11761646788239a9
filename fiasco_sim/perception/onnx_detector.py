"""A YOLO-layout detector in ONNX format, run with onnxruntime (CPU provider).

The model takes one float32 image (1, 3, S_h, S_w) in [0, 1], RGB; it outputs (1, 4 + nc, N):
per candidate the box centre/size ``cx, cy, w, h`` in input pixels and ``nc`` class scores.
Classes are ignored (the detector is class-agnostic): a candidate's score is its best class
score. Two kinds of file:

- a user-supplied ultralytics export: the frame is letterboxed (resized keeping aspect
  ratio, padded with grey 114), decoded with plain NMS, score threshold 0.25 by default;
- the grid detector exported by ``fiasco-sim detector export`` (``onnx_export.py``): its
  ``fiasco.*`` metadata says to resize the frame as the grid detector does and to decode as
  it does (its score threshold, NMS IoU and box voting, :func:`grid_detector.finish_boxes`),
  so its boxes are the torch detector's up to float rounding.

onnxruntime is an optional extra (``pip install 'fiasco-sim[onnx]'``); without it this
detector is a clear one-line error, never a silent fallback. A missing, corrupt or non-ONNX
file, or a model whose input/output shapes are not the layout above, is a one-line
:class:`MissingResourceError`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TypedDict

import numpy as np

from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.detection import (
    Detection,
    check_frames,
    check_rgb,
    detections_from_arrays,
    nms,
    weighted_nms,
)

ONNX_HINT = "pip install 'fiasco-sim[onnx]'"


class _Decoding(TypedDict):
    """A model's resize mode and decoding defaults (:func:`_meta_defaults`)."""

    preprocess: str
    score_threshold: float
    iou_threshold: float
    box_voting: bool


def letterbox(rgb: np.ndarray, height: int, width: int) -> tuple[np.ndarray, float, float, float]:
    """Resize keeping aspect ratio and pad to (height, width): (image, scale, pad_x, pad_y)."""
    import cv2

    h, w = rgb.shape[:2]
    scale = min(height / h, width / w)
    nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
    resized = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    out = np.full((height, width, 3), 114, dtype=np.uint8)
    px, py = (width - nw) // 2, (height - nh) // 2
    out[py : py + nh, px : px + nw] = resized
    return out, scale, float(px), float(py)


def decode_yolo_output(
    output: np.ndarray, score_threshold: float, iou_threshold: float, max_detections: int
) -> tuple[np.ndarray, np.ndarray]:
    """(1, 4+nc, N) ultralytics output -> boxes (n, 4) x0y0x1y1 in input pixels, scores (n,)."""
    out = np.asarray(output, dtype=np.float64)
    if out.ndim == 3 and out.shape[0] == 1:
        out = out[0]
    if out.ndim != 2 or out.shape[0] < 5:
        raise FiascoError(
            f"ONNX detector output must have shape (1, 4+nc, N), got {np.shape(output)}"
        )
    cx, cy, bw, bh = out[:4]
    scores = out[4:].max(axis=0)
    keep = scores >= score_threshold
    boxes = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], axis=1)[keep]
    scores = scores[keep]
    ok = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    boxes, scores = boxes[ok], scores[ok]
    idx = nms(boxes, scores, iou_threshold)[:max_detections]
    return boxes[idx], scores[idx]


class OnnxDetector:
    """Class-agnostic detections from a YOLO-layout ONNX file (see the module docstring).

    ``score_threshold``, ``iou_threshold`` and ``box_voting`` default to the file's
    ``fiasco.*`` metadata when it has them (an exported grid detector), else to 0.25, 0.45 and
    plain NMS. ``threads`` (onnxruntime intra-op threads) defaults to the project's thread
    setting (``$FIASCO_THREADS``, else all cores).
    """

    name = "onnx"

    def __init__(
        self,
        model: str | Path | None = None,
        *,
        score_threshold: float | None = None,
        iou_threshold: float | None = None,
        max_detections: int = 50,
        threads: int | None = None,
        box_voting: bool | None = None,
    ) -> None:
        if model is None:
            raise FiascoError(
                "the onnx detector needs a model file: make_detector('onnx', model='yolo.onnx') "
                "(in a task: detector.onnx_path)"
            )
        path = Path(model)
        try:
            import onnxruntime as ort
        except ImportError:
            raise MissingResourceError(
                f"the onnx detector needs onnxruntime, which is not installed: {ONNX_HINT}"
            ) from None
        if not path.is_file():
            raise MissingResourceError(f"ONNX detector model not found: {path}")
        if max_detections < 1:
            raise FiascoError(f"max_detections must be >= 1, got {max_detections}")
        if threads is None:
            from fiasco_sim.settings import default_threads

            threads = default_threads()
        if int(threads) < 1:
            raise FiascoError(f"threads must be >= 1, got {threads}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        opts.log_severity_level = 3  # errors only: a bad file is reported below, in one line
        raw = path.read_bytes()
        try:
            self.session = ort.InferenceSession(raw, opts, providers=["CPUExecutionProvider"])
        except Exception as exc:
            first = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else ""
            raise MissingResourceError(
                f"ONNX model {path} could not be loaded (not an ONNX file, or corrupt): "
                f"{type(exc).__name__}" + (f": {first}" if first else "")
            ) from None
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1:
            raise MissingResourceError(
                f"ONNX model {path} must have one image input, got {len(inputs)}"
            )
        shape = list(inputs[0].shape)
        fixed = lambda d: isinstance(d, int)  # noqa: E731  (symbolic dims are strings or None)
        if (
            len(shape) != 4
            or not all(fixed(s) for s in shape[1:])
            or shape[1] != 3
            or (fixed(shape[0]) and shape[0] != 1)
            or min(shape[2:]) < 8
        ):
            raise MissingResourceError(
                f"ONNX model {path} must have a fixed (1, 3, H, W) input, got {shape}"
            )
        if "float" not in str(inputs[0].type):
            raise MissingResourceError(
                f"ONNX model {path} must take a float image input, got {inputs[0].type}"
            )
        oshape = list(outputs[0].shape)
        if (
            len(oshape) != 3
            or (fixed(oshape[0]) and oshape[0] != 1)
            or (fixed(oshape[1]) and oshape[1] < 5)
        ):
            raise MissingResourceError(
                f"ONNX model {path} must output (1, 4+nc, N) boxes and scores, got {oshape}"
            )
        self.meta = dict(self.session.get_modelmeta().custom_metadata_map)
        defaults = _meta_defaults(self.meta, path)
        self.preprocess: str = defaults["preprocess"]
        self.input_name = inputs[0].name
        self.input_height, self.input_width = int(shape[2]), int(shape[3])
        self.path = path
        self.weights_hash = hashlib.sha256(raw).hexdigest()
        self.score_threshold = float(
            defaults["score_threshold"] if score_threshold is None else score_threshold
        )
        self.iou_threshold = float(
            defaults["iou_threshold"] if iou_threshold is None else iou_threshold
        )
        self.box_voting = bool(defaults["box_voting"] if box_voting is None else box_voting)
        if not 0.0 <= self.score_threshold <= 1.0 or not 0.0 <= self.iou_threshold <= 1.0:
            raise FiascoError(
                "score and IoU thresholds must be in [0, 1], "
                f"got {self.score_threshold}, {self.iou_threshold}"
            )
        self.max_detections = int(max_detections)
        self.threads = int(threads)

    def _run(self, x: np.ndarray) -> np.ndarray:
        output: object = self.session.run(None, {self.input_name: x})[0]
        out = np.asarray(output)
        if out.ndim != 3 or out.shape[0] != 1 or out.shape[1] < 5:
            raise FiascoError(f"ONNX detector output must have shape (1, 4+nc, N), got {out.shape}")
        return out

    def predict_arrays(
        self, frames: list[np.ndarray] | np.ndarray, score_threshold: float | None = None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Boxes (n, 4) in frame pixels and scores (n,) per frame (as
        ``GridDetector.predict_arrays``)."""
        thr = self.score_threshold if score_threshold is None else float(score_threshold)
        arr = check_frames(frames)
        return [self._predict(frame, thr) for frame in arr]

    def _predict(self, rgb: np.ndarray, thr: float) -> tuple[np.ndarray, np.ndarray]:
        h, w = rgb.shape[:2]
        if self.preprocess == "stretch":
            from fiasco_sim.perception.grid_detector import finish_boxes, resize_frames

            x = resize_frames(rgb, self.input_height, self.input_width).numpy()
            out = self._run(x)[0].astype(np.float64)
            cx, cy, bw, bh = out[:4]
            boxes = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], axis=1)
            scale = (w / self.input_width, h / self.input_height)
            return finish_boxes(
                boxes,
                out[4:].max(axis=0),
                scale,
                (h, w),
                thr,
                self.iou_threshold,
                self.box_voting,
                self.max_detections,
            )
        img, scale_lb, px, py = letterbox(rgb, self.input_height, self.input_width)
        x = img.astype(np.float32).transpose(2, 0, 1)[None] / 255.0
        if self.box_voting:  # every candidate above the threshold, then NMS with box voting
            boxes, scores = decode_yolo_output(self._run(x), thr, 1.0, 1 << 30)
            boxes, scores = weighted_nms(boxes, scores, self.iou_threshold)
            boxes, scores = boxes[: self.max_detections], scores[: self.max_detections]
        else:
            boxes, scores = decode_yolo_output(
                self._run(x), thr, self.iou_threshold, self.max_detections
            )
        boxes = (boxes - (px, py, px, py)) / scale_lb
        boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, w)
        boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, h)
        return boxes, scores

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list[Detection]:
        """Detections in frame pixels; with ``seg`` (item-id map) each names the item it hits."""
        rgb = check_rgb(rgb)
        boxes, scores = self._predict(rgb, self.score_threshold)
        return detections_from_arrays(boxes, scores, seg)


def _meta_defaults(meta: dict[str, str], path: Path) -> _Decoding:
    """Resize mode and decoding defaults from a model's ``fiasco.*`` metadata (ultralytics
    defaults when it has none)."""
    if "fiasco.format" not in meta:
        return {
            "preprocess": "letterbox",
            "score_threshold": 0.25,
            "iou_threshold": 0.45,
            "box_voting": False,
        }
    from fiasco_sim.perception.onnx_export import ONNX_FORMAT, ONNX_FORMAT_VERSION

    if meta.get("fiasco.format") != ONNX_FORMAT or meta.get("fiasco.version") != str(
        ONNX_FORMAT_VERSION
    ):
        raise MissingResourceError(
            f"ONNX model {path} has fiasco metadata {meta.get('fiasco.format')!r} version "
            f"{meta.get('fiasco.version')!r}, expected {ONNX_FORMAT!r} "
            f"version {ONNX_FORMAT_VERSION}; "
            "re-export it with `fiasco-sim detector export`"
        )
    try:
        return {
            "preprocess": {"stretch": "stretch", "letterbox": "letterbox"}[
                meta["fiasco.preprocess"]
            ],
            "score_threshold": float(meta["fiasco.score_threshold"]),
            "iou_threshold": float(meta["fiasco.nms_iou"]),
            "box_voting": {"true": True, "false": False}[meta["fiasco.box_voting"]],
        }
    except (KeyError, ValueError) as exc:
        raise MissingResourceError(
            f"ONNX model {path} has bad fiasco metadata ({exc}); "
            "re-export it with `fiasco-sim detector export`"
        ) from None
