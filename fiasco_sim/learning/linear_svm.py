"""Linear multi-class SVM solvers behind one interface, chosen by measurement (docs/learning.md).

``gram`` (the default) solves exactly the problem of ``SVC(kernel="linear")`` — libsvm's
one-vs-one C-SVM — but hands libsvm the precomputed Gram matrix X·Xᵀ (one BLAS call) instead
of letting it evaluate 1280-d dot products one at a time, then recovers the primal weight
vector of every class pair from the dual coefficients. Predictions equal ``SVC(kernel="linear")``
to rounding, at ~5× less fit time; prediction is one matrix product with the pair weights and
needs no training data. ``svc`` (scikit-learn's SVC with the linear kernel) and ``liblinear``
(``LinearSVC``, one-vs-rest) are kept for comparison; ``auto`` picks ``gram`` up to
``GRAM_LIMIT`` examples and ``svc`` beyond (same solution, no n×n matrix).

The one-vs-one solvers fit every class pair as its own two-class libsvm problem, which is
exactly the sub-problem libsvm's multi-class training solves for that pair (same points in the
same order, same kernel values, C, tolerance): a pair's solution depends on its two classes'
points only. So a refit can **reuse the pairs whose points did not change**:
``fit(X, y, previous=model)`` takes over from ``model`` every pair whose two classes have the
same *class key* (a SHA-256 digest of the class's rows, in order) and fits only the others;
with the ``gram`` solver it also reuses each unchanged class's own Gram block and computes only
the rows of the changed classes. Test-set signs are reused the same way: every fitted pair has
a serial number, and :meth:`LinearSVM.pair_wins` on the array it saw last (same digest)
recomputes only the columns of pairs fitted since.
"""

from __future__ import annotations

import hashlib
import itertools
import warnings
from collections.abc import Callable

import numpy as np
from sklearn.svm import (
    LinearSVC,
    _libsvm,  # the two-class libsvm call SVC.fit makes, without its per-call checks
)
from threadpoolctl import threadpool_limits

from fiasco_sim.errors import FiascoError

SOLVERS = ("auto", "gram", "svc", "liblinear")

# ``auto`` uses ``gram`` up to this many training examples (the float64 Gram matrix of 10,000
# is 800 MB; peak RSS ~1.2 GB) and ``svc`` (libsvm evaluating the linear kernel itself, exact too)
# beyond.
GRAM_LIMIT = 10000

# libsvm's kernel cache for a pair's problem (scikit-learn's SVC default; it changes no result)
_CACHE_MB = 200.0

_serials = (
    itertools.count()
)  # a unique number for every fitted pair (what test-set signs are cached by)


def array_digest(a: np.ndarray) -> bytes:
    """SHA-256 of an array's dtype, shape and bytes: the content key of the pair and test-set
    caches."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.reshape(-1).view(np.uint8).data)
    return h.digest()


def gram_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B.T`` (float64) with every entry as the full Gram matrix ``X @ X.T`` gives it.

    numpy computes ``X @ X.T`` with BLAS ``syrk``, whose entry (i, j) depends on rows i and j
    only; a ``gemm`` of a few rows against all agrees with it except in a single left-over row
    of a 4-row block (OpenBLAS's one-row edge kernel sums in another order). Padding ``A`` to a
    multiple of 4 rows keeps every row in the 4-row kernel (tested against ``syrk``), so blocks
    computed at different times and places fit together exactly.
    """
    pad = (-A.shape[0]) % 4
    if pad:
        A = np.concatenate([A, np.zeros((pad, A.shape[1]))])
    out = A @ B.T
    return out[: out.shape[0] - pad] if pad else out


