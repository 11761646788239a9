"""The procedural grocery generator: determinism, hierarchy, variation, validation."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.datasets import ClassInfo, ProceduralGrocery, load_dataset
from fiasco_sim.datasets.procedural import SHAPES
from fiasco_sim.errors import FiascoError


def _hist(img: np.ndarray) -> np.ndarray:
    """Normalised 4x4x4 RGB histogram."""
    q = (img // 64).astype(np.int64)
    h = np.bincount((q[..., 0] * 16 + q[..., 1] * 4 + q[..., 2]).ravel(), minlength=64).astype(
        float
    )
    return h / h.sum()


def _tv(a: np.ndarray, b: np.ndarray) -> float:
    return 0.5 * float(np.abs(a - b).sum())


@pytest.fixture(scope="module")
def gen() -> ProceduralGrocery:
    return ProceduralGrocery(52, seed=0)


def test_same_seed_same_pixels_and_other_seed_differs() -> None:
    a, b = ProceduralGrocery(12, seed=3), ProceduralGrocery(12, seed=3)
    for fid, inst in [(0, 0), (5, 7), (11, 123456)]:
        assert np.array_equal(a.image(fid, inst), b.image(fid, inst))
        assert np.array_equal(a.texture(fid, inst), b.texture(fid, inst))
    c = ProceduralGrocery(12, seed=4)
    assert not np.array_equal(a.texture(5, 7), c.texture(5, 7))
    assert a.class_names == c.class_names  # the seed changes the look, not the catalogue


def test_class_appearance_does_not_depend_on_n_classes() -> None:
    small, big = ProceduralGrocery(10, seed=1), ProceduralGrocery(130, seed=1)
    assert big.classes[:10] == small.classes
    for fid in (0, 3, 9):
        assert np.array_equal(small.image(fid, 2, 64), big.image(fid, 2, 64))


def test_produce_subset_agrees_with_full_catalogue() -> None:
    full = ProceduralGrocery(120, seed=2)
    produce = ProceduralGrocery(41, seed=2, families=("fruit", "vegetable"))
    assert {c.family for c in produce.classes} == {"fruit", "vegetable"}
    assert produce.produce_ids().tolist() == list(range(41))
    ids = full.produce_ids()
    assert ids.size > 0 and all(full.classes[i].family in ("fruit", "vegetable") for i in ids)
    by_name = {c.name: c.fine_id for c in full.classes}
    shared = [c for c in produce.classes if c.name in by_name][:5]
    assert shared
    for c in shared:
        assert np.array_equal(
            produce.texture(c.fine_id, 4, (32, 48)), full.texture(by_name[c.name], 4, (32, 48))
        )


def test_catalogue_structure(gen: ProceduralGrocery) -> None:
    big = ProceduralGrocery(200, seed=0)
    for g in (gen, big):
        assert len(g.classes) == g.n_classes
        assert all(isinstance(c, ClassInfo) and c.shape in SHAPES for c in g.classes)
        assert [c.fine_id for c in g.classes] == list(range(g.n_classes))
        assert len(set(g.class_names)) == g.n_classes
        assert sorted({c.coarse_id for c in g.classes}) == list(range(g.n_coarse))
        for c in g.classes:
            assert g.coarse_names[c.coarse_id] == c.coarse_name
            # one coarse kind, one item template
            assert all(d.shape == c.shape for d in g.classes if d.coarse_id == c.coarse_id)
    assert {c.shape for c in big.classes} == set(SHAPES)
    # small generators already have two fine classes per coarse kind
    assert np.bincount(gen.coarse_labels).tolist() == [2] * 26


def test_sizes_and_dtypes(gen: ProceduralGrocery) -> None:
    img = gen.image(4, 0, 64)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert gen.image(4, 0).shape == (128, 128, 3)
    tex = gen.texture(4, 0, (40, 100))
    assert tex.shape == (40, 100, 3) and tex.dtype == np.uint8
    for fid in range(gen.n_classes):  # every template renders with a visible object (not flat)
        assert gen.image(fid, 1, 48).std() > 5
    pal = gen.palette(3)
    assert set(pal) == {"base", "second", "accent", "cap"} and all(
        0 <= x <= 1 for v in pal.values() for x in v
    )


def test_classes_and_instances_differ(gen: ProceduralGrocery) -> None:
    # fine classes of one coarse kind (ids 2k, 2k+1) differ; instances of one class differ
    for k in range(0, 26, 5):
        assert not np.array_equal(
            gen.texture(2 * k, 0, (48, 48)), gen.texture(2 * k + 1, 0, (48, 48))
        )
    assert not np.array_equal(gen.image(0, 0, 64), gen.image(0, 1, 64))
    assert not np.array_equal(gen.texture(0, 0, (48, 48)), gen.texture(0, 1, (48, 48)))


def test_hierarchy_in_colour_histograms(gen: ProceduralGrocery) -> None:
    """Instances of a class < fine classes of one coarse kind < other coarse kinds (mean
    distances)."""
    n = 5
    tex = np.array(
        [[_hist(gen.texture(f, i, (48, 48))) for i in range(n)] for f in range(gen.n_classes)]
    )
    # photos: the centre crop, where the product is
    img = np.array(
        [[_hist(gen.image(f, i, 64)[20:44, 20:44]) for i in range(n)] for f in range(gen.n_classes)]
    )
    off = ~np.eye(n, dtype=bool)
    for h in (tex, img):
        d = 0.5 * np.abs(h[:, :, None, None, :] - h[None, None, :, :, :]).sum(-1)
        same = np.mean([d[f, :, f, :][off].mean() for f in range(gen.n_classes)])
        fine = np.mean([d[2 * k, :, 2 * k + 1, :].mean() for k in range(26)])
        coarse = np.array([c.coarse_id for c in gen.classes])
        cross = d.mean(axis=(1, 3))[coarse[:, None] != coarse[None, :]].mean()
        assert same < fine < cross, (same, fine, cross)


def test_dataset_splits_are_disjoint_instances() -> None:
    g = ProceduralGrocery(6, seed=0)
    tr, va, te = (g.dataset(s, 3, size=32) for s in ("train", "val", "test"))
    assert len(tr) == 18 and tr.labels.tolist() == sorted(tr.labels.tolist())
    assert set(tr.instances).isdisjoint(va.instances) and set(va.instances).isdisjoint(te.instances)
    assert np.array_equal(tr.load(4), g.image(1, 1, 32))
    assert tr.coarse_labels.tolist() == [g.classes[int(f)].coarse_id for f in tr.labels]
    assert len({tr.cache_key, va.cache_key, te.cache_key}) == 3
    sub = te.subset([0, 5])
    assert np.array_equal(sub.load(1), te.load(5)) and sub.labels.tolist() == [0, 1]
    ds = load_dataset("procedural", "val", n_classes=6, n_per_class=3, size=32)
    assert ds.cache_key == va.cache_key


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(n_classes=0),
        dict(n_classes=-3),
        dict(n_classes=10_000),
        dict(n_classes="5"),
        dict(n_classes=True),
        dict(n_classes=4.5),
        dict(seed=-1),
        dict(families=("fruit", "toys")),
        dict(families=()),
    ],
)
def test_bad_constructor_arguments(kwargs) -> None:
    with pytest.raises(FiascoError):
        ProceduralGrocery(**kwargs)


def test_bad_call_arguments(gen: ProceduralGrocery) -> None:
    with pytest.raises(FiascoError, match="fine_id"):
        gen.image(52, 0)
    with pytest.raises(FiascoError, match="instance"):
        gen.image(0, -1)
    with pytest.raises(FiascoError, match="size"):
        gen.image(0, 0, size=4)
    with pytest.raises(FiascoError, match="texture size"):
        gen.texture(0, 0, size=(0, 10))
    with pytest.raises(FiascoError, match="split"):
        gen.dataset("holdout", 3)
    with pytest.raises(FiascoError, match="n_per_class"):
        gen.dataset("train", 0)
