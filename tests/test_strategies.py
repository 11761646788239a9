"""The ACS strategy registry, check_strategy, the feedback strategies' formulas, their settings,
and the prequential hook of the episode."""

from __future__ import annotations

import types

import numpy as np
import pytest

from fiasco_sim.checkers import ContractError, check_strategy
from fiasco_sim.contracts import Feedback, StrategyContext
from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.learning import (
    BaseStrategy,
    FIAScoClassifier,
    SyntheticFeatures,
    make_strategy,
    strategy_names,
)
from fiasco_sim.learning import strategy_registry as registry
from fiasco_sim.learning.acs import check_classes

NEW = (
    "high_prequential_error",
    "high_confusion",
    "learning_progress",
    "low_margin",
    "combined",
    "bandit",
)


@pytest.mark.parametrize("name", strategy_names(every=True))
def test_every_registered_strategy_keeps_the_contract(name: str) -> None:
    check_strategy(name)


def test_all_has_the_new_strategies_but_not_the_test_set_ceiling() -> None:
    assert set(NEW) <= set(strategy_names())
    assert "oracle_gain" not in strategy_names() and "oracle_gain" in strategy_names(every=True)
    assert registry.strategy_spec("oracle_gain").reads_test_set


class _Twice(BaseStrategy):
    """Breaks the ranking: its most wanted class comes twice, its last class never."""

    name = "twice"

    def rank(self, learner, classes, context=None):
        keys = list(classes)
        return np.array([keys[0], *keys[:-1]])


class _Peeking(BaseStrategy):
    """Reads the test labels without declaring it: the classes rarest in the test set first."""

    name = "peeking"

    def rank(self, learner, classes, context=None):
        keys = check_classes(classes)
        counts = [
            np.count_nonzero(context.test_y[: len(context.test_y) // 2] == k)
            if context is not None and context.test_y is not None
            else 0
            for k in keys
        ]
        return self._order(keys, np.zeros(len(keys)), np.asarray(counts, dtype=float))


class _Unseeded(BaseStrategy):
    """Breaks determinism: an unseeded generator."""

    name = "unseeded"

    def rank(self, learner, classes, context=None):
        return np.random.default_rng().permutation(np.asarray(classes))


class _Crashing(BaseStrategy):
    """Breaks the clear failure: reads an attribute only some learners have."""

    name = "crashing"

    def rank(self, learner, classes, context=None):
        return np.asarray(classes)[
            np.argsort(learner.cluster_space_.n_clusters + np.arange(len(classes)))
        ]


@pytest.mark.parametrize(
    "broken, message",
    [
        (_Twice, "order every class exactly once"),
        (_Peeking, "test labels are permuted: it reads the test set"),
        (_Unseeded, "not deterministic"),
        (_Crashing, "raise AttributeError"),
    ],
)
def test_check_strategy_catches_broken_strategies(broken, message: str) -> None:
    with pytest.raises(ContractError, match=f"breaks the strategy contract: .*{message}"):
        check_strategy(lambda seed: broken(seed))


def test_a_strategy_in_one_file_is_found_by_name(monkeypatch) -> None:
    from fiasco_sim.experiment.runner import resolve

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))

    @registry.register_strategy("reverse_index")
    class Reverse(BaseStrategy):
        name = "reverse_index"

        def rank(self, learner, classes, context=None):
            return np.asarray(classes)[::-1]

    assert "reverse_index" in strategy_names()
    check_strategy("reverse_index")
    run = resolve("store_procedural", ['learner.acs="reverse_index"'])
    assert run.learner.acs == "reverse_index"
    assert "acs_options" not in run.task.to_dict()["learner"]  # empty settings stay out of records


