"""SLDA, CEC and FACT: toy separation, old classes kept, determinism, bounded memory, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.cli import main
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning import (
    CECClassifier,
    FACTClassifier,
    StreamingLDAClassifier,
    SyntheticFeatures,
    make_strategy,
)

DIM = 64
# small heads and few epochs/episodes keep these tests at a few seconds on one core
FAST = {"hidden_dim": 32, "epochs": 15}


def _learners(seed: int = 0) -> dict[str, object]:
    return {
        "slda": StreamingLDAClassifier(),
        "cec": CECClassifier(random_state=seed, episodes=20, attention_dim=16, **FAST),
        "fact": FACTClassifier(random_state=seed, n_virtual=8, **FAST),
    }


def _stream(n_sessions: int = 3, ways: int = 4, shots: int = 8, seed: int = 0):
    """Gaussian blobs (class means ~ N(0, 0.4²) per dimension, unit noise): separable but not
    trivially."""
    rng = np.random.default_rng(seed)
    n_classes = n_sessions * ways
    means = rng.normal(0, 0.4, (n_classes, DIM))

    def sample(y):
        return means[y] + rng.normal(0, 1, (y.size, DIM))

    sessions = []
    for s in range(n_sessions):
        y = np.repeat(np.arange(s * ways, (s + 1) * ways), shots)
        sessions.append((sample(y), y))
    y_test = np.repeat(np.arange(n_classes), 15)
    return sessions, sample(y_test), y_test


@pytest.mark.parametrize("name", ["slda", "cec", "fact"])
def test_separates_a_toy_problem_and_keeps_old_classes(name):
    sessions, X_test, y_test = _stream()
    learner = _learners()[name]
    X0, y0 = sessions[0]
    learner.partial_fit(X0, y0)
    first = np.isin(y_test, np.unique(y0))
    acc_first = learner.score(X_test[first], y_test[first])
    assert acc_first > 0.6  # chance: 0.25
    for X, y in sessions[1:]:
        learner.partial_fit(X, y)
    assert learner.classes_.tolist() == list(range(12))
    assert learner.score(X_test, y_test) > 0.25  # chance: 1/12
    # the first session's classes are still recognised (among 12) after two more sessions
    assert learner.score(X_test[first], y_test[first]) > 0.25
    scores = learner.decision_function(X_test[:5])
    assert scores.shape == (5, 12) and np.isfinite(scores).all()


@pytest.mark.parametrize("name", ["slda", "cec", "fact"])
def test_same_seed_identical_predictions_different_seed_differs_for_deep(name):
    sessions, X_test, _ = _stream(n_sessions=2)

    def run(seed):
        learner = _learners(seed)[name]
        for X, y in sessions:
            learner.partial_fit(X, y)
        return learner.decision_function(X_test)

    a, b = run(3), run(3)
    np.testing.assert_array_equal(a, b)
    if name != "slda":  # SLDA has no randomness
        assert not np.array_equal(a, run(4))


def test_deep_learners_leave_the_callers_torch_state_alone():
    torch = pytest.importorskip("torch")
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    threads = torch.get_num_threads()
    sessions, X_test, _ = _stream(n_sessions=1)
    for learner in list(_learners().values())[1:]:
        learner.partial_fit(*sessions[0])
        learner.predict(X_test)
    assert torch.equal(torch.rand(3), expected)
    assert torch.get_num_threads() == threads


@pytest.mark.parametrize("name", ["slda", "cec", "fact"])
def test_memory_grows_with_classes_not_examples(name):
    """Returning classes with many new examples must not grow the state (no raw vectors kept)."""
    gen = SyntheticFeatures(n_classes=6, dim=DIM, seed=1)  # CNN-like (non-negative) vectors
    rng = np.random.default_rng(1)
    learner = _learners()[name]
    y = np.repeat(np.arange(6), 4)
    learner.partial_fit(gen.sample(y, rng), y)
    held = learner.nbytes
    assert held > 0
    for _ in range(3):  # 600 more examples of the same classes
        y = rng.integers(0, 6, 200)
        learner.partial_fit(gen.sample(y, rng), y)
    assert learner.nbytes == held
    assert learner.counts_.sum() == 24 + 600
    # a new class adds a constant per-class amount, far below one session's raw vectors
    y = np.repeat([6], 100)
    X = gen.sample(np.repeat([5], 100), rng) + 1.0
    learner.partial_fit(X, y)
    assert 0 < learner.nbytes - held < X.nbytes


def _closed_form_lda(
    X: np.ndarray, y: np.ndarray, shrinkage: float
) -> tuple[np.ndarray, np.ndarray]:
    classes = np.unique(y)
    means = np.stack([X[y == c].mean(0) for c in classes])
    centred = X - means[np.searchsorted(classes, y)]
    sigma = centred.T @ centred / X.shape[0]
    precision = np.linalg.inv((1 - shrinkage) * sigma + shrinkage * np.eye(X.shape[1]))
    W = precision @ means.T
    return W, -0.5 * np.sum(means.T * W, axis=0)


def test_slda_on_a_toy_stream_equals_closed_form_lda():
    rng = np.random.default_rng(0)
    d, n_classes = 6, 4
    means = rng.normal(0, 3, (n_classes, d))
    A = rng.normal(0, 1, (d, d))
    X_all, y_all = [], []
    slda = StreamingLDAClassifier(shrinkage=1e-3)
    # uneven batches, classes arriving late and returning, single-example batches included
    for labels in (
        [0, 0, 1],
        [1, 1, 1, 2],
        [0],
        [3, 3, 2, 0, 0, 1],
        [2],
        list(rng.integers(0, 4, 40)),
    ):
        y = np.asarray(labels)
        X = means[y] + rng.normal(0, 1, (y.size, d)) @ A
        slda.partial_fit(X, y)
        X_all.append(X)
        y_all.append(y)
        Xc, yc = np.concatenate(X_all), np.concatenate(y_all)
        W, b = _closed_form_lda(Xc, yc, 1e-3)
        X_test = rng.normal(0, 3, (20, d))
        np.testing.assert_allclose(
            slda.decision_function(X_test), X_test @ W + b, rtol=1e-8, atol=1e-8
        )
    # and it classifies the toy data well (the generating classes are far apart)
    assert slda.score(Xc, yc) > 0.9


def test_cec_attention_factorisation_equals_plain_self_attention():
    torch = pytest.importorskip("torch")
    from fiasco_sim.learning.cec import adapted_logits, make_attention

    torch.manual_seed(0)
    d, P, n = 12, 5, 70  # more queries than one inference chunk
    attn = make_attention(d, 6, dropout=0.5).eval()
    with torch.no_grad():  # a trained-looking LayerNorm (not the identity init)
        attn.norm.weight.normal_(1.0, 0.3)
        attn.norm.bias.normal_(0.0, 0.3)
    protos, queries = torch.randn(P, d), torch.randn(n, d)
    got = adapted_logits(torch, attn, protos, queries, 16.0)
    # reference: CEC's MultiHeadAttention over the P + 1 nodes of each query, written out plainly
    nodes = torch.cat([protos.expand(n, P, d), queries[:, None, :]], dim=1)  # (n, P+1, d)
    q, k, v = attn.w_q(nodes), attn.w_k(nodes), attn.w_v(nodes)
    w = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(6), dim=2)
    out = attn.norm(attn.fc(w @ v) + nodes)
    ref = 16.0 * torch.nn.functional.cosine_similarity(out[:, P:, :], out[:, :P, :], dim=-1)
    torch.testing.assert_close(got, ref, rtol=1e-4, atol=1e-4)
    # the training path (chunked (n, P, d) tensor; dropout 0 here) gives the same logits
    attn_train = make_attention(d, 6, dropout=0.0)
    attn_train.load_state_dict(attn.state_dict())
    attn_train.train()
    torch.testing.assert_close(
        adapted_logits(torch, attn_train, protos, queries, 16.0), ref, rtol=1e-4, atol=1e-4
    )


@pytest.mark.parametrize(
    "learner, message",
    [
        (StreamingLDAClassifier(shrinkage=0.0), "shrinkage: must be in (0, 1], got 0.0"),
        (StreamingLDAClassifier(shrinkage=2.0), "shrinkage: must be in (0, 1], got 2.0"),
        (CECClassifier(epochs=0), "epochs: must be an integer >= 1, got 0"),
        (CECClassifier(episode_way=1), "episode_way: must be an integer >= 2, got 1"),
        (CECClassifier(dropout=1.0), "dropout: must be in [0, 1), got 1.0"),
        (FACTClassifier(lr=-1.0), "lr: must be > 0, got -1.0"),
        (FACTClassifier(n_virtual=0), "n_virtual: must be an integer >= 1, got 0"),
        (FACTClassifier(eta=1.5), "eta: must be in [0, 1], got 1.5"),
    ],
)
def test_bad_hyper_parameters_raise_one_line_errors(learner, message):
    X = np.ones((4, 3))
    with pytest.raises(FiascoError) as err:
        learner.fit(X, [0, 0, 1, 1])
    assert str(err.value) == message


#: a value out of range (or of the wrong kind) for every hyper-parameter of SLDA, CEC and FACT
BAD_VALUES = {
    "shrinkage": 0.0,
    "distance_threshold": 0.0,
    "hidden_dim": 0,
    "epochs": 2.5,
    "batch_size": 0,
    "lr": 0.0,
    "weight_decay": -1e-4,
    "temperature": float("nan"),
    "random_state": -1,
    "attention_dim": True,
    "episodes": -1,
    "episode_way": 1,
    "episode_shot": 0,
    "episode_query": "10",
    "graph_lr": float("inf"),
    "dropout": -0.1,
    "n_virtual": 0,
    "top_k": 0,
    "alpha": 0.0,
    "eta": 1.01,
    "balance": -0.5,
}


@pytest.mark.parametrize(
    "cls, name",
    [
        (cls, name)
        for cls in (StreamingLDAClassifier, CECClassifier, FACTClassifier)
        for name in sorted(cls().get_params())
    ],
)
def test_every_hyper_parameter_is_checked_by_name(cls, name):
    assert name in BAD_VALUES, f"{cls.__name__}.{name} has no bad value to test"
    learner = cls(**{name: BAD_VALUES[name]})
    with pytest.raises(FiascoError) as err:
        learner.fit(np.ones((4, 3)), [0, 0, 1, 1])
    assert str(err.value).startswith(f"{name}: must be "), str(err.value)
    assert f"got {BAD_VALUES[name]!r}" in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("name", ["slda", "cec", "fact"])
def test_acs_strategies_rank_the_new_learners(name):
    sessions, _, _ = _stream(n_sessions=1)
    learner = _learners()[name]
    learner.partial_fit(*sessions[0])
    classes = np.arange(8)
    ranked = make_strategy("low_class_weight", random_state=0).rank(learner, classes)
    assert sorted(ranked.tolist()) == classes.tolist()
    assert set(ranked[:4].tolist()) == {4, 5, 6, 7}  # unseen first
    assert (
        sorted(make_strategy("uniform", random_state=0).rank(learner, classes).tolist())
        == classes.tolist()
    )
    with pytest.raises(FiascoError, match="needs cluster statistics"):
        make_strategy("low_cluster_variance").rank(learner, classes)
    # with a distance threshold the learner keeps an ACS cluster space beside its model
    clustered = type(learner)(**{**learner.get_params(), "distance_threshold": 5.0})
    clustered.partial_fit(*sessions[0])
    np.testing.assert_array_equal(
        clustered.predict(sessions[0][0]), learner.predict(sessions[0][0])
    )
    assert clustered.nbytes > clustered.model_nbytes == learner.model_nbytes
    assert len(make_strategy("low_cluster_variance").rank(clustered, classes)) == 8


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["run", "--learner", "slda", "--set", "learner.shrinkage=0"],
            "learner.shrinkage: must be in (0, 1]",
        ),
        (
            ["run", "--learner", "cec", "--set", "learner.epochs=0"],
            "learner.epochs: must be an integer >= 1",
        ),
        (
            ["run", "--learner", "fact", "--set", "learner.n_virtual=-2"],
            "learner.n_virtual: must be an integer",
        ),
        (["fscil", "--learners", "slda", "--shrinkage", "1.5"], "shrinkage: must be in (0, 1]"),
        (["fscil", "--learners", "cec", "--episodes", "-1"], "episodes: must be an integer >= 0"),
        (["fscil", "--learners", "fact", "--lr", "0"], "lr: must be a finite number > 0"),
        (["fscil", "--base-classes", "40"], "base-classes (40) must be below"),
    ],
)
def test_cli_bad_hyper_parameters_exit_2_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert err.count("\n") == 0 and err.startswith("fiasco-sim: error:")
    assert not out.exists()


def test_cli_knows_the_new_learners():
    with pytest.raises(SystemExit) as exc:
        main(["run", "--learner", "knn"])
    assert exc.value.code == 2
    from fiasco_sim.experiment.config import LEARNERS

    assert {"slda", "cec", "fact"} <= set(LEARNERS)


def test_traditional_fscil_setting_base_session_then_ways():
    from fiasco_sim.experiment.fscil import FeatureSplits, run_fscil, sessions

    plan = sessions(np.arange(23), 5, seed=1, base_classes=8)
    assert [s.size for s in plan] == [8, 5, 5, 5]
    np.testing.assert_array_equal(np.sort(np.concatenate(plan)), np.arange(23))
    sess, X_test, y_test = _stream(n_sessions=3, ways=4, shots=8)
    X_train = np.concatenate([x for x, _ in sess])
    y_train = np.concatenate([y for _, y in sess])
    feats = FeatureSplits(X_train, y_train, X_test, y_test, tuple("abcdefghijkl"), "blobs")
    seen_sizes = []

    class Spy(StreamingLDAClassifier):
        def partial_fit(self, X, y, classes=None):
            seen_sizes.append((np.unique(y).size, len(y)))
            return super().partial_fit(X, y, classes)

    timings: list = []
    rows = run_fscil(
        feats,
        {"slda": lambda rs: Spy()},
        ways=4,
        shots=2,
        seeds=[0],
        progress=False,
        base_classes=4,
        timings=timings,
    )
    assert seen_sizes == [
        (4, 32),
        (4, 8),
        (4, 8),
    ]  # base: all 8 examples of 4 classes; then 4-way 2-shot
    assert [r["n_classes_seen"] for r in rows] == [4, 8, 12]
    assert len(timings) == 3 and all(t["update_s"] >= 0 for t in timings)


@pytest.mark.slow
@pytest.mark.parametrize(
    "learner, acs", [("slda", "uniform"), ("cec", "uniform"), ("fact", "low_cluster_variance")]
)
def test_short_episode_with_the_new_learners(tmp_path, learner, acs):
    """An interval episode end to end: the initial set is the first session, intervals add
    classes."""
    pytest.importorskip("torch")
    from test_protocols import INTERVAL, run_cli

    from fiasco_sim.experiment.record import check_record

    rc, record = run_cli(
        tmp_path,
        "store_procedural",
        [*INTERVAL, "learner.epochs=5", "learner.episodes=5", "learner.hidden_dim=32"],
        "run",
        "--learner",
        learner,
        "--acs",
        acs,
    )
    assert rc == 0 and record is not None
    assert check_record(record) == []
    assert record["labels"]["learner"] == learner and record["labels"]["acs"] == acs
    assert record["updates"][0]["n_classes"] == 3  # the first session: the initial set
    assert len(record["curve"]["accuracy"]) == 3 and all(
        0.0 <= a <= 1.0 for a in record["curve"]["accuracy"]
    )
