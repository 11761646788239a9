"""Export the grid detector to ONNX (``fiasco-sim detector export``), for :class:`OnnxDetector`.

The exported graph is the net plus its box decoding, in the ultralytics YOLO layout that the
``onnx`` detector reads: input ``images`` float32 ``(1, 3, H, W)`` RGB in [0, 1], output
``output0`` ``(1, 5, cells)`` = ``cx, cy, w, h`` in input pixels and the objectness score (one
class). Metadata properties (``fiasco.*``) carry what the torch detector would do around the
net: the resize (``stretch``: the frame resized to the input size, as the grid detector does;
not letterboxed), the score threshold, the NMS IoU and box voting of the weights file, and the
sha256 of the weights it came from, so ``OnnxDetector`` decodes exactly as ``GridDetector``.

The exporter is torch's ``torch.export``-based one (``dynamo=True``, via onnxscript): offline,
and byte-for-byte deterministic for the same weights and torch/onnxscript versions once its
per-node debug metadata (stack traces naming this checkout's paths) is stripped (the legacy
TorchScript exporter is deprecated). Weights are embedded (no external-data file). The file is
checked with ``onnx.checker`` and written atomically. Needs the ``onnx`` extra (onnx, onnxscript;
onnxruntime to run it): ``pip install 'fiasco-sim[onnx]'``.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, TypedDict

import numpy as np
import torch
from torch import nn

from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.perception.grid_detector import (
    DEFAULT_WEIGHTS,
    GridConfig,
    GridNet,
    decode,
    load_weights,
)

if TYPE_CHECKING:
    from onnx import ModelProto

ONNX_FORMAT = "fiasco-grid-detector-onnx"
ONNX_FORMAT_VERSION = 1
OPSET = 18
INPUT_NAME = "images"
OUTPUT_NAME = "output0"
EXTRA_HINT = "pip install 'fiasco-sim[onnx]'"
MAX_SELF_CHECK_DIFF = 1e-2  # pixels / score units; float rounding gives ~1e-4 on 320x240


class ExportInfo(TypedDict):
    """What :func:`export_grid_onnx` wrote (``fiasco-sim detector export`` prints it)."""

    path: str
    sha256: str
    bytes: int
    weights: str
    weights_sha256: str
    opset: int
    input: list[int]
    output: list[int]
    max_abs_diff: float | None


class GridExport(nn.Module):
    """Grid net + decoding: (1, 3, H, W) in [0, 1] -> (1, 5, cells) ``cx, cy, w, h, score``."""

    def __init__(self, net: GridNet, config: GridConfig) -> None:
        super().__init__()
        self.net = net.eval()
        self.config = config

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        boxes, scores = decode(self.net(x), self.config)
        cx = (boxes[..., 0] + boxes[..., 2]) * 0.5
        cy = (boxes[..., 1] + boxes[..., 3]) * 0.5
        w = boxes[..., 2] - boxes[..., 0]
        h = boxes[..., 3] - boxes[..., 1]
        return torch.stack([cx, cy, w, h, scores], dim=1)


def _require(module: str) -> ModuleType:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingResourceError(
            f"exporting to ONNX needs {module}, which is not installed: {EXTRA_HINT}"
        ) from None


def export_grid_onnx(out: str | Path, weights: str | Path | None = None) -> ExportInfo:
    """Export the grid detector of ``weights`` (default: the shipped file) to ``out``.

    Returns what was written: path, sha256, size, weights hash, opset and (when onnxruntime is
    installed) the largest difference between onnxruntime's and torch's raw outputs on a seeded
    random input, a self-check of the export (over ``MAX_SELF_CHECK_DIFF``: nothing written).
    """
    onnx = _require("onnx")
    _require("onnxscript")
    wpath = Path(weights) if weights is not None else DEFAULT_WEIGHTS
    net, config, meta, digest = load_weights(wpath)
    module = GridExport(net, config).eval()
    example = torch.zeros(1, 3, config.input_height, config.input_width)
    # The exporter reports its stages on stdout; the command prints its own summary.
    with contextlib.redirect_stdout(io.StringIO()), torch.no_grad():
        program = torch.onnx.export(
            module,
            (example,),
            None,
            dynamo=True,
            external_data=False,
            opset_version=OPSET,
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            optimize=True,
            verbose=False,
        )
    if program is None:  # only a legacy (non-dynamo) export to a file returns None
        raise FiascoError("ONNX export produced no program")
    model = program.model_proto
    _strip_export_traces(model)
    props = {
        "fiasco.format": ONNX_FORMAT,
        "fiasco.version": str(ONNX_FORMAT_VERSION),
        "fiasco.preprocess": "stretch",
        "fiasco.score_threshold": repr(float(meta.get("score_threshold", 0.5))),
        "fiasco.nms_iou": repr(float(meta.get("nms_iou", 0.45))),
        "fiasco.box_voting": "true" if meta.get("box_voting", False) else "false",
        "fiasco.weights_sha256": digest,
    }
    onnx.helper.set_model_props(model, props)
    model.doc_string = (
        "fiasco-sim grid detector: output0 (1, 5, cells) = cx, cy, w, h, score in input pixels"
    )
    try:
        onnx.checker.check_model(model, full_check=True)
    except Exception as exc:  # pragma: no cover - an exporter bug, not a user error
        raise FiascoError(
            f"the exported ONNX model fails onnx.checker: {str(exc).splitlines()[0][:200]}"
        ) from None
    data = model.SerializeToString()
    diff = _self_check(data, module, example.shape)
    from fiasco_sim.storage import atomic_path

    path = Path(out)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)
    return {
        "path": str(path),
        "sha256": hashlib.sha256(data).hexdigest(),
        "bytes": len(data),
        "weights": str(wpath),
        "weights_sha256": digest,
        "opset": OPSET,
        "input": [1, 3, config.input_height, config.input_width],
        "output": [1, 5, config.grid_size[0] * config.grid_size[1]],
        "max_abs_diff": diff,
    }


def _strip_export_traces(model: ModelProto) -> None:
    """Drop the exporter's per-node debug metadata (``pkg.torch.onnx.*``: source stack traces
    with absolute paths and source lines, FX node text, module names): with it, the same
    weights gave different files from different checkouts or after an unrelated code edit."""

    def clean(items: Iterable[object]) -> None:
        for item in items:
            if hasattr(item, "metadata_props"):
                keep = [p for p in item.metadata_props if not p.key.startswith("pkg.torch.onnx.")]
                del item.metadata_props[:]
                item.metadata_props.extend(keep)

    graphs = [model.graph]
    while graphs:
        g = graphs.pop()
        for items in (g.node, g.input, g.output, g.value_info, g.initializer):
            clean(items)
        graphs += [a.g for n in g.node for a in n.attribute if a.HasField("g")]
        graphs += [sub for n in g.node for a in n.attribute for sub in a.graphs]
    for f in model.functions:
        clean(f.node)


def _self_check(data: bytes, module: GridExport, shape: torch.Size) -> float | None:
    """Largest |onnxruntime - torch| of the raw outputs on a seeded random input (None without
    onnxruntime); an export that does not reproduce torch is refused, not written."""
    try:
        import onnxruntime as ort
    except ImportError:
        return None
    x = np.random.default_rng(0).random(tuple(shape), dtype=np.float32)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
    got = session.run(None, {INPUT_NAME: x})[0]
    with torch.inference_mode():
        want = module(torch.from_numpy(x)).numpy()
    diff = float(np.max(np.abs(got - want))) if got.shape == want.shape else float("inf")
    if not diff <= MAX_SELF_CHECK_DIFF:
        raise FiascoError(
            f"the exported ONNX model does not reproduce torch (max |diff| {diff:.3g} > "
            f"{MAX_SELF_CHECK_DIFF}); not written"
        )
    return diff
