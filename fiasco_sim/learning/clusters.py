"""The Agg-Var cluster space of CBCL-PR: per class a set of clusters with exact running statistics.

A new vector x of class j joins the nearest cluster of class j when its Euclidean distance to
that centroid is **at most** D (``distance == D`` joins); it opens a new cluster when the nearest
centroid is farther than D or j has none yet. Ties between equally near centroids go to the
older cluster (the one created first). Vectors are processed in the order given.

Each cluster keeps its weight n (vectors assigned), its centroid (n·x̄ₙ = xₙ + (n−1)·x̄ₙ₋₁) and
an exact running per-dimension variance by Welford's method (M2 += (x − x̄ₙ₋₁)(x − x̄ₙ)). The
variance is the population variance M2 / n (the Gaussian's maximum-likelihood spread), so a
singleton cluster has variance 0. For numerical exactness with large feature offsets the
statistics are accumulated in float64 relative to a per-cluster shift — the cluster's first
vector, so x − shift is exact for nearby x — which keeps the variance accurate to ~1e-15
relative even for data like 1e8 + 1e-3·z where plain Welford loses 5 digits. The training
vectors themselves are never kept: memory grows with the number of clusters only.

``variance_update="published"`` reproduces the published code's update as an ablation: it
keeps the *variance* vₙ and updates it as vₙ = (vₙ₋₁ + (x − x̄ₙ₋₁)(x − x̄ₙ)) / n, i.e. it
reuses the variance where Welford keeps the sum of squares, so the variance shrinks like 1/n.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.validation import check_features, check_labels, check_positive, label_key

_INITIAL_CAPACITY = 4
VARIANCE_UPDATES = ("welford", "published")


@dataclass(frozen=True)
class ClassStatistics:
    """Summary of one class's clusters, as the ACS strategies read it.

    ``mean_cluster_variance`` is the mean over the class's clusters of each cluster's mean
    per-dimension population variance; a singleton cluster contributes 0 (it has no spread).
    The arrays are read-only copies (empty when built from plain numbers).
    """

    class_weight: int
    n_clusters: int
    mean_cluster_weight: float
    mean_cluster_variance: float
    centroids: np.ndarray = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    weights: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64), repr=False)
    variances: np.ndarray = field(default_factory=lambda: np.empty((0, 0)), repr=False)

    @classmethod
    def from_numbers(
        cls,
        class_weight: int,
        mean_cluster_weight: float,
        mean_cluster_variance: float,
        n_clusters: int | None = None,
    ) -> ClassStatistics:
        """Statistics from plain numbers (no arrays), e.g. to test a ranking by hand."""
        if n_clusters is None:
            n_clusters = (
                max(1, round(class_weight / mean_cluster_weight)) if mean_cluster_weight > 0 else 0
            )
        return cls(
            int(class_weight),
            int(n_clusters),
            float(mean_cluster_weight),
            float(mean_cluster_variance),
        )


class _ClassClusters:
    """Growable float64 arrays of one class's clusters (shift, relative mean, M2, count)."""

    __slots__ = ("shift", "rel_mean", "m2", "count", "n", "published")

    def __init__(self, dim: int, published: bool = False) -> None:
        self.published = published
        self.shift = np.empty((_INITIAL_CAPACITY, dim))
        self.rel_mean = np.empty((_INITIAL_CAPACITY, dim))
        self.m2 = np.empty((_INITIAL_CAPACITY, dim))
        self.count = np.empty(_INITIAL_CAPACITY, dtype=np.int64)
        self.n = 0

    def _grow(self) -> None:
        cap = 2 * self.count.shape[0]
        self.shift, self.rel_mean, self.m2 = (
            self._grown(self.shift, cap),
            self._grown(self.rel_mean, cap),
            self._grown(self.m2, cap),
        )
        count = np.empty(cap, dtype=np.int64)
        count[: self.n] = self.count[: self.n]
        self.count = count

    def _grown(self, old: np.ndarray, cap: int) -> np.ndarray:
        """``old``'s first ``n`` rows in a new array of ``cap`` rows."""
        new = np.empty((cap, old.shape[1]))
        new[: self.n] = old[: self.n]
        return new

    def open(self, x: np.ndarray) -> None:
        if self.n == self.count.shape[0]:
            self._grow()
        k = self.n
        self.shift[k] = x
        self.rel_mean[k] = 0.0
        self.m2[k] = 0.0
        self.count[k] = 1
        self.n += 1

    def nearest(self, x: np.ndarray) -> tuple[int, float]:
        diff = (x - self.shift[: self.n]) - self.rel_mean[: self.n]
        d2 = np.einsum("ij,ij->i", diff, diff)
        k = int(np.argmin(d2))
        return k, float(np.sqrt(d2[k]))

    def update(self, k: int, x: np.ndarray) -> None:
        n = self.count[k] + 1
        rel = x - self.shift[k]
        delta = rel - self.rel_mean[k]
        self.rel_mean[k] += delta / n
        if self.published:
            # the published code stores v = m2/n and then adds to v as if it were m2
            self.m2[k] = self.m2[k] / self.count[k] + delta * (rel - self.rel_mean[k])
        else:
            self.m2[k] += delta * (rel - self.rel_mean[k])
        self.count[k] = n

    @property
    def nbytes(self) -> int:
        return self.shift.nbytes + self.rel_mean.nbytes + self.m2.nbytes + self.count.nbytes

    def centroids(self) -> np.ndarray:
        return self.shift[: self.n] + self.rel_mean[: self.n]

    def variances(self) -> np.ndarray:
        return self.m2[: self.n] / self.count[: self.n, None]


