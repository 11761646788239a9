"""Baseline learners with the FIASco API: batch SVM (the paper's "SVM" rows) and nearest class
mean."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from fiasco_sim.constraints import ConstraintTable, Interval, Options, check_values
from fiasco_sim.contracts import HasClusterSpace
from fiasco_sim.learning.base import IncrementalClassifier, LinearSVMHead
from fiasco_sim.learning.clusters import VARIANCE_UPDATES, ClusterSpace
from fiasco_sim.learning.linear_svm import SOLVERS, LinearSVM


class BatchSVMClassifier(LinearSVMHead, IncrementalClassifier):
    """Keeps every feature vector seen and retrains a linear SVM on all of them at each update.

    Stored vectors are float32 (as backbones produce them). ``solver="auto"`` uses the exact
    Gram-matrix solver up to ``GRAM_LIMIT`` stored examples and libsvm's linear kernel beyond.
    With ``distance_threshold`` set it also keeps an Agg-Var :class:`ClusterSpace`
    (``cluster_space_``) beside the data — it does not affect the SVM — so the cluster-based
    ACS strategies can rank classes for the batch learner too.
    """

    def __init__(
        self,
        C: float = 1.0,
        solver: str = "auto",
        distance_threshold: float | None = None,
        variance_update: str = "welford",
    ) -> None:
        self.C = C
        self.solver = solver
        self.distance_threshold = distance_threshold
        self.variance_update = variance_update

    #: the hyper-parameters' ranges (:mod:`fiasco_sim.constraints`), checked at every fit
    _parameter_constraints: ClassVar[ConstraintTable] = {
        "C": [Interval(float, 0, None, closed="neither")],
        "solver": [Options(lambda: SOLVERS, "SVM solver")],
        "distance_threshold": [
            Interval(float, 0, None, closed="neither", text="> 0 (the distance threshold D)"),
            None,
        ],
        "variance_update": [Options(lambda: VARIANCE_UPDATES, "variance_update")],
    }

    def _check_params(self) -> None:
        check_values(self, self._parameter_constraints)

    def _reset(self) -> None:
        self.X_ = np.empty(
            (0, self.n_features_in_ if hasattr(self, "n_features_in_") else 0), dtype=np.float32
        )
        self.y_ = np.empty(0)
        if self.distance_threshold is not None:
            self.cluster_space_ = ClusterSpace(
                self.distance_threshold, variance_update=self.variance_update
            )

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        labels = self.classes_[y_index]
        self.n_before_update_ = int(self.X_.shape[0])  # the examples stored before this batch
        self.X_ = np.concatenate([self.X_.reshape(-1, X.shape[1]), X.astype(np.float32)])
        self.y_ = labels if self.y_.size == 0 else np.concatenate([self.y_, labels])
        if self.distance_threshold is not None:
            self.cluster_space_.add(X, labels)
        # the classes without new vectors keep their rows, so their pairs are reused (same solution)
        self.svm_ = LinearSVM(C=self.C, solver=self.solver).fit(
            self.X_,
            np.searchsorted(self.classes_, self.y_),
            n_classes=self.classes_.size,
            previous=self.svm_ if hasattr(self, "svm_") else None,
        )

    @property
    def nbytes(self) -> int:
        """Bytes held: every stored feature vector and label plus the SVM weights."""
        if not hasattr(self, "X_"):
            return 0
        held = int(self.X_.nbytes + self.y_.nbytes) + (
            self.svm_.nbytes if hasattr(self, "svm_") else 0
        )
        return held + (self.cluster_space_.nbytes if isinstance(self, HasClusterSpace) else 0)


class NearestClassMeanClassifier(IncrementalClassifier):
    """Running class means (float64 sums and counts); predicts the class of the nearest mean."""

    def __init__(self) -> None:
        pass

    def _reset(self) -> None:
        self.sums_ = np.empty((0, self.n_features_in_ if hasattr(self, "n_features_in_") else 0))
        self.counts_ = np.empty(0, dtype=np.int64)

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        n_classes, dim = self.classes_.size, X.shape[1]
        sums = np.zeros((n_classes, dim))
        counts = np.zeros(n_classes, dtype=np.int64)
        if old_classes.size:
            where = np.searchsorted(self.classes_, old_classes)
            sums[where] = self.sums_
            counts[where] = self.counts_
        np.add.at(sums, y_index, X)
        np.add.at(counts, y_index, 1)
        self.sums_, self.counts_ = sums, counts
        self.means_ = sums / counts[:, None]

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        """Negative squared Euclidean distance to every class mean."""
        d2 = (
            (X * X).sum(1)[:, None]
            - 2 * X @ self.means_.T
            + (self.means_ * self.means_).sum(1)[None, :]
        )
        return -d2

    @property
    def nbytes(self) -> int:
        if not hasattr(self, "sums_"):
            return 0
        return int(self.sums_.nbytes + self.counts_.nbytes + self.means_.nbytes)
