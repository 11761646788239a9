"""The published protocol's settings (docs/reproduction.md): each a seeded, switchable choice."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.instances import FeatureInstances
from fiasco_sim.experiment.paper import pooled_split, published_initial_counts, spare_container_mask
from fiasco_sim.learning import ClusterSpace, make_strategy
from fiasco_sim.learning.clusters import ClassStatistics
from fiasco_sim.learning.fiasco import allocate_published, draw_pseudo_exemplars


# ----------------------------------------------------------------- initial set
@pytest.mark.parametrize("n", [81, 41])
def test_published_initial_counts_sum_to_the_classes_seeded_and_uneven(n: int) -> None:
    counts = [published_initial_counts(n, n, np.random.default_rng(s)) for s in range(5)]
    for c in counts:
        assert c.sum() == n and c.min() >= 0
        # uneven: weights 1..10 give counts 0, 1 and 2 (10/445 * 81 rounds to 2), each for several
        # classes
        assert (
            {0, 1, 2} <= set(c.tolist())
            and c.max() <= 3
            and np.sum(c == 0) >= 3
            and np.sum(c >= 2) >= 3
        )
    np.testing.assert_array_equal(
        published_initial_counts(n, n, np.random.default_rng(3)), counts[3]
    )
    assert not np.array_equal(counts[0], counts[1])


def test_published_initial_counts_bonus_sees_every_class() -> None:
    c = published_initial_counts(41, 41, np.random.default_rng(0), weights=(1, 9), bonus=1)
    assert c.sum() == 82 and c.min() >= 1


# ----------------------------------------------------------------- pooled split
def test_pooled_split_is_stratified_and_disjoint() -> None:
    rng = np.random.default_rng(0)
    sizes = {0: 40, 1: 23, 2: 7, 3: 100}
    y = np.concatenate([np.full(n, c) for c, n in sizes.items()])
    X = np.arange(y.size, dtype=np.float32)[:, None]  # a row's feature is its id
    split = rng.permutation(y.size) < y.size // 2  # an arbitrary official split to pool
    tr_X, tr_y, te_X, te_y = pooled_split(
        X[split], y[split], X[~split], y[~split], np.random.default_rng(1)
    )
    assert set(tr_X[:, 0]).isdisjoint(te_X[:, 0])
    assert sorted(np.concatenate([tr_X, te_X])[:, 0]) == list(range(y.size))
    for c, n in sizes.items():
        assert np.sum(te_y == c) == math.ceil(0.1 * n)
        assert np.sum(tr_y == c) == n - math.ceil(0.1 * n)
    again = pooled_split(X[split], y[split], X[~split], y[~split], np.random.default_rng(1))
    np.testing.assert_array_equal(again[2], te_X)
    other = pooled_split(X[split], y[split], X[~split], y[~split], np.random.default_rng(2))
    assert not np.array_equal(other[2], te_X)


# ----------------------------------------------------------------- photos used once
def test_photos_are_handed_out_once_when_not_reused() -> None:
    X = np.arange(30, dtype=np.float32).reshape(10, 3)
    y = np.array([0] * 6 + [1] * 4)
    inst = FeatureInstances(X, y, X, y, [0, 1], np.random.default_rng(0), reuse=False)
    got = np.concatenate([inst.draw(0, 4), inst.draw(0, 4), inst.draw(0, 4)])
    assert got.shape[0] == 6 and len({tuple(r) for r in got}) == 6
    assert inst.remaining(0) == 0 and inst.remaining(1) == 4
    assert inst.draw(0, 3).shape == (0, 3)
    recycled = FeatureInstances(X, y, X, y, [0, 1], np.random.default_rng(0))
    assert recycled.remaining(0) is None and recycled.draw(0, 9).shape[0] == 9


def test_spare_containers_leave_one_container_per_class() -> None:
    rng = np.random.default_rng(0)
    classes = np.concatenate([np.arange(81), rng.integers(0, 81, size=39)])
    spare = spare_container_mask(classes, np.random.default_rng(5))
    assert spare.sum() == 39
    assert sorted(classes[~spare].tolist()) == list(range(81))


# ----------------------------------------------------------------- unseen valuation
STATS = {
    "A": ClassStatistics.from_numbers(10, 5.0, 0.4),
    "B": ClassStatistics.from_numbers(3, 1.5, 0.1),
    "C": ClassStatistics.from_numbers(6, 2.0, 0.2),
}


@pytest.mark.parametrize(
    "name,first_seen,last_seen",
    [
        ("low_class_weight", "B", "A"),
        ("low_cluster_weight", "B", "A"),
        ("low_cluster_variance", "B", "A"),
        ("high_cluster_variance", "A", "B"),
    ],
)
def test_unseen_takes_the_extreme_seen_value(name: str, first_seen: str, last_seen: str) -> None:
    for seed in range(8):
        order = (
            make_strategy(name, seed, unseen="extreme")
            .rank_statistics(STATS, ["A", "U", "B", "C"])
            .tolist()
        )
        tied = order.index("U"), order.index("B")
        if name == "high_cluster_variance":
            # the unseen class ties with the lowest-variance class: among the least wanted
            assert sorted(tied) == [2, 3] and order[0] == "A"
        else:
            # the unseen class ties with the most wanted seen class
            assert sorted(tied) == [0, 1] and order[-1] == last_seen
        first = make_strategy(name, seed).rank_statistics(STATS, ["A", "U", "B", "C"]).tolist()
        assert first[0] == "U" and first[1] == first_seen


def test_unseen_extreme_treats_zero_variance_like_unseen() -> None:
    stats = dict(STATS, Z=ClassStatistics.from_numbers(1, 1.0, 0.0))
    orders = [
        make_strategy("high_cluster_variance", s, unseen="extreme").rank_statistics(
            stats, ["A", "B", "C", "Z"]
        )
        for s in range(10)
    ]
    assert all(o[0] == "A" and set(o[2:]) == {"B", "Z"} for o in orders)


# ----------------------------------------------------------------- variance and pseudo-exemplars
def test_published_variance_shrinks_like_one_over_n() -> None:
    x = np.array([[1.0], [-1.0]] * 100)  # true variance 1 (population form)
    exact, buggy = ClusterSpace(10.0), ClusterSpace(10.0, variance_update="published")
    exact.add(x, np.zeros(200, int))
    buggy.add(x, np.zeros(200, int))
    assert exact.statistics_of(0).mean_cluster_variance == pytest.approx(1.0)
    v = []
    for n in (10, 20, 40, 80, 160):
        space = ClusterSpace(10.0, variance_update="published")
        space.add(x[:n], np.zeros(n, int))
        v.append(space.statistics_of(0).mean_cluster_variance)
    ratios = np.array(v[:-1]) / np.array(v[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), v  # doubling n halves it
    assert v[-1] < 0.05


def test_published_pseudo_exemplars_use_singletons_once_and_share_the_rest_equally() -> None:
    np.testing.assert_array_equal(allocate_published(np.array([1, 1, 5, 3]), 40), [1, 1, 19, 19])
    np.testing.assert_array_equal(allocate_published(np.array([1, 1, 1]), 40), [1, 1, 1])
    np.testing.assert_array_equal(allocate_published(np.array([1] * 45 + [4]), 40), [1] * 45 + [0])
    space = ClusterSpace(1.0)
    space.add(np.array([[0.0, 0], [5, 0], [5, 0.5], [9, 9]]), np.array([0, 0, 0, 1]))
    X, labels, counts = draw_pseudo_exemplars(
        space, [0, 1], 40, np.random.default_rng(0), rule="published"
    )
    assert counts.tolist() == [40, 1] and X.shape[0] == 41
    assert labels == [0, 1]


# ----------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "data,key",
    [
        ({"initial_set": "random"}, "protocol.initial_set"),
        ({"split": "80_20"}, "protocol.split"),
        ({"stock": "never"}, "protocol.stock"),
        ({"spare_containers": "full"}, "protocol.spare_containers"),
        ({"initial_weights": [0, 10]}, "protocol.initial_weights"),
        ({"source": "camera", "split": "pooled_90_10"}, "protocol.split"),
        ({"source": "camera", "reuse_photos": False}, "protocol.reuse_photos"),
    ],
)
def test_bad_protocol_preset_values_name_the_key(data: dict, key: str) -> None:
    from fiasco_sim.config import from_mapping

    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        from_mapping(ProtocolConfig, data, "protocol")


@pytest.mark.parametrize(
    "flag",
    [
        'protocol.split="random"',
        'learner.unseen="last"',
        'learner.pseudo_exemplars="all"',
        'learner.variance_update="bessel"',
        "protocol.reuse_photos=1",
    ],
)
def test_bad_preset_values_exit_2_with_one_line(tmp_path, capsys, flag: str) -> None:
    from fiasco_sim.cli import main

    out = tmp_path / "out"
    rc = main(["run", "store_procedural_paper", "--out", str(out), "--quiet", "--set", flag])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("fiasco-sim: error:"), err
    assert not out.exists()


def test_learner_preset_values() -> None:
    from fiasco_sim.config import from_mapping

    cfg = from_mapping(
        LearnerConfig, {"unseen": "extreme", "pseudo_exemplars": "published"}, "learner"
    )
    assert (cfg.unseen, cfg.pseudo_exemplars, cfg.variance_update) == (
        "extreme",
        "published",
        "welford",
    )


# ----------------------------------------------------------------- an episode
@pytest.mark.slow
def test_paper_episode_hands_out_each_photo_once(tmp_path, monkeypatch) -> None:
    """A short paper-protocol episode with 7 pooled training photos per class: a class runs
    out at its first collection, is never collected again, and no photo is given twice."""
    pytest.importorskip("torch").set_num_threads(1)
    from fiasco_sim.cli import main
    from fiasco_sim.experiment.record import read_record

    given: list[np.ndarray] = []
    draw = FeatureInstances.draw

    def spy(self, class_id, n):
        X = draw(self, class_id, n)
        given.append(X)
        return X

    monkeypatch.setattr(FeatureInstances, "draw", spy)
    out = tmp_path / "paper"
    args = ["run", "store_procedural_paper", "--out", str(out), "--quiet"]
    for s in [
        "world.n_classes=6",
        "protocol.procedural_train_per_class=6",
        "protocol.procedural_test_per_class=2",
        "protocol.procedural_image_size=64",
        "world.n_containers=12",
        "protocol.interval_s=60",
        "protocol.n_intervals=2",
    ]:
        args += ["--set", s]
    assert main(args) == 0
    record = read_record(out)
    rows = np.concatenate(given)
    assert len({r.tobytes() for r in rows}) == rows.shape[0]  # no photo twice
    assert (
        record["extra"]["split"] == "pooled_90_10" and record["extra"]["n_test"] == 6
    )  # ceil(0.1 * 8) each
    assert record["extra"]["initial_examples"] == 6  # one per class, spread unevenly
    assert all(n <= 7 for n in record["examples_per_class"].values())
    assert record["extra"]["containers_stocked"] <= 6  # spares empty, used-up classes closed
    assert (
        record["extra"]["container_collections"] <= 6
    )  # each class at most once: 7 photos < 5..9 twice


# ----------------------------------------------------------------- D in the episode regime
def test_episode_regime_stream_and_choice() -> None:
    from fiasco_sim.experiment.d_tradeoff import (
        choose_threshold,
        episode_regime_tradeoff,
        episode_stream,
    )
    from fiasco_sim.learning import FIAScoClassifier
    from fiasco_sim.learning.synthetic import SyntheticFeatures

    gen = SyntheticFeatures(n_classes=8, dim=32, seed=0)
    y = np.repeat(np.arange(8), 120)  # enough photos that no class runs out in 6 intervals
    X = gen.sample(y, np.random.default_rng(0)).astype(np.float32)
    stream = episode_stream(X, y, seed=1, n_intervals=6)
    first = stream.batches[0]
    assert first[0].shape[0] == 8  # one example per class in all, spread unevenly
    rows = np.concatenate([b[0] for b in stream.batches])
    assert len({r.tobytes() for r in rows}) == rows.shape[0]  # photos used once
    sizes = [np.unique(b[1], return_counts=True)[1] for b in stream.batches[1:]]
    assert all(np.all(s >= 5) for s in sizes)  # collections of 5..9 (a class may come twice)
    labels = np.concatenate([b[1] for b in stream.batches[1:]])
    assert np.unique(labels).size < labels.size / 5  # classes come back
    out = episode_regime_tradeoff(
        X,
        y,
        X,
        y,
        [0.5, 50.0, 500.0],
        seeds=[0],
        n_intervals=4,
        make=lambda d: FIAScoClassifier(distance_threshold=d, n_pseudo=5),
    )
    by_d = {r["D"]: r for r in out}
    assert by_d[0.5]["singleton_fraction"] == 1.0 and by_d[500.0]["n_clusters"] == 8
    assert by_d[500.0]["mean_cluster_weight"] > by_d[0.5]["mean_cluster_weight"]
    rows = [
        {"D": 1.0, "average_incremental_accuracy": 0.50},
        {"D": 2.0, "average_incremental_accuracy": 0.495},
        {"D": 3.0, "average_incremental_accuracy": 0.40},
    ]
    assert choose_threshold(rows, 0.01) == 2.0 and choose_threshold(rows, 0.0) == 1.0


@pytest.mark.parametrize(
    "task", ["store_grocery_paper", "store_procedural_paper", "lab_grocery_paper"]
)
def test_paper_tasks_set_every_published_choice(task: str) -> None:
    from fiasco_sim.errors import MissingResourceError
    from fiasco_sim.experiment.runner import resolve
    from fiasco_sim.settings import grocery_root

    if "grocery" in task and grocery_root(required=False) is None:
        pytest.skip("Grocery Store dataset not available (set FIASCO_GROCERY_ROOT)")
    try:
        run = resolve(task)
    except MissingResourceError:
        pytest.skip("Grocery Store dataset not available")
    p, lc = run.protocol, run.learner
    assert (p.initial_set, p.split, p.reuse_photos) == ("published", "pooled_90_10", False)
    assert (lc.unseen, lc.pseudo_exemplars, lc.variance_update, lc.n_pseudo) == (
        "extreme",
        "published",
        "welford",
        40,
    )
    if task.startswith("store"):
        assert (p.spare_containers, p.stock, run.navigation.force_table) == (
            "empty",
            "per_seed",
            "attract_ignore",
        )
        assert p.protocol == "interval"
    else:
        assert (p.protocol, p.initial_weights, p.initial_bonus) == ("request", (1, 9), 1)


def test_episodes_on_grocery_use_the_episode_regime_d() -> None:
    from fiasco_sim.experiment.learners import distance_threshold
    from fiasco_sim.perception.backbones import (
        DEFAULT_DISTANCE_THRESHOLD,
        EPISODE_DISTANCE_THRESHOLD,
    )

    D, source = distance_threshold(LearnerConfig(), "grocery")
    assert (D, source) == (
        EPISODE_DISTANCE_THRESHOLD["mobilenet_v2"],
        "calibrated default (episode regime)",
    )
    # chosen in paired episodes (docs/reproduction.md): the one-increment calibration held up
    assert D == DEFAULT_DISTANCE_THRESHOLD["mobilenet_v2"] == 10.19
    assert distance_threshold(LearnerConfig(D=3.0), "grocery") == (3.0, "given")
    assert distance_threshold(LearnerConfig(), "procedural")[1] == "calibrated default"
