"""Feature banks: backbone features of a whole dataset, cached on disk by what produced them.

The cache key is everything that determines the numbers: the backbone (name, weights sha256,
feature size, input size, preprocessing) and the dataset's ``cache_key`` (source, root, split,
list contents). Its sha256 names the file and the key itself is stored inside it, so a
renamed, stale, truncated or otherwise damaged file is detected on load and rebuilt (with a
warning). Files are written atomically: a cache file is complete or absent.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.storage import write_npz

if TYPE_CHECKING:
    from fiasco_sim.perception.backbones import ImageSource

#: Bump when the file layout or the meaning of the stored arrays changes.
FORMAT_VERSION = 1


class _Dataset(Protocol):
    labels: np.ndarray
    cache_key: str

    def __len__(self) -> int: ...

    def load(self, i: int) -> np.ndarray: ...


class _Backbone(Protocol):
    name: str
    dim: int
    input_size: int
    weights_hash: str

    @property
    def preprocessing(self) -> dict[str, object]: ...

    def extract(
        self,
        images: ImageSource | Sequence[np.ndarray],
        batch_size: int = 32,
        progress: bool = False,
    ) -> np.ndarray: ...


class CacheWarning(UserWarning):
    """A feature-cache file was unusable and is being rebuilt."""


def bank_key(dataset: _Dataset, backbone: _Backbone) -> dict[str, object]:
    """The full description of a feature bank (stored in the file, hashed into its name)."""
    return {
        "format": FORMAT_VERSION,
        "backbone": backbone.name,
        "weights_sha256": backbone.weights_hash,
        "dim": int(backbone.dim),
        "input_size": int(backbone.input_size),
        "preprocessing": backbone.preprocessing,
        "dataset": dataset.cache_key,
        "n": len(dataset),
    }


def bank_path(
    dataset: _Dataset, backbone: _Backbone, cache_dir: str | os.PathLike[str] | None = None
) -> Path:
    """Where the feature bank of ``dataset`` under ``backbone`` lives."""
    from fiasco_sim.settings import cache_dir as default_cache_dir

    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    digest = hashlib.sha256(_key_text(bank_key(dataset, backbone)).encode()).hexdigest()[:24]
    return base / "features" / f"{backbone.name}-{digest}.npz"


def _key_text(key: dict[str, object]) -> str:
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def _read(
    path: Path, key_text: str, n: int, dim: int, labels: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | str:
    """The cached arrays, or a string saying why the file is unusable."""
    try:
        with np.load(path, allow_pickle=False) as data:
            stored_key = str(data["key"])
            X = np.asarray(data["X"])
            y = np.asarray(data["y"])
    except Exception as exc:  # zip/npy/pickle errors of a truncated or foreign file
        return f"unreadable ({type(exc).__name__})"
    if stored_key != key_text:
        return "its stored key does not match"
    if X.dtype != np.float32 or X.shape != (n, dim) or y.dtype != np.int64 or y.shape != (n,):
        return f"wrong array shapes {X.shape}/{y.shape}"
    if not np.array_equal(y, labels):
        return "its labels differ from the dataset's"
    if not np.isfinite(X).all():
        return "it holds non-finite features"
    return X, y


def feature_bank(
    dataset: _Dataset,
    backbone: _Backbone,
    *,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    batch_size: int = 32,
) -> tuple[np.ndarray, np.ndarray]:
    """Features ``X`` (float32, (n, dim)) and fine labels ``y`` (int64, (n,)) of ``dataset``.

    Read from the cache when a valid file exists; otherwise extracted (tqdm progress bar when
    ``progress``) and written atomically under ``cache_dir`` (default
    ``settings.cache_dir()``). A damaged or mismatching cache file is rebuilt with a
    :class:`CacheWarning`.
    """
    key_text = _key_text(bank_key(dataset, backbone))
    path = bank_path(dataset, backbone, cache_dir)
    n, dim = len(dataset), int(backbone.dim)
    labels = np.asarray(dataset.labels, dtype=np.int64)
    if path.exists():
        cached = _read(path, key_text, n, dim, labels)
        if not isinstance(cached, str):
            return cached
        warnings.warn(
            f"feature cache {path} is unusable ({cached}); rebuilding it",
            CacheWarning,
            stacklevel=2,
        )
    X = np.asarray(
        backbone.extract(dataset, batch_size=batch_size, progress=progress), dtype=np.float32
    )
    if X.shape != (n, dim):
        raise FiascoError(
            f"backbone {backbone.name} returned features of shape {X.shape}, expected {(n, dim)}"
        )
    if not np.isfinite(X).all():
        raise FiascoError(
            f"backbone {backbone.name} produced non-finite features for {dataset.cache_key}"
        )
    write_npz(path, X=X, y=labels.copy(), key=np.array(key_text))
    return X, labels.copy()
