"""Array type aliases every layer may use (numpy only, no other package import)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Vector = Sequence[float] | np.ndarray
"""A point, pose or box given as a tuple / list of floats or a 1-D numpy array."""
