"""The contracts between the layers: what the experiment layer needs of a learner (and the
capabilities a learner may declare beyond it), an ACS strategy and its context, an instance
source, a detector and a navigator.

Each is a :class:`typing.Protocol`, so any class with the right methods fits, with no base
class to inherit (the learners are scikit-learn estimators, the navigators share
:class:`~fiasco_sim.navigation.navigator.Navigator`, the detectors nothing). The type checker
holds the experiment layer to them; :mod:`fiasco_sim.checkers` tests an implementation
against them at run time (``check_learner``, ``check_strategy``, ``check_instance_source``,
``check_detector``, ``check_navigator``), as Gymnasium's ``check_env`` tests an environment.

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
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from fiasco_sim.navigation.navigator import NavCommand, Observation

__all__ = [
    "CAPABILITIES",
    "Box",
    "ClusterSpaceView",
    "ClusterStatistics",
    "NO_PREDICTION",
    "Detection",
    "Detector",
    "Feedback",
    "HasClassCounts",
    "HasClusterSpace",
    "HasDecisionFunction",
    "HasExtraTestSets",
    "HasMargins",
    "InstanceSource",
    "Learner",
    "Navigator",
    "Ranker",
    "ReportsChoices",
    "Robot",
    "StoresTrainingData",
    "Strategy",
    "StrategyContext",
    "TimedUpdate",
]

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

    def fit(self, X: ArrayLike, y: ArrayLike) -> Learner: ...

    def partial_fit(
        self, X: ArrayLike, y: ArrayLike, classes: ArrayLike | None = None
    ) -> Learner: ...

    def predict(self, X: ArrayLike) -> np.ndarray: ...

    def get_params(self, deep: bool = True) -> dict[str, object]: ...

    def set_params(self, **params: object) -> Learner: ...


# ------------------------------------------------------------------ learner capabilities
# What a learner may offer beyond the Learner contract. Each is runtime-checkable, so callers
# ask ``isinstance(learner, HasClusterSpace)`` instead of probing attributes; a fitted learner
# that satisfies one must keep its promise (``checkers.check_learner`` checks every capability
# a learner satisfies or declares).


@runtime_checkable
class ClusterStatistics(Protocol):
    """One class's clusters summarised, as the ACS strategies read them
    (``learning.clusters.ClassStatistics``)."""

    @property
    def class_weight(self) -> int: ...

    @property
    def n_clusters(self) -> int: ...

    @property
    def mean_cluster_weight(self) -> float: ...

    @property
    def mean_cluster_variance(self) -> float: ...


class ClusterSpaceView(Protocol):
    """What callers read of a learner's Agg-Var cluster space (``learning.clusters.ClusterSpace``;
    not named here: contracts sits below learning in the layers)."""

    @property
    def distance_threshold(self) -> float: ...

    @property
    def classes(self) -> list[object]:
        """Labels seen so far, in order of first appearance."""

    @property
    def n_clusters(self) -> int: ...

    @property
    def nbytes(self) -> int: ...

    def clusters_of(self, label: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(centroids (k, d), weights (k,), variances (k, d))`` of one class."""

    def class_statistics(self) -> Mapping[object, ClusterStatistics]:
        """Statistics of every seen class, keyed by label (order of first appearance)."""


@runtime_checkable
class HasClusterSpace(Protocol):
    """Keeps an Agg-Var cluster space (``cluster_space_``) of the classes it learned: FIASco,
    the batch SVM, and SLDA / CEC / FACT built with a ``distance_threshold``. The cluster
    statistics ACS strategies read it; it covers exactly the classes of ``classes_``."""

    cluster_space_: ClusterSpaceView


@runtime_checkable
class HasClassCounts(Protocol):
    """Keeps the number of examples learned per class (``counts_``, aligned with ``classes_``)."""

    counts_: np.ndarray


@runtime_checkable
class StoresTrainingData(Protocol):
    """Keeps every example learned (``X_``, ``y_``) and how many were stored before the latest
    increment (``n_before_update_``): the batch SVM (what ``redistrict`` needs)."""

    X_: np.ndarray
    y_: np.ndarray
    n_before_update_: int


@runtime_checkable
class HasDecisionFunction(Protocol):
    """Scores every class: ``decision_function(X)`` is ``(n, len(classes_))``, higher likelier."""

    def decision_function(self, X: ArrayLike) -> np.ndarray: ...


@runtime_checkable
class HasMargins(Protocol):
    """Knows its decision margin: ``margins(X, y)`` is the signed margin of each row to its label
    (positive: classified as the label with room to spare; the SVM learners, one-vs-one: the
    smallest pairwise decision value in the label's favour)."""

    def margins(self, X: ArrayLike, y: ArrayLike) -> np.ndarray: ...


@runtime_checkable
class TimedUpdate(Protocol):
    """Times its own updates: ``last_update_seconds_`` (wall) and ``last_update_cpu_seconds_``
    (process CPU) of the latest ``partial_fit``."""

    last_update_seconds_: float
    last_update_cpu_seconds_: float


#: every learner capability, by the name a strategy or checker states it with
CAPABILITIES: dict[str, type] = {
    "cluster_space": HasClusterSpace,
    "class_counts": HasClassCounts,
    "training_data": StoresTrainingData,
    "decision_function": HasDecisionFunction,
    "margins": HasMargins,
    "timed_update": TimedUpdate,
}


# ------------------------------------------------------------------------- ACS strategies