@pytest.mark.parametrize(
    "override, key",
    [
        (
            'learner.acs_options.members=["low_class_weight", "nonsense"]',
            "learner.acs_options.members",
        ),
        (
            'learner.acs_options.members=["low_class_weight", "oracle_gain"]',
            "learner.acs_options.members",
        ),
        ('learner.acs_options.members=["combined"]', "learner.acs_options.members"),
        ("learner.acs_options.weights=[1.0]", "learner.acs_options.weights"),
        ("learner.acs_options.weights=[0.0, 0.0]", "learner.acs_options.weights"),
        ("learner.acs_options.colour=1", "learner.acs_options.colour"),
    ],
)
def test_bad_combined_settings_are_one_line_errors(override: str, key: str) -> None:
    from fiasco_sim.experiment.runner import resolve

    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as info:
        resolve("store_procedural", ['learner.acs="combined"', override])
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "acs, override, key",
    [
        ("high_prequential_error", "learner.acs_options.prior=[0.0, 1.0]", "prior"),
        ("high_confusion", "learner.acs_options.decay=0.0", "decay"),
        ("learning_progress", 'learner.acs_options.direction="sideways"', "direction"),
        ("learning_progress", "learner.acs_options.window=0", "window"),
        ("bandit", 'learner.acs_options.policy="greedy"', "policy"),
        ("bandit", "learner.acs_options.ucb_c=-1.0", "ucb_c"),
        ("uniform", "learner.acs_options.decay=0.5", "decay"),
    ],
)
def test_bad_strategy_settings_are_one_line_errors(acs: str, override: str, key: str) -> None:
    from fiasco_sim.experiment.runner import resolve

    with pytest.raises(ConfigError, match=f"learner\\.acs_options\\.{key}") as info:
        resolve("store_procedural", [f'learner.acs="{acs}"', override])
    assert "\n" not in str(info.value)


def test_good_settings_reach_the_strategy() -> None:
    from fiasco_sim.experiment.learners import make_ranker
    from fiasco_sim.experiment.runner import resolve

    run = resolve(
        "store_procedural",
        [
            'learner.acs="combined"',
            'learner.acs_options.members=["low_margin", "high_confusion"]',
            "learner.acs_options.weights=[2.0, 1.0]",
        ],
    )
    ranker = make_ranker(run.learner, 0)
    assert ranker.members == ["low_margin", "high_confusion"] and ranker.weights == [2.0, 1.0]
    assert ranker.uses_feedback
    assert run.task.to_dict()["learner"]["acs_options"]["weights"] == [2.0, 1.0]


def _context(batches: list[tuple[list[int], list[int]]], classes=range(4)) -> StrategyContext:
    feedback = tuple(
        Feedback(i + 1, float(i + 1), np.array(y), np.array(p)) for i, (y, p) in enumerate(batches)
    )
    return StrategyContext(np.asarray(list(classes)), feedback)


class _Learned:
    """A learner stand-in that has learned ``classes_`` (feedback strategies read nothing else)."""

    def __init__(self, classes) -> None:
        self.classes_ = np.asarray(classes)


def test_high_prequential_error_is_the_beta_posterior_mean() -> None:
    # class 0: 3 of 4 wrong, class 1: 0 of 4 wrong, class 2: never collected (prior mean 1/2),
    # class 3: not learned yet (first)
    ctx = _context([([0, 0, 0, 0, 1, 1, 1, 1], [1, 1, 1, 0, 1, 1, 1, 1])])
    strategy = make_strategy("high_prequential_error", 0, decay=1.0)
    scores = strategy.scores(_Learned([0, 1, 2]), ctx.classes, ctx)
    assert (
        scores[0] == pytest.approx(4 / 6) and scores[1] == pytest.approx(1 / 6) and scores[2] == 0.5
    )
    assert strategy.rank(_Learned([0, 1, 2]), ctx.classes, ctx).tolist() == [3, 0, 2, 1]


def test_decay_forgets_old_batches() -> None:
    # class 0 was all wrong long ago and all right lately: with decay it is wanted less than with
    # none
    ctx = _context([([0, 0], [1, 1]), ([1], [1]), ([1], [1]), ([0, 0], [0, 0])])
    learner = _Learned([0, 1])
    plain = make_strategy("high_prequential_error", 0, decay=1.0).scores(learner, ctx.classes, ctx)
    forgetful = make_strategy("high_prequential_error", 0, decay=0.5).scores(
        learner, ctx.classes, ctx
    )
    assert plain[0] == pytest.approx(3 / 6)
    assert forgetful[0] == pytest.approx((1 + 0.25) / (2 + 2 * 0.125 + 2))


