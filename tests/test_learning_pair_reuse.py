"""Reuse of unchanged one-vs-one pairs: exact, invalidated by content, not shared.

Issue 23, decision 1: ``LinearSVM.fit(previous=...)`` keeps every pair whose two classes have the
same rows and refits the others; the result must equal a fit from scratch bit for bit (the batch
SVM's records must not change). FIASco keeps the pseudo-exemplars of classes whose clusters did
not change.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.svm import SVC

from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier, LinearSVM
from fiasco_sim.learning.linear_svm import gram_rows

D = 64


def growing_stream(
    seed: int, n_updates: int = 6, n_classes: int = 14
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Batches of a few classes each (some new, some returning), CNN-like non-negative features."""
    rng = np.random.default_rng(seed)
    centres = np.maximum(rng.normal(size=(n_classes, D)), 0.0) * 1.5
    out = []
    for u in range(n_updates):
        classes = rng.choice(n_classes, 3 if u else 4, replace=False)
        y = np.repeat(classes, rng.integers(1, 6, classes.size))
        out.append(
            (np.maximum(centres[y] + rng.normal(size=(y.size, D)), 0.0).astype(np.float32), y)
        )
    return out


def test_gram_rows_equal_the_full_gram_matrix_entry_for_entry() -> None:
    """The Gram blocks computed at different times must be the entries of ``X @ X.T`` itself
    (numpy's syrk) exactly, whatever the number of rows (1-row BLAS edges included)."""
    rng = np.random.default_rng(0)
    for n in (5, 97, 301):
        X = np.maximum(rng.normal(size=(n, 1280)), 0.0)
        full = X @ X.T
        for k in (1, 2, 3, 5, 13, 40):
            rows = np.sort(rng.choice(n, min(k, n), replace=False))
            np.testing.assert_array_equal(gram_rows(X[rows], X), full[rows])


@pytest.mark.parametrize("solver", ["gram", "svc"])
def test_reused_pairs_equal_a_fit_from_scratch(solver: str) -> None:
    """Over several growing updates, the chained fit (reusing pairs) and a fresh fit agree exactly:
    weights, intercepts, decision values and predictions; and they predict like
    SVC(kernel=linear)."""
    X_test = np.maximum(np.random.default_rng(9).normal(size=(300, D)), 0.0) * 1.5
    X, y = np.empty((0, D), np.float32), np.empty(0, np.int64)
    previous = None
    reused = 0
    for Xn, yn in growing_stream(1):
        X, y = np.concatenate([X, Xn]), np.concatenate([y, yn])
        classes = np.unique(y)
        index = np.searchsorted(classes, y)
        chained = LinearSVM(solver=solver).fit(X, index, n_classes=classes.size, previous=previous)
        scratch = LinearSVM(solver=solver).fit(X, index, n_classes=classes.size)
        np.testing.assert_array_equal(chained.coef_, scratch.coef_)
        np.testing.assert_array_equal(chained.intercept_, scratch.intercept_)
        np.testing.assert_array_equal(
            chained.decision_function(X_test), scratch.decision_function(X_test)
        )
        np.testing.assert_array_equal(chained.predict(X_test), scratch.predict(X_test))
        np.testing.assert_array_equal(
            chained.predict(X_test), SVC(kernel="linear").fit(X, index).predict(X_test)
        )
        reused += scratch.n_refit_pairs_ - chained.n_refit_pairs_
        previous = chained
    assert reused > 50  # the stream leaves most pairs unchanged: the cache was exercised


def test_a_changed_class_refits_all_its_pairs_and_only_those() -> None:
    rng = np.random.default_rng(2)
    y = np.repeat(np.arange(6), 5)
    X = rng.normal(size=(y.size, D)) + y[:, None]
    first = LinearSVM().fit(X, y)
    X2 = X.copy()
    X2[y == 3] += 0.01  # class 3's points changed, nothing else
    second = LinearSVM().fit(X2, y, previous=first)
    a, b = np.triu_indices(6, k=1)
    touched = (a == 3) | (b == 3)
    assert second.n_refit_pairs_ == touched.sum() == 5
    assert first._pair_ids is not None and second._pair_ids is not None
    np.testing.assert_array_equal(second._pair_ids[~touched], first._pair_ids[~touched])
    assert not np.isin(second._pair_ids[touched], first._pair_ids).any()
    np.testing.assert_array_equal(second.coef_, LinearSVM().fit(X2, y).coef_)
    # one more class: every old pair is kept, the new class's pairs are fitted
    y3 = np.concatenate([y, [6, 6, 6]])
    X3 = np.concatenate([X2, rng.normal(size=(3, D)) + 6])
    third = LinearSVM().fit(X3, y3, previous=second)
    assert third.n_refit_pairs_ == 6
    # another C is another problem: nothing is reused
    assert LinearSVM(C=0.5).fit(X3, y3, previous=third).n_refit_pairs_ == 21


