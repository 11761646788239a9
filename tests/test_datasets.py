"""Dataset loaders (Grocery Store, CIFAR-100 pickle, image folder), splits and the registry."""

from __future__ import annotations

import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest

from fiasco_sim.datasets import (
    ArrayImages,
    ConcatImages,
    load_cifar100,
    load_dataset,
    load_grocery,
    load_image_folder,
    paper_split,
    stratified_split,
)
from fiasco_sim.errors import FiascoError, MissingResourceError


def _write_cifar(root: Path, n_train: int = 12, n_test: int = 5) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    root.mkdir(parents=True)
    meta = {"fine_label_names": [f"fine{i}" for i in range(4)], "coarse_label_names": ["c0", "c1"]}
    with open(root / "meta", "wb") as fh:
        pickle.dump(meta, fh)
    out = {}
    for split, n in (("train", n_train), ("test", n_test)):
        data = rng.integers(0, 256, size=(n, 3072), dtype=np.uint8)
        fine = rng.integers(0, 4, n).tolist()
        part = {
            b"data": data,
            b"fine_labels": fine,
            b"coarse_labels": [f // 2 for f in fine],
            b"filenames": [b"x"] * n,
        }
        with open(root / split, "wb") as fh:
            pickle.dump(part, fh)
        out[split] = data
    return out


def test_cifar_pickle_round_trip(tmp_path: Path) -> None:
    raw = _write_cifar(tmp_path / "cifar-100-python")
    ds = load_cifar100(tmp_path, "train")  # parent folder is accepted too
    assert (
        len(ds) == 12
        and ds.class_names == ("fine0", "fine1", "fine2", "fine3")
        and ds.coarse_names == ("c0", "c1")
    )
    img = ds.load(3)
    assert img.shape == (32, 32, 3) and img.dtype == np.uint8
    # rows are channel-major: R plane, G plane, B plane
    assert np.array_equal(img[..., 0].ravel(), raw["train"][3, :1024])
    assert np.array_equal(img[..., 2].ravel(), raw["train"][3, 2048:])
    assert np.array_equal(ds.coarse_labels, ds.labels // 2)
    te = load_dataset("cifar100", "test", root=tmp_path / "cifar-100-python")
    assert len(te) == 5 and te.cache_key != ds.cache_key


def test_cifar_errors(tmp_path: Path) -> None:
    with pytest.raises(MissingResourceError, match="not found"):
        load_cifar100(tmp_path / "nowhere")
    _write_cifar(tmp_path / "c")
    with pytest.raises(FiascoError, match="split"):
        load_cifar100(tmp_path / "c", "val")
    (tmp_path / "c" / "test").write_bytes(b"garbage")
    with pytest.raises(FiascoError, match="not a CIFAR-100 pickle"):
        load_cifar100(tmp_path / "c", "test")


def test_image_folder(tmp_path: Path) -> None:
    for cls, colour in (("b_pear", (0, 200, 0)), ("a_apple", (200, 0, 0))):
        (tmp_path / cls).mkdir()
        for i in range(3):
            img = np.full((10, 12, 3), colour, np.uint8)
            cv2.imwrite(str(tmp_path / cls / f"{i}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    (tmp_path / "a_apple" / "notes.txt").write_text("not an image")
    ds = load_image_folder(tmp_path, coarse_of={"a_apple": "fruit", "b_pear": "fruit"})
    assert ds.class_names == ("a_apple", "b_pear") and ds.coarse_names == ("fruit",)
    assert ds.labels.tolist() == [0, 0, 0, 1, 1, 1] and ds.coarse_labels.tolist() == [0] * 6
    assert ds.load(0).shape == (10, 12, 3) and tuple(ds.load(0)[0, 0]) == (200, 0, 0)  # RGB order
    assert tuple(ds.load(-1)[0, 0]) == (0, 200, 0)
    with pytest.raises(FiascoError, match="out of range"):
        ds.load(6)
    via_registry = load_dataset("image_folder", "all", root=tmp_path)
    assert len(via_registry) == 6 and via_registry.class_names == ds.class_names
    tr, te = (
        load_dataset("image_folder", "paper_train", root=tmp_path),
        load_dataset("image_folder", "paper_test", root=tmp_path),
    )
    assert len(tr) + len(te) == 6 and set(te.labels.tolist()) == {0, 1}
    with pytest.raises(MissingResourceError):
        load_image_folder(tmp_path / "missing")
    (tmp_path / "b_pear" / "0.png").unlink()
    with pytest.raises(MissingResourceError, match="0.png"):
        ds.load(3)


def test_stratified_split_properties() -> None:
    labels = np.repeat(np.arange(7), [2, 3, 10, 20, 41, 1, 100])
    tr, te = stratified_split(labels, 0.1, 5)
    assert np.intersect1d(tr, te).size == 0 and tr.size + te.size == labels.size
    for c, n in zip(range(7), [2, 3, 10, 20, 41, 1, 100], strict=False):
        n_te = int((labels[te] == c).sum())
        if n >= 2:
            assert n_te >= 1 and (labels[tr] == c).sum() >= 1
        else:
            assert n_te == 0
        if n >= 10:
            assert n_te == round(0.1 * n)
    tr2, te2 = stratified_split(labels, 0.1, 5)
    assert np.array_equal(te, te2) and np.array_equal(tr, tr2)
    assert not np.array_equal(te, stratified_split(labels, 0.1, 6)[1])
    for bad in (0.0, 1.0, -0.2):
        with pytest.raises(FiascoError, match="test_fraction"):
            stratified_split(labels, bad)


def test_concat_and_paper_split() -> None:
    names, coarse = ("a", "b", "c"), ("x",)
    a = ArrayImages(
        np.zeros((6, 4, 4, 3), np.uint8), [0, 0, 1, 1, 2, 2], [0] * 6, names, coarse, "a"
    )
    b = ArrayImages(np.full((4, 4, 4, 3), 9, np.uint8), [0, 1, 2, 2], [0] * 4, names, coarse, "b")
    both = ConcatImages([a, b])
    assert len(both) == 10 and both.load(7)[0, 0, 0] == 9 and both.load(5)[0, 0, 0] == 0
    tr, te = paper_split([a, b], 0.3, seed=1)
    assert len(tr) + len(te) == 10 and set(te.labels.tolist()) == {0, 1, 2}
    assert tr.cache_key != te.cache_key


def test_registry_errors(tmp_path: Path) -> None:
    with pytest.raises(
        FiascoError,
        match="unknown dataset 'imagenet'; known: procedural, grocery, cifar100, image_folder",
    ):
        load_dataset("imagenet", "train")
    with pytest.raises(FiascoError, match="unknown split"):
        load_dataset("procedural", "dev")
    with pytest.raises(FiascoError, match="needs root"):
        load_dataset("cifar100", "train")
    with pytest.raises(FiascoError, match="unexpected keyword"):
        load_dataset("procedural", "train", colour="red")
    with pytest.raises(MissingResourceError, match=str(tmp_path)):
        load_grocery(tmp_path, "train")


def test_grocery_missing_root_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FIASCO_GROCERY_ROOT", raising=False)
    with pytest.raises(MissingResourceError, match="FIASCO_GROCERY_ROOT") as info:
        load_grocery()
    assert "\n" not in str(info.value)


def test_grocery_real_data(grocery_path: Path) -> None:
    sizes = {"train": 2640, "val": 296, "test": 2485}
    loaded = {s: load_grocery(grocery_path, s) for s in sizes}
    for s, n in sizes.items():
        ds = loaded[s]
        assert len(ds) == n
        assert len(ds.class_names) == 81 and len(ds.coarse_names) == 43
        assert ds.paths[0].is_file()
    assert (
        np.unique(loaded["train"].labels).size == 81 and np.unique(loaded["test"].labels).size == 81
    )
    assert np.unique(loaded["val"].labels).size == 60  # val covers only 60 of the 81 classes
    tr = loaded["train"]
    assert tr.class_names[0] == "Golden-Delicious" and tr.coarse_names[0] == "Apple"
    assert tr.class_names[80] == "Zucchini"
    img = tr.load(0)
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert tr.iconic_path(0).is_file() and tr.iconic_image(0).shape[2] == 3
    assert len({d.cache_key for d in loaded.values()}) == 3
    # fine -> coarse mapping agrees with classes.csv for every line
    mapping = {}
    for f, c in zip(tr.labels, tr.coarse_labels, strict=False):
        assert mapping.setdefault(int(f), int(c)) == int(c)
    te = load_dataset("grocery", "paper_test", root=str(grocery_path), split_seed=0)
    assert np.unique(te.labels).size == 81 and abs(len(te) - 542) < 20
