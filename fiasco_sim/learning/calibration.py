"""Choose the Agg-Var distance threshold D by validation on held-out training data.

D lives in feature units, so it does not transfer between backbones (the paper's D = 15 is for
512-d ResNet-34 features). The grid is relative to a scale of the features themselves: the
median distance from a training vector to its nearest other vector of the same class.
Below that scale nearly every vector is its own cluster (FIASco then replays singletons, i.e.
the data); far above it each class collapses to one Gaussian.

Procedure: a seeded stratified split holds out ``validation_fraction`` of every class; the
classes are dealt into ``n_increments`` seeded groups that arrive one after another (so the
pseudo-exemplars of old classes are what is being tested); after the last increment the
validation accuracy over all classes is recorded for every D of the grid. The chosen D has the
best accuracy; ties (within ``tolerance``) go to the larger D — fewer clusters, less memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning.fiasco import FIAScoClassifier
from fiasco_sim.learning.validation import check_features, check_labels
from fiasco_sim.seeding import derive_rng

DEFAULT_RELATIVE_GRID = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0)


@dataclass(frozen=True)
class ThresholdCalibration:
    """The chosen D, the feature scale it was measured against, and one row per grid value."""

    threshold: float
    reference_distance: float
    table: tuple[dict[str, float], ...]

    def format_table(self) -> str:
        """The grid as a small text table (D, D/reference, validation accuracy, clusters)."""
        lines = ["      D   D/ref  val_acc  clusters"]
        for row in self.table:
            mark = " *" if row["threshold"] == self.threshold else ""
            lines.append(
                f"{row['threshold']:7.3f} {row['relative']:6.2f} {row['accuracy']:8.4f} "
                f"{int(row['clusters']):9d}{mark}"
            )
        return "\n".join(lines)


def median_nearest_neighbour_distance(
    X: np.ndarray, y: np.ndarray, max_per_class: int = 200
) -> float:
    """Median over vectors of the distance to the nearest other vector of the same class."""
    dists = []
    for c in np.unique(y):
        Xc = X[y == c][:max_per_class]
        if Xc.shape[0] < 2:
            continue
        sq = (Xc * Xc).sum(1)
        d2 = sq[:, None] + sq[None, :] - 2 * Xc @ Xc.T
        np.fill_diagonal(d2, np.inf)
        dists.append(np.sqrt(np.maximum(d2.min(1), 0.0)))
    if not dists:
        raise FiascoError(
            "threshold calibration needs at least one class with 2 or more training vectors"
        )
    return float(np.median(np.concatenate(dists)))


def calibrate_threshold(
    X: object,
    y: object,
    grid: Sequence[float] | None = None,
    *,
    relative_grid: Sequence[float] = DEFAULT_RELATIVE_GRID,
    validation_fraction: float = 0.2,
    n_increments: int = 5,
    n_pseudo: int = 40,
    C: float = 1.0,
    random_state: int = 0,
    tolerance: float = 0.0,
    progress: bool = False,
) -> ThresholdCalibration:
    """Pick D for FIASco on ``(X, y)`` (training features) by held-out validation accuracy.

    ``grid`` gives absolute D values; otherwise ``relative_grid`` × the median same-class
    nearest-neighbour distance of the training part.
    """
    X = check_features(X)
    y = check_labels(y, X.shape[0])
    if not 0.0 < validation_fraction < 1.0:
        raise FiascoError(f"validation_fraction must lie in (0, 1), got {validation_fraction}")
    classes = np.unique(y)
    if classes.size < 2:
        raise FiascoError("threshold calibration needs at least 2 classes")
    if n_increments < 1:
        raise FiascoError(f"n_increments must be >= 1, got {n_increments}")
    rng = derive_rng(random_state, "calibration", "split")
    is_val = np.zeros(y.size, dtype=bool)
    for c in classes:
        idx = np.flatnonzero(y == c)
        n_val = int(round(validation_fraction * idx.size))
        if idx.size >= 2:
            n_val = min(max(n_val, 1), idx.size - 1)
            is_val[rng.choice(idx, n_val, replace=False)] = True
    X_train, y_train, X_val, y_val = X[~is_val], y[~is_val], X[is_val], y[is_val]
    if X_val.shape[0] == 0:
        raise FiascoError(
            "threshold calibration needs classes with 2 or more examples to hold some out"
        )
    reference = median_nearest_neighbour_distance(X_train, y_train)
    if grid is None:
        if reference <= 0:
            raise FiascoError(
                "training vectors of each class coincide; give an absolute grid of D values"
            )
        grid = [r * reference for r in relative_grid]
    grid = sorted(float(d) for d in grid)
    if not grid or grid[0] <= 0:
        raise FiascoError(f"the D grid must hold positive values, got {grid}")
    groups = np.array_split(
        derive_rng(random_state, "calibration", "increments").permutation(classes), n_increments
    )
    rows = []
    for d in tqdm(grid, desc="calibrating D", disable=not progress):
        learner = FIAScoClassifier(
            distance_threshold=d, n_pseudo=n_pseudo, C=C, random_state=random_state
        )
        for group in groups:
            mask = np.isin(y_train, group)
            if mask.any():
                learner.partial_fit(X_train[mask], y_train[mask])
        rows.append(
            {
                "threshold": d,
                "relative": d / reference if reference > 0 else float("nan"),
                "accuracy": float(learner.score(X_val, y_val)),
                "clusters": float(learner.cluster_space_.n_clusters),
            }
        )
    best = max(r["accuracy"] for r in rows)
    chosen = max(r["threshold"] for r in rows if r["accuracy"] >= best - tolerance)
    return ThresholdCalibration(threshold=chosen, reference_distance=reference, table=tuple(rows))
