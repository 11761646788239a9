"""The ``camera`` instance source: examples are crops of the robot's own views.

Training examples: when the robot collects at a container (interval protocol) or fetches a
requested one (request protocol), it looks, from the pose it actually reached, at the
container's training items in turn (head aimed at each, small seeded head offsets when an
item is viewed again) and crops each visible item around its segmentation box; each crop
is one example. Detections (request protocol) are classified from the crop of their box in
the search frame. The test set is perception's fixed, seeded set of rendered views of the
held-out (``test``-flagged) items, cached by scene, seed and backbone. Beside it, the dataset's
test photos of the scene's classes (the same split a ``dataset`` run tests on) go through the
same learner at every evaluation, so a camera run's curve can be put beside a dataset run's:
``extra.test_curves.dataset_photos`` in the record (its ``curve`` is ``rendered_views``).
"""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.assembly import SourceInputs, register_source

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.perception.backbones import Backbone
    from fiasco_sim.perception.config import CameraConfig
    from fiasco_sim.sim.config import SimConfig
    from fiasco_sim.world.scene import Scene

#: visible pixels (at 640 x 480, scaled by area: ``CameraConfig.scaled_pixels``) an item needs to
#: give a collection crop
MIN_PIXELS = 240
#: ... and an initial-set approach crop, and a test view
APPROACH_MIN_PIXELS = 200
TEST_MIN_PIXELS = 240
HEAD_JITTER = 0.06