class ClusterSpace:
    """Per-class Agg-Var clusters with distance threshold D; see the module docstring for the rules.

    >>> space = ClusterSpace(distance_threshold=1.0)
    >>> space.add([[0.0, 0.0], [0.5, 0.0], [5.0, 0.0]], [7, 7, 7])
    >>> space.class_statistics()[7].n_clusters
    2
    """

    def __init__(
        self,
        distance_threshold: float,
        n_features: int | None = None,
        variance_update: str = "welford",
    ) -> None:
        self.distance_threshold = check_positive(distance_threshold, "distance_threshold D")
        if variance_update not in VARIANCE_UPDATES:
            raise FiascoError(
                f"unknown variance_update {variance_update!r}; choose one of "
                f"{', '.join(VARIANCE_UPDATES)}"
            )
        self.variance_update = variance_update
        self.n_features = n_features
        self._classes: dict[object, _ClassClusters] = {}
        self._label_kind: str | None = None

    # -- updating -------------------------------------------------------------------------
    def add(self, X: object, y: object) -> None:
        """Assign each row of ``X`` (label ``y[i]``) to a cluster of its class, in order."""
        X = check_features(X, self.n_features)
        y = check_labels(y, X.shape[0])
        self._check_label_kind(y)
        if self.n_features is None:
            self.n_features = X.shape[1]
        dim = self.n_features
        threshold = self.distance_threshold
        for x, label in zip(X, y, strict=True):
            key = label_key(label)
            clusters = self._classes.get(key)
            if clusters is None:
                clusters = self._classes[key] = _ClassClusters(
                    dim, self.variance_update == "published"
                )
            if clusters.n == 0:
                clusters.open(x)
                continue
            k, dist = clusters.nearest(x)
            if dist > threshold:
                clusters.open(x)
            else:
                clusters.update(k, x)

    def _check_label_kind(self, y: np.ndarray) -> None:
        kind = "str" if y.dtype.kind in "US" else ("int" if y.dtype.kind in "iu" else "object")
        if self._label_kind is None:
            self._label_kind = kind
        elif kind != self._label_kind and "object" not in (kind, self._label_kind):
            raise FiascoError(
                f"labels are {kind}s but earlier batches used {self._label_kind}s; use one label "
                "type"
            )

    # -- reading --------------------------------------------------------------------------
    @property
    def classes(self) -> list[object]:
        """Labels seen so far, in order of first appearance."""
        return list(self._classes)

    def __contains__(self, label: object) -> bool:
        return label_key(label) in self._classes

    def __len__(self) -> int:
        return len(self._classes)

    def __iter__(self) -> Iterator[object]:
        return iter(self._classes)

    @property
    def n_clusters(self) -> int:
        """Total clusters over all classes."""
        return sum(c.n for c in self._classes.values())

    @property
    def nbytes(self) -> int:
        """Bytes held by the cluster arrays (allocated capacity, the whole state)."""
        return sum(c.nbytes for c in self._classes.values())

    def _get(self, label: object) -> _ClassClusters:
        clusters = self._classes.get(label_key(label))
        if clusters is None:
            known = ", ".join(map(repr, list(self._classes)[:10]))
            raise FiascoError(
                f"unknown class label {label!r}: the cluster space has not seen it (seen: "
                f"{known}...)"
            )
        return clusters

    def clusters_of(self, label: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(centroids (k, d), weights (k,), variances (k, d))`` of one class (copies)."""
        c = self._get(label)
        return c.centroids(), c.count[: c.n].copy(), c.variances()

    def version_of(self, label: object) -> int:
        """How many vectors class ``label`` has absorbed: it changes exactly when its clusters do
        (every added vector opens or updates one), so it versions the class's cluster state."""
        c = self._get(label)
        return int(c.count[: c.n].sum())

    def statistics_of(self, label: object) -> ClassStatistics:
        """The :class:`ClassStatistics` of one seen class (unknown label: FiascoError)."""
        centroids, weights, variances = self.clusters_of(label)
        for a in (centroids, weights, variances):
            a.flags.writeable = False
        total = int(weights.sum())
        return ClassStatistics(
            class_weight=total,
            n_clusters=int(weights.size),
            mean_cluster_weight=total / weights.size,
            mean_cluster_variance=float(variances.mean(axis=1).mean()),
            centroids=centroids,
            weights=weights,
            variances=variances,
        )

    def class_statistics(self) -> dict[object, ClassStatistics]:
        """Statistics of every seen class, keyed by label (order of first appearance)."""
        return {label: self.statistics_of(label) for label in self._classes}
