"""Feature banks: cache hits without re-extraction, keys, damaged files rebuilt."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.perception.feature_bank import CacheWarning, bank_path, feature_bank


class _Images:
    """A tiny dataset: len(), load(i), labels, cache_key."""

    def __init__(self, n: int = 5, key: str = "tiny:train", seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.images = [rng.integers(0, 256, (8, 8, 3), dtype=np.uint8) for _ in range(n)]
        self.labels = np.arange(n, dtype=np.int64) % 3
        self.cache_key = key

    def __len__(self) -> int:
        return len(self.images)

    def load(self, i: int) -> np.ndarray:
        return self.images[i]


class _CountingBackbone:
    """A deterministic stand-in extractor (mean colour features) that counts extract calls."""

    def __init__(self, name: str = "fake", weights_hash: str = "w0", dim: int = 4) -> None:
        self.name, self.weights_hash, self.dim, self.input_size = name, weights_hash, dim, 8
        self.preprocessing = {"resize_shorter_side": 8}
        self.calls = 0

    def extract(self, images, batch_size=32, progress=False):
        self.calls += 1
        feats = [
            np.resize(images.load(i).reshape(-1, 3).mean(0), self.dim) for i in range(len(images))
        ]
        return np.asarray(feats, dtype=np.float32).reshape(len(images), self.dim)


def test_second_call_is_a_cache_hit(tmp_path):
    ds, bb = _Images(), _CountingBackbone()
    X1, y1 = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)
    X2, y2 = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)
    assert bb.calls == 1
    np.testing.assert_array_equal(X1, X2)
    np.testing.assert_array_equal(y1, y2)
    assert X1.dtype == np.float32 and X1.shape == (5, 4) and y1.dtype == np.int64
    np.testing.assert_array_equal(y1, ds.labels)
    assert bank_path(ds, bb, tmp_path).is_file()
    assert [p.name for p in (tmp_path / "features").iterdir()] == [bank_path(ds, bb, tmp_path).name]


def test_default_cache_dir_comes_from_settings(tmp_path, monkeypatch):
    monkeypatch.setenv("FIASCO_CACHE_DIR", str(tmp_path / "c"))
    ds, bb = _Images(), _CountingBackbone()
    feature_bank(ds, bb, progress=False)
    assert bank_path(ds, bb).parent == tmp_path / "c" / "features"
    assert bank_path(ds, bb).is_file()


def test_key_changes_with_dataset_and_backbone(tmp_path):
    ds = _Images()
    base = bank_path(ds, _CountingBackbone(), tmp_path)
    assert bank_path(_Images(key="tiny:val"), _CountingBackbone(), tmp_path) != base
    assert bank_path(ds, _CountingBackbone(weights_hash="w1"), tmp_path) != base
    assert bank_path(ds, _CountingBackbone(name="other"), tmp_path) != base
    other_prep = _CountingBackbone()
    other_prep.preprocessing = {"resize_shorter_side": 9}
    assert bank_path(ds, other_prep, tmp_path) != base
    assert bank_path(_Images(n=6), _CountingBackbone(), tmp_path) != base
    assert bank_path(_Images(), _CountingBackbone(), tmp_path) == base


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign_key"])
def test_damaged_cache_is_rebuilt_with_a_warning(tmp_path, damage):
    ds, bb = _Images(), _CountingBackbone()
    X1, _ = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)
    path = bank_path(ds, bb, tmp_path)
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:100])
    elif damage == "garbage":
        path.write_bytes(b"\x00" * 64)
    else:  # a valid npz made for another key, copied under this name
        np.savez(path, X=X1 + 1, y=ds.labels, key=np.array("{}"))
    with pytest.warns(CacheWarning, match="rebuilding"):
        X2, _ = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)
    assert bb.calls == 2
    np.testing.assert_array_equal(X1, X2)
    X3, _ = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)  # rebuilt file is good
    assert bb.calls == 2
    np.testing.assert_array_equal(X1, X3)


def test_real_backbone_bank_matches_direct_extraction(tmp_path):
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from fiasco_sim.perception.backbones import load_backbone

    bb = load_backbone("resnet18", allow_random=True, threads=1)
    ds = _Images(n=3)
    X, y = feature_bank(ds, bb, cache_dir=tmp_path, progress=False)
    np.testing.assert_array_equal(X, bb.extract(ds.images))
    assert X.shape == (3, 512)
