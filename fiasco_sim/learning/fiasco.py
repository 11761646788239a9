"""The FIASco learner: Agg-Var clusters + Gaussian pseudo-exemplars + a linear SVM.

Each ``partial_fit(X, y)``:

1. adds the batch to the :class:`~fiasco_sim.learning.clusters.ClusterSpace` (threshold D);
2. draws ``n_pseudo`` (N_P) pseudo-exemplars for every *old* class — every class that had
   clusters before this batch, returning classes included (their clusters already hold the new
   vectors) — shared among its clusters in proportion to cluster weight (largest-remainder
   rounding, see :func:`allocate_pseudo_exemplars`), each drawn from a Gaussian at the centroid
   with that cluster's per-dimension variance (a singleton, variance 0, contributes copies of
   its centroid);
3. trains a linear SVM on those pseudo-exemplars plus the batch's own feature vectors (for a
   class first seen in this batch these are its only training examples).

A class's draws come from its own stream, ``derive_rng(random_state, "fiasco",
"pseudo_exemplars", str(label), version)``, where ``version`` (:meth:`ClusterSpace.version_of`,
the number of vectors the class has absorbed) changes exactly when its clusters do. So a run is
reproducible, and a class whose clusters did not change keeps the same pseudo-exemplars (they
are kept, not redrawn) — its rows of the SVM's training set are the same, and the SVM reuses
every pair of two such classes (``LinearSVM.fit(previous=...)``: the same solution, not refitted).
"""

from __future__ import annotations

import time
from typing import ClassVar

import numpy as np

from fiasco_sim.constraints import ConstraintTable, Interval, Options, check_values
from fiasco_sim.contracts import HasClusterSpace
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.base import IncrementalClassifier, LinearSVMHead
from fiasco_sim.learning.clusters import VARIANCE_UPDATES, ClusterSpace
from fiasco_sim.learning.linear_svm import SOLVERS, LinearSVM
from fiasco_sim.seeding import derive_rng


def allocate_pseudo_exemplars(weights: np.ndarray, n_pseudo: int) -> np.ndarray:
    """Split ``n_pseudo`` among clusters in proportion to ``weights``; the counts sum to
    ``n_pseudo``.

    Largest-remainder (Hamilton) rounding: each cluster gets ⌊N_P·wᵢ/W⌋, and the left-over
    units go one each to the clusters with the largest fractional parts (ties: heavier cluster
    first, then the older cluster). With more clusters than N_P some get none.
    """
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 1 or weights.size == 0 or np.any(weights <= 0):
        raise FiascoError("cluster weights must be a non-empty 1-D array of positive counts")
    quota = n_pseudo * weights / weights.sum()
    counts = np.floor(quota).astype(np.int64)
    left = n_pseudo - int(counts.sum())
    if left > 0:
        frac = quota - counts
        order = np.lexsort((np.arange(weights.size), -weights, -frac))
        counts[order[:left]] += 1
    return counts


def allocate_published(weights: np.ndarray, n_pseudo: int) -> np.ndarray:
    """The published code's split: each singleton cluster once, ``n_pseudo`` minus the singletons
    shared *equally* (``round(rest / k)``, half to even) among the k clusters of weight > 1
    (none when the singletons alone reach ``n_pseudo``). The counts need not sum to ``n_pseudo``."""
    weights = np.asarray(weights)
    if weights.ndim != 1 or weights.size == 0 or np.any(weights <= 0):
        raise FiascoError("cluster weights must be a non-empty 1-D array of positive counts")
    single = weights == 1
    counts = single.astype(np.int64)
    n_multi = int(np.count_nonzero(~single))
    if n_multi:
        rest = max(int(n_pseudo) - int(single.sum()), 0)
        counts[~single] = int(np.rint(rest / n_multi))
    return counts


PSEUDO_RULES = ("weighted", "published")