@dataclass(frozen=True)
class Feedback:
    """One labelled batch the robot collected, predicted by the learner *before* it learned it
    (test-then-train, "prequential" feedback). ``step``: the update it fed (1 = the first batch
    after the initial set); ``x``: the protocol's x (simulated seconds or request number);
    ``labels``: the true labels; ``predictions``: the learner's labels for them
    (:data:`NO_PREDICTION` where the learner had learned nothing yet)."""

    step: int
    x: float
    labels: np.ndarray
    predictions: np.ndarray


#: the prediction of a learner that has learned nothing yet (integer labels)
NO_PREDICTION = -1


@dataclass(frozen=True)
class StrategyContext:
    """Everything a strategy may read besides the learner (docs/learning.md, "What a strategy
    may read"): the classes to rank, the robot's own prequential ``feedback`` (oldest first) and
    the strategy's own earlier orderings (``history``, oldest first).

    ``test_X`` / ``test_y`` are the episode's test set. The episode fills them in only for a
    strategy that declares ``reads_test_set`` (an analysis ceiling, kept out of ``--acs all``);
    :func:`fiasco_sim.checkers.check_strategy` hands them to every strategy, with the labels
    permuted, to catch one that reads them without saying so.
    """

    classes: np.ndarray
    feedback: tuple[Feedback, ...] = ()
    history: tuple[np.ndarray, ...] = ()
    test_X: np.ndarray | None = None
    test_y: np.ndarray | None = None


@runtime_checkable
class Strategy(Protocol):
    """An ACS strategy (``fiasco_sim.learning.strategy_registry``): ``rank`` orders every class
    of ``classes`` exactly once, most wanted first, from the learner (through the capabilities
    above only) and ``context``; ``None`` means an empty context (no feedback, no history).
    Random draws come from the strategy's own seeded stream, so equal seeds and equal call
    sequences give equal orderings. ``uses_feedback``: the episode must collect prequential
    feedback for it; ``reads_test_set``: it reads the test set (an analysis ceiling only)."""

    name: str
    uses_feedback: bool
    reads_test_set: bool

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray: ...


@runtime_checkable
class ReportsChoices(Protocol):
    """A strategy that makes a choice per ranking the record should show (the bandit's member):
    ``choice_record()`` is a JSON-ready dict the episode copies to ``extra.strategy_choices``."""

    def choice_record(self) -> dict[str, list[object]]: ...


#: the name the experiment layer used before strategies had a context
Ranker = Strategy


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

    # env: the episode's environment (an experiment-layer type, which contracts may not name);
    # rgb: the search frame where needs_rgb, else None. Each source types them as it needs.
    def examples(self, env: Any, container: int, class_id: int, n: int) -> np.ndarray: ...

    def detection_features(
        self, env: Any, container: int, class_id: int, rgb: Any, box: Box
    ) -> np.ndarray: ...

    def remaining(self, class_id: int) -> int | None: ...


@runtime_checkable
class HasExtraTestSets(Protocol):
    """An instance source with more test sets than its own: ``test_set_name`` names its own
    (the record's ``curve``); ``extra_tests`` maps a name to ``(X, y)`` evaluated through the
    same learner at every evaluation (the camera source's dataset photos, issue 24)."""

    test_set_name: str
    extra_tests: Mapping[str, tuple[np.ndarray, np.ndarray]]


@runtime_checkable
class HasRenderSize(Protocol):
    """An instance source whose examples are cut from head-camera renders of one size
    (``render_size``: width, height; the camera source): the frames whose detections it
    describes are rendered at that size too (``Episode.frame_size``)."""

    render_size: tuple[int, int]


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

    def reset(self, pose: Sequence[float] | np.ndarray, time: float = 0.0) -> None: ...

    def set_ordering(
        self, ordering: Sequence[int] | np.ndarray, table: str | None = None
    ) -> dict[int, float]: ...

    def step(
        self,
        obs: Observation,
        target: tuple[int | None, Sequence[float] | np.ndarray] | None = None,
    ) -> NavCommand: ...

    @property
    def forces(self) -> Mapping[int, float]: ...


# ------------------------------------------------------------------------------------------
# The robot (added by the typexp helper; issue 22 item 3): the one interface the protocols and
# the navigation legs drive. Kept in this block on its own.


@runtime_checkable
class Robot(Protocol):
    """What a protocol or a navigation leg needs of the simulated robot: the clock, the poses,
    the range scan, the base command held for one control period, the collision count, a reset.

    :class:`~fiasco_sim.sim.RobotSim` fits it, and so does the protocols' environment
    (:class:`~fiasco_sim.experiment.environment.SimEnvironment`, which passes every call on to
    its ``RobotSim``); :mod:`fiasco_sim.navigation.episode` drives nothing else, so it never
    imports MuJoCo. Poses are ``np.array([x, y, yaw])``: ``true_pose`` scores the outcome,
    ``odometry_pose`` (dead reckoning, with drift) is what navigation sees. ``range_scan`` is
    ``(distances, angles)``. ``set_base_velocity`` commands the base in the robot frame (m/s
    forward, m/s left, rad/s), held until changed; ``step_control`` advances one control period.
    """

    @property
    def time(self) -> float: ...

    def true_pose(self) -> np.ndarray: ...

    def odometry_pose(self) -> np.ndarray: ...

    def range_scan(self) -> tuple[np.ndarray, np.ndarray]: ...

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None: ...

    def step_control(self) -> None: ...

    def collision_count(self) -> int: ...

    def reset(self) -> None: ...