def test_test_set_signs_are_reused_for_unchanged_pairs_only() -> None:
    rng = np.random.default_rng(3)
    y = np.repeat(np.arange(5), 6)
    X = rng.normal(size=(y.size, D)) + y[:, None] * 0.5
    X_test = rng.normal(size=(200, D)) + rng.integers(0, 5, 200)[:, None] * 0.5
    first = LinearSVM().fit(X, y)
    first.predict(X_test)
    X2 = X.copy()
    X2[y == 1] = rng.normal(size=((y == 1).sum(), D)) + 4.0
    second = LinearSVM().fit(X2, y, previous=first)
    np.testing.assert_array_equal(second.pair_wins(X_test), second.pair_decisions(X_test) > 0)
    np.testing.assert_array_equal(second.predict(X_test), LinearSVM().fit(X2, y).predict(X_test))
    other = X_test[::-1].copy()  # another array: no stale signs
    np.testing.assert_array_equal(second.pair_wins(other), second.pair_decisions(other) > 0)


@pytest.mark.parametrize(
    "make",
    [
        lambda: BatchSVMClassifier(),
        lambda: FIAScoClassifier(distance_threshold=6.0, n_pseudo=6, random_state=4),
    ],
)
def test_the_cache_does_not_leak_across_learners_or_clones(make) -> None:  # type: ignore[no-untyped-def]
    stream_a, stream_b = growing_stream(5), growing_stream(6)
    X_test = np.maximum(np.random.default_rng(8).normal(size=(100, D)), 0.0)
    a = make()
    for X, y in stream_a:
        a.partial_fit(X, y)
    b = clone(a)
    assert not hasattr(b, "svm_")
    for X, y in stream_b:
        b.partial_fit(X, y)
    fresh = make()
    for X, y in stream_b:
        fresh.partial_fit(X, y)
    np.testing.assert_array_equal(b.decision_function(X_test), fresh.decision_function(X_test))
    a.fit(*stream_b[0])  # fit() forgets: no pair of the earlier stream survives
    np.testing.assert_array_equal(
        a.decision_function(X_test), make().fit(*stream_b[0]).decision_function(X_test)
    )


def test_batch_svm_reuses_the_pairs_of_classes_without_new_data() -> None:
    model = BatchSVMClassifier()
    stream = growing_stream(7)
    for X, y in stream:
        model.partial_fit(X, y)
        n = model.classes_.size
        changed = np.isin(model.classes_, np.unique(y))
        a, b = np.triu_indices(n, k=1)
        assert model.svm_.n_refit_pairs_ == np.count_nonzero(changed[a] | changed[b])


def test_fiasco_keeps_the_pseudo_exemplars_of_classes_whose_clusters_did_not_change() -> None:
    model = FIAScoClassifier(distance_threshold=6.0, n_pseudo=5, random_state=1)
    stream = growing_stream(3, n_updates=5)
    kept: dict[object, np.ndarray] = {}
    last_y = np.empty(0, dtype=np.int64)
    for X, y in stream:
        model.partial_fit(X, y)
        space = model.cluster_space_
        for label, (_, rows) in model.pseudo_exemplars_.items():
            if label in kept:
                if label in y:  # touched: its clusters changed, so new draws
                    assert not np.allclose(rows, kept[label])
                else:
                    np.testing.assert_array_equal(rows, kept[label])
            assert rows.shape == (5, D) and label in space
        kept = {label: rows for label, (_, rows) in model.pseudo_exemplars_.items()}
        # The SVM refits the pairs of every class whose rows changed: each class of this batch
        # (new pseudo-exemplars plus its batch), and those of the previous batch whose rows
        # were its batch vectors then (unless its pseudo-exemplars are exactly those vectors).
        n = model.classes_.size
        a, b = np.triu_indices(n, k=1)
        now = np.isin(model.classes_, y)
        before = np.isin(model.classes_, np.concatenate([y, last_y]))
        assert (
            np.count_nonzero(now[a] | now[b])
            <= model.svm_.n_refit_pairs_
            <= np.count_nonzero(before[a] | before[b])
        )
        last_y = y
    assert model.cache_nbytes > 0


def test_fiasco_same_seed_same_model_after_reuse() -> None:
    """Determinism with the per-class streams: same seed, same decision values; and a model whose
    updates reused pairs equals one refitted from scratch at every update."""
    X_test = np.maximum(np.random.default_rng(8).normal(size=(100, D)), 0.0)

    def run(seed: int, scratch: bool) -> np.ndarray:
        model = FIAScoClassifier(
            distance_threshold=30.0, n_pseudo=6, random_state=seed
        )  # clusters with spread
        for X, y in growing_stream(4):
            if scratch and hasattr(model, "svm_"):
                del model.svm_  # no previous fit: every pair from scratch
            model.partial_fit(X, y)
        return model.decision_function(X_test)

    np.testing.assert_array_equal(run(2, False), run(2, False))
    np.testing.assert_array_equal(run(2, False), run(2, True))
    assert not np.array_equal(run(2, False), run(3, False))
