"""Synthetic CNN-like feature vectors for tests, calibration checks and the learner benchmark.

Structure mimics ReLU-pooled ImageNet features of a coarse/fine label hierarchy: every class has
a mean vector (a sparse, non-negative coarse prototype plus a smaller fine offset, so fine
classes of one coarse class are genuinely close), and examples scatter around it with
per-dimension spread before the ReLU. Values are non-negative float32, like pooled features.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.seeding import derive_rng


@dataclass(frozen=True)
class SyntheticFeatures:
    """A generator of labelled feature vectors for ``n_classes`` classes in ``dim`` dimensions."""

    n_classes: int
    dim: int = 1280
    n_coarse: int = 0
    coarse_scale: float = 1.0
    fine_scale: float = 0.18
    spread: float = 1.0
    sparsity: float = 0.6
    nuisance_rank: int = 16
    nuisance_scale: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_classes < 1 or self.dim < 1:
            raise FiascoError(f"n_classes and dim must be >= 1, got {self.n_classes}, {self.dim}")
        if min(self.coarse_scale, self.fine_scale, self.spread, self.nuisance_scale) < 0:
            raise FiascoError("coarse_scale, fine_scale, spread and nuisance_scale must be >= 0")
        if self.nuisance_rank < 0:
            raise FiascoError(f"nuisance_rank must be >= 0, got {self.nuisance_rank}")

    @cached_property
    def class_means(self) -> np.ndarray:
        """The (n_classes, dim) pre-ReLU class means."""
        rng = derive_rng(self.seed, "synthetic", "means")
        n_coarse = self.n_coarse or max(1, self.n_classes // 4)
        active = rng.random((n_coarse, self.dim)) > self.sparsity
        coarse = active * np.abs(rng.normal(0.0, self.coarse_scale, (n_coarse, self.dim)))
        coarse_of = np.arange(self.n_classes) % n_coarse
        fine = rng.normal(0.0, self.fine_scale, (self.n_classes, self.dim))
        return coarse[coarse_of] + fine - 0.2

    @cached_property
    def nuisance_basis(self) -> np.ndarray:
        """The (nuisance_rank, dim) directions of shared within-class variation."""
        rng = derive_rng(self.seed, "synthetic", "nuisance")
        return (
            rng.normal(0.0, 1.0, (self.nuisance_rank, self.dim))
            * (self.coarse_scale / np.sqrt(self.dim))
            * 8.0
        )

    def sample(self, labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Feature vectors (float32, non-negative) for the given class labels."""
        labels = np.asarray(labels, dtype=np.int64)
        if labels.size and (labels.min() < 0 or labels.max() >= self.n_classes):
            raise FiascoError(
                f"labels must lie in [0, {self.n_classes}), got {labels.min()}..{labels.max()}"
            )
        means = self.class_means
        x = means[labels] + rng.normal(0.0, self.spread, (labels.size, self.dim))
        if self.nuisance_rank > 0:
            # Shared low-rank variation (pose, lighting): it makes the within-class spread
            # anisotropic, so a discriminative linear model beats nearest-class-mean.
            z = rng.normal(0.0, self.nuisance_scale, (labels.size, self.nuisance_rank))
            x += z @ self.nuisance_basis
        return np.maximum(x, 0.0).astype(np.float32)

    def dataset(self, n_per_class: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n_per_class`` examples of every class, shuffled: ``(X, y)``."""
        y = np.repeat(np.arange(self.n_classes), n_per_class)
        rng.shuffle(y)
        return self.sample(y, rng), y
