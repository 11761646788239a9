"""FIASco and the baselines: pseudo-exemplars, determinism, accuracy, bad input, sklearn API."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.svm import SVC

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning import (
    BatchSVMClassifier,
    ClusterSpace,
    FIAScoClassifier,
    LinearSVM,
    NearestClassMeanClassifier,
    SyntheticFeatures,
    allocate_pseudo_exemplars,
    draw_pseudo_exemplars,
)

GEN = SyntheticFeatures(n_classes=12, dim=48, fine_scale=1.0, spread=0.8, nuisance_rank=4, seed=5)


def increments(seed: int = 0, n_per_class: int = 8) -> list[tuple[np.ndarray, np.ndarray]]:
    """Three class-incremental batches of 4 classes each."""
    rng = np.random.default_rng(seed)
    out = []
    for group in np.array_split(np.arange(12), 3):
        y = np.repeat(group, n_per_class)
        out.append((GEN.sample(y, rng), y))
    return out


def held_out() -> tuple[np.ndarray, np.ndarray]:
    return GEN.dataset(15, np.random.default_rng(99))


@given(st.lists(st.integers(1, 1000), min_size=1, max_size=30), st.integers(1, 200))
def test_allocation_sums_exactly_and_is_proportional(weights: list[int], n_pseudo: int) -> None:
    w = np.array(weights)
    counts = allocate_pseudo_exemplars(w, n_pseudo)
    assert counts.sum() == n_pseudo and (counts >= 0).all()
    quota = n_pseudo * w / w.sum()
    assert np.all(np.abs(counts - quota) < 1.0)  # largest remainder: within one of the quota


def test_allocation_tie_rule() -> None:
    assert allocate_pseudo_exemplars(np.array([1, 1, 1]), 4).tolist() == [2, 1, 1]
    assert allocate_pseudo_exemplars(np.array([1, 2, 1]), 2).tolist() == [
        1,
        1,
        0,
    ]  # equal fractions: oldest first
    assert allocate_pseudo_exemplars(np.array([3, 1]), 40).tolist() == [30, 10]


def test_pseudo_exemplar_counts_and_statistics() -> None:
    rng = np.random.default_rng(0)
    space = ClusterSpace(distance_threshold=30.0)
    a = rng.normal(5.0, [0.5, 2.0, 1.0], size=(300, 3))  # one wide cluster
    b = np.array([[100.0, 100.0, 100.0]])  # a far singleton of the same class
    space.add(np.concatenate([a, b]), np.zeros(301, int))
    space.add(rng.normal(-5.0, 1.0, size=(50, 3)), np.ones(50, int))
    X, labels, counts = draw_pseudo_exemplars(space, [0, 1], 4000, np.random.default_rng(1))
    assert labels == [0, 1] and counts.tolist() == [4000, 4000] and X.shape == (8000, 3)
    centroids, weights, variances = space.clusters_of(0)
    per_cluster = allocate_pseudo_exemplars(weights, 4000)
    first, singleton = X[: per_cluster[0]], X[per_cluster[0] : 4000]
    assert singleton.shape[0] == per_cluster[1] == 13  # 4000 * 1/301, rounded up by remainder
    np.testing.assert_array_equal(singleton, np.repeat(centroids[1:], per_cluster[1], axis=0))
    assert np.all(np.abs(first.mean(0) - centroids[0]) < 4 * np.sqrt(variances[0] / first.shape[0]))
    np.testing.assert_allclose(first.var(0), variances[0], rtol=0.1)


def test_fiasco_trains_on_pseudo_exemplars_of_old_classes_plus_new_data() -> None:
    batches = increments()
    model = FIAScoClassifier(distance_threshold=8.0, n_pseudo=7, random_state=0)
    model.partial_fit(*batches[0])
    assert model.n_pseudo_exemplars_ == 0  # no old classes yet
    model.partial_fit(*batches[1])
    assert model.n_pseudo_exemplars_ == 4 * 7
    model.partial_fit(*batches[2])
    assert model.n_pseudo_exemplars_ == 8 * 7
    assert model.classes_.tolist() == list(range(12))
    assert model.cluster_space_.class_statistics()[0].class_weight == 8


def test_fiasco_learns_incrementally_about_as_well_as_batch_svm() -> None:
    X_test, y_test = held_out()
    fiasco = FIAScoClassifier(distance_threshold=8.0, n_pseudo=20, random_state=0)
    batch, ncm = BatchSVMClassifier(), NearestClassMeanClassifier()
    for X, y in increments():
        for model in (fiasco, batch, ncm):
            model.partial_fit(X, y)
    acc = {type(m).__name__: m.score(X_test, y_test) for m in (fiasco, batch, ncm)}
    assert acc["BatchSVMClassifier"] > 0.7, acc
    assert acc["FIAScoClassifier"] > acc["BatchSVMClassifier"] - 0.1, acc
    assert 1 / 12 < acc["NearestClassMeanClassifier"] < acc["BatchSVMClassifier"], acc


def test_determinism_same_seed_same_predictions_other_seed_other_pseudo_exemplars() -> None:
    X_test, _ = held_out()

    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        model = FIAScoClassifier(distance_threshold=8.0, n_pseudo=10, random_state=seed)
        for X, y in increments():
            model.partial_fit(X, y)
        return model.predict(X_test), model.decision_function(X_test)

    p1, d1 = run(3)
    p2, d2 = run(3)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(d1, d2)
    _, d3 = run(4)
    assert not np.allclose(d1, d3)


def test_fit_resets_and_equals_one_partial_fit() -> None:
    X, y = increments()[0]
    a = FIAScoClassifier(distance_threshold=8.0, random_state=1)
    a.partial_fit(*increments()[1])
    a.fit(X, y)
    b = FIAScoClassifier(distance_threshold=8.0, random_state=1).partial_fit(X, y)
    assert a.classes_.tolist() == b.classes_.tolist() and a.n_updates_ == 1
    np.testing.assert_array_equal(a.decision_function(X), b.decision_function(X))


def test_class_returning_in_many_increments() -> None:
    rng = np.random.default_rng(7)
    model = FIAScoClassifier(distance_threshold=8.0, n_pseudo=5, random_state=0)
    for i in range(12):
        labels = np.array([i % 3, (i + 1) % 3, 3 + i % 2])
        model.partial_fit(GEN.sample(labels, rng), labels)
    stats = model.cluster_space_.class_statistics()
    assert (
        sorted(stats) == [0, 1, 2, 3, 4]
        and stats[0].class_weight == 8
        and stats[3].class_weight == 6
    )
    X_test, y_test = GEN.dataset(10, np.random.default_rng(8))
    mask = y_test < 5
    assert model.score(X_test[mask], y_test[mask]) > 0.7


def test_string_labels_and_single_class() -> None:
    X, _ = increments()[0]
    model = FIAScoClassifier(distance_threshold=8.0).partial_fit(X[:3], ["apple"] * 3)
    assert model.predict(X[:2]).tolist() == ["apple", "apple"]
    model.partial_fit(X[8:12], ["pear"] * 4)
    assert set(model.predict(X[:12])) <= {"apple", "pear"}
    with pytest.raises(FiascoError, match="integer labels but earlier"):
        model.partial_fit(X[:2], [1, 2])


def test_gram_solver_equals_exact_linear_svc() -> None:
    X, y = GEN.dataset(10, np.random.default_rng(11))
    X_test, _ = held_out()
    reference = SVC(kernel="linear").fit(X, y)
    for solver in ("auto", "gram", "svc"):
        model = LinearSVM(solver=solver).fit(X, y)
        np.testing.assert_array_equal(model.predict(X_test), reference.predict(X_test))
        np.testing.assert_allclose(
            model.decision_function(X_test), reference.decision_function(X_test), atol=1e-8
        )


@pytest.mark.parametrize("n_classes", [2, 3, 10])
def test_linear_svm_predicts_like_linear_svc(n_classes: int) -> None:
    # Overlapping classes, so that the intercept decides many predictions (the two-class
    # sign error of weight vs intercept agreed with SVC on ~70 % of them).
    rng = np.random.default_rng(n_classes)
    centres = rng.normal(size=(n_classes, 6))
    y = np.repeat(np.arange(n_classes), 40)
    X = centres[y] + 1.2 * rng.normal(size=(y.size, 6)) + 3.0
    X_test = centres[rng.integers(0, n_classes, 400)] + 1.2 * rng.normal(size=(400, 6)) + 3.0
    svc = SVC(kernel="linear").fit(X, y)
    reference = svc.predict(X_test)
    assert len(np.unique(reference)) == n_classes
    for solver in ("auto", "gram", "svc"):
        model = LinearSVM(solver=solver).fit(X, y)
        np.testing.assert_array_equal(model.predict(X_test), reference, err_msg=solver)
        if n_classes == 2:  # SVC: one column, positive for class 1; ours: positive for class 0
            np.testing.assert_allclose(
                model.pair_decisions(X_test)[:, 0], -svc.decision_function(X_test), atol=1e-6
            )
        else:
            np.testing.assert_allclose(
                model.decision_function(X_test), svc.decision_function(X_test), atol=1e-6
            )


@pytest.mark.parametrize("solver", ["gram", "svc", "liblinear"])
def test_one_shot_data_fits_without_scikit_learns_regression_warning(solver: str) -> None:
    # 1-2 examples per class (the paper preset's initial set): scikit-learn's "more unique
    # classes than half of > 20 samples" guess would print a warning at every update
    y = np.concatenate([np.arange(30), np.arange(5)])
    X = np.eye(30)[y] + 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = LinearSVM(solver=solver).fit(X, y)
    np.testing.assert_array_equal(model.predict(X), y)


def test_sklearn_compatibility() -> None:
    model = FIAScoClassifier(distance_threshold=3.0, n_pseudo=5, C=0.5, random_state=2)
    params = model.get_params()
    assert params == {
        "distance_threshold": 3.0,
        "n_pseudo": 5,
        "C": 0.5,
        "solver": "auto",
        "random_state": 2,
        "pseudo_exemplars": "weighted",
        "variance_update": "welford",
    }
    copy = clone(model)
    assert copy.get_params() == params and not hasattr(copy, "classes_")
    copy.set_params(n_pseudo=9)
    assert copy.n_pseudo == 9
    for cls in (BatchSVMClassifier, NearestClassMeanClassifier):
        assert clone(cls()).get_params() == cls().get_params()


def test_memory_fiasco_holds_no_training_data() -> None:
    fiasco = FIAScoClassifier(distance_threshold=1e6, n_pseudo=5)
    batch = BatchSVMClassifier()
    rng = np.random.default_rng(0)
    sizes = []
    for _ in range(4):
        y = np.repeat(np.arange(3), 50)
        X = GEN.sample(y, rng)
        fiasco.partial_fit(X, y)
        batch.partial_fit(X, y)
        sizes.append((fiasco.nbytes, batch.nbytes))
    assert sizes[0][0] == sizes[-1][0]  # fiasco: three clusters, whatever the data
    assert sizes[-1][1] > 3 * sizes[0][1]  # batch: grows with every example


BAD_INPUTS = [
    ("wrong dim", lambda m, X, y: m.partial_fit(X[:, :5], y), "5 features per sample"),
    ("predict wrong dim", lambda m, X, y: m.predict(X[:, :5]), "5 features per sample"),
    (
        "nan",
        lambda m, X, y: m.partial_fit(np.where(np.eye(*X.shape) > 0, np.nan, X), y),
        "NaN or inf",
    ),
    ("inf predict", lambda m, X, y: m.predict(np.full_like(X, np.inf)), "NaN or inf"),
    ("empty", lambda m, X, y: m.partial_fit(X[:0], y[:0]), "empty batch"),
    ("y length", lambda m, X, y: m.partial_fit(X, y[:-1]), "labels but X has"),
    ("unknown label", lambda m, X, y: m.class_index(99), "unknown class label 99"),
    (
        "unknown cluster label",
        lambda m, X, y: m.cluster_space_.clusters_of(99),
        "unknown class label 99",
    ),
    ("classes arg", lambda m, X, y: m.partial_fit(X, y, classes=[0]), "not in the given classes"),
]


@pytest.mark.parametrize(("case", "call", "message"), BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_a_clear_error(case: str, call, message: str) -> None:  # type: ignore[no-untyped-def]
    X, y = increments()[0]
    model = FIAScoClassifier(distance_threshold=8.0).partial_fit(X, y)
    with pytest.raises(FiascoError, match=message):
        call(model, X, y)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (
            {"distance_threshold": 0.0},
            "distance_threshold: must be > 0 \\(the distance threshold D\\)",
        ),
        ({"distance_threshold": -2.0}, "distance_threshold: must be > 0"),
        ({"n_pseudo": 0}, "n_pseudo: must be an integer >= 1 \\(N_P\\)"),
        ({"pseudo_exemplars": "all"}, "pseudo_exemplars: unknown pseudo_exemplars rule 'all'"),
        ({"n_pseudo": 2.5}, "n_pseudo"),
        ({"solver": "magic"}, "unknown SVM solver 'magic'"),
        ({"random_state": -1}, "random_state"),
    ],
)
def test_bad_parameters(params: dict, message: str) -> None:
    X, y = increments()[0]
    with pytest.raises(FiascoError, match=message):
        FIAScoClassifier(**params).partial_fit(X, y)


@pytest.mark.parametrize("cls", [FIAScoClassifier, BatchSVMClassifier, NearestClassMeanClassifier])
def test_predict_before_fit(cls: type) -> None:
    with pytest.raises(FiascoError, match="not fitted yet") as info:
        cls().predict(np.zeros((1, 4)))
    assert isinstance(info.value, NotFittedError)


def test_pseudo_exemplar_stream_per_seed_and_update() -> None:
    """Each update draws from its own stream of the seed: same seed same draws, other seed
    others."""
    from fiasco_sim.seeding import derive_rng

    space = ClusterSpace(distance_threshold=100.0)
    rng = np.random.default_rng(0)
    space.add(rng.normal(size=(20, 4)), np.repeat([0, 1], 10))

    def draws(seed: int, update: int) -> np.ndarray:
        return draw_pseudo_exemplars(
            space, [0, 1], 6, derive_rng(seed, "fiasco", "pseudo_exemplars", update)
        )[0]

    np.testing.assert_array_equal(draws(1, 2), draws(1, 2))
    assert not np.allclose(draws(1, 2), draws(2, 2))
    assert not np.allclose(draws(1, 2), draws(1, 3))


@pytest.mark.parametrize("n_class", [2, 3, 9])
def test_pairs_fitted_one_by_one_equal_libsvms_multi_class_solution(n_class: int) -> None:
    """Each pair is its own two-class libsvm problem: the same solution as the pair's sub-problem
    of libsvm's one multi-class training (scikit-learn's SVC): intercepts bit for bit, weights
    to rounding (SVC sums the weight of a pair over the union of its classes' support vectors)."""
    rng = np.random.default_rng(5)
    y = np.repeat(np.arange(n_class), rng.integers(2, 9, n_class))
    X = rng.normal(size=(y.size, 7)) + y[:, None] * 0.7
    sign = -1.0 if n_class == 2 else 1.0  # SVC flips a two-class model's signs
    for solver, svc in (
        ("gram", SVC(kernel="precomputed").fit(X @ X.T, y)),
        ("svc", SVC(kernel="linear").fit(X, y)),
    ):
        model = LinearSVM(solver=solver).fit(X, y)
        np.testing.assert_array_equal(model.intercept_, sign * svc.intercept_)
        # the multi-class weights, pair by pair from the dual (as SVC.coef_ does)
        loc = np.concatenate([[0], np.cumsum(svc.n_support_)])
        sv = X[svc.support_]
        part = [
            svc.dual_coef_[:, loc[c] : loc[c + 1]] @ sv[loc[c] : loc[c + 1]] for c in range(n_class)
        ]
        want = [part[a][b - 1] + part[b][a] for a in range(n_class) for b in range(a + 1, n_class)]
        np.testing.assert_allclose(model.coef_, sign * np.array(want), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("d", [7, 513, 1280])
def test_float32_pair_signs_equal_the_float64_signs(d: int) -> None:
    """``positive_products`` decides every sign as float64 does, also for decisions placed at
    float32's rounding of zero, where the plain float32 product gets signs wrong."""
    from fiasco_sim.learning.linear_svm import positive_products

    rng = np.random.default_rng(d)
    n, m = 400, 300
    X = np.abs(rng.normal(size=(n, d))) * 20.0
    W = rng.normal(size=(m, d))
    exact = X @ W.T
    # each pair's intercept puts one row's decision within a few float32 roundings of zero
    row = rng.integers(0, n, m)
    ulp = np.abs(exact[row, np.arange(m)]) * 2.0**-24 + 1e-30
    b = -exact[row, np.arange(m)] + rng.uniform(-4.0, 4.0, m) * ulp * np.sqrt(d)
    want = exact + b > 0
    plain = (X.astype(np.float32) @ W.astype(np.float32).T).astype(np.float64) + b > 0
    assert np.any(plain != want)  # the case is hard: float32 alone is wrong somewhere
    np.testing.assert_array_equal(positive_products(X, W, b), want)
    model = LinearSVM()
    model.coef_, model.intercept_, model._coef32 = W, b, None
    np.testing.assert_array_equal(model.pair_wins(X), want)


def test_predict_from_float32_signs_equals_the_float64_votes() -> None:
    """``LinearSVM.predict`` (float32 signs, checked) equals the vote of float64 decisions."""
    from fiasco_sim.learning.linear_svm import _pair_votes

    X, y = GEN.dataset(10, np.random.default_rng(3))
    Xt, _ = held_out()
    model = LinearSVM().fit(X, y)
    want = np.argmax(_pair_votes(model.pair_decisions(Xt), model.n_classes_)[0], axis=1)
    np.testing.assert_array_equal(model.predict(Xt), want)
