"""Novelty of a feature against what a learner has learned: the distance to the nearest centroid.

Plain numpy, for the perceived field's open-set belief (``fiasco_sim.experiment.perceived``):
FIASco's Agg-Var cluster space opens a new cluster for a vector farther than D from every
centroid of its class, so a view farther than (a multiple of) D from *every* centroid of
*every* class is unlike anything the learner has learned — novel.
"""

from __future__ import annotations

import numpy as np

from fiasco_sim.errors import FiascoError


def nearest_centroid_distance(X: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Euclidean distance of each row of ``X`` (n, d) to its nearest row of ``centroids`` (k, d);
    ``inf`` for every row when there is no centroid."""
    X = np.asarray(X, dtype=np.float64)
    X = X.reshape(0, 0) if X.size == 0 and X.ndim < 2 else np.atleast_2d(X)
    C = np.asarray(centroids, dtype=np.float64)
    if C.size == 0:
        return np.full(X.shape[0], np.inf)
    C = np.atleast_2d(C)
    if X.shape[0] and X.shape[1] != C.shape[1]:
        raise FiascoError(f"features have {X.shape[1]} dimensions but the centroids {C.shape[1]}")
    if X.shape[0] == 0:
        return np.zeros(0)
    # |x - c|^2 = |x|^2 + |c|^2 - 2 x.c, clipped at 0 against rounding
    sq = (X * X).sum(1)[:, None] + (C * C).sum(1)[None, :] - 2.0 * (X @ C.T)
    return np.sqrt(np.maximum(sq.min(axis=1), 0.0))
