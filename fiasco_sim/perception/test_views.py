"""The fixed test set of ``camera`` mode: seeded rendered views of held-out items.

Held-out items are the ones the world flags ``test`` (they carry test-split textures). Each
is seen ``views_per_item`` times, from a seeded random distance (0.7-2.2 m), bearing (up to
±0.6 rad off the container's approach direction), head offset and light level (light
intensities scaled by 0.6-1.3), and cropped around its segmentation box. The same scene and
seed give the same views, so every run of a sweep is scored on the identical test set.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from tqdm.auto import tqdm

from fiasco_sim.errors import FiascoError
from fiasco_sim.perception.crops import (
    DEFAULT_PADDING,
    ApproachConfig,
    ItemViews,
    approach_crops,
    crop_features,
    view_item,
)
from fiasco_sim.seeding import derive_rng

if TYPE_CHECKING:
    from fiasco_sim.perception.backbones import Backbone
    from fiasco_sim.perception.crop_cache import CropFeatureCache
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.config import WorldConfig
    from fiasco_sim.world.scene import ContainerInfo, ItemInfo, Scene


class _Headlight(Protocol):
    diffuse: np.ndarray
    ambient: np.ndarray


class _Visual(Protocol):
    @property
    def headlight(self) -> _Headlight: ...


class LitModel(Protocol):
    """What :func:`light_scale` changes of a ``mujoco.MjModel``: its lights' diffuse colours
    and the headlight."""

    light_diffuse: np.ndarray

    @property
    def vis(self) -> _Visual: ...


class ViewTask(Protocol):
    """What :func:`camera_svm_upper_bound` reads of a task (``experiment.task.Task``)."""

    @property
    def name(self) -> str: ...

    @property
    def world(self) -> WorldConfig: ...


@dataclass(frozen=True)
class TestViewConfig:
    """How the camera-mode test views are drawn."""

    views_per_item: int = 4
    distance: tuple[float, float] = (0.7, 2.2)
    bearing: float = 0.6
    light: tuple[float, float] = (0.6, 1.3)
    head_jitter: float = 0.08
    min_pixels: int = 240
    padding: float = DEFAULT_PADDING
    width: int = 640  # as ApproachConfig: crops come from a 640x480 render of the head camera
    height: int = 480
    max_tries: int = 12

    __test__ = False  # not a pytest test class

    def validate(self) -> TestViewConfig:
        if self.views_per_item < 1 or self.max_tries < 1 or self.min_pixels < 1:
            raise FiascoError("test views need views_per_item, max_tries and min_pixels >= 1")
        lo, hi = self.distance
        if not 0 < lo <= hi:
            raise FiascoError(
                f"test view distance range must satisfy 0 < min <= max, got {self.distance}"
            )
        if not 0 < self.light[0] <= self.light[1]:
            raise FiascoError(
                f"test view light range must be positive and ordered, got {self.light}"
            )
        return self


@contextlib.contextmanager
def light_scale(model: LitModel, factor: float) -> Iterator[None]:
    """Scale every light's diffuse colour and the headlight by ``factor`` inside the block."""
    diffuse = model.light_diffuse.copy()
    head_d = model.vis.headlight.diffuse.copy()
    head_a = model.vis.headlight.ambient.copy()
    try:
        model.light_diffuse[:] = np.clip(diffuse * factor, 0, 1)
        model.vis.headlight.diffuse[:] = np.clip(head_d * factor, 0, 1)
        model.vis.headlight.ambient[:] = np.clip(head_a * factor, 0, 1)
        yield
    finally:
        model.light_diffuse[:] = diffuse
        model.vis.headlight.diffuse[:] = head_d
        model.vis.headlight.ambient[:] = head_a


def _container_of(scene: Scene, item: ItemInfo) -> ContainerInfo:
    return next(c for c in scene.containers if c.id == item.container)


