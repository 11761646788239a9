"""CIFAR-100 in its python pickle format (``train``, ``test``, ``meta`` in one directory)."""

from __future__ import annotations

import os
import pickle
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fiasco_sim.datasets.base import ArrayImages, file_digest
from fiasco_sim.errors import FiascoError, MissingResourceError

CIFAR_SPLITS = ("train", "test")


def _unpickle(path: Path) -> dict[str, Any]:  # the pickle's arrays and lists, as stored
    if not path.is_file():
        raise MissingResourceError(f"CIFAR-100 file not found: {path}")
    try:
        with open(path, "rb") as fh:
            obj = pickle.load(fh, encoding="latin1")
    except (pickle.UnpicklingError, EOFError, ValueError) as exc:
        raise FiascoError(f"{path}: not a CIFAR-100 pickle ({exc})") from exc
    if not isinstance(obj, dict):
        raise FiascoError(f"{path}: not a CIFAR-100 pickle (a {type(obj).__name__}, not a dict)")
    return {k.decode() if isinstance(k, bytes) else k: v for k, v in obj.items()}


def _names(values: Iterable[object]) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def load_cifar100(root: str | os.PathLike[str], split: str = "train") -> ArrayImages:
    """Load a split of CIFAR-100 (``root/{train,test,meta}``; ``data`` rows of 3072 uint8, CHW)."""
    if split not in CIFAR_SPLITS:
        raise FiascoError(f"unknown CIFAR-100 split {split!r}; known: {', '.join(CIFAR_SPLITS)}")
    base = Path(root).expanduser()
    if (base / "cifar-100-python").is_dir() and not (base / "meta").exists():
        base = base / "cifar-100-python"
    if not base.is_dir():
        raise MissingResourceError(f"CIFAR-100 directory not found: {base}")
    meta = _unpickle(base / "meta")
    part = _unpickle(base / split)
    try:
        data = np.asarray(part["data"], dtype=np.uint8)
        fine = np.asarray(part["fine_labels"], dtype=np.int64)
        coarse = np.asarray(part["coarse_labels"], dtype=np.int64)
        fine_names = _names(meta["fine_label_names"])
        coarse_names = _names(meta["coarse_label_names"])
    except KeyError as exc:
        raise FiascoError(f"{base}: CIFAR-100 pickle lacks the key {exc.args[0]!r}") from exc
    if data.ndim != 2 or data.shape[1] != 3072:
        raise FiascoError(f"{base / split}: 'data' must be (n, 3072) uint8 rows, got {data.shape}")
    if fine.shape != (data.shape[0],) or coarse.shape != (data.shape[0],):
        raise FiascoError(
            f"{base / split}: {data.shape[0]} images but {fine.size} fine / "
            f"{coarse.size} coarse labels"
        )
    images = np.ascontiguousarray(data.reshape(-1, 3, 32, 32).transpose(0, 2, 3, 1))
    key = f"cifar100:{base.resolve()}:{split}:{file_digest(base / split)}"
    return ArrayImages(images, fine, coarse, fine_names, coarse_names, key)
