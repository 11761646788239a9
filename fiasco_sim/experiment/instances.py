"""Where training examples and the test set of an episode come from.

``dataset`` source (the paper's simulation): an example of class ``c`` is the feature vector
of one of ``c``'s train-split samples, drawn without replacement from a seeded per-class
permutation (recycled only once a class's samples are exhausted; with ``reuse=False`` never:
an exhausted class then gives no more examples, :meth:`FeatureInstances.remaining` is 0). The
test set is fixed for the episode and covers every class of the scene, so classes never
collected count as wrong.

The ``camera`` source feeds crops of the robot's own views through the same interface (see
:mod:`fiasco_sim.experiment.camera`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from fiasco_sim.contracts import InstanceSource


class FeatureInstances:
    """Labelled feature vectors per class with seeded draws, and a fixed test set."""

    def __init__(
        self,
        train_X: np.ndarray,
        train_y: np.ndarray,
        test_X: np.ndarray,
        test_y: np.ndarray,
        classes: Sequence[int],
        rng: np.random.Generator,
        test_per_class: int | None = None,
        reuse: bool = True,
    ) -> None:
        train_X = np.asarray(train_X, dtype=np.float32)
        train_y = np.asarray(train_y, dtype=np.int64)
        test_X = np.asarray(test_X, dtype=np.float32)
        test_y = np.asarray(test_y, dtype=np.int64)
        if train_X.ndim != 2 or test_X.ndim != 2 or train_X.shape[1] != test_X.shape[1]:
            raise FiascoError(
                f"train/test features must be 2-D with one width, got {train_X.shape}, "
                f"{test_X.shape}"
            )
        self.classes = np.asarray(sorted(set(int(c) for c in classes)), dtype=np.int64)
        self.dim = int(train_X.shape[1])
        self.reuse = bool(reuse)
        self._rng = rng
        self._train: dict[int, np.ndarray] = {}
        self._order: dict[int, np.ndarray] = {}
        self._next: dict[int, int] = {}
        test_parts, test_labels = [], []
        for c in self.classes:
            rows = np.flatnonzero(train_y == c)
            test_rows = np.flatnonzero(test_y == c)
            if rows.size == 0 or test_rows.size == 0:
                raise FiascoError(
                    f"class {int(c)} of the scene has {rows.size} train and {test_rows.size} test "
                    "samples in the dataset; every scene class needs both"
                )
            self._train[int(c)] = train_X[rows]
            self._order[int(c)] = rng.permutation(rows.size)
            self._next[int(c)] = 0
            if test_per_class is not None and test_rows.size > test_per_class:
                test_rows = np.sort(rng.choice(test_rows, size=test_per_class, replace=False))
            test_parts.append(test_X[test_rows])
            test_labels.append(np.full(test_rows.size, c, dtype=np.int64))
        self.test_X = np.concatenate(test_parts)
        self.test_y = np.concatenate(test_labels)

    def remaining(self, class_id: int) -> int | None:
        """Photos of ``class_id`` not yet handed out (``None`` when photos are reused)."""
        if self.reuse:
            return None
        c = int(class_id)
        return int(self._train[c].shape[0] - self._next[c])

    def draw(self, class_id: int, n: int) -> np.ndarray:
        """``n`` examples of ``class_id`` (the next ones of its permutation; reshuffled when used
        up, or — ``reuse=False`` — only the ones left)."""
        c = int(class_id)
        if c not in self._train:
            raise FiascoError(f"class {c} is not a class of this scene")
        X = self._train[c]
        out = []
        for _ in range(int(n)):
            if self._next[c] >= X.shape[0]:
                if not self.reuse:
                    break
                self._order[c] = self._rng.permutation(X.shape[0])
                self._next[c] = 0
            out.append(self._order[c][self._next[c]])
            self._next[c] += 1
        return X[np.asarray(out, dtype=np.int64)] if out else np.empty((0, self.dim), np.float32)

    def training_pool(self) -> tuple[np.ndarray, np.ndarray]:
        """Every training vector of the scene's classes (for calibrating D)."""
        X = np.concatenate([self._train[int(c)] for c in self.classes])
        y = np.concatenate(
            [np.full(self._train[int(c)].shape[0], c, dtype=np.int64) for c in self.classes]
        )
        return X, y

    #: The dataset source classifies detections without looking at pixels.
    needs_rgb = False

    def initial_examples(self, class_id: int, n: int) -> np.ndarray:
        """Examples of the initial training set (dataset source: train-split samples)."""
        return self.draw(class_id, n)

    def examples(self, env: object, container: int, class_id: int, n: int) -> np.ndarray:
        """Training examples received at ``container`` (dataset source: train-split samples)."""
        return self.draw(class_id, n)

    def detection_features(
        self, env: object, container: int, class_id: int, rgb: object, box: object
    ) -> np.ndarray:
        """The feature a detection of ``container`` is classified by (dataset source: a sample)."""
        return self.appearance(class_id)

    def appearance(self, class_id: int) -> np.ndarray:
        """One feature vector of what an item of ``class_id`` looks like (for classifying
        detections).

        Drawn from the class's train samples with replacement, without consuming training draws.
        """
        X = self._train[int(class_id)]
        return X[int(self._rng.integers(X.shape[0]))][None, :]


def initial_set(
    instances: InstanceSource, rng: np.random.Generator, n_classes: int, per_class: tuple[int, int]
) -> list[tuple[int, int]]:
    """The small, uneven initial training set: ``n_classes`` random classes, (lo..hi) examples
    each."""
    n = min(int(n_classes), instances.classes.size)
    chosen = rng.choice(instances.classes, size=n, replace=False) if n else np.empty(0, np.int64)
    lo, hi = per_class
    return [(int(c), int(rng.integers(lo, hi + 1))) for c in chosen]


def accuracy(learner: object, X: np.ndarray, y: np.ndarray) -> float:
    """Accuracy on the whole test set; an untrained learner scores 0 (every class unseen)."""
    if not hasattr(learner, "classes_"):
        return 0.0
    pred = learner.predict(X)  # type: ignore[attr-defined]
    return float(np.mean(np.asarray(pred) == y))