def item_views(
    scene: Scene,
    sim: RobotSim,
    item_ids: Sequence[int],
    config: TestViewConfig,
    seed: int,
    stream: str = "test_views",
    progress: bool = False,
) -> ItemViews:
    """Seeded random views of ``item_ids`` (see the module docstring); an item may give fewer
    views than asked when it is hidden from every drawn pose."""
    from fiasco_sim.perception.detector_training import pose_is_free

    config = config.validate()
    by_id = {it.id: it for it in scene.items}
    parts = []
    for item_id in tqdm(item_ids, desc=stream.replace("_", " "), unit="item", disable=not progress):
        if int(item_id) not in by_id:
            raise FiascoError(f"no item {item_id} in the scene")
        item = by_id[int(item_id)]
        container = _container_of(scene, item)
        rng = derive_rng(seed, stream, int(item_id))
        crops: list[np.ndarray] = []
        poses: list[np.ndarray] = []
        pixels: list[int] = []
        tries = 0
        while (
            len(crops) < config.views_per_item and tries < config.max_tries * config.views_per_item
        ):
            tries += 1
            d = rng.uniform(*config.distance)
            bearing = container.approach[2] + rng.uniform(-config.bearing, config.bearing)
            xy = np.array(item.position[:2]) - d * np.array([math.cos(bearing), math.sin(bearing)])
            light = rng.uniform(*config.light)
            pan_off, tilt_off = rng.uniform(-config.head_jitter, config.head_jitter, 2)
            if not pose_is_free(scene, xy):
                continue
            yaw = math.atan2(item.position[1] - xy[1], item.position[0] - xy[0])
            with light_scale(sim.model, light):
                got = view_item(
                    sim,
                    item.id,
                    (xy[0], xy[1], yaw),
                    width=config.width,
                    height=config.height,
                    padding=config.padding,
                    min_pixels=config.min_pixels,
                    pan_offset=pan_off,
                    tilt_offset=tilt_off,
                )
            if got is None:
                continue
            crops.append(got[0])
            poses.append(got[1])
            pixels.append(got[2])
        if crops:
            n = len(crops)
            parts.append(
                ItemViews(
                    crops,
                    np.full(n, item.id, np.int64),
                    np.full(n, item.fine_id, np.int64),
                    np.stack(poses),
                    np.asarray(pixels, np.int64),
                )
            )
    return ItemViews.concat(parts)


def test_items(scene: Scene) -> list[int]:
    """Ids of the held-out (``test``-flagged) items of a scene."""
    return [it.id for it in scene.items if it.test]


def camera_test_views(
    scene: Scene,
    sim: RobotSim,
    config: TestViewConfig | None = None,
    seed: int = 0,
    progress: bool = False,
) -> ItemViews:
    """The camera-mode test set of a scene: crops and labels of its held-out items."""
    items = test_items(scene)
    if not items:
        raise FiascoError("the scene has no items flagged test (world.test_fraction is 0?)")
    return item_views(scene, sim, items, config or TestViewConfig(), seed, "test_views", progress)


def camera_training_views(
    scene: Scene,
    sim: RobotSim,
    config: ApproachConfig | None = None,
    seed: int = 0,
    items: Sequence[int] | None = None,
    progress: bool = False,
) -> ItemViews:
    """Camera-mode training crops: each (non-test) item seen along an approach from its container's
    approach point backwards (:func:`~fiasco_sim.perception.crops.approach_crops`)."""
    config = config or ApproachConfig()
    ids = [it.id for it in scene.items if not it.test] if items is None else list(items)
    by_id = {it.id: it for it in scene.items}
    parts = []
    far = max(config.distances) + 1.0
    for item_id in tqdm(ids, desc="approach views", unit="item", disable=not progress):
        item = by_id[int(item_id)]
        c = _container_of(scene, item)
        start = (
            item.position[0] - far * math.cos(c.approach[2]),
            item.position[1] - far * math.sin(c.approach[2]),
            c.approach[2],
        )
        parts.append(approach_crops(sim, item.id, config, seed=seed, start=start, scene=scene))
    return ItemViews.concat(parts)


def views_features(views: ItemViews, backbone: Backbone, batch_size: int = 32) -> np.ndarray:
    """Backbone features of a set of views (n, dim)."""
    return crop_features(backbone, views.crops, batch_size)


