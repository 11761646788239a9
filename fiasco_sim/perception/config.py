"""``[detector]``: options of the camera-mode detector that ``protocol.detector`` names."""

from __future__ import annotations

from dataclasses import dataclass

from fiasco_sim.errors import ConfigError


@dataclass(frozen=True)
class DetectorConfig:
    """Detector options of a task.

    ``onnx_path``: the ONNX model that ``protocol.detector = "onnx"`` runs (an ultralytics
    YOLO export, or the grid detector written by ``fiasco-sim detector export``); a relative
    path is taken from the working directory. Required by that detector in camera mode.
    """

    onnx_path: str | None = None

    def validate(self, prefix: str = "detector") -> None:
        """Check value ranges; the error names the dotted key."""
        if self.onnx_path is not None and not self.onnx_path.strip():
            raise ConfigError(f"{prefix}.onnx_path: must be a file path, got an empty string")
