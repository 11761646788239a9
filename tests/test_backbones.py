"""Backbones: names, weight files, random opt-in, real ImageNet weights, batching."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from fiasco_sim.errors import FiascoError, MissingResourceError  # noqa: E402
from fiasco_sim.perception.backbones import (  # noqa: E402
    BACKBONE_NAMES,
    DEFAULT_BACKBONE,
    load_backbone,
)


@pytest.fixture(autouse=True)
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _images(n: int, size: tuple[int, int] = (40, 56), seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (*size, 3), dtype=np.uint8) for _ in range(n)]


@pytest.fixture(scope="module")
def mobilenet():
    return load_backbone("mobilenet_v2", threads=1)


def test_unknown_name_lists_the_names():
    with pytest.raises(FiascoError, match="unknown backbone 'vgg16'.*mobilenet_v2.*resnet50"):
        load_backbone("vgg16")


def test_default_backbone_is_known_and_thresholds_cover_every_backbone():
    from fiasco_sim.perception.backbones import DEFAULT_DISTANCE_THRESHOLD

    assert DEFAULT_BACKBONE in BACKBONE_NAMES
    assert set(DEFAULT_DISTANCE_THRESHOLD) <= set(BACKBONE_NAMES)
    assert all(d > 0 for d in DEFAULT_DISTANCE_THRESHOLD.values())


def test_missing_weights_file_names_the_path(tmp_path):
    missing = tmp_path / "nope" / "resnet34.pth"
    with pytest.raises(MissingResourceError, match=str(missing)):
        load_backbone("resnet34", weights=missing)


def test_missing_hub_checkpoint_names_the_hub_path(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    with pytest.raises(MissingResourceError) as err:
        load_backbone("resnet18")
    assert str(tmp_path / "torch" / "hub" / "checkpoints" / "resnet18-f37072fd.pth") in str(
        err.value
    )
    assert "\n" not in str(err.value)


def test_corrupt_weights_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "resnet18-f37072fd.pth"
    bad.write_bytes(b"this is not a checkpoint" * 10)
    with pytest.raises(
        MissingResourceError, match=r"corrupt or unreadable: .*resnet18-f37072fd\.pth"
    ):
        load_backbone("resnet18", weights=bad)


def test_weights_of_another_architecture_are_rejected(tmp_path):
    net = load_backbone("resnet18", allow_random=True, threads=1)._features.net
    path = tmp_path / "r18.pth"
    torch.save(net.state_dict(), path)
    with pytest.raises(MissingResourceError, match="does not fit backbone 'resnet34'"):
        load_backbone("resnet34", weights=path)
    # the same file loads into its own architecture and is hashed
    bb = load_backbone("resnet18", weights=path, threads=1)
    assert len(bb.weights_hash) == 64 and bb.weights_path == path


def test_random_resnet18_gives_float32_512_and_is_deterministic():
    imgs = _images(3)
    a = load_backbone("resnet18", allow_random=True, threads=1)
    b = load_backbone("resnet18", allow_random=True, threads=1)
    fa, fb = a.extract(imgs), b.extract(imgs)
    assert fa.dtype == np.float32 and fa.shape == (3, 512)
    assert a.dim == 512 and a.weights_hash == "random-init-seed0"
    np.testing.assert_array_equal(fa, fb)


def test_mobilenet_real_weights_shape_determinism_and_hash(mobilenet):
    imgs = _images(4, size=(30, 70))
    f1 = mobilenet.extract(imgs)
    f2 = mobilenet.extract(imgs)
    assert f1.shape == (4, 1280) and f1.dtype == np.float32
    np.testing.assert_array_equal(f1, f2)
    assert np.isfinite(f1).all() and (f1 >= 0).all()  # pooled ReLU6 activations
    assert mobilenet.weights_hash.startswith("b0353104")  # torchvision names files by sha256 prefix


def test_mobilenet_weights_are_imagenet_not_random(mobilenet):
    imgs = _images(6)
    random_net = load_backbone("mobilenet_v2", allow_random=True, threads=1)
    assert not np.allclose(mobilenet.extract(imgs), random_net.extract(imgs), atol=1e-3)
    # a trained net sees a flat grey image and random noise differently; a fresh init barely does
    grey = [np.full((64, 64, 3), 128, np.uint8)]
    d_trained = np.linalg.norm(mobilenet.extract(grey) - mobilenet.extract(imgs[:1]))
    d_random = np.linalg.norm(random_net.extract(grey) - random_net.extract(imgs[:1]))
    assert d_trained > 5 * d_random


def test_mobilenet_recognises_grocery_fruit(mobilenet, grocery_path):
    """ImageNet classes in the Grocery val split: banana (954), lemon (951), pineapple (953)."""
    import cv2

    wanted = {"Banana": 954, "Lemon": 951, "Pineapple": 953}
    rows = [
        line.split(",") for line in (grocery_path / "dataset" / "val.txt").read_text().splitlines()
    ]
    picks: list[tuple[str, int]] = []
    for name, imagenet_id in wanted.items():
        paths = [r[0].strip() for r in rows if f"/{name}/" in r[0]][:2]
        picks += [(p, imagenet_id) for p in paths]
    assert len(picks) >= 4
    imgs = [
        cv2.cvtColor(cv2.imread(str(grocery_path / "dataset" / p)), cv2.COLOR_BGR2RGB)
        for p, _ in picks
    ]
    top5 = np.argsort(-mobilenet.imagenet_logits(imgs), axis=1)[:, :5]
    hits = [want in row for (_, want), row in zip(picks, top5, strict=True)]
    assert np.mean(hits) >= 0.75


@pytest.mark.parametrize("name", ["mobilenet_v2", "efficientnet_lite0"])
def test_batch_size_does_not_change_features(name, mobilenet):
    bb = mobilenet if name == "mobilenet_v2" else load_backbone(name, threads=1)
    imgs = _images(5, size=(50, 33), seed=3)
    full = bb.extract(imgs, batch_size=5)
    ones = bb.extract(imgs, batch_size=1)
    twos = bb.extract(imgs, batch_size=2)
    np.testing.assert_allclose(full, ones, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(full, twos, rtol=1e-4, atol=1e-5)
    assert full.shape == (5, 1280)


def test_efficientnet_lite0_loads_its_package_weights():
    bb = load_backbone("efficientnet_lite0", threads=1)
    assert bb.weights_hash.startswith("57934424") and bb.dim == 1280
    # its TensorFlow input scaling (x - 127) / 128, not ImageNet mean/std (docs/perception.md)
    assert (
        bb.preprocessing["mean"] == [127 / 255] * 3 and bb.preprocessing["std"] == [128 / 255] * 3
    )
    assert load_backbone("mobilenet_v2", threads=1).preprocessing["mean"] == [0.485, 0.456, 0.406]


class _Source:
    def __init__(self, images):
        self.images = images
        self.loaded: list[int] = []

    def __len__(self):
        return len(self.images)

    def load(self, i):
        self.loaded.append(i)
        return self.images[i]


def test_extract_accepts_a_dataset_and_grey_or_rgba_images(mobilenet):
    imgs = _images(3)
    src = _Source(imgs)
    np.testing.assert_array_equal(mobilenet.extract(src, batch_size=2), mobilenet.extract(imgs))
    assert src.loaded == [0, 1, 2]
    rgba = np.dstack([imgs[0], np.zeros(imgs[0].shape[:2], np.uint8)])
    np.testing.assert_array_equal(mobilenet.extract([rgba]), mobilenet.extract(imgs[:1]))
    grey = np.zeros((20, 20), np.uint8)
    assert mobilenet.extract([grey]).shape == (1, 1280)
    assert mobilenet.extract([]).shape == (0, 1280)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((10, 10, 3), np.float32), "image 0: expected dtype uint8"),
        (
            np.zeros((10, 10, 5), np.uint8),
            r"image 0: expected an HxWx3 RGB array, got shape \(10, 10, 5\)",
        ),
        (np.zeros((0, 10, 3), np.uint8), "image 0: expected an HxWx3"),
    ],
)
def test_bad_images_are_one_line_errors(mobilenet, bad, match):
    with pytest.raises(FiascoError, match=match):
        mobilenet.extract([bad])


def test_bad_batch_size_and_threads():
    bb = load_backbone("resnet18", allow_random=True, threads=1)
    with pytest.raises(FiascoError, match="batch_size"):
        bb.extract(_images(1), batch_size=0)
    with pytest.raises(FiascoError, match="threads"):
        load_backbone("resnet18", allow_random=True, threads=0)


def test_extract_sets_and_restores_thread_count():
    bb = load_backbone("resnet18", allow_random=True, threads=1)
    torch.set_num_threads(2)
    bb.extract(_images(1))
    assert torch.get_num_threads() == 2 and bb.threads == 1


@pytest.mark.parametrize("name", ["mobilenet_v2", "resnet18"])
def test_frozen_runtime_gives_the_eager_features_and_is_batch_invariant(name, mobilenet):
    eager = mobilenet if name == "mobilenet_v2" else load_backbone(name, allow_random=True)
    frozen = load_backbone(name, allow_random=name != "mobilenet_v2", threads=1, runtime="frozen")
    images = _images(5, (70, 90), seed=3)
    a, b = eager.extract(images), frozen.extract(images)
    # the same net to float rounding (folded batch norms, other convolution kernels) ...
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-4 * float(np.abs(a).max()))
    assert not np.array_equal(a, b) or name == "resnet18"
    # ... and a row's feature does not depend on the batch it is in
    one_by_one = np.concatenate([frozen.extract([im]) for im in images])
    np.testing.assert_array_equal(b, one_by_one)
    # eager features are untouched by freezing a copy of the same weights
    np.testing.assert_array_equal(eager.extract(images), a)


def test_runtime_is_part_of_the_cache_key_only_when_frozen(mobilenet):
    frozen = load_backbone("mobilenet_v2", threads=1, runtime="frozen")
    assert "runtime" not in mobilenet.preprocessing
    assert frozen.preprocessing == {**mobilenet.preprocessing, "runtime": "frozen"}
    assert frozen.runtime == "frozen" and "frozen" in repr(frozen)


def test_unknown_runtime_is_one_line():
    with pytest.raises(FiascoError, match="unknown inference runtime 'jit'; choose one of"):
        load_backbone("resnet18", allow_random=True, runtime="jit")  # type: ignore[arg-type]
