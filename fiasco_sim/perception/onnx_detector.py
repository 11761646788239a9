"""A user-supplied YOLO model in ONNX format (ultralytics export layout), run with onnxruntime.

The model takes one float32 image (1, 3, S_h, S_w) in [0, 1], RGB, letterboxed (resized
keeping aspect ratio, padded with grey 114); it outputs (1, 4 + nc, N): per candidate the box
centre/size ``cx, cy, w, h`` in input pixels and ``nc`` class scores. Classes are ignored
(the detector is class-agnostic): a candidate's score is its best class score. onnxruntime
is an optional extra (``pip install fiasco-sim[onnx]``); without it this detector is a clear
error, never a silent fallback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.detection import Detection, check_rgb, detections_from_arrays, nms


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
        raise FiascoError(f"ONNX detector output must have shape (1, 4+nc, N), got {np.shape(output)}")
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
    """Class-agnostic detections from a user-supplied ultralytics-layout YOLO ONNX file."""

    name = "onnx"

    def __init__(
        self,
        model: str | Path | None = None,
        *,
        score_threshold: float = 0.25,
        iou_threshold: float = 0.45,
        max_detections: int = 50,
        threads: int | None = 1,
    ) -> None:
        if model is None:
            raise FiascoError("the onnx detector needs a model file: make_detector('onnx', model='yolo.onnx')")
        path = Path(model)
        try:
            import onnxruntime as ort
        except ImportError:
            raise MissingResourceError(
                "the onnx detector needs onnxruntime, which is not installed: pip install 'fiasco-sim[onnx]'"
            ) from None
        if not path.is_file():
            raise MissingResourceError(f"ONNX detector model not found: {path}")
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = int(threads)
            opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise MissingResourceError(f"ONNX model {path} could not be loaded ({type(exc).__name__})") from None
        inp = self.session.get_inputs()[0]
        shape = inp.shape
        if len(shape) != 4 or not all(isinstance(s, int) for s in shape[2:]):
            raise MissingResourceError(f"ONNX model {path} must have a fixed (1, 3, H, W) input, got {shape}")
        self.input_name = inp.name
        self.input_height, self.input_width = int(shape[2]), int(shape[3])
        self.path = path
        self.score_threshold = float(score_threshold)
        self.iou_threshold = float(iou_threshold)
        self.max_detections = int(max_detections)

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list[Detection]:
        """Detections in frame pixels; with ``seg`` (item-id map) each names the item it hits."""
        rgb = check_rgb(rgb)
        img, scale, px, py = letterbox(rgb, self.input_height, self.input_width)
        x = img.astype(np.float32).transpose(2, 0, 1)[None] / 255.0
        output: Any = self.session.run(None, {self.input_name: x})[0]
        boxes, scores = decode_yolo_output(output, self.score_threshold, self.iou_threshold, self.max_detections)
        h, w = rgb.shape[:2]
        boxes = (boxes - (px, py, px, py)) / scale
        boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, w)
        boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, h)
        return detections_from_arrays(boxes, scores, seg)
