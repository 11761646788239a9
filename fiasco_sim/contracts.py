"""The contracts between the layers: what the experiment layer needs of a learner, an ACS
ranker, an instance source, a detector and a navigator.

Each is a :class:`typing.Protocol`, so any class with the right methods fits, with no base
class to inherit (the learners are scikit-learn estimators, the navigators share
:class:`~fiasco_sim.navigation.navigator.Navigator`, the detectors nothing). The type checker
holds the experiment layer to them; :mod:`fiasco_sim.checkers` tests an implementation
against them at run time (``check_learner``, ``check_instance_source``, ``check_detector``,
``check_navigator``), as Gymnasium's ``check_env`` tests an environment.

This module imports numpy only (the navigation types it names are imported for the type
checker alone), so every layer may import it; learning and navigation stay free of MuJoCo. The
detector's data type, :class:`Detection`, lives here with its contract (perception's detectors
and ``perception/detection.py`` import it from here).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from fiasco_sim.navigation.navigator import NavCommand, Observation

__all__ = ["Box", "Detection", "Detector", "InstanceSource", "Learner", "Navigator", "Ranker"]

Box = tuple[float, float, float, float]
"""A pixel box ``(x0, y0, x1, y1)``, ``x1``/``y1`` exclusive."""


@dataclass(frozen=True)
class Detection:
    """One detected object: pixel box ``(x0, y0, x1, y1)``, score in [0, 1], item hit (or None)."""

    box: Box
    score: float
    item_id: int | None = None

    @property
    def area(self) -> float:
        x0, y0, x1, y1 = self.box
        return max(0.0, x1 - x0) * max(0.0, y1 - y0)


@runtime_checkable
class Detector(Protocol):
    """Frame in, class-agnostic detections out (``perception/detectors.py::DETECTORS``).
    ``seg`` (item ids per pixel) is optional."""

    name: str

    def detect(self, rgb: np.ndarray, seg: np.ndarray | None = None) -> list[Detection]: ...


class Learner(Protocol):
    """An incremental classifier with the scikit-learn API (``fiasco_sim.learning``).

    ``partial_fit`` learns one increment (labels may be new or seen before) and returns the
    learner; ``fit`` forgets everything first. After the first increment ``classes_`` is the
    sorted array of every label seen and ``predict`` returns labels from it, one per row. An
    unfitted learner has no ``classes_`` (``predict`` raises
    :class:`~fiasco_sim.learning.NotFittedFiascoError`). Bad hyper-parameters raise a
    :class:`~fiasco_sim.errors.FiascoError` naming the parameter at the first fit.
    """

    classes_: np.ndarray

    def fit(self, X: Any, y: Any) -> Learner: ...

    def partial_fit(self, X: Any, y: Any, classes: Any = None) -> Learner: ...

    def predict(self, X: Any) -> np.ndarray: ...

    def get_params(self, deep: bool = True) -> dict[str, Any]: ...

    def set_params(self, **params: Any) -> Learner: ...


@runtime_checkable
class Ranker(Protocol):
    """An ACS strategy: every class of ``classes`` ordered most wanted first (``fiasco_sim.learning.acs``)."""

    def rank(self, learner: Any, classes: Sequence[Any] | np.ndarray) -> np.ndarray: ...


@runtime_checkable
class InstanceSource(Protocol):
    """Where an episode's training examples and test set come from (``experiment/instances.py``,
    ``experiment/camera.py``).

    ``classes``: the scene's class ids (sorted int64). ``test_X`` (n, dim) float32 and
    ``test_y`` (n,) int64 are the fixed test set, labels from ``classes``. Every example method
    returns a float32 ``(k, dim)`` array of the same width: ``initial_examples`` at most ``n``
    rows, ``examples`` (collected at ``container`` in ``env``) at most ``n`` rows,
    ``detection_features`` (one detection's box in frame ``rgb``) at most one row.
    ``needs_rgb``: whether ``detection_features`` reads the pixels. ``remaining``: photos of a
    class not yet handed out (``None`` when photos are reused).
    """

    classes: np.ndarray
    test_X: np.ndarray
    test_y: np.ndarray
    needs_rgb: bool

    def initial_examples(self, class_id: int, n: int) -> np.ndarray: ...

    def examples(self, env: Any, container: int, class_id: int, n: int) -> np.ndarray: ...

    def detection_features(self, env: Any, container: int, class_id: int, rgb: Any,
                           box: Any) -> np.ndarray: ...

    def remaining(self, class_id: int) -> int | None: ...


@runtime_checkable
class Navigator(Protocol):
    """A navigator (``navigation/registry.py::make_navigator``, one per mode of ``MODES``):
    observation in, velocity command out.

    ``reset`` starts a leg at an odometry pose; ``set_ordering`` turns an ACS ordering into
    per-class forces (returned); ``step`` returns a :class:`NavCommand` (robot-frame velocities
    within the configured limits, a ``CommandState``); ``counters`` and ``time_in_state`` are what
    the records report.
    """

    counters: dict[str, int]
    time_in_state: dict[str, float]

    def reset(self, pose: Any, time: float = 0.0) -> None: ...

    def set_ordering(self, ordering: Sequence[int] | np.ndarray, table: str | None = None) -> dict[int, float]: ...

    def step(self, obs: Observation, target: tuple[int | None, Any] | None = None) -> NavCommand: ...

    @property
    def forces(self) -> Mapping[int, float]: ...
