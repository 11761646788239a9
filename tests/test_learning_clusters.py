"""Agg-Var cluster space: exact Welford statistics, the update rule, the threshold boundary."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.clusters import ClusterSpace


def exact_two_pass(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and population variance per column, in exact rational arithmetic."""
    means, variances = [], []
    for col in x.T:
        values = [Fraction(float(v)) for v in col]
        mu = sum(values) / len(values)
        means.append(float(mu))
        variances.append(float(sum((v - mu) ** 2 for v in values) / len(values)))
    return np.array(means), np.array(variances)


def one_cluster(x: np.ndarray) -> ClusterSpace:
    space = ClusterSpace(distance_threshold=1e300)
    space.add(x, np.zeros(x.shape[0], dtype=int))
    assert space.n_clusters == 1
    return space


@pytest.mark.parametrize(
    ("offset", "spread"),
    [(0.0, 1.0), (1e8, 1.0), (1e8, 1e-3), (-1e8, 1e-3), (1e6, 1e-6), (3.0, 1e4)],
)
def test_welford_matches_exact_two_pass_even_badly_conditioned(
    offset: float, spread: float
) -> None:
    rng = np.random.default_rng(1)
    x = offset + spread * rng.normal(size=(400, 3))
    centroids, weights, variances = one_cluster(x).clusters_of(0)
    mean, var = exact_two_pass(x)
    assert weights.tolist() == [400]
    np.testing.assert_allclose(centroids[0], mean, rtol=1e-12)
    np.testing.assert_allclose(variances[0], var, rtol=1e-9)


def test_welford_matches_numpy_two_pass_on_features() -> None:
    rng = np.random.default_rng(2)
    x = np.maximum(rng.normal(0.3, 1.0, size=(300, 64)), 0).astype(np.float32)
    centroids, _, variances = one_cluster(x).clusters_of(0)
    x64 = x.astype(np.float64)
    np.testing.assert_allclose(centroids[0], x64.mean(0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(variances[0], x64.var(0), rtol=1e-9, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    arrays(
        np.float64, st.tuples(st.integers(1, 30), st.integers(1, 4)), elements=st.floats(-1e3, 1e3)
    ),
    st.floats(-1e9, 1e9),
)
def test_welford_property_any_data_any_offset(x: np.ndarray, offset: float) -> None:
    data = x + offset
    centroids, _, variances = one_cluster(data).clusters_of(0)
    mean, var = exact_two_pass(data)
    scale = np.abs(data).max() + 1.0
    np.testing.assert_allclose(centroids[0], mean, rtol=1e-12, atol=1e-15 * scale)
    np.testing.assert_allclose(
        variances[0], var, rtol=1e-9, atol=1e-9 * (var.max() + 1e-300) + 1e-30 * scale**2
    )


def test_centroid_follows_the_incremental_update_rule() -> None:
    space = ClusterSpace(distance_threshold=10.0)
    xs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0], [2.0, 1.0]])
    previous = None
    for n, x in enumerate(xs, start=1):
        space.add(x[None, :], [5])
        centroid = space.clusters_of(5)[0][0]
        if previous is not None:
            # n·x̄ₙ = xₙ + (n−1)·x̄ₙ₋₁
            np.testing.assert_allclose(n * centroid, x + (n - 1) * previous, rtol=1e-15)
        previous = centroid
    np.testing.assert_allclose(previous, xs.mean(0))


def test_cluster_creation_at_the_threshold_boundary() -> None:
    space = ClusterSpace(distance_threshold=2.0)
    space.add([[0.0, 0.0]], ["a"])
    space.add([[2.0, 0.0]], ["a"])  # exactly D away: joins (distance == D joins)
    stats = space.statistics_of("a")
    assert stats.n_clusters == 1 and stats.weights.tolist() == [2]
    np.testing.assert_allclose(stats.centroids[0], [1.0, 0.0])
    space.add([[3.0 + 1e-9, 0.0]], ["a"])  # just over D from the centroid (1, 0): new cluster
    stats = space.statistics_of("a")
    assert stats.n_clusters == 2 and stats.weights.tolist() == [2, 1]
    space.add([[1.0, 2.0]], ["a"])  # exactly D from (1, 0), sqrt(8) from (3, 0): joins the first
    assert space.statistics_of("a").weights.tolist() == [3, 1]


