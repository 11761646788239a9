"""Threshold calibration on synthetic features: a sensible D, a complete table, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.errors import FiascoError
from fiasco_sim.learning import SyntheticFeatures, calibrate_threshold
from fiasco_sim.learning.calibration import median_nearest_neighbour_distance


def data() -> tuple[np.ndarray, np.ndarray]:
    gen = SyntheticFeatures(
        n_classes=10, dim=32, fine_scale=1.0, spread=0.7, nuisance_rank=3, seed=3
    )
    return gen.dataset(20, np.random.default_rng(0))


def test_calibration_returns_grid_table_and_best_threshold() -> None:
    X, y = data()
    result = calibrate_threshold(
        X, y, relative_grid=(0.25, 1.0, 4.0, 50.0), n_increments=3, n_pseudo=10
    )
    assert [row["relative"] for row in result.table] == pytest.approx([0.25, 1.0, 4.0, 50.0])
    accuracies = [row["accuracy"] for row in result.table]
    chosen = next(row for row in result.table if row["threshold"] == result.threshold)
    assert chosen["accuracy"] == max(accuracies)
    clusters = [row["clusters"] for row in result.table]
    assert clusters == sorted(clusters, reverse=True)  # larger D, fewer clusters
    assert clusters[-1] == 10  # far above the feature scale: one cluster per class
    assert all(0.0 <= a <= 1.0 for a in accuracies) and max(accuracies) > 0.5
    assert "val_acc" in result.format_table()
    again = calibrate_threshold(
        X, y, relative_grid=(0.25, 1.0, 4.0, 50.0), n_increments=3, n_pseudo=10
    )
    assert again == result  # deterministic for a seed


def test_absolute_grid_and_reference_distance() -> None:
    X, y = data()
    result = calibrate_threshold(X, y, grid=[1e6], n_increments=2, n_pseudo=5)
    assert result.threshold == 1e6 and len(result.table) == 1
    ref = median_nearest_neighbour_distance(X, y)
    assert 0.5 * ref < result.reference_distance < 1.5 * ref


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"grid": [0.0, 1.0]}, "positive"),
        ({"validation_fraction": 1.0}, "validation_fraction"),
        ({"n_increments": 0}, "n_increments"),
    ],
)
def test_calibration_errors(kwargs: dict, message: str) -> None:
    X, y = data()
    with pytest.raises(FiascoError, match=message):
        calibrate_threshold(X, y, **kwargs)


def test_calibration_needs_two_classes() -> None:
    with pytest.raises(FiascoError, match="at least 2 classes"):
        calibrate_threshold(np.ones((5, 3)), np.zeros(5, int))
