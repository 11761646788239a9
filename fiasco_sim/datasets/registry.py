"""``load_dataset(name, split, **kw)``: one entry point for every dataset source."""

from __future__ import annotations

from collections.abc import Callable

from fiasco_sim.datasets.base import LabelledImages
from fiasco_sim.errors import FiascoError

PAPER_SPLITS = ("paper_train", "paper_test")


def _procedural(
    split: str,
    n_classes: int = 40,
    seed: int = 0,
    n_per_class: int = 50,
    size: int = 128,
    families: tuple[str, ...] | None = None,
) -> LabelledImages:
    from fiasco_sim.datasets.procedural import ProceduralGrocery

    return ProceduralGrocery(n_classes, seed, families).dataset(split, n_per_class, size)


def _grocery(split: str, root: str | None = None, check_files: bool = False) -> LabelledImages:
    from fiasco_sim.datasets.grocery import load_grocery

    return load_grocery(root, split, check_files=check_files)


def _cifar(split: str, root: str | None = None) -> LabelledImages:
    from fiasco_sim.datasets.cifar import load_cifar100

    if root is None:
        raise FiascoError("cifar100 needs root= (the folder holding the train/test/meta pickles)")
    return load_cifar100(root, split)


def _image_folder(
    split: str, root: str | None = None, coarse_of: dict[str, str] | None = None
) -> LabelledImages:
    from fiasco_sim.datasets.image_folder import load_image_folder

    if root is None:
        raise FiascoError("image_folder needs root= (the folder holding one sub-folder per class)")
    if split != "all":
        raise FiascoError(
            f"image_folder has one split, 'all' (or {', '.join(PAPER_SPLITS)}), got {split!r}"
        )
    return load_image_folder(root, coarse_of)


# name -> (loader, official splits)
_LOADERS: dict[str, tuple[Callable[..., LabelledImages], tuple[str, ...]]] = {
    "procedural": (_procedural, ("train", "val", "test")),
    "grocery": (_grocery, ("train", "val", "test")),
    "cifar100": (_cifar, ("train", "test")),
    "image_folder": (_image_folder, ("all",)),
}
DATASET_NAMES = tuple(_LOADERS)


def load_dataset(
    name: str,
    split: str = "train",
    *,
    test_fraction: float = 0.1,
    split_seed: int = 0,
    **kw: object,
) -> LabelledImages:
    """Load ``split`` of dataset ``name`` (keyword arguments go to its loader).

    ``paper_train`` / ``paper_test`` pool the official splits and take the paper's stratified
    90:10 split (``test_fraction``, seeded by ``split_seed``).
    """
    if name not in _LOADERS:
        raise FiascoError(f"unknown dataset {name!r}; known: {', '.join(DATASET_NAMES)}")
    loader, splits = _LOADERS[name]
    if split in PAPER_SPLITS:
        from fiasco_sim.datasets.splits import paper_split

        train, test = paper_split(
            [_call(loader, name, s, kw) for s in splits], test_fraction, split_seed
        )
        return train if split == "paper_train" else test
    if split not in splits:
        raise FiascoError(
            f"unknown split {split!r} of {name}; known: {', '.join(splits + PAPER_SPLITS)}"
        )
    return _call(loader, name, split, kw)


def _call(
    loader: Callable[..., LabelledImages], name: str, split: str, kw: dict[str, object]
) -> LabelledImages:
    try:
        return loader(split, **kw)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise FiascoError(f"dataset {name}: {exc}") from exc
        raise