def test_high_confusion_counts_both_directions() -> None:
    # 2 is never wrong itself but swallows the examples of 0: it is as confused as 0
    ctx = _context([([0, 0, 1, 1, 2, 2], [2, 2, 1, 1, 2, 2])])
    scores = make_strategy("high_confusion", 0, decay=1.0).scores(
        _Learned([0, 1, 2, 3]), ctx.classes, ctx
    )
    assert (
        scores[0] == pytest.approx(3 / 4)
        and scores[2] == pytest.approx(3 / 8)
        and scores[1] == pytest.approx(1 / 6)
    )
    assert scores[3] == 0.5


def test_learning_progress_and_its_opposite() -> None:
    # class 0: error 1 -> 0 (improved), class 1: 0.5 -> 1 (got worse), class 2: collected once
    ctx = _context([([0, 1, 1, 2], [3, 1, 3, 3]), ([0, 1, 1], [0, 3, 3])])
    learner = _Learned([0, 1, 2, 3])
    least = make_strategy("learning_progress", 0).rank(learner, ctx.classes, ctx).tolist()
    most = (
        make_strategy("learning_progress", 0, direction="most")
        .rank(learner, ctx.classes, ctx)
        .tolist()
    )
    assert set(least[:2]) == {2, 3} and least[2:] == [
        1,
        0,
    ]  # classes without a progress measure first
    assert set(most[:2]) == {2, 3} and most[2:] == [0, 1]


def test_low_margin_wants_the_class_its_svm_separates_least() -> None:
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [10.6, 0.0]])  # 1 and 2 lie close together
    y = np.repeat([0, 1, 2], 10)
    X = centres[y] + rng.normal(0.0, 0.2, (30, 2))
    learner = FIAScoClassifier(distance_threshold=1.0, n_pseudo=5, random_state=0).partial_fit(X, y)
    margins = make_strategy("low_margin", 0).margins(learner)
    assert margins[0] > margins[1] and margins[0] > margins[2]
    order = make_strategy("low_margin", 0).rank(learner, [0, 1, 2, 3]).tolist()
    assert order[0] == 3 and order[-1] == 0


def test_combined_with_one_weight_follows_that_member() -> None:
    gen = SyntheticFeatures(n_classes=8, dim=16, fine_scale=1.0, seed=1)
    rng = np.random.default_rng(0)
    learner = FIAScoClassifier(distance_threshold=3.0, n_pseudo=3, random_state=0)
    y = np.repeat([0, 1, 2, 3, 4], [1, 2, 3, 4, 5])
    learner.partial_fit(gen.sample(y, rng), y)
    fused = make_strategy(
        "combined", 7, members=["low_class_weight", "uniform"], weights=[1.0, 0.0]
    )
    twin = make_strategy("combined", 7, members=["low_class_weight", "uniform"], weights=[1.0, 0.0])
    order = fused.rank(learner, np.arange(8)).tolist()
    assert order == twin._strategies[0].rank(learner, np.arange(8)).tolist()
    assert order[3:] == [0, 1, 2, 3, 4]


def test_bandit_is_seeded_and_rewards_the_member_behind_a_gain() -> None:
    ctx0 = _context([], classes=range(3))
    a = make_strategy("bandit", 3, members=["low_class_weight", "uniform"], policy="ucb")
    b = make_strategy("bandit", 3, members=["low_class_weight", "uniform"], policy="ucb")
    learner = _Learned([0, 1, 2])
    learner.counts_ = np.array([1, 2, 3])
    assert a.rank(learner, [0, 1, 2], ctx0).tolist() == b.rank(learner, [0, 1, 2], ctx0).tolist()
    first = a.choices[0][1]
    # class 0 collected under the first pick, then again: its prequential accuracy rose 0 -> 1
    ctx1 = _context([([0, 0], [1, 1])], classes=range(3))
    a.rank(learner, [0, 1, 2], ctx1)
    ctx2 = _context([([0, 0], [1, 1]), ([0, 0], [0, 0])], classes=range(3))
    s, n = a.rewards(ctx2)
    assert n[first] == 1 and s[first] == pytest.approx(1.0)


