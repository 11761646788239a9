"""Offline FSCIL benchmark: protocol pieces, end-to-end CLI on a tiny procedural set, bad input."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from fiasco_sim.cli import main
from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.fscil import (
    FeatureSplits,
    FSCILSettings,
    draw_shots,
    run_fscil,
    sessions,
    summarise,
)

TINY = [
    "--n-classes",
    "6",
    "--ways",
    "3",
    "--shots",
    "2",
    "--seeds",
    "2",
    "--n-per-class",
    "4",
    "--n-test-per-class",
    "3",
    "-D",
    "10",
    "--threads",
    "1",
    "--no-progress",
]


def test_sessions_cover_every_class_once_and_depend_on_the_seed():
    classes = np.arange(23)
    plan = sessions(classes, 10, seed=3)
    assert [s.size for s in plan] == [10, 10, 3]
    np.testing.assert_array_equal(np.sort(np.concatenate(plan)), classes)
    again = sessions(classes, 10, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(plan, again, strict=True))
    assert not np.array_equal(np.concatenate(plan), np.concatenate(sessions(classes, 10, seed=4)))


def test_draw_shots_takes_distinct_examples_of_each_class():
    y = np.repeat(np.arange(4), 6)
    idx = draw_shots(y, np.array([2, 0]), 5, np.random.default_rng(0))
    assert idx.size == 10 and np.unique(idx).size == 10
    assert (y[idx[:5]] == 2).all() and (y[idx[5:]] == 0).all()
    with pytest.raises(
        FiascoError, match="class 1 has only 6 training examples, fewer than shots=7"
    ):
        draw_shots(y, np.array([1]), 7, np.random.default_rng(0))


def _blobs(seed: int = 0) -> FeatureSplits:
    rng = np.random.default_rng(seed)
    means = rng.normal(0, 4, (6, 8))
    ytr, yte = np.repeat(np.arange(6), 10), np.repeat(np.arange(6), 5)
    return FeatureSplits(
        means[ytr] + rng.normal(0, 1, (60, 8)),
        ytr,
        means[yte] + rng.normal(0, 1, (30, 8)),
        yte,
        tuple("abcdef"),
        "blobs",
    )


class _Memorise:
    """A minimal learner: nearest stored example (enough to test the protocol's bookkeeping)."""

    def partial_fit(self, X, y):
        self.X = np.vstack([getattr(self, "X", np.empty((0, X.shape[1]))), X])
        self.y = np.concatenate([getattr(self, "y", np.empty(0, dtype=y.dtype)), y])
        return self

    def predict(self, X):
        d = ((X[:, None, :] - self.X[None]) ** 2).sum(-1)
        return self.y[np.argmin(d, 1)]


def test_run_fscil_rows_accuracy_and_determinism():
    feats = _blobs()
    rows = run_fscil(
        feats, {"memo": lambda rs: _Memorise()}, ways=4, shots=3, seeds=[0, 1], progress=False
    )
    assert [(r["seed"], r["increment"], r["n_classes_seen"]) for r in rows] == [
        (0, 1, 4),
        (0, 2, 6),
        (1, 1, 4),
        (1, 2, 6),
    ]
    assert all(0.0 <= r["accuracy"] <= 1.0 for r in rows)
    assert rows == run_fscil(
        feats, {"memo": lambda rs: _Memorise()}, ways=4, shots=3, seeds=[0, 1], progress=False
    )
    # well separated blobs: a memorising learner is nearly perfect on the seen classes
    assert np.mean([r["accuracy"] for r in rows]) > 0.9


def test_real_learners_same_seed_same_numbers():
    from fiasco_sim.experiment.fscil import make_learners

    settings = FSCILSettings(n_pseudo=5)
    rows1 = run_fscil(
        _blobs(), make_learners(settings, 3.0), ways=3, shots=4, seeds=[5], progress=False
    )
    rows2 = run_fscil(
        _blobs(), make_learners(settings, 3.0), ways=3, shots=4, seeds=[5], progress=False
    )
    assert rows1 == rows2
    assert {r["learner"] for r in rows1} == {"fiasco", "batch_svm", "ncm"}


def test_summarise_is_mean_and_sample_std_of_per_seed_averages():
    rows = [
        {"learner": "a", "seed": s, "increment": t, "n_classes_seen": t, "accuracy": acc}
        for s, accs in [(0, (1.0, 0.5)), (1, (0.5, 0.5))]
        for t, acc in enumerate(accs, 1)
    ]
    (summary,) = summarise(rows)
    assert summary["mean"] == pytest.approx(0.625) and summary["n_seeds"] == 2
    assert summary["std"] == pytest.approx(np.std([0.75, 0.5], ddof=1))


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_end_to_end_on_tiny_procedural(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fscil", *TINY, "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "fscil.csv",
        "fscil.png",
        "run.json",
        "summary.csv",
    ]
    curves = _read(out / "fscil.csv")
    assert list(curves[0]) == ["learner", "seed", "increment", "n_classes_seen", "accuracy"]
    assert len(curves) == 3 * 2 * 2  # learners x seeds x increments
    assert {r["n_classes_seen"] for r in curves} == {"3", "6"}
    summary = _read(out / "summary.csv")
    assert [r["learner"] for r in summary] == ["fiasco", "batch_svm", "ncm"]
    for r in summary:
        assert 0 < float(r["mean"]) <= 1 and r["n_seeds"] == "2"
        per_seed = [
            np.mean(
                [
                    float(c["accuracy"])
                    for c in curves
                    if c["learner"] == r["learner"] and c["seed"] == s
                ]
            )
            for s in ("0", "1")
        ]
        assert float(r["mean"]) == pytest.approx(np.mean(per_seed), abs=1e-6)
    assert (out / "fscil.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert str(out / "summary.csv") in capsys.readouterr().out
    # a rerun reads the cached feature banks and reproduces the numbers exactly
    out2 = tmp_path / "again"
    assert main(["fscil", *TINY, "--out", str(out2)]) == 0
    assert (out / "fscil.csv").read_text() == (out2 / "fscil.csv").read_text()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--dataset", "cifar"], "unknown dataset 'cifar'"),
        (["--backbone", "vgg"], "unknown backbone 'vgg'"),
        (["--ways", "0"], "ways must be an integer >= 1"),
        (["--shots", "0"], "shots must be an integer >= 1"),
        (["--seeds", "0"], "seeds must be an integer >= 1"),
        (["--ways", "7"], r"ways \(7\) exceeds the number of classes \(6\)"),
        (["-D", "-1"], "distance threshold D must be a finite number > 0"),
        (["--learners", "fiasco,knn"], "unknown learners"),
        (["--backbone", "resnet34"], "weights file for backbone 'resnet34' not found"),
        (
            ["--dataset", "grocery", "--grocery-root", "/nonexistent/grocery"],
            "Grocery Store dataset not found at /nonexistent/grocery",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    tmp_path, capsys, monkeypatch, extra, message
):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    out = tmp_path / "out"
    assert main(["fscil", *TINY, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fiasco-sim: error: ") and "\n" not in err
    assert __import__("re").search(message, err), err
    assert not out.exists()


def test_out_that_is_a_file_is_rejected(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["fscil", *TINY, "--out", str(target)]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert target.read_text() == "x"


def test_distance_threshold_given_tabled_or_calibrated_on_train():
    from fiasco_sim.experiment.fscil import choose_distance_threshold
    from fiasco_sim.perception.backbones import (
        DEFAULT_DISTANCE_THRESHOLD,
        PROCEDURAL_DISTANCE_THRESHOLD,
    )

    assert choose_distance_threshold(FSCILSettings(distance_threshold=2.5)) == (2.5, "given")
    D, source = choose_distance_threshold(FSCILSettings(dataset="grocery", backbone="mobilenet_v2"))
    assert (D, source) == (DEFAULT_DISTANCE_THRESHOLD["mobilenet_v2"], "calibrated default")
    D, _ = choose_distance_threshold(FSCILSettings(dataset="procedural", backbone="mobilenet_v2"))
    assert D == PROCEDURAL_DISTANCE_THRESHOLD["mobilenet_v2"]
    # resnet18 has no table entry: D is calibrated on the train features (scale-relative grid)
    feats = _blobs()
    D, source = choose_distance_threshold(FSCILSettings(backbone="resnet18"), feats)
    assert source == "calibrated on the train split" and 0 < D < 20
    with pytest.raises(FiascoError, match="no default D for backbone resnet18"):
        choose_distance_threshold(FSCILSettings(backbone="resnet18"))


def test_run_fscil_rejects_more_ways_than_classes():
    with pytest.raises(FiascoError, match=r"ways \(7\) exceeds the number of classes \(6\)"):
        run_fscil(
            _blobs(), {"memo": lambda rs: _Memorise()}, ways=7, shots=2, seeds=[0], progress=False
        )
