"""``[detector]``: options of the camera-mode detector that ``protocol.detector`` names."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from fiasco_sim.constraints import Constraint, FilePath, check_constraints


@dataclass(frozen=True)
class DetectorConfig:
    """Detector options of a task.

    ``onnx_path``: the ONNX model that ``protocol.detector = "onnx"`` runs (an ultralytics
    YOLO export, or the grid detector written by ``fiasco-sim detector export``); a relative
    path is taken from the working directory. Required by that detector in camera mode.
    """

    onnx_path: str | None = None

    _parameter_constraints: ClassVar[dict[str, list[Constraint | None]]] = {
        "onnx_path": [FilePath(), None],
    }

    def validate(self, prefix: str = "detector") -> None:
        """Check the constraint table; the error names the dotted key."""
        check_constraints(self, prefix)
