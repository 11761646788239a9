"""`LabelledImages`: the one dataset type every stage consumes (images + fine/coarse labels)."""

from __future__ import annotations

import abc
import hashlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from fiasco_sim.errors import FiascoError, MissingResourceError


@runtime_checkable
class HasImagePaths(Protocol):
    """A dataset that knows the file of each image (:class:`FolderImages`, a subset of one)."""

    @property
    def paths(self) -> Sequence[Path]: ...


class LabelledImages(abc.ABC):
    """A labelled image collection: ``len()``, ``load(i)`` and parallel label arrays.

    ``labels`` are fine class ids (int64), ``coarse_labels`` their coarse ids; ``class_names[k]``
    names fine id ``k`` and ``coarse_names[c]`` coarse id ``c``. ``cache_key`` identifies the
    content (source, root, split, list hash), so feature banks can be cached by it.
    """

    def __init__(
        self,
        labels: Sequence[int] | np.ndarray,
        coarse_labels: Sequence[int] | np.ndarray,
        class_names: Sequence[str],
        coarse_names: Sequence[str],
        cache_key: str,
    ) -> None:
        self.labels = np.asarray(labels, dtype=np.int64).reshape(-1)
        self.coarse_labels = np.asarray(coarse_labels, dtype=np.int64).reshape(-1)
        if self.labels.shape != self.coarse_labels.shape:
            raise FiascoError(
                f"labels ({self.labels.size}) and coarse_labels ({self.coarse_labels.size}) "
                "differ in length"
            )
        self.class_names = tuple(str(n) for n in class_names)
        self.coarse_names = tuple(str(n) for n in coarse_names)
        if self.labels.size and (
            self.labels.min() < 0 or self.labels.max() >= len(self.class_names)
        ):
            raise FiascoError(
                f"fine labels must lie in [0, {len(self.class_names)}), "
                f"got {self.labels.min()}..{self.labels.max()}"
            )
        if self.coarse_labels.size and (
            self.coarse_labels.min() < 0 or self.coarse_labels.max() >= len(self.coarse_names)
        ):
            raise FiascoError(f"coarse labels must lie in [0, {len(self.coarse_names)})")
        self.cache_key = str(cache_key)

    def __len__(self) -> int:
        return int(self.labels.size)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.cache_key!r}, n={len(self)}, "
            f"classes={len(self.class_names)})"
        )

    @property
    def n_classes(self) -> int:
        """Number of fine class names (ids ``0..n_classes-1``; some may have no images here)."""
        return len(self.class_names)

    def load(self, i: int) -> np.ndarray:
        """Image ``i`` as uint8 ``(H, W, 3)`` RGB."""
        n = len(self)
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool):
            raise FiascoError(f"image index must be an integer, got {type(i).__name__}")
        if not -n <= i < n:
            raise FiascoError(f"image index {i} out of range for {n} images of {self.cache_key}")
        return self._load(int(i) % n)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self._load(i)

    @abc.abstractmethod
    def _load(self, i: int) -> np.ndarray:
        """Load image ``i`` (already range-checked)."""

    def subset(self, indices: Sequence[int] | np.ndarray) -> LabelledImages:
        """The images at ``indices`` (same class names; the cache key records which)."""
        idx = np.asarray(indices)
        if idx.dtype == bool:
            if idx.shape != (len(self),):
                raise FiascoError(
                    f"boolean subset mask must have length {len(self)}, got {idx.shape}"
                )
            idx = np.flatnonzero(idx)
        idx = idx.astype(np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise FiascoError(
                f"subset indices must lie in [0, {len(self)}), got {idx.min()}..{idx.max()}"
            )
        return SubsetImages(self, idx)


class SubsetImages(LabelledImages):
    """A view of some images of a parent dataset (indices into it)."""

    def __init__(self, parent: LabelledImages, indices: np.ndarray) -> None:
        digest = hashlib.sha256(indices.astype("<i8").tobytes()).hexdigest()[:16]
        super().__init__(
            parent.labels[indices],
            parent.coarse_labels[indices],
            parent.class_names,
            parent.coarse_names,
            f"{parent.cache_key}|subset={digest}",
        )
        self.parent = parent
        self.indices = indices

    def _load(self, i: int) -> np.ndarray:
        return self.parent._load(int(self.indices[i]))

    @property
    def paths(self) -> list[Path]:
        """File paths of the images, when the parent has them."""
        parent_paths = self.parent.paths if isinstance(self.parent, HasImagePaths) else None
        if parent_paths is None:
            raise AttributeError("paths")
        return [parent_paths[int(j)] for j in self.indices]


class ArrayImages(LabelledImages):
    """Images held in memory as a uint8 ``(n, H, W, 3)`` array (e.g. CIFAR-100)."""

    def __init__(
        self, images: np.ndarray, labels, coarse_labels, class_names, coarse_names, cache_key: str
    ) -> None:
        images = np.asarray(images)
        if images.dtype != np.uint8 or images.ndim != 4 or images.shape[-1] != 3:
            raise FiascoError(
                f"images must be uint8 (n, H, W, 3), got {images.dtype} {images.shape}"
            )
        super().__init__(labels, coarse_labels, class_names, coarse_names, cache_key)
        if images.shape[0] != len(self):
            raise FiascoError(f"{images.shape[0]} images but {len(self)} labels")
        self.images = images

    def _load(self, i: int) -> np.ndarray:
        return self.images[i]


class FileImages(LabelledImages):
    """Images read from files (jpg/png) on demand; ``paths[i]`` is image ``i``."""

    def __init__(
        self,
        paths: Sequence[Path],
        labels,
        coarse_labels,
        class_names,
        coarse_names,
        cache_key: str,
    ) -> None:
        super().__init__(labels, coarse_labels, class_names, coarse_names, cache_key)
        self.paths = [Path(p) for p in paths]
        if len(self.paths) != len(self):
            raise FiascoError(f"{len(self.paths)} image paths but {len(self)} labels")

    def _load(self, i: int) -> np.ndarray:
        return read_rgb(self.paths[i])


def read_rgb(path: Path) -> np.ndarray:
    """Read an image file as uint8 RGB; a missing or unreadable file is a one-line error."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        if not Path(path).is_file():
            raise MissingResourceError(f"image file not found: {path}")
        raise MissingResourceError(f"image file unreadable (not a jpg/png?): {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def file_digest(path: Path, n: int = 16) -> str:
    """Short sha256 of a file's bytes (for cache keys of list files)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:n]


class ConcatImages(LabelledImages):
    """Several datasets with the same class names, one after another (e.g. pooled official
    splits)."""

    def __init__(self, parts: Sequence[LabelledImages]) -> None:
        parts = list(parts)
        if not parts:
            raise FiascoError("nothing to concatenate")
        first = parts[0]
        for p in parts[1:]:
            if p.class_names != first.class_names or p.coarse_names != first.coarse_names:
                raise FiascoError(
                    f"cannot concatenate {p.cache_key} and {first.cache_key}: class names differ"
                )
        super().__init__(
            np.concatenate([p.labels for p in parts]),
            np.concatenate([p.coarse_labels for p in parts]),
            first.class_names,
            first.coarse_names,
            "+".join(p.cache_key for p in parts),
        )
        self.parts = parts
        self._starts = np.cumsum([0] + [len(p) for p in parts])

    def _load(self, i: int) -> np.ndarray:
        k = int(np.searchsorted(self._starts, i, side="right") - 1)
        return self.parts[k]._load(i - int(self._starts[k]))
