"""What every incremental learner shares: label bookkeeping, input checks, predict/score.

Subclasses implement ``_reset()``, ``_update(X, y_index, old_classes)`` and
``_class_scores(X) -> (n, n_classes)``; ``classes_`` is the sorted array of every label seen.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.validation import check_features, check_fitted, check_labels

if TYPE_CHECKING:
    from fiasco_sim.learning.linear_svm import LinearSVM


class IncrementalClassifier(ClassifierMixin, BaseEstimator):
    """Base of the FIASco, batch-SVM and nearest-class-mean learners (scikit-learn API)."""

    classes_: np.ndarray
    n_features_in_: int

    def fit(self, X: object, y: object) -> IncrementalClassifier:
        """Forget everything, then learn from ``(X, y)`` as one increment."""
        for attr in [a for a in vars(self) if a.endswith("_") and not a.startswith("__")]:
            delattr(self, attr)
        return self.partial_fit(X, y)

    def partial_fit(self, X: object, y: object, classes: object = None) -> IncrementalClassifier:
        """Learn one increment ``(X, y)``; labels may be new or return from earlier increments.

        ``classes`` (scikit-learn's partial_fit argument) is optional here: the label set
        grows as labels arrive; when given, every label of ``y`` must be in it.
        """
        start, start_cpu = time.perf_counter(), time.process_time()
        X = check_features(X, self.n_features_in_ if hasattr(self, "n_features_in_") else None)
        y = check_labels(y, X.shape[0])
        if classes is not None:
            unknown = np.setdiff1d(y, np.asarray(classes))
            if unknown.size:
                raise FiascoError(
                    f"labels {unknown[:5].tolist()} of y are not in the given classes"
                )
        self._check_params()
        if not hasattr(self, "classes_"):
            self._reset()
            self.n_features_in_ = X.shape[1]
            self.n_updates_ = 0
            old = np.empty(0, dtype=y.dtype)
        else:
            old = self.classes_
            if (old.dtype.kind in "US") != (y.dtype.kind in "US"):
                raise FiascoError(
                    f"y holds {y.dtype.kind in 'US' and 'string' or 'integer'} labels but earlier "
                    f"increments used {old.dtype.kind in 'US' and 'string' or 'integer'} labels"
                )
        classes = np.unique(np.concatenate([old, y]))
        self.classes_ = classes
        self._update(X, np.searchsorted(classes, y), old)
        self.n_updates_ += 1
        self.last_update_seconds_ = time.perf_counter() - start
        # CPU seconds of the whole process (all threads): a load-independent cost measure
        self.last_update_cpu_seconds_ = time.process_time() - start_cpu
        return self

    def decision_function(self, X: object) -> np.ndarray:
        """Per-class scores ``(n_samples, n_classes)`` in the order of ``classes_`` (higher:
        likelier)."""
        check_fitted(self)
        X = check_features(X, self.n_features_in_)
        return self._class_scores(X)

    def predict(self, X: object) -> np.ndarray:
        """Predicted labels (from ``classes_``)."""
        check_fitted(self)
        X = check_features(X, self.n_features_in_)
        return self.classes_[self._predict_index(X)]

    def _predict_index(self, X: np.ndarray) -> np.ndarray:
        return np.argmax(self._class_scores(X), axis=1)

    def class_index(self, label: int | str | np.generic) -> int:
        """Index of ``label`` in ``classes_`` (FiascoError if the learner never saw it)."""
        check_fitted(self)
        pos = int(np.searchsorted(self.classes_, label))
        if pos >= self.classes_.size or self.classes_[pos] != label:
            raise FiascoError(
                f"unknown class label {label!r}: {type(self).__name__} has not seen it"
            )
        return pos

    # -- subclass hooks -----------------------------------------------------------------------
    def _check_params(self) -> None:
        """Validate hyper-parameters (called by every partial_fit, as scikit-learn does)."""

    def _reset(self) -> None:
        raise NotImplementedError

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        raise NotImplementedError

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class LinearSVMHead:
    """Scores and predictions from the fitted linear SVM ``svm_`` (FIASco and the batch SVM)."""

    svm_: LinearSVM
    classes_: np.ndarray
    n_features_in_: int

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        return self.svm_.decision_function(X)

    def _predict_index(self, X: np.ndarray) -> np.ndarray:
        return self.svm_.predict(X)

    def margins(self, X: object, y: object) -> np.ndarray:
        """The SVM's signed margin of each row of ``X`` to its label ``y`` (labels from
        ``classes_``): one-vs-one, the smallest decision value of the label's pairwise SVMs in the
        label's favour (negative: a pair votes against it); one-vs-rest, the label's score minus
        the best other. 1 where the SVM knows a single class."""
        from fiasco_sim.learning.linear_svm import _signed_pairs

        check_fitted(self)
        X = check_features(X, self.n_features_in_)  # set with classes_ (partial_fit)
        labels = np.asarray(y)
        index = np.searchsorted(self.classes_, labels)
        if (
            labels.shape != (X.shape[0],)
            or np.any(index >= self.classes_.size)
            or not np.array_equal(self.classes_[np.minimum(index, self.classes_.size - 1)], labels)
        ):
            raise FiascoError("margins needs one label from classes_ per row of X")
        svm = self.svm_
        if svm._single is not None or self.classes_.size < 2:
            return np.ones(X.shape[0])
        rows = np.arange(X.shape[0])
        if not svm.ovo:
            scores = svm.decision_function(X)
            own = scores[rows, index].copy()
            scores[rows, index] = -np.inf
            return own - scores.max(axis=1)
        signed, _ = _signed_pairs(self.classes_.size)
        toward = (
            svm.pair_decisions(np.asarray(X, dtype=np.float64)) * signed[:, index].T
        )  # (n, n_pairs)
        toward[signed[:, index].T == 0] = np.inf
        return toward.min(axis=1)
