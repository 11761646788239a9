"""The Grocery Store dataset (Klasson et al., 2019): list files, class table, iconic images."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from fiasco_sim.datasets.base import FileImages, file_digest, read_rgb
from fiasco_sim.errors import FiascoError, MissingResourceError
from fiasco_sim.settings import grocery_root

GROCERY_SPLITS = ("train", "val", "test")


class GroceryImages(FileImages):
    """One split of the Grocery Store dataset (images read from disk on demand)."""

    def __init__(
        self,
        root: Path,
        split: str,
        paths,
        labels,
        coarse_labels,
        class_names,
        coarse_names,
        iconic_paths: list[Path],
        cache_key: str,
    ) -> None:
        super().__init__(paths, labels, coarse_labels, class_names, coarse_names, cache_key)
        self.root = root
        self.split = split
        self.iconic_paths = iconic_paths

    def iconic_path(self, fine_id: int) -> Path:
        """Path of the class's iconic (product-shot) image."""
        if not 0 <= int(fine_id) < len(self.class_names):
            raise FiascoError(f"fine_id must lie in [0, {len(self.class_names)}), got {fine_id}")
        return self.iconic_paths[int(fine_id)]

    def iconic_image(self, fine_id: int) -> np.ndarray:
        """The class's iconic image, uint8 RGB."""
        return read_rgb(self.iconic_path(fine_id))


def read_class_table(root: Path) -> tuple[list[str], list[int], list[str], list[Path]]:
    """Parse ``dataset/classes.csv``: fine names, coarse id per fine id, coarse names, iconic
    paths."""
    path = root / "dataset" / "classes.csv"
    if not path.is_file():
        raise MissingResourceError(f"Grocery Store class table not found: {path}")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 2:
        raise FiascoError(f"{path}: no class rows")
    table: dict[int, tuple[str, int, str, str]] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        try:
            name, fid, cname, cid, iconic = (
                row[0].strip(),
                int(row[1]),
                row[2].strip(),
                int(row[3]),
                row[4].strip(),
            )
        except (IndexError, ValueError) as exc:
            raise FiascoError(
                f"{path}:{lineno}: expected 'name, id, coarse name, coarse id, iconic path, ...'"
            ) from exc
        table[fid] = (name, cid, cname, iconic)
    n = max(table) + 1
    if sorted(table) != list(range(n)):
        raise FiascoError(f"{path}: fine class ids are not 0..{n - 1}")
    coarse: dict[int, str] = {}
    for _name, cid, cname, _ in table.values():
        if coarse.setdefault(cid, cname) != cname:
            raise FiascoError(f"{path}: coarse id {cid} has two names ({coarse[cid]!r}, {cname!r})")
    nc = max(coarse) + 1
    if sorted(coarse) != list(range(nc)):
        raise FiascoError(f"{path}: coarse class ids are not 0..{nc - 1}")
    class_names = [table[i][0] for i in range(n)]
    coarse_of = [table[i][1] for i in range(n)]
    coarse_names = [coarse[i] for i in range(nc)]
    iconic_paths = [root / "dataset" / table[i][3].lstrip("/") for i in range(n)]
    return class_names, coarse_of, coarse_names, iconic_paths


def load_grocery(
    root: str | os.PathLike[str] | None = None, split: str = "train", check_files: bool = False
) -> GroceryImages:
    """Load a split from ``dataset/{split}.txt`` (lines ``path, fine id, coarse id``, paths relative
    to ``dataset/``). ``root`` defaults to ``settings.grocery_root()`` (``$FIASCO_GROCERY_ROOT``).
    ``check_files`` verifies every listed image exists (one stat per image)."""
    if split not in GROCERY_SPLITS:
        raise FiascoError(
            f"unknown Grocery Store split {split!r}; known: {', '.join(GROCERY_SPLITS)}"
        )
    base = grocery_root(root)
    assert base is not None  # required=True raises when there is none
    list_file = base / "dataset" / f"{split}.txt"
    if not list_file.is_file():
        raise MissingResourceError(f"Grocery Store list file not found: {list_file}")
    class_names, coarse_of, coarse_names, iconic = read_class_table(base)
    paths: list[Path] = []
    labels: list[int] = []
    coarse: list[int] = []
    with open(list_file, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            parts = [p.strip() for p in line.split(",")]
            try:
                rel, fid, cid = parts[0], int(parts[1]), int(parts[2])
            except (IndexError, ValueError) as exc:
                raise FiascoError(
                    f"{list_file}:{lineno}: expected 'path, fine id, coarse id', "
                    f"got {line.strip()!r}"
                ) from exc
            if not 0 <= fid < len(class_names):
                raise FiascoError(f"{list_file}:{lineno}: fine id {fid} not in classes.csv")
            if coarse_of[fid] != cid:
                raise FiascoError(
                    f"{list_file}:{lineno}: coarse id {cid} disagrees with classes.csv "
                    f"({coarse_of[fid]})"
                )
            paths.append(base / "dataset" / rel)
            labels.append(fid)
            coarse.append(cid)
    if check_files:
        for p in paths:
            if not p.is_file():
                raise MissingResourceError(
                    f"Grocery Store image listed in {list_file.name} not found: {p}"
                )
    key = f"grocery:{base}:{split}:{file_digest(list_file)}"
    return GroceryImages(base, split, paths, labels, coarse, class_names, coarse_names, iconic, key)
