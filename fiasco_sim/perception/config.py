"""``[detector]``: options of the camera-mode detector that ``protocol.detector`` names."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from fiasco_sim.constraints import Constraint, FilePath, Interval, check_constraints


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


#: the resolution the camera source's pixel thresholds are stated at (scaled by area to others)
REFERENCE_PIXELS = 640 * 480


@dataclass(frozen=True)
class CameraConfig:
    """``[camera]``: what the ``camera`` instance source renders its views at.

    ``crop_width`` × ``crop_height``: the head-camera render that every crop the source learns
    or is tested from is cut from (the collection crops at the container, the initial set's
    approach crops and the rendered test views: one camera). ``crop_padding``: the crop is the
    square around the item's box grown by this fraction of the box's longer side on each side
    (context around the item). The minimum visible pixels an item needs to give a crop are
    stated at 640 × 480 and scaled by area (:meth:`scaled_pixels`), so every resolution crops
    the same poses. The defaults were chosen from a grid of resolutions and paddings
    (docs/experiments.md, "Resolution and crop size"): 640 × 480 — the test views' size, where
    training and test crops first come from one camera — and a padding of 0.4, 3 points of final
    accuracy above 0.15 at no cost; 960 × 720 adds 2.6 points at 37 % more episode time.

    ``inference``: how the source's backbone and the grid detector run (``eager`` PyTorch or
    ``frozen`` TorchScript, :mod:`fiasco_sim.perception.frozen`): the same nets to float
    rounding; ``frozen`` (the default) is the faster of the two and was checked against
    ``eager`` on paired seeds (the speed-up and the check: docs/experiments.md, "Speed of the
    detected camera episode")."""

    crop_width: int = 640
    crop_height: int = 480
    crop_padding: float = 0.4
    inference: Literal["eager", "frozen"] = "frozen"

    _parameter_constraints: ClassVar[dict[str, list[Constraint | None]]] = {
        "crop_width": [Interval(int, 32, 4096, text="between 32 and 4096 pixels")],
        "crop_height": [Interval(int, 32, 4096, text="between 32 and 4096 pixels")],
        "crop_padding": [
            Interval(float, 0, 2, closed="both", text="between 0 and 2 (a fraction of the box)")
        ],
    }

    def validate(self, prefix: str = "camera") -> None:
        """Check the constraint table; the error names the dotted key."""
        check_constraints(self, prefix)

    def scaled_pixels(self, at_reference: int) -> int:
        """A pixel-count threshold stated at 640 × 480, at this resolution (at least 1)."""
        scale = self.crop_width * self.crop_height / REFERENCE_PIXELS
        return max(1, round(at_reference * scale))
