"""Calibrate D in the episode regime: examples arrive 5–9 at a time, classes come back.

:func:`calibrate_threshold` (one increment per class group) tests a regime the robot never
sees. In an episode the learner starts from a small uneven set and then, every interval,
receives a few *collections* — 5–9 examples of one class each, classes drawn again and
again — so clusters grow by revisits. :func:`episode_regime_tradeoff` replays that stream
offline on a feature bank (no simulation): the same seeded stream for every D, photos
handed out once, accuracy on held-out data after every interval. Per D it reports average
incremental accuracy, the memory of the learned state, the mean cluster weight, the share of
singleton clusters and the train time per update; :func:`choose_threshold` then picks the
largest D within ``tolerance`` of the best accuracy (fewest clusters for the accuracy).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fiasco_sim.contracts import HasClusterSpace, StoresTrainingData
from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.validation import check_features, check_labels
from fiasco_sim.seeding import derive_rng


@dataclass(frozen=True)
class EpisodeStream:
    """The batches of one offline episode: the initial set, then one batch per interval."""

    batches: tuple[tuple[np.ndarray, np.ndarray], ...]


def episode_stream(
    X: np.ndarray,
    y: np.ndarray,
    seed: int,
    *,
    n_intervals: int = 30,
    collections_per_interval: tuple[int, int] = (4, 9),
    examples: tuple[int, int] = (5, 9),
    initial_weights: tuple[int, int] = (1, 10),
) -> EpisodeStream:
    """A seeded episode-like stream over ``(X, y)``: the published uneven initial set (one
    example per class in all), then ``n_intervals`` batches of a random number of collections,
    each 5–9 examples of a uniformly drawn class (revisits allowed); photos are used once."""
    from fiasco_sim.experiment.paper import published_initial_counts

    X = check_features(X)
    y = check_labels(y, X.shape[0])
    rng = derive_rng(seed, "episode_regime", "stream")
    classes = np.unique(y)
    pools = {int(c): list(rng.permutation(np.flatnonzero(y == c))) for c in classes}

    def take(c: int, n: int) -> list[int]:
        got, pools[c] = pools[c][:n], pools[c][n:]
        return got

    counts = published_initial_counts(classes.size, classes.size, rng, initial_weights)
    rows = [r for c, n in zip(classes, counts, strict=True) for r in take(int(c), int(n))]
    batches = [(X[rows], y[rows])]
    for _ in range(n_intervals):
        rows = []
        for _ in range(
            int(rng.integers(collections_per_interval[0], collections_per_interval[1] + 1))
        ):
            open_classes = [c for c in pools if pools[c]]
            if not open_classes:
                break
            c = int(rng.choice(open_classes))
            rows += take(c, int(rng.integers(examples[0], examples[1] + 1)))
        if rows:
            batches.append((X[rows], y[rows]))
    return EpisodeStream(tuple(batches))


@runtime_checkable
class ReportsSize(Protocol):
    """A learner that reports its model's size in bytes (the batch SVM's ``nbytes``)."""

    @property
    def nbytes(self) -> int: ...


def replay(
    learner: object, stream: EpisodeStream, X_val: np.ndarray, y_val: np.ndarray
) -> dict[str, float]:
    """Feed ``stream`` to ``learner`` (partial_fit per batch); accuracy after every batch counts
    unseen validation classes as wrong. Returns the summary row (no D in it)."""
    acc, times = [], []
    for Xb, yb in stream.batches:
        t0 = time.perf_counter()
        learner.partial_fit(Xb, yb)  # type: ignore[attr-defined]
        times.append(time.perf_counter() - t0)
        acc.append(float(np.mean(learner.predict(X_val) == y_val)))  # type: ignore[attr-defined]
    row = {
        "average_incremental_accuracy": float(np.mean(acc)),
        "final_accuracy": acc[-1],
        "train_time_per_update_s": float(np.mean(times[1:] if len(times) > 1 else times)),
        "nbytes": float(learner.nbytes if isinstance(learner, ReportsSize) else 0),
    }
    space = learner.cluster_space_ if isinstance(learner, HasClusterSpace) else None
    if space is not None and space.n_clusters:
        weights = np.concatenate([space.clusters_of(c)[1] for c in space.classes])
        row.update(
            n_clusters=float(weights.size),
            mean_cluster_weight=float(weights.mean()),
            singleton_fraction=float(np.mean(weights == 1)),
        )
    if isinstance(learner, StoresTrainingData):
        row["stored_vectors"] = float(learner.X_.shape[0])
    return row


def episode_regime_tradeoff(
    X: np.ndarray,
    y: np.ndarray,
    X_val: np.ndarray,
    y_val: np.ndarray,
    grid: Sequence[float],
    make: Callable[[float], object],
    seeds: Sequence[int] = (0,),
    **stream_options: object,
) -> list[dict[str, float]]:
    """One row per (D, seed): ``make(D)`` builds a fresh learner, replayed on the seed's stream."""
    if not grid or min(grid) <= 0:
        raise FiascoError(f"the D grid must hold positive values, got {list(grid)}")
    rows = []
    for seed in seeds:
        stream = episode_stream(X, y, int(seed), **stream_options)  # type: ignore[arg-type]
        for d in grid:
            row = replay(make(float(d)), stream, X_val, y_val)
            rows.append({"D": float(d), "seed": float(seed), **row})
    return rows


def choose_threshold(rows: Sequence[dict[str, float]], tolerance: float = 0.01) -> float:
    """The largest D whose seed-mean average incremental accuracy is within ``tolerance`` of the
    best."""
    ds = sorted({r["D"] for r in rows})
    if not ds:
        raise FiascoError("no rows to choose D from")
    mean = {
        d: float(np.mean([r["average_incremental_accuracy"] for r in rows if r["D"] == d]))
        for d in ds
    }
    best = max(mean.values())
    return max(d for d in ds if mean[d] >= best - tolerance)
