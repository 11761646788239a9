"""ACS from the learner's own feedback: how well it predicts what the robot collects.

Test-then-train ("prequential"): the episode predicts every collected batch with the current
learner before the learner learns it, and hands the strategy those (labels, predictions)
(:class:`fiasco_sim.contracts.Feedback`). Formulas (docs/learning.md, "Strategies beyond the
paper"): batch ``b`` (its ``step``) gets the weight ``w_b = decay ** (latest step - step)``, so
``decay = 1`` counts every batch alike and a smaller one forgets old batches.

* ``high_prequential_error`` — per class ``c``: ``e_c = Σ_b w_b · #{c predicted wrong in b}``,
  ``n_c = Σ_b w_b · #{c in b}``; score ``(α + e_c) / (α + β + n_c)`` (the Beta(α, β) posterior
  mean of the error), highest wanted first. A class never collected scores the prior mean.
* ``high_confusion`` — both directions: ``FN_c`` (c predicted as another class) plus ``FP_c``
  (another class predicted as c); score ``(α + FN_c + FP_c) / (α + β + n_c + p_c)`` with
  ``p_c = Σ_b w_b · #{predicted c in b}``; highest first.
* ``learning_progress`` — per class its error ``e_c(k)`` in each batch ``k = 1..K`` that held it;
  progress ``π_c = e_c(max(1, K - window)) - e_c(K)`` (the fall of its error over the last
  ``window`` collections). ``direction = "least"``: lowest progress first (the learner is still
  not improving there); ``"most"``: highest first (learning-progress curiosity). Classes with
  fewer than two collections have no progress yet and come before those that have.
* ``low_margin`` — the learner's decision margin of each class on its own points, on the class's
  cluster centroids (mean weighted by cluster weight) or, for a learner that stores its data,
  on its stored examples; lowest mean margin first. The margin is the learner's ``margins``
  (the SVM learners: one-vs-one, the smallest pairwise decision value in the class's favour),
  else its ``decision_function`` score of the class minus the best other score. Reads the
  learner only (no feedback).

Under every strategy a class the learner has not learned yet comes first; ties break by the
strategy's seeded draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from fiasco_sim.constraints import Interval, Options
from fiasco_sim.contracts import (
    HasClusterSpace,
    HasDecisionFunction,
    HasMargins,
    Learner,
    StoresTrainingData,
    StrategyContext,
)
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.acs import BaseStrategy, check_classes
from fiasco_sim.learning.strategy_registry import Option, register_strategy
from fiasco_sim.learning.validation import label_key

__all__ = [
    "HighConfusionStrategy",
    "HighPrequentialErrorStrategy",
    "LearningProgressStrategy",
    "LowMarginStrategy",
    "learned_classes",
    "prequential_counts",
]


@runtime_checkable
class _Fitted(Protocol):
    """A learner after its first increment (the Learner contract: ``classes_`` only then)."""

    classes_: np.ndarray


def learned_classes(learner: object) -> set[object]:
    """The classes ``learner`` has learned (its ``classes_``; none before the first fit)."""
    # the Learner contract: no classes_ until fitted
    classes = learner.classes_ if isinstance(learner, _Fitted) else None
    return set() if classes is None else {label_key(c) for c in np.asarray(classes)}


def prequential_counts(
    context: StrategyContext | None, decay: float = 1.0
) -> dict[str, dict[object, float]]:
    """Decay-weighted per-class counts of the context's feedback: ``n`` (examples of the class),
    ``wrong`` (of them predicted wrong), ``predicted`` (examples predicted as the class) and
    ``false_positive`` (predicted as the class, truly another)."""
    out: dict[str, dict[object, float]] = {
        "n": {},
        "wrong": {},
        "predicted": {},
        "false_positive": {},
    }
    if context is None or not context.feedback:
        return out
    latest = max(f.step for f in context.feedback)
    for f in context.feedback:
        w = float(decay) ** (latest - f.step)
        labels, pred = np.asarray(f.labels), np.asarray(f.predictions)
        wrong = labels != pred
        for c, n in zip(*np.unique(labels, return_counts=True), strict=True):
            k = label_key(c)
            out["n"][k] = out["n"].get(k, 0.0) + w * int(n)
            out["wrong"][k] = out["wrong"].get(k, 0.0) + w * int(
                np.count_nonzero(wrong & (labels == c))
            )
        for c, n in zip(*np.unique(pred, return_counts=True), strict=True):
            k = label_key(c)
            out["predicted"][k] = out["predicted"].get(k, 0.0) + w * int(n)
            out["false_positive"][k] = out["false_positive"].get(k, 0.0) + w * int(
                np.count_nonzero(wrong & (pred == c))
            )
    return out


class _TwoPositive:
    """Two finite numbers > 0 (a Beta prior's alpha and beta)."""

    def holds(self, value: object) -> bool:
        return (
            isinstance(value, (list, tuple))
            and len(value) == 2
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v > 0
                for v in value
            )
        )

    def describe(self, value: object) -> str:
        return "two numbers > 0 (Beta alpha, beta)"


