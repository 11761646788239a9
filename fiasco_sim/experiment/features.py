"""Feature vectors of the ``dataset`` instance source, cached by the feature bank.

Procedural tasks: the world's own class generator renders ``procedural_train_per_class``
train-split and ``procedural_test_per_class`` test-split photos of each scene class (the
same appearance as the items' textures). Grocery tasks: the official train split and the
test (or validation) split of the scene's classes. ``protocol.split = "pooled_90_10"`` pools
the two and splits every class 90:10 per seed (the published protocol). Features are extracted once
per (dataset, backbone) and cached on disk, so sweeps never recompute them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.assembly import SourceInputs, register_source
from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
from fiasco_sim.experiment.instances import FeatureInstances
from fiasco_sim.experiment.learners import backbone_name

if TYPE_CHECKING:
    from fiasco_sim.datasets.base import LabelledImages
    from fiasco_sim.perception.backbones import Backbone
    from fiasco_sim.perception.frozen import Runtime
    from fiasco_sim.world.catalog import Catalog


def load_backbone_for(cfg: LearnerConfig, runtime: Runtime = "eager") -> Backbone:
    """The episode's backbone (random weights only when ``learner.allow_random_backbone``), run
    ``runtime`` (:mod:`fiasco_sim.perception.frozen`)."""
    from fiasco_sim.perception.backbones import load_backbone

    return load_backbone(
        backbone_name(cfg), allow_random=cfg.allow_random_backbone, runtime=runtime
    )


def dataset_family(catalog: Catalog) -> str:
    """``procedural`` or ``grocery``: the family the backbone's calibrated D belongs to."""
    return "procedural" if catalog.source == "procedural" else "grocery"


def scene_datasets(
    catalog: Catalog, protocol: ProtocolConfig
) -> tuple[LabelledImages, LabelledImages]:
    """(train, test) labelled-image datasets covering the scene's classes."""
    ids = [c.fine_id for c in catalog.classes]
    if catalog.source == "procedural":
        from fiasco_sim.datasets.procedural import ProceduralGrocery

        # a generator of exactly the classes up to the largest scene id (the catalog's own may
        # hold more: its first n classes are the same under any n, but the feature cache key
        # names n, so this keeps the cached features of earlier runs)
        assert catalog.procedural is not None
        gen = ProceduralGrocery(max(ids) + 1, catalog.procedural.seed, catalog.procedural.families)
        size = protocol.procedural_image_size
        train = gen.dataset("train", protocol.procedural_train_per_class, size, fine_ids=ids)
        test = gen.dataset("test", protocol.procedural_test_per_class, size, fine_ids=ids)
        return train, test
    from fiasco_sim.datasets import load_dataset

    root = catalog.config.grocery_root
    return load_dataset("grocery", "train", root=root), load_dataset(
        "grocery", protocol.test_split, root=root
    )


def dataset_instances(
    catalog: Catalog,
    protocol: ProtocolConfig,
    backbone: Backbone,
    rng: np.random.Generator,
    progress: bool = False,
) -> FeatureInstances:
    """The ``dataset`` instance source of a scene: cached train/test features of its classes."""
    from fiasco_sim.perception.feature_bank import feature_bank

    train, test = scene_datasets(catalog, protocol)
    X_train, y_train = feature_bank(train, backbone, progress=progress)
    X_test, y_test = feature_bank(test, backbone, progress=progress)
    ids = [c.fine_id for c in catalog.classes]
    if protocol.split == "pooled_90_10":
        from fiasco_sim.experiment.paper import pooled_split

        keep_train, keep_test = np.isin(y_train, ids), np.isin(y_test, ids)
        X_train, y_train, X_test, y_test = pooled_split(
            X_train[keep_train], y_train[keep_train], X_test[keep_test], y_test[keep_test], rng
        )
    return FeatureInstances(
        X_train,
        y_train,
        X_test,
        y_test,
        ids,
        rng,
        protocol.test_per_class,
        reuse=protocol.reuse_photos,
    )


@register_source("dataset", uses_pool=True)
def dataset_source(inputs: SourceInputs) -> FeatureInstances:
    """The ``dataset`` source is the dataset pool itself (:func:`dataset_instances`, built by
    the run before the source)."""
    if inputs.pool is None:
        raise FiascoError("the dataset source needs the dataset pool (built when uses_pool)")
    return inputs.pool
