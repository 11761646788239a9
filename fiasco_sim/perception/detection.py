"""Box geometry, non-maximum suppression and detection metrics (the detector contract,
``Detection`` and ``Detector``, is in :mod:`fiasco_sim.contracts`; the registry of detectors in
:mod:`fiasco_sim.perception.detectors`).

A detector turns one RGB camera frame into class-agnostic boxes with scores (the learner
classifies the crops). Boxes are ``(x0, y0, x1, y1)`` in pixels, ``x1``/``y1`` exclusive, so a
box covering pixel columns 3..9 is ``(3, *, 10, *)``. When ground truth is available (the
segmentation render) a detection also names the item it hits.

Metrics follow PASCAL VOC: detections are matched greedily by score to the unmatched
ground-truth box of highest IoU (≥ the threshold); ground truth flagged ``ignore`` (e.g. items
covering fewer than 400 pixels) neither counts as missed nor turns a detection that hits it
into a false positive. As in COCO's area-range evaluation, an unmatched detection whose box is
smaller than ``min_area`` is ignored too (it is about an object outside the evaluated size
range). AP is the area under the all-point interpolated precision/recall curve.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import ArrayLike

# the detector contract's types (defined in fiasco_sim.contracts), re-exported for perception
from fiasco_sim.contracts import Box, Detection, Detector  # noqa: F401
from fiasco_sim.errors import FiascoError


def as_box(values: Iterable[float]) -> Box:
    """Four numbers as a :data:`Box` of floats."""
    x0, y0, x1, y1 = (float(v) for v in values)
    return x0, y0, x1, y1


def check_rgb(rgb: ArrayLike) -> np.ndarray:
    """``rgb`` as a uint8 HxWx3 array, or a one-line error saying what it is instead."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise FiascoError(f"expected an RGB frame of shape (H, W, 3), got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise FiascoError(f"expected a uint8 RGB frame, got dtype {arr.dtype}")
    return arr


def check_frames(frames: ArrayLike) -> np.ndarray:
    """A batch of uint8 RGB frames ``(B, H, W, 3)`` (one frame ``(H, W, 3)`` becomes a batch of
    one); anything else is a one-line :class:`FiascoError`."""
    arr = frames if isinstance(frames, np.ndarray) else np.asarray(frames)
    if arr.ndim == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8:
        raise FiascoError(
            f"expected uint8 frames of shape (B, H, W, 3), got {arr.shape} {arr.dtype}"
        )
    return arr


def as_boxes(boxes: ArrayLike) -> np.ndarray:
    """Boxes as a float64 (n, 4) array; rejects other shapes and x1 < x0 / y1 < y0."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 4))
    if arr.ndim == 1 and arr.shape[0] == 4:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise FiascoError(f"boxes must have shape (n, 4) as (x0, y0, x1, y1), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise FiascoError("boxes contain NaN or infinite coordinates")
    if np.any(arr[:, 2] < arr[:, 0]) or np.any(arr[:, 3] < arr[:, 1]):
        raise FiascoError("boxes must satisfy x1 >= x0 and y1 >= y0")
    return arr


def box_area(boxes: ArrayLike) -> np.ndarray:
    """Areas of (n, 4) boxes."""
    b = as_boxes(boxes)
    return (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])


def box_iou(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Pairwise IoU matrix (len(a), len(b)) of two box sets; 0 where the union is empty."""
    a, b = as_boxes(a), as_boxes(b)
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    ix0 = np.maximum(a[:, None, 0], b[None, :, 0])
    iy0 = np.maximum(a[:, None, 1], b[None, :, 1])
    ix1 = np.minimum(a[:, None, 2], b[None, :, 2])
    iy1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(ix1 - ix0, 0, None) * np.clip(iy1 - iy0, 0, None)
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, inter / union, 0.0)


def nms(boxes: ArrayLike, scores: ArrayLike, iou_threshold: float = 0.45) -> np.ndarray:
    """Indices of the boxes kept by greedy non-maximum suppression, highest score first.

    A box is dropped when its IoU with an already kept, higher-scoring box exceeds
    ``iou_threshold``. Ties in score keep the lower index first (stable sort).
    """
    _, _, groups = _greedy_groups(boxes, scores, iou_threshold, "nms")
    return np.asarray([kept for kept, _ in groups], dtype=np.int64)


