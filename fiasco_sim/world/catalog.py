"""The classes a world holds and their textures, from the procedural generator or Grocery Store
photos.

A :class:`Catalog` lists the task's classes (original fine / coarse ids of the source, so the
world agrees with the offline datasets) with the item template each uses, and makes the
texture variants of a class for a split: training items carry ``train`` textures, items
flagged ``test`` carry ``test`` textures (for the Grocery Store source: photos of the test
split only).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from fiasco_sim.datasets.grocery import load_grocery, read_class_table
from fiasco_sim.datasets.procedural import (
    _KINDS,
    SPLIT_OFFSETS,
    VARIETIES_PER_KIND,
    ProceduralGrocery,
)
from fiasco_sim.errors import ConfigError, FiascoError, MissingResourceError
from fiasco_sim.seeding import derive_rng
from fiasco_sim.settings import GROCERY_ENV, grocery_root
from fiasco_sim.world.config import WorldConfig
from fiasco_sim.world.templates import SHAPE_ALIASES, item_template

TEXTURE_SPLITS = ("train", "test")
PROCEDURAL_DEFAULT_CLASSES = {"all": 81, "produce": 41}

# Grocery Store coarse classes -> (item template, scale of the template). Sizes follow the
# real products: melons and cabbages are big, garlic and mushrooms small.
GROCERY_SHAPES: dict[str, tuple[str, float]] = {
    "Apple": ("fruit_sphere", 1.0),
    "Avocado": ("fruit_ellipsoid", 1.0),
    "Banana": ("vegetable_capsule", 1.0),
    "Kiwi": ("fruit_ellipsoid", 0.8),
    "Lemon": ("fruit_ellipsoid", 0.95),
    "Lime": ("fruit_sphere", 0.8),
    "Mango": ("fruit_ellipsoid", 1.2),
    "Melon": ("fruit_sphere", 1.6),
    "Nectarine": ("fruit_sphere", 0.9),
    "Orange": ("fruit_sphere", 1.0),
    "Papaya": ("fruit_ellipsoid", 1.5),
    "Passion-Fruit": ("fruit_sphere", 0.8),
    "Peach": ("fruit_sphere", 0.95),
    "Pear": ("fruit_ellipsoid", 1.1),
    "Pineapple": ("fruit_ellipsoid", 1.6),
    "Plum": ("fruit_sphere", 0.75),
    "Pomegranate": ("fruit_sphere", 1.1),
    "Red-Grapefruit": ("fruit_sphere", 1.3),
    "Satsumas": ("fruit_sphere", 0.85),
    "Juice": ("box", 1.0),
    "Milk": ("box", 1.0),
    "Oatghurt": ("box", 0.85),
    "Oat-Milk": ("box", 1.0),
    "Sour-Cream": ("can", 0.9),
    "Sour-Milk": ("box", 1.0),
    "Soyghurt": ("can", 1.0),
    "Soy-Milk": ("box", 1.0),
    "Yoghurt": ("box", 0.85),
    "Asparagus": ("vegetable_capsule", 0.9),
    "Aubergine": ("fruit_ellipsoid", 1.5),
    "Cabbage": ("fruit_sphere", 1.6),
    "Carrots": ("vegetable_capsule", 0.85),
    "Cucumber": ("vegetable_capsule", 1.2),
    "Garlic": ("fruit_sphere", 0.7),
    "Ginger": ("fruit_ellipsoid", 0.9),
    "Leek": ("vegetable_capsule", 1.4),
    "Mushroom": ("fruit_sphere", 0.6),
    "Onion": ("fruit_sphere", 1.0),
    "Pepper": ("fruit_ellipsoid", 1.1),
    "Potato": ("fruit_ellipsoid", 1.0),
    "Red-Beet": ("fruit_sphere", 0.9),
    "Tomato": ("fruit_sphere", 0.9),
    "Zucchini": ("vegetable_capsule", 1.2),
}


@dataclass(frozen=True)
class ItemClass:
    """One class of the world: source ids and names, item template, size scale, produce or not."""

    fine_id: int
    name: str
    coarse_id: int
    coarse_name: str
    shape: str
    scale: float
    produce: bool


@dataclass(frozen=True)
class Texture:
    """One texture variant: the image, its PNG encoding, and where it came from (a photo path
    relative to the dataset's ``dataset/`` folder, or a procedural key)."""

    image: np.ndarray
    source: str
    png: bytes


def _texture(image: np.ndarray, source: str) -> Texture:
    ok, buf = cv2.imencode(
        ".png", np.ascontiguousarray(image[:, :, ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 1]
    )
    if not ok:
        raise FiascoError(f"could not encode texture {source} as PNG")
    image.setflags(write=False)
    return Texture(image, source, buf.tobytes())


class Catalog:
    """The task's classes and their texture variants (see the module docstring)."""

    def __init__(
        self,
        config: WorldConfig,
        classes: tuple[ItemClass, ...],
        source: str,
        procedural: ProceduralGrocery | None = None,
        root: Path | None = None,
    ) -> None:
        self.config = config
        self.classes = classes
        self.source = source
        self.procedural = procedural
        """The procedural generator (None for Grocery Store photos)."""
        self._root = root
        self._photos: dict[str, dict[int, list[str]]] = {}
        self._textures: dict[tuple[int, str, int], list[Texture]] = {}

    def __len__(self) -> int:
        return len(self.classes)

    def by_id(self) -> dict[int, ItemClass]:
        """Classes keyed by fine id."""
        return {c.fine_id: c for c in self.classes}

    def _split_photos(self, split: str) -> dict[int, list[str]]:
        if split not in self._photos:
            assert self._root is not None
            self._photos[split] = _photos_by_class(str(self._root), split)
        return self._photos[split]

    def textures(self, fine_id: int, split: str, seed: int) -> list[Texture]:
        """The ``textures_per_class`` variants of class ``fine_id`` for ``split`` (train / test)."""
        if split not in TEXTURE_SPLITS:
            raise FiascoError(f"texture split must be one of {TEXTURE_SPLITS}, got {split!r}")
        # Procedural textures do not depend on the layout seed; photo choices do.
        key = (int(fine_id), split, -1 if self.procedural is not None else int(seed))
        if key not in self._textures:
            self._textures[key] = self._make_textures(int(fine_id), split, int(seed))
        return self._textures[key]

    def _make_textures(self, fine_id: int, split: str, seed: int) -> list[Texture]:
        n, size = self.config.textures_per_class, self.config.texture_size
        if self.procedural is not None:
            out = []
            for k in range(n):
                instance = SPLIT_OFFSETS[split] + k
                image = self.procedural.texture(fine_id, instance, (size, size))
                out.append(
                    _texture(
                        image, f"procedural:{self.procedural.seed}:{fine_id}:{split}:{instance}"
                    )
                )
            return out
        photos = self._split_photos(split).get(int(fine_id), [])
        if not photos:
            raise MissingResourceError(
                f"Grocery Store {split} split has no photos of class {fine_id}"
            )
        rng = derive_rng(seed, "world", "photos", split, int(fine_id))
        picks = rng.choice(len(photos), size=min(n, len(photos)), replace=False)
        out = []
        for i in sorted(int(p) for p in picks):
            rel = photos[i]
            assert self._root is not None  # a photo catalog has its dataset root
            image = _square(_read_photo(self._root / "dataset" / rel, size), size)
            out.append(_texture(image, rel))
        return out


@functools.lru_cache(maxsize=8)
def _photos_by_class(root: str, split: str) -> dict[int, list[str]]:
    """Photo paths (relative to ``dataset/``) per fine id of a split, from the dataset's list
    file."""
    images = load_grocery(root, split)
    base = images.root / "dataset"
    per_class: dict[int, list[str]] = {}
    for path, label in zip(images.paths, images.labels, strict=True):
        per_class.setdefault(int(label), []).append(Path(path).relative_to(base).as_posix())
    return per_class


def _read_photo(path: Path, size: int) -> np.ndarray:
    """A photo as uint8 RGB, decoded at reduced resolution when that still exceeds ``size``."""
    flag = cv2.IMREAD_COLOR
    probe = cv2.imread(str(path), cv2.IMREAD_REDUCED_COLOR_2) if size <= 160 else None
    image = probe if probe is not None and min(probe.shape[:2]) >= size else None
    if image is None:
        image = cv2.imread(str(path), flag)
    if image is None:
        raise MissingResourceError(f"cannot read Grocery Store photo {path}")
    return np.ascontiguousarray(image[:, :, ::-1])


def _square(image: np.ndarray, size: int) -> np.ndarray:
    """Centre-crop to a square and resize (area interpolation) to ``size`` x ``size``."""
    h, w = image.shape[:2]
    s = min(h, w)
    y0, x0 = (h - s) // 2, (w - s) // 2
    crop = image[y0 : y0 + s, x0 : x0 + s]
    return np.ascontiguousarray(cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA))


def _select(
    config: WorldConfig, names: list[str], eligible: list[int], default_n: int, prefix: str
) -> list[int]:
    """Fine ids chosen by ``classes`` (names) or the first ``n_classes`` eligible ids."""
    key = f"{prefix}." if prefix else ""
    if config.classes:
        index = {n: i for i, n in enumerate(names)}
        chosen = []
        for name in config.classes:
            if name not in index:
                close = [n for n in names if name.lower() in n.lower()][:3]
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ConfigError(f"{key}classes: unknown class {name!r}{hint}")
            if index[name] not in eligible:
                raise ConfigError(
                    f"{key}classes: {name!r} is not in class_subset {config.class_subset!r}"
                )
            chosen.append(index[name])
        return sorted(chosen)
    n = config.n_classes if config.n_classes is not None else default_n
    if n > len(eligible):
        raise ConfigError(
            f"{key}n_classes: {n} classes requested but the {config.texture_source} source "
            "has only "
            f"{len(eligible)} in class_subset {config.class_subset!r}"
        )
    return eligible[:n]


_CATALOGS: dict[tuple, Catalog] = {}
_MAX_CATALOGS = 4


def resolve_catalog(config: WorldConfig, prefix: str = "world") -> Catalog:
    """The catalog of a world config; bad class choices and a missing dataset name the key.

    Catalogs (and the textures they made) are reused for configs that agree on the class and
    texture keys, so building a world for many seeds in one process encodes each texture once.
    """
    cache_key = (
        config.texture_source,
        config.grocery_root,
        config.class_subset,
        config.n_classes,
        config.classes,
        config.procedural_seed,
        config.textures_per_class,
        config.texture_size,
        os.environ.get(GROCERY_ENV) if config.texture_source == "grocery" else None,
    )
    if cache_key in _CATALOGS:
        return _CATALOGS[cache_key]
    catalog = _resolve_catalog(config, prefix)
    if len(_CATALOGS) >= _MAX_CATALOGS:
        _CATALOGS.pop(next(iter(_CATALOGS)))
    _CATALOGS[cache_key] = catalog
    return catalog


def _resolve_catalog(config: WorldConfig, prefix: str) -> Catalog:
    key = f"{prefix}." if prefix else ""
    if config.texture_source == "procedural":
        default_n = PROCEDURAL_DEFAULT_CLASSES[config.class_subset]
        families = ("fruit", "vegetable") if config.class_subset == "produce" else None
        wanted = config.n_classes if config.n_classes is not None else default_n
        try:
            # The first n classes of a generator are the same classes under any n, so the
            # catalog asks for the largest sensible generator and selects from it.
            gen_n = max(wanted, 1)
            if config.classes:  # names may be any slot: take the whole generator
                gen_n = VARIETIES_PER_KIND * sum(
                    families is None or k.family in families for k in _KINDS
                )
            generator = ProceduralGrocery(gen_n, config.procedural_seed, families)
        except FiascoError as exc:
            raise ConfigError(f"{key}n_classes: {exc}") from exc
        names = list(generator.class_names)
        eligible = list(range(len(names)))
        ids = _select(config, names, eligible, default_n, prefix)
        classes = tuple(
            ItemClass(
                c.fine_id,
                c.name,
                c.coarse_id,
                c.coarse_name,
                SHAPE_ALIASES.get(c.shape, c.shape),
                _procedural_scale(c.shape, c.extent),
                c.family in ("fruit", "vegetable"),
            )
            for c in (generator.classes[i] for i in ids)
        )
        return Catalog(config, classes, "procedural", procedural=generator)
    try:
        root = grocery_root(config.grocery_root)
    except MissingResourceError as exc:
        raise ConfigError(f"{key}grocery_root: {exc}") from exc
    assert root is not None
    class_names, coarse_of, coarse_names, iconic = read_class_table(root)
    produce = [
        i
        for i, p in enumerate(iconic)
        if "/Fruit/" in p.as_posix() or "/Vegetables/" in p.as_posix()
    ]
    eligible = produce if config.class_subset == "produce" else list(range(len(class_names)))
    ids = _select(config, class_names, eligible, len(eligible), prefix)
    grocery_classes = []
    for i in ids:
        coarse = coarse_names[coarse_of[i]]
        shape, scale = GROCERY_SHAPES.get(coarse, ("box", 1.0))
        grocery_classes.append(
            ItemClass(i, class_names[i], coarse_of[i], coarse, shape, scale, i in produce)
        )
    return Catalog(config, tuple(grocery_classes), "grocery", root=root)


def _procedural_scale(shape: str, extent: tuple[float, float, float]) -> float:
    """Uniform scale of the item template so its largest side matches the class's extent."""
    template = item_template(shape).extent()
    return float(np.clip(max(extent) / float(template.max()), 0.5, 2.0))
