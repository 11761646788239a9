"""What both protocols share: the learner loop, evaluation, ranking, navigation and video hooks.

An :class:`Episode` owns the seeded streams, the instance source, the learner and its ACS
strategy, the navigator and (optionally) a video recorder; the protocols
(:mod:`~fiasco_sim.experiment.interval`, :mod:`~fiasco_sim.experiment.request`) drive it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, cast

import numpy as np

from fiasco_sim.contracts import Box, HasRenderSize
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.instances import accuracy, initial_set
from fiasco_sim.experiment.record import EpisodeLog
from fiasco_sim.seeding import derive_rng

if TYPE_CHECKING:
    from fiasco_sim.contracts import (
        Detector,
        Feedback,
        InstanceSource,
        Learner,
        Navigator,
        Strategy,
    )
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.navigation.config import NavigationConfig
    from fiasco_sim.navigation.navigator import NavCommand


#: What a request search shows in the head view: each detection's box and predicted label.
Detections = Sequence[tuple[Box, str]]


class FrameSink(Protocol):
    """What the episode tells a video (:class:`~fiasco_sim.experiment.video.VideoRecorder`, or
    the Gymnasium environment's live frames): collections, interval starts, frames; ``abort``
    when the episode could not be built."""

    def note_collection(
        self, container: int, class_id: int, n: int, predicted: int | None = None
    ) -> None: ...

    def new_interval(self) -> None: ...

    def maybe_frame(
        self,
        ep: Episode,
        log: EpisodeLog,
        ordering: np.ndarray,
        diag: NavCommand | None = None,
        force: bool = False,
        detections: Detections | None = None,
    ) -> None: ...

    def abort(self) -> None: ...


@dataclass
class Episode:
    """One episode's moving parts. ``env`` is a
    :class:`~fiasco_sim.experiment.environment.SimEnvironment`."""

    seed: int
    protocol: ProtocolConfig
    learner_config: LearnerConfig
    navigation: NavigationConfig
    env: SimEnvironment
    instances: InstanceSource
    learner: Learner
    ranker: Strategy
    class_names: dict[int, str]
    video: FrameSink | None = None
    detector: Detector = None  # type: ignore[assignment]  # None: the oracle (set in __post_init__)
    on_progress: Callable[[int, int, EpisodeLog], None] | None = None
    navigator: Navigator = None  # type: ignore[assignment]  # None: made from ``navigation``
    ordering: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    last_accuracy: float = 0.0
    #: the prequential feedback of the collected batches (only for a strategy that uses it)
    feedback: list[Feedback] = field(default_factory=list)
    #: every ordering the strategy gave, oldest first
    orderings: list[np.ndarray] = field(default_factory=list)
    #: the curves on the source's extra test sets, by name: ``{"x": [...], "accuracy": [...]}``
    test_curves: dict[str, dict[str, list[float]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from fiasco_sim.navigation.registry import make_navigator

        if self.navigator is None:
            self.navigator = make_navigator(
                self.navigation, self.rng("navigation"), prior_map=self.env.prior_map()
            )
        if self.detector is None:
            from fiasco_sim.perception.detectors import make_detector

            self.detector = make_detector("oracle")

    # --------------------------------------------------------------- streams
    def rng(self, *names: str) -> np.random.Generator:
        """The episode's named random stream (independent of every other stream)."""
        return derive_rng(self.seed, "episode", *names)

    @property
    def control_dt(self) -> float:
        return float(self.env.control_dt)

    @property
    def scene_classes(self) -> np.ndarray:
        return self.instances.classes

    def class_name(self, class_id: int) -> str:
        return self.class_names.get(int(class_id), str(class_id))

    @property
    def frame_size(self) -> tuple[int, int] | None:
        """(width, height) of the head frames whose detections the instance source describes:
        the size its examples are rendered at (``HasRenderSize``: the camera source), so a
        detection's crop comes from the camera the learner learned from; None (the sim's camera
        size) for a source that reads no pixels. One rule for the request protocol's search
        frames and the detected field's looks; the video scales their boxes to its head view."""
        source = self.instances
        if source.needs_rgb and isinstance(source, HasRenderSize):
            w, h = source.render_size
            return int(w), int(h)
        return None

    def start(self, log: EpisodeLog, x0: float) -> np.ndarray:
        """Begin an episode: initial training, reset, first evaluation at ``x0``, first ranking,
        navigator reset and first video frame. Returns the first ACS ordering."""
        self.initial_training(log)  # before the reset: camera mode renders the initial views
        self.env.reset()
        self.evaluate_at(log, x0)
        ordering = self.rank()
        self.navigator_reset(self.env.odometry_pose(), ordering)
        self.frame(log, ordering, force=True)
        return ordering

    # --------------------------------------------------------------- learning
    def initial_training(self, log: EpisodeLog) -> None:
        """Train on the small, uneven initial set (nothing if it is empty); ``initial_set``
        chooses ours (``classes``) or the published one (:mod:`~fiasco_sim.experiment.paper`)."""
        proto = self.protocol
        if proto.initial_set == "published":
            from fiasco_sim.experiment.paper import published_initial_counts

            classes = self.scene_classes
            total = classes.size if proto.initial_total is None else proto.initial_total
            counts = published_initial_counts(
                classes.size, total, self.rng("initial"), proto.initial_weights, proto.initial_bonus
            )
            plan = [(int(c), int(n)) for c, n in zip(classes, counts, strict=True) if n > 0]
        else:
            plan = initial_set(
                self.instances, self.rng("initial"), proto.initial_classes, proto.initial_examples
            )
        X = [self.instances.initial_examples(c, n) for c, n in plan]
        log.extra["initial_examples"] = int(sum(x.shape[0] for x in X))
        log.extra["initial_classes"] = int(sum(1 for x in X if x.shape[0] > 0))
        y = [np.full(x.shape[0], c, dtype=np.int64) for x, (c, _) in zip(X, plan, strict=True)]
        for x, (c, _) in zip(X, plan, strict=True):
            log.count_examples(self.class_name(c), x.shape[0])
        self.update(log, 0.0, X, y)

    def update(
        self,
        log: EpisodeLog,
        x: float,
        batch_X: Sequence[np.ndarray],
        batch_y: Sequence[np.ndarray],
        collected: bool = False,
    ) -> None:
        """One learner update with the examples of a block (skipped when the block is empty).

        ``collected``: the block is a batch the robot collected (not the initial set); for a
        strategy that uses feedback it is first predicted by the current learner (test, then
        train) and the (labels, predictions) are kept for the strategy and the record."""
        if not batch_X:
            return
        X = np.concatenate(batch_X)
        y = np.concatenate(batch_y)
        if X.shape[0] == 0:
            return
        if collected and self.ranker.uses_feedback:
            self._prequential(log, x, X, y)
        start = time.perf_counter()
        self.learner.partial_fit(X, y)
        elapsed = time.perf_counter() - start
        n_total = (int(log.updates[-1]["n_total"]) if log.updates else 0) + int(X.shape[0])
        log.add_update(
            x,
            int(X.shape[0]),
            n_total,
            elapsed,
            n_classes=int(np.unique(y).size),
            n_classes_known=int(len(self.learner.classes_)),
        )

    def _prequential(self, log: EpisodeLog, x: float, X: np.ndarray, y: np.ndarray) -> None:
        """Predict the collected batch before the learner learns it; keep and record the result."""
        from fiasco_sim.contracts import NO_PREDICTION, Feedback

        if hasattr(self.learner, "classes_"):  # the Learner contract: fitted once classes_ exists
            pred = np.asarray(self.learner.predict(X))
        else:
            pred = np.full(y.shape, NO_PREDICTION, dtype=y.dtype)
        self.feedback.append(Feedback(len(self.feedback) + 1, float(x), y.copy(), pred))
        entry = cast(
            dict[str, list[float]],
            log.extra.setdefault("prequential", {"x": [], "n": [], "accuracy": []}),
        )
        entry["x"].append(float(x))
        entry["n"].append(int(y.size))
        entry["accuracy"].append(float(np.mean(pred == y)))

    def evaluate(self) -> float:
        """Accuracy on the fixed test set of all scene classes (unseen classes count as wrong)."""
        self.last_accuracy = accuracy(self.learner, self.instances.test_X, self.instances.test_y)
        return self.last_accuracy

    def evaluate_at(self, log: EpisodeLog, x: float) -> float:
        """Evaluate, add the point to the record's curve and, for a source with extra test sets
        (``HasExtraTestSets``), one point to each of its named curves (:attr:`test_curves`)."""
        from fiasco_sim.contracts import HasExtraTestSets

        acc = self.evaluate()
        log.add_point(x, acc)
        if isinstance(self.instances, HasExtraTestSets):
            for name, (X, y) in self.instances.extra_tests.items():
                curve = self.test_curves.setdefault(name, {"x": [], "accuracy": []})
                curve["x"].append(log.curve_x[-1])
                curve["accuracy"].append(accuracy(self.learner, X, y))
        return acc

    def rank(self) -> np.ndarray:
        """The ACS ordering of every scene class, most wanted first, from the learner and the
        strategy's context (its feedback and earlier orderings; the test set only for a strategy
        that declares it reads it, an analysis ceiling)."""
        from fiasco_sim.contracts import StrategyContext

        test = self.ranker.reads_test_set
        context = StrategyContext(
            self.scene_classes,
            tuple(self.feedback),
            tuple(self.orderings),
            self.instances.test_X if test else None,
            self.instances.test_y if test else None,
        )
        self.ordering = np.asarray(self.ranker.rank(self.learner, self.scene_classes, context))
        self.orderings.append(self.ordering)
        return self.ordering

    # --------------------------------------------------------------- navigation
    def navigator_reset(self, pose: np.ndarray, ordering: np.ndarray) -> None:
        self.navigator.reset(pose, self.env.time)
        self.set_ordering(ordering)

    def set_ordering(self, ordering: np.ndarray) -> None:
        self.navigator.set_ordering([int(c) for c in ordering])

    def navigate(
        self,
        now: float,
        pose: np.ndarray,
        scan: tuple[np.ndarray, np.ndarray],
        positions: np.ndarray,
        classes: np.ndarray,
        ids: np.ndarray | None = None,
        target: tuple[int | None, np.ndarray] | None = None,
    ) -> tuple[tuple[float, float, float], NavCommand]:
        """One navigator step: the velocity command (robot frame) and its diagnostics."""
        from fiasco_sim.navigation.navigator import Observation

        obs = Observation(now, pose, scan[0], scan[1], positions, classes, ids)
        cmd = self.navigator.step(obs, target)
        return (cmd.vx, cmd.vy, cmd.wz), cmd

    def record_navigation(self, log: EpisodeLog) -> None:
        """Copy the navigator's escape count and time per state into the log."""
        from fiasco_sim.navigation.command import CommandState

        nav = self.navigator
        log.escapes = int(nav.counters.get("escapes", 0))
        log.time_escaping_s = float(nav.time_in_state.get(CommandState.ESCAPE, 0.0))
        log.time_exploring_s = float(nav.time_in_state.get(CommandState.EXPLORE, 0.0))
        log.extra["navigation_time_in_state_s"] = {
            k: round(v, 6) for k, v in sorted(nav.time_in_state.items())
        }
        log.extra["navigation_counters"] = dict(nav.counters)

    def record_strategy(self, log: EpisodeLog) -> None:
        """Copy a strategy's per-ranking choices (the bandit's member) into
        ``extra.strategy_choices``."""
        from fiasco_sim.contracts import ReportsChoices

        if isinstance(self.ranker, ReportsChoices):
            log.extra["strategy_choices"] = self.ranker.choice_record()

    # --------------------------------------------------------------- hooks
    def note_collection(
        self, container: int, class_id: int, n: int, predicted: int | None = None
    ) -> None:
        if self.video is not None:
            self.video.note_collection(container, class_id, n, predicted)

    def new_interval(self) -> None:
        if self.video is not None:
            self.video.new_interval()

    def frame(
        self,
        log: EpisodeLog,
        ordering: np.ndarray,
        diag: NavCommand | None = None,
        force: bool = False,
        detections: Detections | None = None,
    ) -> None:
        if self.video is not None:
            self.video.maybe_frame(self, log, ordering, diag, force=force, detections=detections)

    def progress(self, done: int, total: int, log: EpisodeLog) -> None:
        if self.on_progress is not None:
            self.on_progress(done, total, log)
