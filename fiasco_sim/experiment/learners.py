"""Build an episode's learner and ACS strategy from its ``[learner]`` section, seeded."""

from __future__ import annotations

from typing import Any

from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.config import LearnerConfig
from fiasco_sim.seeding import derive_rng


def backbone_name(cfg: LearnerConfig) -> str:
    """The backbone of ``cfg`` (the package default when unset)."""
    from fiasco_sim.perception.backbones import DEFAULT_BACKBONE

    return cfg.backbone or DEFAULT_BACKBONE


def distance_threshold(cfg: LearnerConfig, dataset_family: str) -> float:
    """FIASco's D: ``learner.D`` if set, else the calibrated default of the backbone."""
    if cfg.D is not None:
        return float(cfg.D)
    from fiasco_sim.perception import backbones

    lookup = getattr(backbones, "distance_threshold_for", None)
    if lookup is None:
        raise ConfigError("learner.D: no calibrated default available for this backbone; set learner.D")
    return float(lookup(backbone_name(cfg), dataset_family))


def make_learner(cfg: LearnerConfig, seed: int, dataset_family: str) -> Any:
    """A fresh FIASco or batch-SVM learner; FIASco's pseudo-exemplar draws are seeded by ``seed``."""
    from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier

    if cfg.learner == "svm":
        return BatchSVMClassifier()
    rs = int(derive_rng(seed, "learner", "fiasco").integers(2**31))
    return FIAScoClassifier(distance_threshold=distance_threshold(cfg, dataset_family),
                            n_pseudo=cfg.n_pseudo, random_state=rs)


def make_ranker(cfg: LearnerConfig, seed: int) -> Any:
    """The ACS strategy with its own seeded stream (never the environment's)."""
    from fiasco_sim.learning import make_strategy

    rs = int(derive_rng(seed, "acs", cfg.acs).integers(2**31))
    return make_strategy(cfg.acs, random_state=rs)
