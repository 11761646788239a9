"""On-disk cache of backbone features of rendered crops, so sweeps do not re-render/re-extract.

An entry is keyed by everything that produced it: task / scene seed, item id, the camera pose
bucket (robot pose and head angles quantised), the crop settings, and the backbone with the
hash of its weights. The key is hashed into the file name and stored inside the file too; a
stored key that does not match, or a file that cannot be read, is rebuilt. Writes are atomic
(a reader never sees half a file).
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.settings import cache_dir
from fiasco_sim.storage import write_npz

CACHE_VERSION = 1


def pose_bucket(
    pose: Vector, head: Vector = (0.0, 0.0), *, metres: float = 0.1, degrees: float = 10.0
) -> tuple[int, ...]:
    """Quantise a robot pose ``(x, y, yaw)`` and head ``(pan, tilt)`` into integer buckets.

    Positions in steps of ``metres``, angles (radians in) in steps of ``degrees``; yaw and
    pan wrap so that -180° and +180° share a bucket.
    """
    if len(pose) != 3 or len(head) != 2:
        raise FiascoError(
            f"pose_bucket needs pose (x, y, yaw) and head (pan, tilt), got {pose}, {head}"
        )
    if metres <= 0 or degrees <= 0:
        raise FiascoError("pose bucket sizes must be positive")
    x, y, yaw = (float(v) for v in pose)
    pan, tilt = (float(v) for v in head)
    n_turn = max(1, round(360.0 / degrees))

    def ang(a: float, wrap: bool) -> int:
        b = round(math.degrees(a) / degrees)
        return b % n_turn if wrap else b

    return (round(x / metres), round(y / metres), ang(yaw, True), ang(pan, True), ang(tilt, False))


def cache_key(**parts: object) -> str:
    """A stable sha256 of the key parts (JSON with sorted keys; tuples as lists)."""
    try:
        text = json.dumps({"v": CACHE_VERSION, **parts}, sort_keys=True, default=_plain)
    except TypeError as exc:
        raise FiascoError(f"crop cache key part is not serialisable: {exc}") from None
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(o: object) -> object:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, (tuple, np.ndarray)):
        return list(np.asarray(o).tolist()) if isinstance(o, np.ndarray) else list(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


class CropFeatureCache:
    """Feature arrays (plus optional labels/extra arrays) by key, under ``root``.

    ``get_or_compute(parts, compute)`` returns the cached dict of arrays for the key parts,
    or calls ``compute() -> dict[str, ndarray]``, stores and returns it. ``hits``/``misses``
    count what happened (for tests and logs).
    """

    def __init__(self, root: str | Path | None = None, enabled: bool = True) -> None:
        self.root = Path(root) if root is not None else cache_dir() / "crop_features"
        self.enabled = enabled
        self.hits = 0
        self.misses = 0

    def path_for(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.npz"

    def load(self, parts: Mapping[str, object]) -> dict[str, np.ndarray] | None:
        """The stored arrays for ``parts``, or None when absent, corrupt or stale (then removed)."""
        key = cache_key(**parts)
        path = self.path_for(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                stored = str(data["__key__"])
                arrays = {k: data[k] for k in data.files if k != "__key__"}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
            path.unlink(missing_ok=True)
            return None
        if stored != key:
            path.unlink(missing_ok=True)
            return None
        return arrays

    def store(self, parts: Mapping[str, object], arrays: Mapping[str, np.ndarray]) -> None:
        """Write ``arrays`` for ``parts`` atomically."""
        if "__key__" in arrays:
            raise FiascoError("'__key__' is reserved in crop cache entries")
        key = cache_key(**parts)
        write_npz(
            self.path_for(key),
            __key__=np.asarray(key),
            **{k: np.asarray(v) for k, v in arrays.items()},
        )

    def get_or_compute(
        self, parts: Mapping[str, object], compute: Callable[[], Mapping[str, np.ndarray]]
    ) -> dict[str, np.ndarray]:
        """Cached arrays for ``parts``; computed (and stored) on a miss."""
        if self.enabled:
            found = self.load(parts)
            if found is not None:
                self.hits += 1
                return found
        self.misses += 1
        arrays = {k: np.asarray(v) for k, v in compute().items()}
        if self.enabled:
            self.store(parts, arrays)
        return arrays