def test_other_classes_clusters_are_never_joined() -> None:
    space = ClusterSpace(distance_threshold=5.0)
    space.add([[0.0], [0.1], [0.2]], [0, 1, 0])
    assert space.statistics_of(0).n_clusters == 1 and space.statistics_of(0).class_weight == 2
    assert space.statistics_of(1).n_clusters == 1 and space.statistics_of(1).class_weight == 1


def test_class_statistics_and_singleton_variance() -> None:
    space = ClusterSpace(distance_threshold=1.5)
    # class 0: one cluster {0, 1} (variance 0.25 per dim) and a singleton at 10
    space.add([[0.0, 0.0], [1.0, 1.0], [10.0, 10.0]], [0, 0, 0])
    stats = space.class_statistics()[0]
    assert stats.class_weight == 3 and stats.n_clusters == 2
    assert stats.mean_cluster_weight == pytest.approx(1.5)
    # mean over clusters of per-cluster mean variance; the singleton contributes 0
    assert stats.mean_cluster_variance == pytest.approx((0.25 + 0.0) / 2)
    np.testing.assert_allclose(stats.variances, [[0.25, 0.25], [0.0, 0.0]])
    with pytest.raises(ValueError):
        stats.centroids[0, 0] = 1.0  # read-only views of the state


def test_class_returning_in_many_increments_keeps_exact_statistics() -> None:
    rng = np.random.default_rng(3)
    space = ClusterSpace(distance_threshold=1e6)
    chunks = [rng.normal(5.0, 2.0, size=(rng.integers(1, 6), 4)) for _ in range(25)]
    for i, chunk in enumerate(chunks):
        space.add(chunk, np.full(chunk.shape[0], 7))
        space.add(rng.normal(size=(2, 4)), [i % 3 + 100] * 2)  # other classes in between
    data = np.concatenate(chunks)
    stats = space.statistics_of(7)
    assert stats.class_weight == data.shape[0] and stats.n_clusters == 1
    np.testing.assert_allclose(stats.centroids[0], data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(stats.variances[0], data.var(0), rtol=1e-9)


def test_memory_bounded_by_clusters_not_examples() -> None:
    rng = np.random.default_rng(4)
    space = ClusterSpace(distance_threshold=100.0)
    space.add(rng.normal(size=(10, 32)), np.zeros(10, int))
    before = space.nbytes
    space.add(rng.normal(size=(5000, 32)), np.zeros(5000, int))  # all join the one cluster
    assert space.n_clusters == 1 and space.nbytes == before
    assert space.nbytes < 10 * 32 * 8 * 4  # a few (capacity) rows, nothing per example


@pytest.mark.parametrize(
    ("X", "y", "message"),
    [
        (np.zeros((0, 3)), [], "empty batch"),
        ([[1.0, np.nan, 0.0]], [0], "NaN or inf"),
        ([[1.0, np.inf, 0.0]], [0], "NaN or inf"),
        ([1.0, 2.0, 3.0], [0], "2-D"),
        ([[1.0, 2.0, 3.0]], [0, 1], "1 samples"),
        ([[1.0, 2.0]], [0], "2 features per sample"),
    ],
)
def test_bad_input_is_a_clear_error(X: object, y: object, message: str) -> None:
    space = ClusterSpace(distance_threshold=1.0)
    space.add([[0.0, 0.0, 0.0]], [0])
    with pytest.raises(FiascoError, match=message):
        space.add(X, y)


@pytest.mark.parametrize("threshold", [0.0, -1.0, float("nan"), float("inf"), "5"])
def test_bad_threshold(threshold: object) -> None:
    with pytest.raises(FiascoError, match="distance_threshold"):
        ClusterSpace(distance_threshold=threshold)  # type: ignore[arg-type]


def test_unknown_label_is_a_clear_error() -> None:
    space = ClusterSpace(distance_threshold=1.0)
    space.add([[0.0]], [1])
    with pytest.raises(FiascoError, match="unknown class label 2"):
        space.statistics_of(2)
    with pytest.raises(FiascoError, match="label"):
        space.add([[0.0]], ["one"])
