"""ACS strategies: the paper's ordering example, unseen classes first, seeded tie-breaking."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning import (
    STRATEGIES,
    BatchSVMClassifier,
    ClassStatistics,
    FIAScoClassifier,
    NearestClassMeanClassifier,
    SyntheticFeatures,
    make_strategy,
)

PAPER = {
    "A": ClassStatistics.from_numbers(
        class_weight=4, mean_cluster_weight=4.0, mean_cluster_variance=0.5
    ),
    "B": ClassStatistics.from_numbers(
        class_weight=7, mean_cluster_weight=3.5, mean_cluster_variance=1.3
    ),
}
STATISTIC_STRATEGIES = (
    "low_class_weight",
    "low_cluster_weight",
    "low_cluster_variance",
    "high_cluster_variance",
)


@pytest.mark.parametrize(
    ("name", "first"),
    [
        ("low_class_weight", "A"),
        ("low_cluster_variance", "A"),
        ("low_cluster_weight", "B"),
        ("high_cluster_variance", "B"),
    ],
)
def test_paper_ordering_example(name: str, first: str) -> None:
    for seed in range(5):
        order = make_strategy(name, seed).rank_statistics(PAPER, ["A", "B"])
        assert order.tolist() == [first, "AB".replace(first, "")]


def test_paper_example_from_a_real_cluster_space() -> None:
    """Build A (one cluster of 4, variance 0.5) and B (two clusters of 3 and 4, mean
    variance 1.3)."""
    model = FIAScoClassifier(distance_threshold=10.0, n_pseudo=4)
    s = np.sqrt(0.5)  # ±s around a centre: population variance 0.5 in every dimension
    a = np.array([[s, s], [-s, -s], [s, -s], [-s, s]])
    b1 = 100 + np.sqrt(1.0) * np.array([[1.0, 1.0], [-1.0, -1.0], [0.0, 0.0]]) * np.sqrt(
        1.5
    )  # var 1.0
    b2 = -100 + np.sqrt(1.6) * np.array(
        [[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]]
    )  # var 1.6
    model.partial_fit(np.concatenate([a, b1, b2]), ["A"] * 4 + ["B"] * 7)
    stats = model.cluster_space_.class_statistics()
    assert (stats["A"].class_weight, stats["A"].mean_cluster_weight) == (4, 4.0)
    assert stats["A"].mean_cluster_variance == pytest.approx(0.5)
    assert (stats["B"].class_weight, stats["B"].n_clusters, stats["B"].mean_cluster_weight) == (
        7,
        2,
        3.5,
    )
    assert stats["B"].mean_cluster_variance == pytest.approx(1.3)
    for name, first in [
        ("low_class_weight", "A"),
        ("low_cluster_variance", "A"),
        ("low_cluster_weight", "B"),
        ("high_cluster_variance", "B"),
    ]:
        assert make_strategy(name, 0).rank(model, ["A", "B"])[0] == first


@pytest.mark.parametrize("name", STATISTIC_STRATEGIES)
def test_unseen_classes_are_wanted_first(name: str) -> None:
    for seed in range(5):
        order = make_strategy(name, seed).rank_statistics(PAPER, ["A", "Z", "B", "Y"]).tolist()
        assert set(order[:2]) == {"Y", "Z"} and set(order[2:]) == {"A", "B"}


@pytest.mark.parametrize("name", STRATEGIES)
def test_unseen_first_and_all_classes_ranked_from_learners(name: str) -> None:
    gen = SyntheticFeatures(n_classes=8, dim=16, fine_scale=1.0, seed=1)
    rng = np.random.default_rng(0)
    learner = (
        BatchSVMClassifier()
        if name == "redistrict"
        else FIAScoClassifier(distance_threshold=3.0, n_pseudo=3)
    )
    for group in ([0, 1, 2], [2, 3, 4]):
        y = np.repeat(group, 6)
        learner.partial_fit(gen.sample(y, rng), y)
    scene = np.arange(8)
    order = make_strategy(name, 1).rank(learner, scene)
    assert sorted(order.tolist()) == scene.tolist()
    if name != "uniform":
        assert set(order[:3].tolist()) == {5, 6, 7}


def test_ties_broken_by_the_seeded_generator_not_by_index() -> None:
    tied = {c: ClassStatistics.from_numbers(5, 5.0, 1.0) for c in range(20)}
    classes = np.arange(20)
    for name in STATISTIC_STRATEGIES:
        orders = [
            tuple(make_strategy(name, seed).rank_statistics(tied, classes)) for seed in range(6)
        ]
        assert len(set(orders)) == 6  # different seeds, different orders
        assert all(o != tuple(classes) and o != tuple(classes[::-1]) for o in orders)
        again = tuple(make_strategy(name, 3).rank_statistics(tied, classes))
        assert again == orders[3]  # same seed, same order


def test_partial_ties_only_shuffle_within_the_tie() -> None:
    table = {0: 3.0, 1: 1.0, 2: 1.0, 3: 1.0, 4: 0.5}
    seen_orders = set()
    for seed in range(20):
        order = (
            make_strategy("low_class_weight", seed).rank_statistics(table, [0, 1, 2, 3, 4]).tolist()
        )
        assert order[0] == 4 and order[-1] == 0 and set(order[1:4]) == {1, 2, 3}
        seen_orders.add(tuple(order))
    assert len(seen_orders) > 1


def test_uniform_fresh_order_every_call_and_reproducible() -> None:
    classes = np.arange(30)
    strategy = make_strategy("uniform", 5)
    first = [strategy.rank(None, classes).tolist() for _ in range(3)]
    assert first[0] != first[1] != first[2]
    again = make_strategy("uniform", 5)
    assert [again.rank(None, classes).tolist() for _ in range(3)] == first
    assert make_strategy("uniform", 6).rank(None, classes).tolist() != first[0]


def test_uniform_has_its_own_stream() -> None:
    """Drawing from the environment's generator does not change the uniform strategy's orders."""
    env = np.random.default_rng(5)
    a = make_strategy("uniform", 5)
    b = make_strategy("uniform", 5)
    env.random(100)
    assert a.rank(None, range(10)).tolist() == b.rank(None, range(10)).tolist()


def test_low_class_weight_works_for_baselines_but_cluster_strategies_need_clusters() -> None:
    X = np.random.default_rng(0).normal(size=(7, 4))
    y = np.array([0, 0, 0, 1, 2, 2, 0])
    for learner in (BatchSVMClassifier().fit(X, y), NearestClassMeanClassifier().fit(X, y)):
        order = make_strategy("low_class_weight", 0).rank(learner, [0, 1, 2, 3]).tolist()
        assert order == [3, 1, 2, 0]
        with pytest.raises(FiascoError, match="needs cluster statistics"):
            make_strategy("low_cluster_variance", 0).rank(learner, [0, 1])
    with pytest.raises(FiascoError, match="redistrict needs the stored training data"):
        make_strategy("redistrict", 0).rank(
            FIAScoClassifier(distance_threshold=1.0).fit(X, y), [0, 1]
        )


def test_unfitted_learner_all_unseen() -> None:
    order = make_strategy("low_cluster_variance", 0).rank(FIAScoClassifier(), [3, 1, 2])
    assert sorted(order.tolist()) == [1, 2, 3]


def test_redistrict_scores_changed_predictions() -> None:
    gen = SyntheticFeatures(n_classes=6, dim=16, fine_scale=1.0, seed=2)
    rng = np.random.default_rng(0)
    learner = BatchSVMClassifier()
    y0 = np.repeat([0, 1, 2, 3], 9)
    learner.partial_fit(gen.sample(y0, rng), y0)
    strategy = make_strategy("redistrict", 0)
    assert set(strategy.scores(learner).values()) == {0.0}  # nothing old yet: all tie
    y1 = np.repeat([3, 4], 9)  # class 3 returns, class 4 is new
    learner.partial_fit(gen.sample(y1, rng), y1)
    scores = strategy.scores(learner)
    assert scores[4] == 1.0 and all(0.0 <= scores[c] <= 1.0 for c in range(4))
    order = strategy.rank_scores(scores, [0, 1, 2, 3, 4, 5]).tolist()
    assert order[0] == 5 and order[1] == 4
    rest = order[2:]
    assert [scores[c] for c in rest] == sorted((scores[c] for c in rest), reverse=True)


def test_make_strategy_errors() -> None:
    with pytest.raises(
        FiascoError, match="unknown ACS strategy 'best'; choose one of low_class_weight"
    ):
        make_strategy("best", 0)
    with pytest.raises(FiascoError, match="random_state"):
        make_strategy("uniform", -3)
    with pytest.raises(FiascoError, match="duplicate"):
        make_strategy("uniform", 0).rank(None, [1, 1])
    with pytest.raises(FiascoError, match="non-empty"):
        make_strategy("uniform", 0).rank(None, [])
    with pytest.raises(FiascoError, match="lacks 'mean_cluster_variance'"):
        make_strategy("low_cluster_variance", 0).rank_statistics({1: {"class_weight": 3}}, [1])
    assert STRATEGIES == (
        "low_class_weight",
        "low_cluster_weight",
        "low_cluster_variance",
        "high_cluster_variance",
        "uniform",
        "redistrict",
    )


def test_batch_svm_with_threshold_keeps_clusters_for_acs() -> None:
    X = np.random.default_rng(0).normal(size=(9, 4))
    y = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    learner = BatchSVMClassifier(distance_threshold=100.0).fit(X, y)
    plain = BatchSVMClassifier().fit(X, y)
    np.testing.assert_array_equal(learner.decision_function(X), plain.decision_function(X))
    assert learner.cluster_space_.statistics_of(2).class_weight == 4
    order = make_strategy("low_cluster_weight", 0).rank(learner, [0, 1, 2, 3]).tolist()
    assert order == [3, 1, 0, 2]


@settings(max_examples=50, deadline=None)
@given(
    st.dictionaries(st.integers(0, 40), st.integers(1, 5), min_size=1, max_size=25),
    st.integers(0, 10),
    st.sampled_from(STATISTIC_STRATEGIES),
    st.integers(0, 2**31 - 1),
)
def test_ranking_property_unseen_first_then_sorted(
    table: dict[int, int], n_unseen: int, name: str, seed: int
) -> None:
    stats = {c: ClassStatistics.from_numbers(v, v / 2, v / 3) for c, v in table.items()}
    unseen = [100 + i for i in range(n_unseen)]
    order = make_strategy(name, seed).rank_statistics(stats, [*table, *unseen]).tolist()
    assert set(order[:n_unseen]) == set(unseen)
    field = {"low_class_weight": "class_weight", "low_cluster_weight": "mean_cluster_weight"}.get(
        name, "mean_cluster_variance"
    )
    values = [getattr(stats[c], field) for c in order[n_unseen:]]
    assert values == sorted(values, reverse=(name == "high_cluster_variance"))
