"""Where things live: dataset roots, cache directory, thread counts (from the environment)."""

from __future__ import annotations

import os
from pathlib import Path

from fiasco_sim.errors import MissingResourceError

GROCERY_ENV = "FIASCO_GROCERY_ROOT"
CACHE_ENV = "FIASCO_CACHE_DIR"
THREADS_ENV = "FIASCO_THREADS"

PROJECT_ROOT = Path(__file__).resolve().parent.parent
TASKS_DIR = PROJECT_ROOT / "tasks"
MODELS_DIR = PROJECT_ROOT / "models"

GROCERY_HINT = (
    "get the Grocery Store dataset (MIT licence) from github.com/marcusklasson/GroceryStoreDataset "
    f"and point {GROCERY_ENV} (or --grocery-root) at the folder that contains dataset/"
)


def grocery_root(
    explicit: str | os.PathLike[str] | None = None, *, required: bool = True
) -> Path | None:
    """The Grocery Store dataset root: ``explicit``, else ``$FIASCO_GROCERY_ROOT``.

    The root is the folder holding ``dataset/train.txt``. Raises a clear error naming the
    path it looked at when ``required`` and the dataset is not there.
    """
    raw = explicit if explicit is not None else os.environ.get(GROCERY_ENV)
    if raw is None or str(raw) == "":
        if required:
            raise MissingResourceError(f"Grocery Store dataset location not set: {GROCERY_HINT}")
        return None
    root = Path(raw).expanduser().resolve()
    if (root / "dataset" / "train.txt").is_file():
        return root
    if (root / "train.txt").is_file() and root.name == "dataset":
        return root.parent
    if required:
        raise MissingResourceError(
            f"Grocery Store dataset not found at {root} (no dataset/train.txt there): "
            f"{GROCERY_HINT}"
        )
    return None


def cache_dir() -> Path:
    """Directory for feature banks and rendered-crop caches (``$FIASCO_CACHE_DIR`` or ~/.cache)."""
    raw = os.environ.get(CACHE_ENV)
    base = Path(raw).expanduser() if raw else Path.home() / ".cache" / "fiasco-sim"
    base.mkdir(parents=True, exist_ok=True)
    return base


def default_threads() -> int:
    """Threads for torch and llvmpipe together (``$FIASCO_THREADS``, default: all cores)."""
    raw = os.environ.get(THREADS_ENV)
    if raw:
        try:
            n = int(raw)
        except ValueError as exc:
            raise MissingResourceError(
                f"{THREADS_ENV} must be a positive integer, got {raw!r}"
            ) from exc
        if n >= 1:
            return n
    return max(1, os.cpu_count() or 1)