class LinearSVM:
    """A fitted-or-not linear multi-class SVM: ``fit(X, y)``, ``decision_function``, ``predict``.

    ``y`` must hold integer class indices 0..n_classes-1 (the estimators map labels to indices).
    With one class only, the model predicts that class (an SVM needs two).
    """

    def __init__(
        self, C: float = 1.0, solver: str = "auto", tol: float = 1e-3, max_iter: int = -1
    ) -> None:
        if solver not in SOLVERS:
            raise FiascoError(f"unknown SVM solver {solver!r}; choose one of {', '.join(SOLVERS)}")
        self.C = C
        self.solver = solver
        self.tol = tol
        self.max_iter = max_iter
        self.n_classes_ = 0
        # the caches (module docstring); fit resets them, and weights may be set by hand
        self._coef32: np.ndarray | None = None  # float32 copy of coef_ for pair_wins, on first use
        self._pair_ids: np.ndarray | None = None  # every pair's fit serial (None: no pair cache)
        self._wins: tuple[bytes, np.ndarray, np.ndarray] | None = None  # pair_wins' last signs
        self._config: tuple[str, float, float, int, int] | None = None  # what pair reuse matches
        # each class's own Gram block (``gram`` solver) by its key
        self._gram_diag: dict[bytes, np.ndarray] = {}

    # The pair weights (n_pairs, d) and intercepts (n_pairs,) of one-vs-one, in libsvm's order
    # (0,1), (0,2), ..., (1,2), ...; or (n_classes, d) one-vs-rest weights for liblinear.
    coef_: np.ndarray
    intercept_: np.ndarray
    # the caches (see the module docstring): each pair's place in coef_ by its two class keys
    _pair_index: dict[tuple[bytes, bytes], int]

    def fit(
        self,
        X: np.ndarray,
        y: np.ndarray,
        n_classes: int | None = None,
        previous: LinearSVM | None = None,
    ) -> LinearSVM:
        """Fit on ``(X, y)``; with ``previous`` (an earlier fit of the same C, solver and
        tolerance) take over its pairs whose two classes' rows are unchanged (same solution)."""
        y = np.asarray(y, dtype=np.int64)
        self._coef32 = None  # float32 copy of coef_ for pair_wins, made on first use
        self._pair_ids = None  # serial number of every pair's fit (None: no pair cache)
        self._wins = None  # (digest, signs, pair ids) of pair_wins
        self.n_classes_ = int(n_classes if n_classes is not None else y.max() + 1)
        present = np.unique(y)
        if present.size < 2:
            self._single: int | None = int(present[0])
            self.coef_ = np.zeros((0, X.shape[1]))
            self.intercept_ = np.zeros(0)
            return self
        self._single = None
        if present.size != self.n_classes_:
            raise FiascoError(
                f"SVM training data covers {present.size} of {self.n_classes_} classes"
            )
        solver = self.solver
        if solver == "auto":
            solver = "gram" if X.shape[0] <= GRAM_LIMIT else "svc"
        self.fitted_solver_ = solver
        with warnings.catch_warnings():
            # y holds class indices by construction; few-shot data (more classes than half the
            # examples) makes scikit-learn guess "regression" and warn on every update.
            warnings.filterwarnings(
                "ignore", message="The number of unique classes is greater than 50%"
            )
            if solver == "liblinear":
                return self._fit_liblinear(X, y)
            return self._fit_pairs(X, y, solver, previous)

    def _fit_liblinear(self, X: np.ndarray, y: np.ndarray) -> LinearSVM:
        model = LinearSVC(
            C=self.C, tol=self.tol * 1e-1, max_iter=max(self.max_iter, 1000), dual="auto"
        )
        model.fit(X, y)
        self.coef_ = model.coef_.astype(np.float64)
        self.intercept_ = model.intercept_.astype(np.float64)
        if self.n_classes_ == 2:
            self.coef_ = np.vstack([-self.coef_, self.coef_])
            self.intercept_ = np.concatenate([-self.intercept_, self.intercept_])
        return self

    def _fit_pairs(
        self, X: np.ndarray, y: np.ndarray, solver: str, previous: LinearSVM | None
    ) -> LinearSVM:
        """Every class pair as its own two-class libsvm problem, reusing ``previous``'s unchanged
        pairs."""
        n, d = self.n_classes_, X.shape[1]
        order = np.argsort(y, kind="stable")  # each class's rows, in their order in X
        Xs = np.ascontiguousarray(np.asarray(X, dtype=np.float64)[order])
        bounds = np.searchsorted(y[order], np.arange(n + 1))
        rows = [slice(int(bounds[c]), int(bounds[c + 1])) for c in range(n)]
        keys = [array_digest(Xs[r]) for r in rows]
        self._config = (solver, float(self.C), float(self.tol), int(self.max_iter), d)
        old = previous if previous is not None and previous._config == self._config else None
        old_pairs: dict[tuple[bytes, bytes], int] = old._pair_index if old is not None else {}
        old_diag: dict[bytes, np.ndarray] = old._gram_diag if old is not None else {}
        first, second = np.triu_indices(n, k=1)
        todo = [p for p in range(first.size) if (keys[first[p]], keys[second[p]]) not in old_pairs]

        gram = solver == "gram"
        fresh: list[int] = []  # classes whose Gram rows (against all rows) are computed now
        if gram:
            fresh = [c for c in range(n) if keys[c] not in old_diag]
            covered = set(fresh)
            for p in todo:
                if first[p] not in covered and second[p] not in covered:
                    covered.add(int(first[p]))
                    fresh.append(int(first[p]))
            fresh.sort()
        at: dict[int, slice] = {}
        k = 0
        for c in fresh:
            at[c] = slice(k, k + rows[c].stop - rows[c].start)
            k = at[c].stop
        if (
            len(fresh) == n
        ):  # every class: the full Gram matrix (syrk, half the products of gram_rows)
            R = Xs @ Xs.T
        else:
            R = (
                gram_rows(np.concatenate([Xs[rows[c]] for c in fresh]), Xs)
                if fresh
                else np.empty((0, Xs.shape[0]))
            )

        def block(
            a: int, b: int
        ) -> np.ndarray:  # Gram entries of class a's rows (rows) x class b's (columns)
            if a == b and a not in at:
                return old_diag[keys[a]]
            return R[at[a], rows[b]] if a in at else R[at[b], rows[a]].T

        self._gram_diag = {keys[c]: block(c, c) for c in range(n)} if gram else {}
        index = {
            (keys[a], keys[b]): p
            for p, (a, b) in enumerate(zip(first.tolist(), second.tolist(), strict=True))
        }
        coef = np.empty((first.size, d))
        intercept = np.empty(first.size)
        ids = np.empty(first.size, dtype=np.int64)
        kept = [(p, old_pairs[key]) for key, p in index.items() if key in old_pairs]
        if kept:
            assert old is not None and old._pair_ids is not None
            new_at, old_at = np.array(kept).T
            coef[new_at], intercept[new_at], ids[new_at] = (
                old.coef_[old_at],
                old.intercept_[old_at],
                old._pair_ids[old_at],
            )
        # each class's dual coefficients (over all its rows, 0 off the support vectors) per refitted
        # pair
        duals: dict[int, list[tuple[int, np.ndarray]]] = {}
        _libsvm.set_verbosity_wrap(
            0
        )  # libsvm's global print switch (SVC.fit sets it at every call too)
        if gram and len(fresh) == n and len(todo) == first.size:
            # Nothing to reuse: one multi-class libsvm call solves the same pair problems (the same
            # code, svm_train_one on each pair's points, reading the same kernel entries) without
            # a call's overhead per pair; its duals are split per pair below like the others.
            self._fit_all_pairs(
                R, y[order].astype(np.float64), bounds, first, second, duals, intercept
            )
            for p in todo:
                ids[p] = next(_serials)
        for p in [] if duals else todo:
            a, b = int(first[p]), int(second[p])
            alpha_a, alpha_b, intercept[p] = self._fit_pair(
                Xs[rows[a]], Xs[rows[b]], block, a, b, gram
            )
            duals.setdefault(a, []).append((p, alpha_a))
            duals.setdefault(b, []).append((p, alpha_b))
            ids[p] = next(_serials)
        # A pair's weights = its first class's part + its second class's part, each a row of
        # (the class's dual coefficients in its pairs) @ (the class's rows), as libsvm's multi-class
        # weights are recovered. Rows padded to a multiple of 4, so that every row is summed by
        # the same BLAS kernel, whatever the number of pairs refitted (see gram_rows).
        parts: dict[tuple[int, int], np.ndarray] = {}
        with threadpool_limits(
            1, user_api="blas"
        ):  # small products: threads only add hand-off latency
            for c, entries in duals.items():
                A = np.zeros((len(entries) + (-len(entries)) % 4, rows[c].stop - rows[c].start))
                for j, (_, alpha) in enumerate(entries):
                    A[j] = alpha
                W = A @ Xs[rows[c]]
                for j, (p, _) in enumerate(entries):
                    parts[(p, c)] = W[j]
        for p in todo:
            np.add(parts[(p, int(first[p]))], parts[(p, int(second[p]))], out=coef[p])
        self.coef_, self.intercept_, self._pair_ids, self._pair_index = coef, intercept, ids, index
        self.n_refit_pairs_ = len(todo)  # pairs fitted by this call (the others were reused)
        if old is not None and old._wins is not None:
            self._wins = (
                old._wins
            )  # its signs of reused pairs stay valid (pair_wins checks the ids)
        return self

    def _fit_all_pairs(
        self,
        K: np.ndarray,
        y: np.ndarray,
        bounds: np.ndarray,
        first: np.ndarray,
        second: np.ndarray,
        duals: dict[int, list[tuple[int, np.ndarray]]],
        intercept: np.ndarray,
    ) -> None:
        """Every pair at once (libsvm's multi-class training on the class-sorted Gram matrix ``K``),
        filling ``duals`` and ``intercept`` as :meth:`_fit_pair` does pair by pair."""
        support, _, n_sv, dual, icpt, *_ = _libsvm.fit(
            K,
            y,
            svm_type=0,
            kernel="precomputed",
            C=float(self.C),
            tol=float(self.tol),
            cache_size=_CACHE_MB,
            max_iter=int(self.max_iter),
        )
        loc = np.concatenate([[0], np.cumsum(n_sv)])
        for p, (a, b) in enumerate(zip(first.tolist(), second.tolist(), strict=True)):
            for c, row in (
                (a, b - 1),
                (b, a),
            ):  # class c's coefficients in pair (a, b): row of dual
                alpha = np.zeros(int(bounds[c + 1] - bounds[c]))
                alpha[support[loc[c] : loc[c + 1]] - bounds[c]] = dual[row, loc[c] : loc[c + 1]]
                duals.setdefault(c, []).append((p, alpha))
            intercept[p] = icpt[p]

    def _fit_pair(
        self,
        Xa: np.ndarray,
        Xb: np.ndarray,
        block: Callable[[int, int], np.ndarray],
        a: int,
        b: int,
        gram: bool,
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Pair (a, b) as a two-class libsvm problem: the dual coefficients over a's rows and over
        b's rows (0 off the support vectors) and the intercept, positive favouring a — libsvm's
        own convention, as in its multi-class model (scikit-learn flips a two-class SVC's signs)."""
        na, nb = Xa.shape[0], Xb.shape[0]
        y = np.zeros(na + nb)
        y[na:] = 1.0
        if gram:
            data = np.empty((na + nb, na + nb))
            gab = block(a, b)
            data[:na, :na], data[:na, na:] = block(a, a), gab
            data[na:, :na], data[na:, na:] = gab.T, block(b, b)
            kernel = "precomputed"
        else:
            data, kernel = np.concatenate([Xa, Xb]), "linear"
        support, _, _, dual, rho, *_ = _libsvm.fit(
            data,
            y,
            svm_type=0,
            kernel=kernel,
            C=float(self.C),
            tol=float(self.tol),
            cache_size=_CACHE_MB,
            max_iter=int(self.max_iter),
        )
        alpha = np.zeros(na + nb)
        alpha[support] = dual[0]
        return alpha[:na], alpha[na:], float(rho[0])

    @property
    def ovo(self) -> bool:
        return self.solver != "liblinear"  # auto, gram and svc all solve libsvm's OvO problem

    def pair_decisions(self, X: np.ndarray) -> np.ndarray:
        """One-vs-one decision values (n, n_pairs); positive favours the first class of a pair."""
        return X @ self.coef_.T + self.intercept_

    def pair_wins(self, X: np.ndarray) -> np.ndarray:
        """``pair_decisions(X) > 0`` (n, n_pairs) at float32 cost: see :func:`positive_products`.

        The signs on the last array seen (same digest) are kept: for the same ``X`` again —
        the fixed test set, after a refit with ``previous`` — only the columns of pairs fitted
        since are computed."""
        ids = self._pair_ids
        if ids is None:  # no pair cache (liblinear, or weights set by hand)
            if self._coef32 is None:
                self._coef32 = self.coef_.astype(np.float32)
                self._coef_norm = np.linalg.norm(self.coef_, axis=1)
            return positive_products(X, self.coef_, self.intercept_, self._coef32, self._coef_norm)
        digest = array_digest(X)
        wins = np.empty((X.shape[0], ids.size), dtype=bool)
        todo = np.ones(ids.size, dtype=bool)
        if self._wins is not None and self._wins[0] == digest:
            _, old_wins, old_ids = self._wins
            sorter = np.argsort(old_ids)
            pos = np.minimum(np.searchsorted(old_ids, ids, sorter=sorter), old_ids.size - 1)
            src = sorter[pos]
            hit = old_ids[src] == ids
            wins[:, hit] = old_wins[:, src[hit]]
            todo = ~hit
        if todo.any():
            W = self.coef_[todo]
            wins[:, todo] = positive_products(X, W, self.intercept_[todo])
        self._wins = (digest, wins, ids)
        return wins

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

    @property
    def cache_nbytes(self) -> int:
        """Bytes kept only for reuse: the classes' Gram blocks and the last test-set signs."""
        diag = sum(g.nbytes for g in self._gram_diag.values())
        wins = self._wins
        return int(diag + (wins[1].nbytes if wins is not None else 0))


def _signed_pairs(
    n_classes: int, dtype: type[np.floating] = np.float64
) -> tuple[np.ndarray, np.ndarray]:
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


def positive_products(
    X: np.ndarray,
    W: np.ndarray,
    b: np.ndarray,
    W32: np.ndarray | None = None,
    W_norm: np.ndarray | None = None,
) -> np.ndarray:
    """The signs of ``X @ W.T + b > 0`` as float64 gives them, at about the cost of a float32
    product.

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
    margin = np.multiply.outer(
        (gamma * np.linalg.norm(X64, axis=1)).astype(np.float32), W_norm.astype(np.float32)
    )
    margin += (4.0 * u * np.abs(b)).astype(np.float32)
    wins = approx > 0
    np.abs(approx, out=approx)
    rows, cols = np.nonzero(~(approx > margin))  # NaN (float32 overflow) is rechecked too
    for k in range(0, rows.size, _RECHECK_CHUNK):
        r, c = rows[k : k + _RECHECK_CHUNK], cols[k : k + _RECHECK_CHUNK]
        wins[r, c] = np.einsum("ij,ij->i", X64[r], W[c]) + b[c] > 0
    return wins
