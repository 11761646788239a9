"""Active class selection: turn a learner's state into an ordering of classes, most wanted first.

Strategies (docs/learning.md, docs/design.md):

* ``low_class_weight`` — fewest examples seen first;
* ``low_cluster_weight`` — lowest mean cluster weight (examples per cluster) first;
* ``low_cluster_variance`` / ``high_cluster_variance`` — lowest / highest mean cluster variance
  (mean over a class's clusters of the per-dimension population variance; singletons count 0);
* ``uniform`` — a fresh random order at every call;
* ``redistrict`` — for the batch SVM: classes whose cross-validated predictions change most
  when the latest batch is added are wanted most (see :class:`RedistrictStrategy`).

Every strategy ranks **all** classes it is given (the scene's classes). Classes the learner has
not seen come first under every statistic-based strategy (in random order among themselves) —
``unseen="first"``. With ``unseen="extreme"`` (the published code's rule) an unseen class takes
the smallest positive value of the statistic among the seen classes (and so does a seen class
whose variance is 0, as there): it ties with the most wanted class under the ``low_*``
strategies and with the least wanted under ``high_cluster_variance``.
Ties — equal statistics, or unseen classes — are broken by a random draw from the strategy's
own generator ``derive_rng(random_state, "acs", name)``, never by class index; a fresh draw is
made at each call, so the stream advances identically for a given seed and call sequence.

Statistics come from the learner's cluster space (the capability
:class:`~fiasco_sim.contracts.HasClusterSpace`: FIASco, or the batch SVM built with
``distance_threshold=D``, which then keeps clusters beside its data). ``low_class_weight``
also works for any baseline (from its class counts or stored labels); the cluster-based
strategies raise a FiascoError for a learner without clusters rather than invent statistics.
Use :meth:`StatisticStrategy.rank_statistics` to rank a plain table of numbers.

Every strategy here is registered (:mod:`fiasco_sim.learning.strategy_registry`); the
strategies beyond the paper live in :mod:`fiasco_sim.learning.strategies`. :class:`BaseStrategy`
is the base any strategy may share: validated seed, its own stream, seeded tie-breaking.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from fiasco_sim.constraints import Interval, Options
from fiasco_sim.contracts import (
    ClusterStatistics,
    HasClassCounts,
    HasClusterSpace,
    Learner,
    StoresTrainingData,
    StrategyContext,
)
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.linear_svm import LinearSVM
from fiasco_sim.learning.strategy_registry import Option, make_strategy, register_strategy
from fiasco_sim.learning.validation import label_key
from fiasco_sim.seeding import derive_rng

__all__ = [
    "STRATEGIES",
    "BaseStrategy",
    "RedistrictStrategy",
    "StatisticStrategy",
    "Strategy",
    "UniformStrategy",
    "learner_statistics",
    "make_strategy",
]

#: the paper's strategies (the registry holds these and every other: ``strategy_names()``)
STRATEGIES = (
    "low_class_weight",
    "low_cluster_weight",
    "low_cluster_variance",
    "high_cluster_variance",
    "uniform",
    "redistrict",
)

# statistic name, sign (+1: low value wanted first, -1: high value wanted first)
_STATISTIC_RULES: dict[str, tuple[str, float]] = {
    "low_class_weight": ("class_weight", 1.0),
    "low_cluster_weight": ("mean_cluster_weight", 1.0),
    "low_cluster_variance": ("mean_cluster_variance", 1.0),
    "high_cluster_variance": ("mean_cluster_variance", -1.0),
}
UNSEEN_RULES = ("first", "extreme")


def check_classes(classes: object) -> list[object]:
    """The labels to rank as hashable keys (a one-line FiascoError for an empty, 2-D or duplicated
    list)."""
    arr = np.asarray(classes)
    if arr.ndim != 1 or arr.size == 0:
        raise FiascoError(
            f"classes to rank must be a non-empty 1-D list of labels, got shape {arr.shape}"
        )
    keys = [label_key(c) for c in arr]
    if len(set(keys)) != len(keys):
        raise FiascoError("classes to rank contain duplicate labels")
    return keys


class BaseStrategy:
    """Base: ``rank(learner, classes, context=None) -> ndarray`` of the classes, most wanted first
    (the :class:`~fiasco_sim.contracts.Strategy` protocol); a validated seed, the strategy's own
    stream ``derive_rng(random_state, "acs", name)`` and seeded tie-breaking (:meth:`_order`)."""

    name = ""
    uses_feedback = False
    reads_test_set = False

    def __init__(self, random_state: int | None = 0) -> None:
        if random_state is not None and (
            isinstance(random_state, bool)
            or not isinstance(random_state, (int, np.integer))
            or random_state < 0
        ):
            raise FiascoError(
                f"random_state must be a non-negative int or None, got {random_state!r}"
            )
        self.random_state = 0 if random_state is None else int(random_state)
        self._rng = derive_rng(int(self.random_state), "acs", self.name)

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        raise NotImplementedError

    def _order(self, keys: list[object], primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
        """Sort by ``primary`` then ``secondary`` ascending; remaining ties by a fresh random
        draw."""
        tie_break = self._rng.random(len(keys))
        order = np.lexsort((tie_break, secondary, primary))
        out = np.empty(len(keys), dtype=object)
        out[:] = keys
        ranked = out[order]
        try:
            return ranked.astype(np.asarray(keys).dtype)
        except (TypeError, ValueError):
            return ranked

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, random_state={self.random_state!r})"


#: the base class's earlier name
Strategy = BaseStrategy

_UNSEEN: dict[str, Option] = {"unseen": ("first", [Options(lambda: UNSEEN_RULES, "unseen rule")])}
_CLASS_COUNTS = ("cluster_space", "class_counts", "training_data")


class StatisticStrategy(BaseStrategy):
    """Order by one class statistic (low or high first); unseen classes first, or
    (``unseen="extreme"``) valued like the extreme seen class."""

    def __init__(self, name: str, random_state: int | None = 0, unseen: str = "first") -> None:
        if name not in _STATISTIC_RULES:
            raise FiascoError(
                f"{name!r} is not a statistic strategy; choose one of {', '.join(_STATISTIC_RULES)}"
            )
        if unseen not in UNSEEN_RULES:
            raise FiascoError(
                f"unknown unseen rule {unseen!r}; choose one of {', '.join(UNSEEN_RULES)}"
            )
        self.name = name
        self.unseen = unseen
        self.statistic, self.sign = _STATISTIC_RULES[name]
        super().__init__(random_state)

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        return self.rank_statistics(learner_statistics(learner, self.statistic), classes)

    def rank_statistics(
        self,
        table: Mapping[object, ClusterStatistics | Mapping[str, float] | float],
        classes: Sequence[object] | np.ndarray,
    ) -> np.ndarray:
        """Rank ``classes`` from a table label -> statistics (ClassStatistics, dict or the number
        itself)."""
        keys = check_classes(classes)
        table = {label_key(k): v for k, v in table.items()}
        seen = np.array([k in table for k in keys])
        values = np.zeros(len(keys))
        for i, k in enumerate(keys):
            if seen[i]:
                values[i] = _statistic_value(table[k], self.statistic)
        if self.unseen == "extreme":
            positive = values[seen & (values > 0)]
            fix = float(positive.min()) if positive.size else 0.0
            # the published code: an unseen class (and a zero-variance one) gets the smallest
            # positive seen value
            replace = ~seen | (values <= 0) if "variance" in self.statistic else ~seen
            values = np.where(replace, fix, values)
            return self._order(keys, np.zeros(len(keys)), self.sign * values)
        return self._order(keys, seen.astype(np.float64), np.where(seen, self.sign * values, 0.0))


@register_strategy("low_class_weight", options=_UNSEEN, needs=[_CLASS_COUNTS])
class LowClassWeightStrategy(StatisticStrategy):
    """Fewest examples seen first."""

    def __init__(self, random_state: int | None = 0, unseen: str = "first") -> None:
        super().__init__("low_class_weight", random_state, unseen)


@register_strategy("low_cluster_weight", options=_UNSEEN, needs=[("cluster_space",)])
class LowClusterWeightStrategy(StatisticStrategy):
    """Lowest mean cluster weight first."""

    def __init__(self, random_state: int | None = 0, unseen: str = "first") -> None:
        super().__init__("low_cluster_weight", random_state, unseen)


@register_strategy("low_cluster_variance", options=_UNSEEN, needs=[("cluster_space",)])
class LowClusterVarianceStrategy(StatisticStrategy):
    """Lowest mean cluster variance first."""

    def __init__(self, random_state: int | None = 0, unseen: str = "first") -> None:
        super().__init__("low_cluster_variance", random_state, unseen)


@register_strategy("high_cluster_variance", options=_UNSEEN, needs=[("cluster_space",)])
class HighClusterVarianceStrategy(StatisticStrategy):
    """Highest mean cluster variance first."""

    def __init__(self, random_state: int | None = 0, unseen: str = "first") -> None:
        super().__init__("high_cluster_variance", random_state, unseen)


#: how each statistic of :data:`_STATISTIC_RULES` is read from a class's cluster statistics
_STATISTIC_FIELDS: dict[str, Callable[[ClusterStatistics], float]] = {
    "class_weight": lambda s: s.class_weight,
    "n_clusters": lambda s: s.n_clusters,
    "mean_cluster_weight": lambda s: s.mean_cluster_weight,
    "mean_cluster_variance": lambda s: s.mean_cluster_variance,
}


def _statistic_value(
    entry: ClusterStatistics | Mapping[str, float] | float, statistic: str
) -> float:
    if isinstance(entry, ClusterStatistics):
        value = _STATISTIC_FIELDS[statistic](entry)
    elif isinstance(entry, Mapping):
        if statistic not in entry:
            raise FiascoError(f"statistics entry lacks {statistic!r} (has {sorted(entry)})")
        value = entry[statistic]
    else:
        value = entry
    value = float(value)
    if not np.isfinite(value):
        raise FiascoError(f"statistic {statistic} is not finite: {value}")
    return value


def learner_statistics(learner: object, statistic: str) -> dict[object, ClusterStatistics | float]:
    """The per-class table a statistic strategy reads from ``learner`` (empty before any fit)."""
    if isinstance(learner, HasClusterSpace):
        return dict(learner.cluster_space_.class_statistics())
    if not hasattr(learner, "classes_"):
        if hasattr(learner, "partial_fit"):
            return {}  # an unfitted learner: every class is unseen
        raise FiascoError(f"cannot rank classes from a {type(learner).__name__}: not a learner")
    if statistic == "class_weight":
        return {
            label_key(c): float(n)
            for c, n in zip(
                learner.classes_, _class_counts(learner, np.asarray(learner.classes_)), strict=True
            )
        }
    raise FiascoError(
        f"{statistic} needs cluster statistics, which {type(learner).__name__} does not keep; "
        "use FIAScoClassifier or BatchSVMClassifier(distance_threshold=D), or the strategies "
        "low_class_weight, uniform or redistrict"
    )


def _class_counts(learner: object, classes: np.ndarray) -> np.ndarray:
    """Examples learned per class of ``classes`` (the learner's ``classes_``)."""
    if isinstance(learner, HasClassCounts):
        return np.asarray(learner.counts_)
    if isinstance(learner, StoresTrainingData):
        return np.array([np.count_nonzero(learner.y_ == c) for c in classes])
    raise FiascoError(f"{type(learner).__name__} keeps no class counts")


@register_strategy("uniform")
class UniformStrategy(BaseStrategy):
    """A fresh uniformly random order of the classes at every call (own seeded stream)."""

    name = "uniform"

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        keys = check_classes(classes)
        zeros = np.zeros(len(keys))
        return self._order(keys, zeros, zeros)


@register_strategy(
    "redistrict",
    options={"n_folds": (3, [Interval(int, 2, None, closed="left")])},
    needs=[("training_data",)],
)
class RedistrictStrategy(BaseStrategy):
    """Redistricting (Lomasky et al., 2007) for
    :class:`~fiasco_sim.learning.baselines.BatchSVMClassifier`.

    Let O be the examples stored before the latest ``partial_fit`` and B the latest batch. O is
    split into ``n_folds`` seeded folds; for each fold F two linear SVMs (the learner's C and
    solver) are trained, on O∖F and on (O∖F) ∪ B, and both predict F. A class's score is the
    fraction of its examples in O whose prediction changed. Highest score is wanted first.
    Unseen classes come first; classes seen only in B (no examples in O) score 1 (all that is
    known about them is new); before any second update every seen class ties (random order).
    """

    name = "redistrict"

    def __init__(self, random_state: int | None = 0, n_folds: int = 3) -> None:
        super().__init__(random_state)
        if n_folds < 2:
            raise FiascoError(f"redistrict needs n_folds >= 2, got {n_folds}")
        self.n_folds = n_folds

    def rank(
        self,
        learner: Learner,
        classes: Sequence[object] | np.ndarray,
        context: StrategyContext | None = None,
    ) -> np.ndarray:
        keys = check_classes(classes)
        return self.rank_scores(self.scores(learner), keys)

    def rank_scores(
        self, scores: Mapping[object, float], classes: Sequence[object] | np.ndarray
    ) -> np.ndarray:
        """Rank ``classes`` from a table label -> redistricting score (higher: more wanted)."""
        keys = check_classes(classes)
        scores = {label_key(k): float(v) for k, v in scores.items()}
        seen = np.array([k in scores for k in keys])
        values = np.array([-scores[k] if s else 0.0 for k, s in zip(keys, seen, strict=True)])
        return self._order(keys, seen.astype(np.float64), values)

    def scores(self, learner: object) -> dict[object, float]:
        """Redistricting score of every class the learner has seen."""
        if not hasattr(learner, "classes_"):
            return {}
        classes = np.asarray(learner.classes_)
        if not isinstance(learner, StoresTrainingData):
            raise FiascoError(
                f"redistrict needs the stored training data of BatchSVMClassifier; "
                f"{type(learner).__name__} keeps none"
            )
        X, y, n_old = learner.X_, learner.y_, learner.n_before_update_
        old_y = y[:n_old]
        result = {label_key(c): 1.0 for c in classes}
        if n_old == 0:
            return {k: 0.0 for k in result}
        old_classes = np.unique(old_y)
        if n_old < self.n_folds or old_classes.size < 2:
            for c in old_classes:
                result[label_key(c)] = 0.0
            return result
        fold = self._rng.permutation(n_old) % self.n_folds
        changed = np.zeros(n_old, dtype=bool)
        new_X, new_y = X[n_old:], y[n_old:]
        for f in range(self.n_folds):
            held = fold == f
            train_X, train_y = X[:n_old][~held], old_y[~held]
            before = _fit_predict(learner, train_X, train_y, X[:n_old][held], classes)
            after = _fit_predict(
                learner,
                np.concatenate([train_X, new_X]),
                np.concatenate([train_y, new_y]),
                X[:n_old][held],
                classes,
            )
            changed[held] = before != after
        for c in old_classes:
            result[label_key(c)] = float(changed[old_y == c].mean())
        return result


@runtime_checkable
class _SVMParameters(Protocol):
    """A learner with a linear SVM's hyper-parameters (the batch SVM)."""

    C: float
    solver: str


def _fit_predict(
    learner: object, X: np.ndarray, y: np.ndarray, X_test: np.ndarray, classes: np.ndarray
) -> np.ndarray:
    present, index = np.unique(y, return_inverse=True)
    C, solver = (
        (learner.C, learner.solver) if isinstance(learner, _SVMParameters) else (1.0, "auto")
    )
    svm = LinearSVM(C=C, solver=solver).fit(X, index, n_classes=present.size)
    return present[svm.predict(X_test)]