def draw_pseudo_exemplars(
    space: ClusterSpace,
    labels: list[object],
    n_pseudo: int,
    rng: np.random.Generator,
    rule: str = "weighted",
) -> tuple[np.ndarray, list[object], np.ndarray]:
    """Pseudo-exemplars of ``labels``: ``(X (n, d) float64, labels, counts per label)``.

    Rows are grouped by label in the order given; with ``rule="weighted"`` ``counts[i]`` ==
    ``n_pseudo`` for every label (:func:`allocate_pseudo_exemplars`), with ``"published"`` the
    count of :func:`allocate_published`.
    """
    if not labels:
        return np.empty((0, space.n_features or 0)), [], np.empty(0, dtype=np.int64)
    if rule not in PSEUDO_RULES:
        raise FiascoError(
            f"unknown pseudo-exemplar rule {rule!r}; choose one of {', '.join(PSEUDO_RULES)}"
        )
    allocate = allocate_pseudo_exemplars if rule == "weighted" else allocate_published
    centres, scales, counts = [], [], []
    for label in labels:
        centroids, weights, variances = space.clusters_of(label)
        per_cluster = allocate(weights, n_pseudo)
        rows = np.repeat(np.arange(weights.size), per_cluster)
        centres.append(centroids[rows])
        scales.append(np.sqrt(variances[rows]))
        counts.append(int(per_cluster.sum()))
    centre = np.concatenate(centres)
    # float32 standard normals: half the cost of float64, and far finer than the spread they scale
    X = centre + np.concatenate(scales) * rng.standard_normal(centre.shape, dtype=np.float32)
    return X, list(labels), np.asarray(counts, dtype=np.int64)


