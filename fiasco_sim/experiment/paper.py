"""The published protocol's choices (docs/reproduction.md), as small seeded functions.

Each follows the published code (github chrismcclurg/FSCIL-ACS, ``minecraft/main.py`` and
``minecraft/models/malmo/malmo_functions.py``; ``pepper/models/cbcl/cbcl_init.py`` for the
real-robot run) and is switched on by one ``[protocol]`` setting, so each can be switched
back alone: the uneven initial counts (``initial_set = "published"``), the pooled 90:10 split
(``split = "pooled_90_10"``) and the empty spare containers (``spare_containers = "empty"``).
"""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.errors import FiascoError

POOLED_TEST_FRACTION = 0.10


def published_initial_counts(
    n_classes: int,
    total: int,
    rng: np.random.Generator,
    weights: tuple[int, int] = (1, 10),
    bonus: int = 0,
) -> np.ndarray:
    """Initial examples per class, spread unevenly as the published code does.

    Class c gets a weight w_c drawn uniformly from ``weights`` (inclusive), then the count
    rint(w_c / Σw · total) (half to even); while the counts sum to more than ``total`` a
    random class loses one if it has more than one (the published loop), while less a random
    class gains one. Then every class gets ``bonus`` more (1 in the published real-robot code,
    so that every class is seen at the start). Most classes start with 0–2 examples.
    """
    if n_classes < 1:
        raise FiascoError(f"the initial set needs at least one class, got {n_classes}")
    if total < 0 or bonus < 0:
        raise FiascoError(f"initial total and bonus must be >= 0, got {total}, {bonus}")
    lo, hi = weights
    w = rng.integers(lo, hi + 1, size=n_classes).astype(np.float64)
    counts = np.rint(w / w.sum() * total).astype(np.int64)
    if total < n_classes and counts.sum() > total and np.all(counts <= 1):
        counts[:] = 0
        counts[rng.choice(n_classes, size=total, replace=False)] = 1
    while counts.sum() != total:
        ix = int(rng.integers(n_classes))
        if counts.sum() > total:
            if counts[ix] > 1:
                counts[ix] -= 1
        else:
            counts[ix] += 1
    return counts + int(bonus)


def pooled_split(
    train_X: np.ndarray,
    train_y: np.ndarray,
    test_X: np.ndarray,
    test_y: np.ndarray,
    rng: np.random.Generator,
    test_fraction: float = POOLED_TEST_FRACTION,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All photos of a class pooled (train and test split), then a stratified split per class.

    Each class keeps ⌈test_fraction · n⌉ of its n pooled photos for testing (scikit-learn's
    ``train_test_split`` rounding, as in the published code; at least one stays for training).
    Returns ``(train_X, train_y, test_X, test_y)``; train and test are disjoint.
    """
    X = np.concatenate([np.asarray(train_X), np.asarray(test_X)])
    y = np.concatenate([np.asarray(train_y), np.asarray(test_y)])
    is_test = np.zeros(y.size, dtype=bool)
    for c in np.unique(y):
        rows = np.flatnonzero(y == c)
        if rows.size < 2:
            continue
        n_test = min(max(1, math.ceil(test_fraction * rows.size)), rows.size - 1)
        is_test[rng.choice(rows, size=n_test, replace=False)] = True
    return X[~is_test], y[~is_test], X[is_test], y[is_test]


def spare_container_mask(classes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Which containers are spare: for a class with several containers, all but one (seeded).

    The published map has one container per class and leaves the other slots empty; this
    world fills them with second containers of some classes, which ``spare_containers =
    "empty"`` keeps empty (never stocked, so never offered).
    """
    classes = np.asarray(classes)
    spare = np.zeros(classes.size, dtype=bool)
    for c in np.unique(classes):
        rows = np.flatnonzero(classes == c)
        if rows.size > 1:
            keep = int(rng.choice(rows))
            spare[rows[rows != keep]] = True
    return spare