_DECAY: Option = (0.5, [Interval(float, 0, 1, closed="right")])
_PRIOR_OPTIONS: dict[str, Option] = {
    "prior": ((1.0, 1.0), [_TwoPositive()]),
    "decay": _DECAY,
}


class _ScoredStrategy(BaseStrategy):
    """Unseen classes first, then the highest score; ties by the seeded draw."""

    def _rank_scores(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        score: dict[object, float],
        group: dict[object, float] | None = None,
    ) -> np.ndarray:
        keys = check_classes(classes)
        seen = learned_classes(learner)
        primary = np.array(
            [0.0 if k not in seen else 1.0 + (group or {}).get(k, 0.0) for k in keys]
        )
        secondary = np.array([-score.get(k, 0.0) if k in seen else 0.0 for k in keys])
        return self._order(keys, primary, secondary)


class _PrequentialScoredStrategy(_ScoredStrategy):
    """A score per class from the prequential counts with a Beta ``prior`` and ``decay``."""

    uses_feedback = True

    def __init__(
        self, random_state: int | None = 0, prior: Sequence[float] = (1.0, 1.0), decay: float = 0.5
    ) -> None:
        super().__init__(random_state)
        self.prior, self.decay = (float(prior[0]), float(prior[1])), float(decay)

    def scores(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None,
    ) -> dict[object, float]:
        raise NotImplementedError

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        return self._rank_scores(learner, classes, self.scores(learner, classes, context))


@register_strategy("high_prequential_error", options=_PRIOR_OPTIONS, uses_feedback=True)
class HighPrequentialErrorStrategy(_PrequentialScoredStrategy):
    """Classes whose collected examples the learner got wrong most (Beta posterior mean of the
    prequential error; module docstring)."""

    name = "high_prequential_error"
    uses_feedback = True

    def scores(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None,
    ) -> dict[object, float]:
        counts = prequential_counts(context, self.decay)
        a, b = self.prior
        return {
            k: (a + counts["wrong"].get(k, 0.0)) / (a + b + counts["n"].get(k, 0.0))
            for k in check_classes(classes)
        }


@register_strategy("high_confusion", options=_PRIOR_OPTIONS, uses_feedback=True)
class HighConfusionStrategy(_PrequentialScoredStrategy):
    """Classes most often confused with others in the prequential predictions, both directions."""

    name = "high_confusion"
    uses_feedback = True

    def scores(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None,
    ) -> dict[object, float]:
        counts = prequential_counts(context, self.decay)
        a, b = self.prior
        out = {}
        for k in check_classes(classes):
            confused = counts["wrong"].get(k, 0.0) + counts["false_positive"].get(k, 0.0)
            total = counts["n"].get(k, 0.0) + counts["predicted"].get(k, 0.0)
            out[k] = (a + confused) / (a + b + total)
        return out