def cached_view_features(
    kind: str,
    scene: Scene,
    sim: RobotSim,
    scene_key: str,
    backbone: Backbone,
    *,
    seed: int = 0,
    config: TestViewConfig | ApproachConfig | None = None,
    cache: CropFeatureCache | None = None,
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """Features + labels + item ids of ``kind`` = ``test`` or ``train`` views, through the crop
    cache.

    The cache key holds ``scene_key`` (e.g. ``"lab_grocery/seed0"``: whatever identifies the
    scene), the view kind, seed and settings, and the backbone's name and weights hash.
    """
    from fiasco_sim.perception.crop_cache import CropFeatureCache

    if kind not in ("test", "train"):
        raise FiascoError(f"view kind must be 'test' or 'train', got {kind!r}")
    cache = cache or CropFeatureCache()
    if config is None:
        config = TestViewConfig() if kind == "test" else ApproachConfig()
    parts: dict[str, object] = {
        "kind": f"{kind}_views",
        "scene": scene_key,
        "seed": int(seed),
        "config": asdict(config),
        "backbone": backbone.name,
        "weights": backbone.weights_hash,
        "preprocessing": backbone.preprocessing,
    }

    def compute() -> dict[str, np.ndarray]:
        if kind == "test":
            views = camera_test_views(scene, sim, config, seed, progress)  # type: ignore[arg-type]
        else:
            views = camera_training_views(scene, sim, config, seed, progress=progress)  # type: ignore[arg-type]
        return {
            "features": views_features(views, backbone),
            "labels": views.labels,
            "item_ids": views.item_ids,
            "poses": views.poses,
            "pixels": views.pixels,
        }

    return cache.get_or_compute(parts, compute)


def camera_svm_upper_bound(
    task: ViewTask,
    backbone: Backbone,
    *,
    seed: int = 0,
    train_config: ApproachConfig | None = None,
    test_config: TestViewConfig | None = None,
    cache: CropFeatureCache | None = None,
    progress: bool = False,
) -> dict[str, object]:
    """Linear-SVM accuracy on a task's camera-mode test views, trained on camera-mode crops of
    every (non-test) item of every class at once: the upper bound of an incremental learner
    that sees the same crops.

    ``task`` is a loaded :class:`~fiasco_sim.experiment.task.Task`. Features go through the crop
    cache.
    """
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import LinearSVC

    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.world.scene import build_scene

    scene = build_scene(task.world)
    key = f"{task.name}/world-seed{scene.seed}/{scene.texture_source}"
    with RobotSim(scene) as sim:
        train = cached_view_features(
            "train",
            scene,
            sim,
            key,
            backbone,
            seed=seed,
            config=train_config,
            cache=cache,
            progress=progress,
        )
        test = cached_view_features(
            "test",
            scene,
            sim,
            key,
            backbone,
            seed=seed,
            config=test_config,
            cache=cache,
            progress=progress,
        )
    if len(train["labels"]) == 0 or len(test["labels"]) == 0:
        raise FiascoError(f"task {task.name}: no camera-mode crops rendered (items never visible?)")
    clf = make_pipeline(StandardScaler(), LinearSVC(C=0.01, max_iter=5000, random_state=seed))
    clf.fit(train["features"], train["labels"])
    pred = clf.predict(test["features"])
    seen = np.isin(test["labels"], np.unique(train["labels"]))
    return {
        "task": task.name,
        "backbone": backbone.name,
        "classes": int(len(np.unique(train["labels"]))),
        "train_crops": int(len(train["labels"])),
        "test_views": int(len(test["labels"])),
        "test_items": int(len(np.unique(test["item_ids"]))),
        "accuracy": float(np.mean(pred == test["labels"])),
        "accuracy_seen_classes": float(np.mean(pred[seen] == test["labels"][seen]))
        if seen.any()
        else float("nan"),
        "median_train_pixels": float(np.median(train["pixels"])),
        "median_test_pixels": float(np.median(test["pixels"])),
    }