class CameraInstances:
    """Examples and test set from rendered head-camera crops (see the module docstring)."""

    needs_rgb = True
    #: the name of the record's ``curve`` (``HasExtraTestSets``)
    test_set_name = "rendered_views"

    def __init__(
        self,
        scene: Scene,
        env: SimEnvironment,
        backbone: Backbone,
        rng: np.random.Generator,
        scene_key: str,
        test_per_class: int | None = None,
        progress: bool = False,
        photos: tuple[np.ndarray, np.ndarray] | None = None,
        camera: CameraConfig | None = None,
    ) -> None:
        """``photos``: the dataset's test photos of the scene's classes ``(X, y)`` (features of
        the same backbone), evaluated beside the rendered views as ``dataset_photos``;
        ``camera``: the render size and crop padding of every view (``[camera]``)."""
        from fiasco_sim.perception.config import CameraConfig
        from fiasco_sim.perception.test_views import TestViewConfig, cached_view_features

        self.scene = scene
        self.env = env
        self.backbone = backbone
        self.dim = int(backbone.dim)
        self._rng = rng
        self.camera = camera = camera or CameraConfig()
        self.classes = np.asarray(sorted({int(c.fine_id) for c in scene.classes}), dtype=np.int64)
        views = TestViewConfig(
            width=camera.crop_width,
            height=camera.crop_height,
            padding=camera.crop_padding,
            min_pixels=camera.scaled_pixels(TEST_MIN_PIXELS),
        )
        test = cached_view_features(
            "test", scene, env.sim, scene_key, backbone, seed=0, config=views, progress=progress
        )
        env.reset()  # the test views moved the robot
        X, y = np.asarray(test["features"], np.float32), np.asarray(test["labels"], np.int64)
        if X.shape[0] == 0:
            raise FiascoError(
                "camera mode: no test views could be rendered (no visible test items)"
            )
        if test_per_class is not None:
            keep = np.concatenate([np.flatnonzero(y == c)[:test_per_class] for c in np.unique(y)])
            X, y = X[np.sort(keep)], y[np.sort(keep)]
        self.test_X, self.test_y = X, y
        self.extra_tests: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if photos is not None:
            self.extra_tests["dataset_photos"] = photos
        self.classes_without_test = sorted(set(self.classes.tolist()) - set(np.unique(y).tolist()))
        test_ids = {it.id for it in scene.items if it.test}
        self._train_items = [
            [i for i in ids if i not in test_ids] for ids in env.container_item_ids
        ]

    @property
    def render_size(self) -> tuple[int, int]:
        """(width, height) of every render the source cuts crops from, the detected field's
        looks and the request protocol's search frames included (``contracts.HasRenderSize``,
        read through ``Episode.frame_size``)."""
        return (self.camera.crop_width, self.camera.crop_height)

    def remaining(self, class_id: int) -> int | None:
        """Always ``None``: rendered views never run out (the instance-source contract)."""
        return None

    def initial_examples(self, class_id: int, n: int) -> np.ndarray:
        """Initial-set examples: crops along seeded approaches to the class's training items
        (perception's approach views; the robot is reset afterwards by the protocol)."""
        from fiasco_sim.perception.crops import ApproachConfig, approach_crops

        containers = [c for c in self.scene.containers if int(c.fine_id) == int(class_id)]
        test_ids = {it.id for it in self.scene.items if it.test}
        items = [i for c in containers for i in c.items if i not in test_ids]
        crops: list[np.ndarray] = []
        cam = self.camera
        config = ApproachConfig(
            width=cam.crop_width,
            height=cam.crop_height,
            padding=cam.crop_padding,
            min_pixels=cam.scaled_pixels(APPROACH_MIN_PIXELS),
        )
        seed = int(self._rng.integers(2**31))
        for item_id in items:
            item = next(it for it in self.scene.items if it.id == item_id)
            c = next(c for c in containers if c.id == item.container)
            far = max(config.distances) + 1.0
            start = (
                item.position[0] - far * np.cos(c.approach[2]),
                item.position[1] - far * np.sin(c.approach[2]),
                c.approach[2],
            )
            crops.extend(
                approach_crops(
                    self.env.sim, item_id, config, seed=seed, start=start, scene=self.scene
                ).crops
            )
            if len(crops) >= n:
                break
        crops = crops[: int(n)]
        if not crops:
            return np.zeros((0, self.dim), np.float32)
        return np.asarray(self.backbone.extract(crops), np.float32)

    def examples(self, env: SimEnvironment, container: int, class_id: int, n: int) -> np.ndarray:
        """Up to ``n`` crops of the container's training items seen from the robot's pose."""
        from fiasco_sim.perception.crops import extract_crops, item_target
        from fiasco_sim.perception.detector_training import aim_head
        from fiasco_sim.perception.oracle_detector import item_boxes

        sim = env.sim
        items = self._train_items[int(container)] or list(env.container_item_ids[int(container)])
        w, h = self.render_size
        min_pixels = self.camera.scaled_pixels(MIN_PIXELS)
        crops = []
        for k in range(int(n)):
            item_id = items[k % len(items)]
            pan, tilt = (
                (0.0, 0.0) if k < len(items) else self._rng.uniform(-HEAD_JITTER, HEAD_JITTER, 2)
            )
            aim_head(sim, item_target(sim, item_id), float(pan), float(tilt))
            seg = sim.item_mask(sim.render_head(w, h, kind="segmentation"))
            found = item_boxes(np.where(seg == item_id, seg, -1), min_pixels)
            if len(found.ids) == 0:
                continue
            got, _ = extract_crops(
                sim.render_head(w, h, kind="rgb"), found.boxes, self.camera.crop_padding
            )
            crops.extend(got)
        sim.set_head(0.0, 0.0, instant=True)
        if not crops:
            return np.zeros((0, self.dim), np.float32)
        return np.asarray(self.backbone.extract(crops), np.float32)

    def crop_features(self, rgb: np.ndarray, boxes: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Features of the padded crops of ``boxes`` in ``rgb``, in one backbone batch, and the
        indices of the boxes that gave a crop (the perceived field's detections)."""
        from fiasco_sim.perception.crops import extract_crops

        crops, kept = extract_crops(rgb, boxes, self.camera.crop_padding)
        if not crops:
            return np.zeros((0, self.dim), np.float32), kept
        return np.asarray(self.backbone.extract(crops), np.float32), kept

    def detection_features(
        self,
        env: SimEnvironment,
        container: int,
        class_id: int,
        rgb: np.ndarray,
        box: Sequence[float],
    ) -> np.ndarray:
        """The feature of a detection: its padded crop in the search frame."""
        from fiasco_sim.perception.crops import extract_crops

        crops, _ = extract_crops(rgb, [box], self.camera.crop_padding)
        if not crops:
            return np.zeros((0, self.dim), np.float32)
        return np.asarray(self.backbone.extract(crops), np.float32)


def scene_key(task_name: str, scene: Scene, sim_config: SimConfig) -> str:
    """What identifies a scene's camera views for the crop cache: the task name plus a digest
    of the world config, the compiled scene's MJCF (so a change to the layout code invalidates
    the cache, not only a change of settings) and the sim config (camera, resolution)."""
    from fiasco_sim.config import to_dict

    config = to_dict(scene.config)
    if (
        not scene.config.clutter.active
    ):  # no clutter: the key of before the setting existed (caches stay valid)
        config.pop("clutter", None)
    h = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
    h.update(scene.to_xml().encode())
    h.update(json.dumps(to_dict(sim_config), sort_keys=True).encode())
    return f"{task_name}/{h.hexdigest()[:16]}"


@register_source("camera", uses_detector=True)
def camera_source(inputs: SourceInputs) -> CameraInstances:
    """The ``camera`` source of a run: crops of the robot's own views, test views cached by
    :func:`scene_key` (the task name, scene and sim config)."""
    from fiasco_sim.experiment.features import dataset_instances
    from fiasco_sim.seeding import derive_rng

    run, world = inputs.run, inputs.world
    pool = inputs.pool
    if pool is None:  # its own stream: the source's is not touched (same examples as before)
        rng = derive_rng(run.seed, "episode", "dataset_photos")
        pool = dataset_instances(world.catalog, run.protocol, world.backbone, rng, inputs.progress)
    return CameraInstances(
        world.scene,
        inputs.env,
        world.backbone,
        inputs.rng,
        scene_key(run.task_name, world.scene, run.task.sim),
        run.protocol.test_per_class,
        progress=inputs.progress,
        photos=(pool.test_X, pool.test_y),
        camera=run.task.camera,
    )