def test_oracle_gain_needs_and_reads_the_test_set() -> None:
    strategy = make_strategy("oracle_gain", 0)
    with pytest.raises(FiascoError, match="reads the test set"):
        strategy.rank(_Learned([0]), [0, 1])


def test_prequential_hook_predicts_before_learning() -> None:
    from fiasco_sim.experiment.episode import Episode
    from fiasco_sim.experiment.record import EpisodeLog

    gen = SyntheticFeatures(n_classes=4, dim=8, fine_scale=1.0, seed=0)
    rng = np.random.default_rng(0)
    learner = FIAScoClassifier(distance_threshold=3.0, n_pseudo=3, random_state=0)
    ep = types.SimpleNamespace(
        learner=learner, ranker=make_strategy("high_prequential_error", 0), feedback=[]
    )
    ep._prequential = lambda *a: Episode._prequential(ep, *a)
    log = EpisodeLog(x_unit="s")
    y0 = np.array([0, 0, 1, 1])
    Episode.update(ep, log, 0.0, [gen.sample(y0, rng)], [y0])  # the initial set: no feedback
    assert ep.feedback == []
    y1 = np.array([2, 2, 2, 0])
    X1 = gen.sample(y1, rng)
    before = learner.predict(X1)
    Episode.update(ep, log, 120.0, [X1], [y1], collected=True)
    assert len(ep.feedback) == 1 and ep.feedback[0].step == 1
    assert np.array_equal(
        ep.feedback[0].predictions, before
    )  # predicted by the learner before the update
    assert not np.isin(2, before) and np.isin(2, learner.classes_)
    assert log.extra["prequential"] == {
        "x": [120.0],
        "n": [4],
        "accuracy": [float(np.mean(before == y1))],
    }
    ep.ranker = make_strategy(
        "low_class_weight", 0
    )  # a strategy without feedback: nothing predicted
    Episode.update(ep, log, 240.0, [X1], [y1], collected=True)
    assert len(ep.feedback) == 1 and log.extra["prequential"]["n"] == [4]


def test_the_sweep_finds_every_strategy() -> None:
    from fiasco_sim.commands.sweep import _strategies
    from fiasco_sim.experiment.sweep import plan_runs

    in_all, every = _strategies()
    assert set(NEW) <= set(in_all) and "oracle_gain" not in in_all and "oracle_gain" in every
    runs = plan_runs(
        "store_procedural", learners=["fiasco"], acs=in_all, navs=["potential_field"], seeds=[0]
    )
    assert {r.acs for r in runs} == set(in_all) - {"redistrict"}  # redistrict needs the batch SVM


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_bad_settings_of_a_named_strategy_exit_2_with_one_line(
    tmp_path, capsys, command: str
) -> None:
    from fiasco_sim.cli import main

    argv = [
        command,
        "store_procedural",
        "--acs",
        "combined",
        "--out",
        str(tmp_path / "out"),
        "--quiet",
        "--set",
        'learner.acs_options.members=["low_class_weight"]',
        "--set",
        "learner.acs_options.weights=[1.0, 2.0]",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(
        "fiasco-sim: error: learner.acs_options.weights: must be one number >= 0 per member (1)"
    )
    assert "\n" not in err and not (tmp_path / "out").exists()


def test_a_combination_with_redistrict_needs_the_batch_svm() -> None:
    from fiasco_sim.experiment.runner import resolve

    members = 'learner.acs_options.members=["low_class_weight", "redistrict"]'
    with pytest.raises(ConfigError, match="learner.acs: 'combined' needs the batch learner"):
        resolve("store_procedural", ['learner.acs="combined"', members])
    assert (
        resolve(
            "store_procedural", ['learner.acs="combined"', 'learner.learner="svm"', members]
        ).learner.acs
        == "combined"
    )
