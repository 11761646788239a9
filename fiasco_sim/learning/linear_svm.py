"""Linear multi-class SVM solvers behind one interface, chosen by measurement (docs/learning.md).

``gram`` (the default) solves exactly the problem of ``SVC(kernel="linear")`` — libsvm's
one-vs-one C-SVM — but hands libsvm the precomputed Gram matrix X·Xᵀ (one BLAS call) instead
of letting it evaluate 1280-d dot products one at a time, then recovers the primal weight
vector of every class pair from the dual coefficients. Predictions equal ``SVC(kernel="linear")``
to rounding, at ~5× less fit time; prediction is one matrix product with the pair weights and
needs no training data. ``svc`` (scikit-learn's SVC with the linear kernel) and ``liblinear``
(``LinearSVC``, one-vs-rest) are kept for comparison; ``auto`` picks ``gram`` up to
``GRAM_LIMIT`` examples and ``svc`` beyond (same solution, no n×n matrix).
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.svm import SVC, LinearSVC
from threadpoolctl import threadpool_limits

from fiasco_sim.errors import FiascoError

SOLVERS = ("auto", "gram", "svc", "liblinear")

# ``auto`` uses ``gram`` up to this many training examples (the float64 Gram matrix of 10,000
# is 800 MB; peak RSS ~1.2 GB) and ``svc`` (libsvm evaluating the linear kernel itself, exact too) beyond.
GRAM_LIMIT = 10000


class LinearSVM:
    """A fitted-or-not linear multi-class SVM: ``fit(X, y)``, ``decision_function``, ``predict``.

    ``y`` must hold integer class indices 0..n_classes-1 (the estimators map labels to indices).
    With one class only, the model predicts that class (an SVM needs two).
    """

    def __init__(self, C: float = 1.0, solver: str = "auto", tol: float = 1e-3, max_iter: int = -1) -> None:
        if solver not in SOLVERS:
            raise FiascoError(f"unknown SVM solver {solver!r}; choose one of {', '.join(SOLVERS)}")
        self.C = C
        self.solver = solver
        self.tol = tol
        self.max_iter = max_iter
        self.n_classes_ = 0

    # The pair weights (n_pairs, d) and intercepts (n_pairs,) of one-vs-one, in libsvm's order
    # (0,1), (0,2), ..., (1,2), ...; or (n_classes, d) one-vs-rest weights for liblinear.
    coef_: np.ndarray
    intercept_: np.ndarray

    def fit(self, X: np.ndarray, y: np.ndarray, n_classes: int | None = None) -> LinearSVM:
        y = np.asarray(y, dtype=np.int64)
        self._coef32: np.ndarray | None = None  # float32 copy of coef_ for pair_wins, made on first use
        self.n_classes_ = int(n_classes if n_classes is not None else y.max() + 1)
        present = np.unique(y)
        if present.size < 2:
            self._single: int | None = int(present[0])
            self.coef_ = np.zeros((0, X.shape[1]))
            self.intercept_ = np.zeros(0)
            return self
        self._single = None
        if present.size != self.n_classes_:
            raise FiascoError(f"SVM training data covers {present.size} of {self.n_classes_} classes")
        solver = self.solver
        if solver == "auto":
            solver = "gram" if X.shape[0] <= GRAM_LIMIT else "svc"
        self.fitted_solver_ = solver
        with warnings.catch_warnings():
            # y holds class indices by construction; few-shot data (more classes than half the
            # examples) makes scikit-learn guess "regression" and warn on every update.
            warnings.filterwarnings("ignore", message="The number of unique classes is greater than 50%")
            return self._fit(X, y, solver)

    def _fit(self, X: np.ndarray, y: np.ndarray, solver: str) -> LinearSVM:
        if solver == "liblinear":
            model = LinearSVC(C=self.C, tol=self.tol * 1e-1, max_iter=max(self.max_iter, 1000), dual="auto")
            model.fit(X, y)
            self.coef_ = model.coef_.astype(np.float64)
            self.intercept_ = model.intercept_.astype(np.float64)
            if self.n_classes_ == 2:
                self.coef_ = np.vstack([-self.coef_, self.coef_])
                self.intercept_ = np.concatenate([-self.intercept_, self.intercept_])
            return self
        X64 = np.ascontiguousarray(X, dtype=np.float64)
        if solver == "gram":
            model = SVC(kernel="precomputed", C=self.C, tol=self.tol, max_iter=self.max_iter)
            model.fit(X64 @ X64.T, y)
            sv = X64[model.support_]
        else:
            model = SVC(kernel="linear", C=self.C, tol=self.tol, max_iter=self.max_iter)
            model.fit(X64, y)
            sv = model.support_vectors_
        # One consistent public pair: ``dual_coef_`` and ``intercept_``. For exactly two classes
        # scikit-learn negates both (so that positive favours ``classes_[1]``); negate them back
        # to libsvm's convention, positive favouring the first class of the pair.
        sign = -1.0 if self.n_classes_ == 2 else 1.0
        self.coef_ = sign * _one_vs_one_coef(model.dual_coef_, model.n_support_, sv)
        self.intercept_ = sign * np.asarray(model.intercept_, dtype=np.float64)
        return self

    @property
    def ovo(self) -> bool:
        return self.solver != "liblinear"  # auto, gram and svc all solve libsvm's OvO problem

    def pair_decisions(self, X: np.ndarray) -> np.ndarray:
        """One-vs-one decision values (n, n_pairs); positive favours the first class of a pair."""
        return X @ self.coef_.T + self.intercept_

    def pair_wins(self, X: np.ndarray) -> np.ndarray:
        """``pair_decisions(X) > 0`` (n, n_pairs) at float32 cost: see :func:`positive_products`."""
        if getattr(self, "_coef32", None) is None:
            self._coef32 = self.coef_.astype(np.float32)
            self._coef_norm = np.linalg.norm(self.coef_, axis=1)
        return positive_products(X, self.coef_, self.intercept_, self._coef32, self._coef_norm)

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        """Per-class scores (n, n_classes): OvO votes plus scaled confidences (like SVC's "ovr")."""
        X = np.asarray(X, dtype=np.float64)
        if self._single is not None:
            scores = np.full((X.shape[0], max(self.n_classes_, 1)), -1.0)
            scores[:, self._single] = 1.0
            return scores
        if not self.ovo:
            return X @ self.coef_.T + self.intercept_
        dec = self.pair_decisions(X)
        votes, conf = _pair_votes(dec, self.n_classes_)
        # Same transform as scikit-learn's _ovr_decision_function: confidences squashed into
        # (-1/3, 1/3) so they only break ties between equal vote counts.
        return votes + conf / (3 * (np.abs(conf) + 1))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class indices; OvO majority vote with libsvm's rule (ties: lowest class index)."""
        X = np.asarray(X, dtype=np.float64)
        if self._single is not None:
            return np.full(X.shape[0], self._single, dtype=np.int64)
        if not self.ovo:
            return np.argmax(X @ self.coef_.T + self.intercept_, axis=1)
        return np.argmax(_votes(self.pair_wins(X), self.n_classes_), axis=1)

    @property
    def nbytes(self) -> int:
        return int(self.coef_.nbytes + self.intercept_.nbytes) if hasattr(self, "coef_") else 0


def _signed_pairs(n_classes: int, dtype: type[np.floating] = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """(n_pairs, n_classes) matrix with +1 at each pair's first class and −1 at its second, and
    the votes every class gets when it always wins as the second class of its pairs."""
    first, second = np.triu_indices(n_classes, k=1)
    pairs = np.arange(first.size)
    signed: np.ndarray = np.zeros((first.size, n_classes), dtype=dtype)
    signed[pairs, first] = 1.0
    signed[pairs, second] = -1.0
    return signed, np.bincount(second, minlength=n_classes).astype(dtype)


def _votes(wins: np.ndarray, n_classes: int) -> np.ndarray:
    """OvO votes per class (n, n_classes) from pair wins (n, n_pairs, bool: first class wins):
    wins @ (first − second) + (votes every class gets when it always wins as second).

    Sums of at most n_pairs ±1 terms: exact in float32 (integers below 2²⁴)."""
    signed, as_second = _signed_pairs(n_classes, np.float32)
    return (wins.astype(np.float32) @ signed + as_second).astype(np.float64)


def _pair_votes(dec: np.ndarray, n_classes: int) -> tuple[np.ndarray, np.ndarray]:
    """OvO votes and summed signed confidences per class from pair decisions (n, n_pairs).
    A pair's vote goes to its first class where dec > 0, else to its second."""
    signed, _ = _signed_pairs(n_classes)
    return _votes(dec > 0, n_classes), dec @ signed


# Rows of exact float64 products recomputed at once for the uncertain signs (bounds memory).
_RECHECK_CHUNK = 4096


def positive_products(X: np.ndarray, W: np.ndarray, b: np.ndarray, W32: np.ndarray | None = None,
                      W_norm: np.ndarray | None = None) -> np.ndarray:
    """The signs of ``X @ W.T + b > 0`` as float64 gives them, at about the cost of a float32 product.

    Evaluating a fitted SVM on the test set multiplies thousands of test features with
    thousands of pair weights; only the signs decide the votes. The float32 value differs from
    the exact one by at most γ·Σ|xₖwₖ| + 4u·|b| (u = 2⁻²⁴, γ = (d+8)u/(1−(d+8)u): rounding X, W
    and b to float32, any order of the d-term sums, adding b), and Σ|xₖwₖ| ≤ ‖x‖·‖w‖. Only
    entries within that bound of zero (typically < 1 %) can have the wrong sign; they (and any
    that overflowed float32) are recomputed in float64.
    """
    X64 = np.asarray(X, dtype=np.float64)
    W32 = W.astype(np.float32) if W32 is None else W32
    W_norm = np.linalg.norm(W, axis=1) if W_norm is None else W_norm
    u = 2.0**-24
    n_terms = X64.shape[1] + 8
    gamma = n_terms * u / (1.0 - n_terms * u) * 1.001  # 0.1 %: the bound's own float32 rounding
    with np.errstate(over="ignore", invalid="ignore"):  # overflowing entries are rechecked below
        approx = X64.astype(np.float32) @ W32.T
        approx += b.astype(np.float32)
    margin = np.multiply.outer((gamma * np.linalg.norm(X64, axis=1)).astype(np.float32), W_norm.astype(np.float32))
    margin += (4.0 * u * np.abs(b)).astype(np.float32)
    wins = approx > 0
    np.abs(approx, out=approx)
    rows, cols = np.nonzero(~(approx > margin))  # NaN (float32 overflow) is rechecked too
    for k in range(0, rows.size, _RECHECK_CHUNK):
        r, c = rows[k : k + _RECHECK_CHUNK], cols[k : k + _RECHECK_CHUNK]
        wins[r, c] = np.einsum("ij,ij->i", X64[r], W[c]) + b[c] > 0
    return wins


def _one_vs_one_coef(dual_coef: np.ndarray, n_support: np.ndarray, support_vectors: np.ndarray) -> np.ndarray:
    """Primal weights of every class pair from libsvm's dual (as scikit-learn's SVC.coef_)."""
    n_class = dual_coef.shape[0] + 1
    locs = np.concatenate([[0], np.cumsum(n_support)])
    # block[c] = dual_coef[:, SVs of c] @ SVs of c : (n_class - 1, d)
    # Many small products: multi-threaded BLAS only adds hand-off latency here (10x slower on
    # a busy 2-core machine), so run them on one thread.
    d = support_vectors.shape[1]
    blocks = np.empty((n_class, n_class - 1, d))
    with threadpool_limits(1, user_api="blas"):
        for c in range(n_class):
            np.matmul(dual_coef[:, locs[c] : locs[c + 1]], support_vectors[locs[c] : locs[c + 1]], out=blocks[c])
    # pair (c1, c2), c1 < c2, in libsvm's order: blocks[c1][c2 - 1] + blocks[c2][c1], one slice per c1
    coef = np.empty((n_class * (n_class - 1) // 2, d))
    p = 0
    for c1 in range(n_class - 1):
        k = n_class - 1 - c1
        np.add(blocks[c1, c1:], blocks[c1 + 1:, c1], out=coef[p : p + k])
        p += k
    return coef