def weighted_nms(
    boxes: ArrayLike, scores: ArrayLike, iou_threshold: float = 0.45
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy NMS with box voting: each kept box becomes the score-weighted mean of itself and
    the boxes it suppresses (IoU > ``iou_threshold``); its score stays the highest one.

    Neighbouring grid cells on one elongated item tend to predict boxes shifted to either side
    of it; averaging such a cluster centres the box instead of keeping one of the shifted ones.
    Returns (boxes (n, 4), scores (n,)), highest score first.
    """
    b, s, groups = _greedy_groups(boxes, scores, iou_threshold, "weighted_nms")
    out_b = [(b[g] * s[g][:, None]).sum(0) / max(float(s[g].sum()), 1e-12) for _, g in groups]
    out_s = [float(s[kept]) for kept, _ in groups]
    return np.asarray(out_b, dtype=np.float64).reshape(-1, 4), np.asarray(out_s, dtype=np.float64)


def _greedy_groups(
    boxes: ArrayLike, scores: ArrayLike, iou_threshold: float, caller: str
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, np.ndarray]]]:
    """The greedy NMS pass shared by :func:`nms` and :func:`weighted_nms`.

    Returns the validated boxes and scores and, highest score first, each kept box's index with
    the indices it suppresses (itself included).
    """
    b = as_boxes(boxes)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(s) != len(b):
        raise FiascoError(f"{caller} got {len(b)} boxes but {len(s)} scores")
    if not 0.0 <= iou_threshold <= 1.0:
        raise FiascoError(f"iou_threshold must be in [0, 1], got {iou_threshold}")
    order = np.argsort(-s, kind="stable")
    groups: list[tuple[int, np.ndarray]] = []
    while len(order):
        i = int(order[0])
        overlap = box_iou(b[i : i + 1], b[order])[0]
        suppressed = (overlap > iou_threshold) | (order == i)
        groups.append((i, order[suppressed]))
        order = order[~suppressed]
    return b, s, groups


def detections_from_arrays(
    boxes: np.ndarray, scores: np.ndarray, seg: np.ndarray | None = None, min_overlap: float = 0.3
) -> list[Detection]:
    """Wrap arrays as :class:`Detection` objects, naming the item each box hits when ``seg`` is
    given."""
    out = []
    for box, score in zip(as_boxes(boxes), np.asarray(scores).reshape(-1), strict=True):
        item = item_in_box(seg, box, min_overlap) if seg is not None else None
        out.append(Detection(as_box(box), float(score), item))
    return out


def item_in_box(seg: np.ndarray, box: Sequence[float], min_fraction: float = 0.3) -> int | None:
    """The item id (>= 0) covering most pixels inside ``box`` of an item-id map, or None.

    None when no item covers at least ``min_fraction`` of the box (the box hits background).
    """
    h, w = seg.shape[:2]
    x0, y0 = max(0, int(np.floor(box[0]))), max(0, int(np.floor(box[1])))
    x1, y1 = min(w, int(np.ceil(box[2]))), min(h, int(np.ceil(box[3])))
    if x1 <= x0 or y1 <= y0:
        return None
    patch = seg[y0:y1, x0:x1].reshape(-1)
    patch = patch[patch >= 0]
    if patch.size == 0:
        return None
    ids, counts = np.unique(patch, return_counts=True)
    best = int(np.argmax(counts))
    if counts[best] < min_fraction * (x1 - x0) * (y1 - y0):
        return None
    return int(ids[best])


@dataclass
class FrameTruth:
    """Ground truth of one frame: boxes, and which of them are ignored (too small, cut off)."""

    boxes: np.ndarray
    ignore: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        self.boxes = as_boxes(self.boxes)
        ign = np.asarray(self.ignore, dtype=bool).reshape(-1)
        if ign.size == 0 and len(self.boxes):
            ign = np.zeros(len(self.boxes), dtype=bool)
        if len(ign) != len(self.boxes):
            raise FiascoError(
                f"ignore flags ({len(ign)}) do not match ground-truth boxes ({len(self.boxes)})"
            )
        self.ignore = ign


@dataclass(frozen=True)
class DetectionMetrics:
    """Precision and recall at ``score_threshold`` and AP over all scores, at one IoU threshold."""

    precision: float
    recall: float
    ap: float
    n_truth: int
    n_detections: int
    true_positives: int
    false_positives: int
    iou_threshold: float
    score_threshold: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def match_frame(
    det_boxes: np.ndarray,
    det_scores: np.ndarray,
    truth: FrameTruth,
    iou_threshold: float,
    min_area: float = 0.0,
) -> np.ndarray:
    """Per detection: 1 true positive, 0 false positive, -1 ignored (hit an ignored truth box,
    or unmatched with a box smaller than ``min_area``)."""
    det_boxes = as_boxes(det_boxes)
    order = np.argsort(-np.asarray(det_scores, dtype=np.float64), kind="stable")
    result = np.zeros(len(det_boxes), dtype=np.int8)
    small = box_area(det_boxes) < min_area if len(det_boxes) else np.zeros(0, dtype=bool)
    if len(truth.boxes) == 0:
        result[small] = -1
        return result
    iou = box_iou(det_boxes, truth.boxes)
    taken = np.zeros(len(truth.boxes), dtype=bool)
    for i in order:
        # Prefer an unmatched counted box; fall back to an ignored one, else a false positive.
        cand = np.where((iou[i] >= iou_threshold) & ~taken & ~truth.ignore)[0]
        if len(cand):
            j = cand[np.argmax(iou[i, cand])]
            taken[j] = True
            result[i] = 1
            continue
        if np.any((iou[i] >= iou_threshold) & truth.ignore) or small[i]:
            result[i] = -1
    return result


def average_precision(tp: np.ndarray, n_truth: int) -> float:
    """All-point interpolated AP from a score-sorted 0/1 true-positive vector."""
    if n_truth == 0:
        return float("nan")
    if len(tp) == 0:
        return 0.0
    ctp = np.cumsum(tp)
    cfp = np.cumsum(1 - tp)
    recall = ctp / n_truth
    precision = ctp / np.maximum(ctp + cfp, 1)
    mrec = np.concatenate([[0.0], recall, [recall[-1]]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.where(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))


def evaluate_detections(
    predictions: Sequence[tuple[np.ndarray, np.ndarray]],
    truths: Sequence[FrameTruth],
    iou_threshold: float = 0.5,
    score_threshold: float = 0.5,
    min_area: float = 0.0,
) -> DetectionMetrics:
    """Precision/recall (detections scoring ≥ ``score_threshold``) and AP over a set of frames.

    ``predictions[k]`` is ``(boxes (n, 4), scores (n,))`` of frame ``k``; ``truths[k]`` its
    ground truth. Unmatched detections with box area under ``min_area`` are ignored (see the
    module docstring). Precision is 1 when nothing is detected, recall 1 when there is nothing
    to find.
    """
    if len(predictions) != len(truths):
        raise FiascoError(
            f"got predictions for {len(predictions)} frames but truth for {len(truths)}"
        )
    all_scores, all_tp = [], []
    n_truth = 0
    for (boxes, scores), truth in zip(predictions, truths, strict=True):
        scores = np.asarray(scores, dtype=np.float64).reshape(-1)
        boxes = as_boxes(boxes)
        if len(scores) != len(boxes):
            raise FiascoError(f"a frame has {len(boxes)} boxes but {len(scores)} scores")
        m = match_frame(boxes, scores, truth, iou_threshold, min_area)
        counted = m >= 0
        all_scores.append(scores[counted])
        all_tp.append(m[counted].astype(np.float64))
        n_truth += int(np.sum(~truth.ignore))
    scores = np.concatenate(all_scores) if all_scores else np.zeros(0)
    tp = np.concatenate(all_tp) if all_tp else np.zeros(0)
    order = np.argsort(-scores, kind="stable")
    ap = average_precision(tp[order], n_truth)
    above = scores >= score_threshold
    n_tp = int(tp[above].sum())
    n_det = int(above.sum())
    return DetectionMetrics(
        precision=n_tp / n_det if n_det else 1.0,
        recall=n_tp / n_truth if n_truth else 1.0,
        ap=ap,
        n_truth=n_truth,
        n_detections=n_det,
        true_positives=n_tp,
        false_positives=n_det - n_tp,
        iou_threshold=iou_threshold,
        score_threshold=score_threshold,
    )