def class_error_history(context: StrategyContext | None) -> dict[object, list[float]]:
    """Per class, its prequential error in each feedback batch that held it (oldest first)."""
    out: dict[object, list[float]] = {}
    for f in context.feedback if context is not None else ():
        labels, pred = np.asarray(f.labels), np.asarray(f.predictions)
        for c in np.unique(labels):
            mine = labels == c
            out.setdefault(label_key(c), []).append(float(np.mean(pred[mine] != c)))
    return out


@register_strategy(
    "learning_progress",
    uses_feedback=True,
    options={
        "window": (2, [Interval(int, 1, None, closed="left")]),
        "direction": ("least", [Options(lambda: ("least", "most"), "learning-progress direction")]),
    },
)
class LearningProgressStrategy(_ScoredStrategy):
    """Classes whose prequential error fell the least over the last ``window`` collections first
    (``direction="most"``: fell the most first); module docstring."""

    name = "learning_progress"
    uses_feedback = True

    def __init__(
        self, random_state: int | None = 0, window: int = 2, direction: str = "least"
    ) -> None:
        super().__init__(random_state)
        if direction not in ("least", "most"):
            raise FiascoError(
                f"learning_progress direction must be 'least' or 'most', got {direction!r}"
            )
        self.window, self.direction = int(window), direction

    def progress(self, context: StrategyContext | None) -> dict[object, float]:
        """``π_c`` of every class collected at least twice."""
        out = {}
        for k, errors in class_error_history(context).items():
            if len(errors) >= 2:
                out[k] = errors[max(0, len(errors) - 1 - self.window)] - errors[-1]
        return out

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        progress = self.progress(context)
        sign = -1.0 if self.direction == "least" else 1.0
        keys = check_classes(classes)
        known = {
            k: 1.0 for k in keys if k in progress
        }  # classes with a progress measure come after the others
        return self._rank_scores(learner, keys, {k: sign * v for k, v in progress.items()}, known)


@register_strategy(
    "low_margin", needs=[("margins", "decision_function"), ("cluster_space", "training_data")]
)
class LowMarginStrategy(_ScoredStrategy):
    """Lowest mean decision margin of each class on its own centroids (or stored points) first."""

    name = "low_margin"

    def margins(self, learner: Learner) -> dict[object, float]:
        """Mean margin of every learned class (own score minus the best other)."""
        if not learned_classes(learner):
            return {}
        classes = np.asarray(learner.classes_)
        if not isinstance(learner, (HasMargins, HasDecisionFunction)):
            raise FiascoError(
                f"low_margin needs a learner with margins or decision_function; "
                f"{type(learner).__name__} has neither"
            )
        if isinstance(learner, HasClusterSpace):
            parts = [learner.cluster_space_.clusters_of(c)[:2] for c in classes]
            points = np.concatenate([p[0] for p in parts])
            weights = np.concatenate([p[1] for p in parts]).astype(np.float64)
            owner = np.repeat(np.arange(classes.size), [p[0].shape[0] for p in parts])
        elif isinstance(learner, StoresTrainingData):
            points, owner = learner.X_, np.searchsorted(classes, learner.y_)
            weights = np.ones(points.shape[0])
        else:
            raise FiascoError(
                f"low_margin needs the learner's cluster space or stored data; "
                f"{type(learner).__name__} keeps neither (use FIAScoClassifier or "
                "BatchSVMClassifier)"
            )
        if classes.size < 2:
            return {label_key(classes[0]): 0.0}
        if isinstance(learner, HasMargins):
            margin = np.asarray(learner.margins(points, classes[owner]), dtype=np.float64)
        else:
            scores = np.asarray(learner.decision_function(points), dtype=np.float64)
            own = scores[np.arange(owner.size), owner]
            others = scores.copy()
            others[np.arange(owner.size), owner] = -np.inf
            margin = own - others.max(axis=1)
        out = {}
        for i, c in enumerate(classes):
            mine = owner == i
            out[label_key(c)] = (
                float(np.average(margin[mine], weights=weights[mine])) if mine.any() else 0.0
            )
        return out

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        return self._rank_scores(
            learner, classes, {k: -v for k, v in self.margins(learner).items()}
        )
