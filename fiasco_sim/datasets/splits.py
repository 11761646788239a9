"""Splits: the paper's 90:10 stratified train/test split and held-out validation parts."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fiasco_sim.datasets.base import ConcatImages, LabelledImages
from fiasco_sim.errors import FiascoError
from fiasco_sim.seeding import SeedLike, as_generator


def stratified_split(
    labels: Sequence[int] | np.ndarray, test_fraction: float = 0.1, rng: SeedLike = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(train, test)`` with ``test_fraction`` of every class in the test part.

    Each class with >= 2 samples has at least one sample in each part; a single-sample class
    stays in train. Deterministic for an int seed; both index arrays are sorted.
    """
    y = np.asarray(labels)
    if y.ndim != 1:
        raise FiascoError(f"labels must be 1-D, got shape {y.shape}")
    if isinstance(test_fraction, bool) or not 0.0 < float(test_fraction) < 1.0:
        raise FiascoError(f"test_fraction must lie strictly between 0 and 1, got {test_fraction!r}")
    gen = as_generator(rng)
    test: list[np.ndarray] = []
    for c in np.unique(y):
        idx = np.flatnonzero(y == c)
        n = idx.size
        if n < 2:
            continue
        k = int(min(max(round(n * float(test_fraction)), 1), n - 1))
        test.append(gen.choice(idx, size=k, replace=False))
    test_idx = np.sort(np.concatenate(test)) if test else np.zeros(0, np.int64)
    mask = np.ones(y.size, bool)
    mask[test_idx] = False
    return np.flatnonzero(mask).astype(np.int64), test_idx.astype(np.int64)


def split_dataset(
    ds: LabelledImages, test_fraction: float = 0.1, rng: SeedLike = 0
) -> tuple[LabelledImages, LabelledImages]:
    """``ds`` split into stratified ``(train, test)`` subsets (see :func:`stratified_split`)."""
    tr, te = stratified_split(ds.labels, test_fraction, rng)
    return ds.subset(tr), ds.subset(te)


def holdout_validation(
    train: LabelledImages, fraction: float = 0.1, rng: SeedLike = 0
) -> tuple[LabelledImages, LabelledImages]:
    """A training set split into ``(fit, validation)``: the validation part is stratified."""
    return split_dataset(train, fraction, rng)


def paper_split(
    parts: Sequence[LabelledImages], test_fraction: float = 0.1, seed: int = 0
) -> tuple[LabelledImages, LabelledImages]:
    """The paper's protocol: pool the official splits, then a 90:10 stratified train/test split."""
    pooled = parts[0] if len(parts) == 1 else ConcatImages(parts)
    return split_dataset(pooled, test_fraction, seed)