class FIAScoClassifier(LinearSVMHead, IncrementalClassifier):
    """FIASco: few-shot incremental learner of CBCL-PR clusters, pseudo-exemplars and a linear SVM.

    Parameters
    ----------
    distance_threshold : D, the Agg-Var distance threshold (feature units; calibrate it per
        backbone with :func:`fiasco_sim.learning.calibration.calibrate_threshold`). The
        default 15.0 is the paper's value for 512-d ResNet-34 features.
    n_pseudo : N_P, pseudo-exemplars per old class per update (the paper: 40 Grocery, 5 CIFAR-100).
    C : SVM regularisation.
    solver : linear SVM solver, one of ``linear_svm.SOLVERS`` (``auto``: the exact libsvm OvO
        problem, through the precomputed Gram matrix up to ``GRAM_LIMIT`` examples).
    random_state : int seed of the pseudo-exemplar draws (None means 0).
    pseudo_exemplars : ``weighted`` (N_P per old class by cluster weight) or ``published``
        (:func:`allocate_published`, the published code's rule).
    variance_update : ``welford`` (exact) or ``published`` (the published 1/n-shrinking update;
        an ablation, see :mod:`fiasco_sim.learning.clusters`).
    """

    def __init__(
        self,
        distance_threshold: float = 15.0,
        n_pseudo: int = 40,
        C: float = 1.0,
        solver: str = "auto",
        random_state: int | None = None,
        pseudo_exemplars: str = "weighted",
        variance_update: str = "welford",
    ) -> None:
        self.distance_threshold = distance_threshold
        self.n_pseudo = n_pseudo
        self.C = C
        self.solver = solver
        self.random_state = random_state
        self.pseudo_exemplars = pseudo_exemplars
        self.variance_update = variance_update

    #: label -> ((cluster version, N_P, rule), rows): each old class's kept pseudo-exemplars
    pseudo_exemplars_: dict[object, tuple[tuple[int, int, str], np.ndarray]]

    #: the hyper-parameters' ranges (:mod:`fiasco_sim.constraints`, as the config sections declare
    #: theirs); a bad value is a one-line error naming the parameter at the first fit
    _parameter_constraints: ClassVar[ConstraintTable] = {
        "distance_threshold": [
            Interval(float, 0, None, closed="neither", text="> 0 (the distance threshold D)")
        ],
        "n_pseudo": [Interval(int, 1, None, closed="left", text="an integer >= 1 (N_P)")],
        "C": [Interval(float, 0, None, closed="neither")],
        "solver": [Options(lambda: SOLVERS, "SVM solver")],
        "random_state": [
            Interval(int, 0, None, closed="left", text="a non-negative int or None"),
            None,
        ],
        "pseudo_exemplars": [Options(lambda: PSEUDO_RULES, "pseudo_exemplars rule")],
        "variance_update": [Options(lambda: VARIANCE_UPDATES, "variance_update")],
    }

    def _check_params(self) -> None:
        check_values(self, self._parameter_constraints)
        if isinstance(self, HasClusterSpace) and self.cluster_space_.distance_threshold != float(
            self.distance_threshold
        ):
            raise FiascoError("distance_threshold changed after fitting; call fit() to start over")

    def _reset(self) -> None:
        self.cluster_space_ = ClusterSpace(
            self.distance_threshold, variance_update=self.variance_update
        )

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        t0 = time.perf_counter()
        labels = self.classes_[y_index]
        self.cluster_space_.add(X, labels)
        t1 = time.perf_counter()
        P, counts = self._pseudo_exemplars(old_classes)
        P_index = np.repeat(np.searchsorted(self.classes_, old_classes), counts)
        t2 = time.perf_counter()
        self.svm_ = LinearSVM(C=self.C, solver=self.solver).fit(
            np.concatenate([P, X]),
            np.concatenate([P_index, y_index]),
            n_classes=self.classes_.size,
            previous=self.svm_ if hasattr(self, "svm_") else None,
        )
        t3 = time.perf_counter()
        self.n_pseudo_exemplars_ = int(P.shape[0])
        self.timing_ = {"clusters": t1 - t0, "pseudo_exemplars": t2 - t1, "svm": t3 - t2}

    def _pseudo_exemplars(self, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pseudo-exemplars of ``labels`` (rows grouped by label) and their count per label.

        Each class's come from its own stream keyed by its cluster version, and are kept in
        ``pseudo_exemplars_`` (label → (key, rows)): a class whose clusters did not change since
        its last draw reuses them (the same rows it would draw again) instead of drawing anew."""
        seed = 0 if self.random_state is None else int(self.random_state)
        space = self.cluster_space_
        kept: dict[object, tuple[tuple[int, int, str], np.ndarray]] = (
            self.pseudo_exemplars_ if hasattr(self, "pseudo_exemplars_") else {}
        )
        now: dict[object, tuple[tuple[int, int, str], np.ndarray]] = {}
        for label in labels.tolist():
            key = (space.version_of(label), int(self.n_pseudo), str(self.pseudo_exemplars))
            hit = kept.get(label)
            if hit is None or hit[0] != key:
                rng = derive_rng(seed, "fiasco", "pseudo_exemplars", str(label), key[0])
                rows = draw_pseudo_exemplars(
                    space, [label], self.n_pseudo, rng, self.pseudo_exemplars
                )[0]
                hit = (key, rows)
            now[label] = hit
        self.pseudo_exemplars_ = now
        d = space.n_features or 0
        P = (
            np.concatenate([now[label][1] for label in labels.tolist()])
            if labels.size
            else np.empty((0, d))
        )
        counts = np.asarray([now[label][1].shape[0] for label in labels.tolist()], dtype=np.int64)
        return P, counts

    @property
    def nbytes(self) -> int:
        """Bytes of learned state: the cluster arrays plus the SVM weights (no training data)."""
        if not isinstance(self, HasClusterSpace):
            return 0
        return self.cluster_space_.nbytes + (self.svm_.nbytes if hasattr(self, "svm_") else 0)

    @property
    def cache_nbytes(self) -> int:
        """Bytes of what is kept only to save work: the kept pseudo-exemplars (recomputable
        from the clusters and the seed) and the SVM's pair caches
        (:attr:`LinearSVM.cache_nbytes`)."""
        held = self.pseudo_exemplars_ if hasattr(self, "pseudo_exemplars_") else {}
        kept = sum(rows.nbytes for _, rows in held.values())
        return int(kept) + (self.svm_.cache_nbytes if hasattr(self, "svm_") else 0)
