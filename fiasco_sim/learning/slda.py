"""Deep streaming linear discriminant analysis (SLDA; Hayes & Kanan, CVPR-W 2020) on frozen
features.

The model is a Gaussian class-conditional classifier with one covariance shared by all classes:
class means μ_k and the pooled within-class covariance Σ, and the score of class k is the LDA
discriminant ``x·Λμ_k − ½ μ_kᵀΛμ_k`` with ``Λ = ((1 − ε)Σ + εI)⁻¹`` (ε: ``shrinkage``, the
paper's and Avalanche's default 1e-4; no class priors, as in both).

Streaming update. Avalanche's ``StreamingLDA`` updates Σ one sample at a time with a running
approximation. Here each ``partial_fit`` batch is merged *exactly* (Chan et al.'s parallel
update of the within-class scatter): for a batch of class k with m vectors, mean b and scatter
S_B, ``S += S_B + n_k m / (n_k + m) (μ_k − b)(μ_k − b)ᵀ`` and then μ_k, n_k are updated; Σ = S / N.
After any sequence of batches Σ and μ_k equal the closed-form estimates on all data seen, so
the scores equal a batch LDA's (tests check this). The precision and the discriminant weights
are recomputed once per update (one Cholesky solve of the d×d matrix), not per prediction.

State: the d×d scatter (float64: 13 MB at d = 1280), class sums and counts, and the (d, K)
weights. No training vectors are kept; memory is constant in the number of examples.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from fiasco_sim.constraints import ConstraintTable, Interval, check_values
from fiasco_sim.contracts import HasClusterSpace
from fiasco_sim.learning.base import IncrementalClassifier
from fiasco_sim.learning.clusters import ClusterSpace
from fiasco_sim.learning.prototypes import DISTANCE_THRESHOLD


class StreamingLDAClassifier(IncrementalClassifier):
    """SLDA: streaming class means + shared covariance with shrinkage (scikit-learn API).

    Parameters
    ----------
    shrinkage : ε of ``Λ = ((1 − ε)Σ + εI)⁻¹`` (paper / Avalanche default 1e-4).
    distance_threshold : when set, an Agg-Var :class:`ClusterSpace` with this D is kept beside
        the model for the cluster-statistic ACS strategies (it does not affect predictions).
    """

    def __init__(self, shrinkage: float = 1e-4, distance_threshold: float | None = None) -> None:
        self.shrinkage = shrinkage
        self.distance_threshold = distance_threshold

    #: the hyper-parameters' ranges (:mod:`fiasco_sim.constraints`), checked at every fit; ε in
    #: (0, 1]: 0 would leave Σ singular with fewer examples than dimensions
    _parameter_constraints: ClassVar[ConstraintTable] = {
        "shrinkage": [Interval(float, 0, 1, closed="right")],
        "distance_threshold": [*DISTANCE_THRESHOLD],
    }

    def _check_params(self) -> None:
        check_values(self, self._parameter_constraints)

    def _reset(self) -> None:
        d = self.n_features_in_ if hasattr(self, "n_features_in_") else 0
        self.sums_ = np.empty((0, d))
        self.counts_ = np.empty(0, dtype=np.int64)
        self.scatter_ = np.zeros((d, d))
        self.n_seen_ = 0
        if self.distance_threshold is not None:
            self.cluster_space_ = ClusterSpace(self.distance_threshold)

    def _update(self, X: np.ndarray, y_index: np.ndarray, old_classes: np.ndarray) -> None:
        n_classes, d = self.classes_.size, X.shape[1]
        if self.scatter_.shape != (d, d):
            self.scatter_ = np.zeros((d, d))
        sums = np.zeros((n_classes, d))
        counts = np.zeros(n_classes, dtype=np.int64)
        if old_classes.size:
            where = np.searchsorted(self.classes_, old_classes)
            sums[where] = self.sums_
            counts[where] = self.counts_
        for k in np.unique(y_index):
            B = X[y_index == k]
            m = B.shape[0]
            b = B.mean(axis=0)
            centred = B - b
            self.scatter_ += centred.T @ centred
            n_k = counts[k]
            if n_k:
                diff = sums[k] / n_k - b
                self.scatter_ += (n_k * m / (n_k + m)) * np.outer(diff, diff)
            sums[k] += B.sum(axis=0)
            counts[k] += m
        self.sums_, self.counts_ = sums, counts
        self.n_seen_ += int(X.shape[0])
        if self.distance_threshold is not None:
            self.cluster_space_.add(X, self.classes_[y_index])
        self._refresh()

    def _refresh(self) -> None:
        """Discriminant weights W = Λ M (d, K) and offsets c_k = ½ μ_kᵀ Λ μ_k."""
        eps = float(self.shrinkage)
        d = self.scatter_.shape[0]
        sigma = self.covariance_
        A = (1.0 - eps) * sigma
        A[np.diag_indices(d)] += eps
        M = (self.sums_ / self.counts_[:, None]).T  # (d, K)
        self.means_ = M.T
        try:
            W = cho_solve(cho_factor(A, lower=True, check_finite=False), M, check_finite=False)
        except np.linalg.LinAlgError:  # not expected (A ⪰ εI), but never crash on rounding
            W = np.linalg.pinv(A, hermitian=True) @ M
        self.coef_ = W
        self.intercept_ = -0.5 * np.einsum("dk,dk->k", M, W)

    @property
    def covariance_(self) -> np.ndarray:
        """The pooled within-class covariance Σ = S / N (population normalisation, as Avalanche)."""
        return self.scatter_ / max(self.n_seen_, 1)

    def _class_scores(self, X: np.ndarray) -> np.ndarray:
        return X @ self.coef_ + self.intercept_

    @property
    def model_nbytes(self) -> int:
        """Bytes of the model: scatter, class sums/counts, discriminant weights (no training
        data)."""
        if not hasattr(self, "scatter_"):
            return 0
        held = self.scatter_.nbytes + self.sums_.nbytes + self.counts_.nbytes
        if hasattr(self, "coef_"):  # coef_, intercept_ and means_ are set together (_refresh)
            held += self.coef_.nbytes + self.intercept_.nbytes + self.means_.nbytes
        return int(held)

    @property
    def nbytes(self) -> int:
        """All bytes held: the model plus the optional ACS cluster space."""
        return self.model_nbytes + (
            self.cluster_space_.nbytes if isinstance(self, HasClusterSpace) else 0
        )
