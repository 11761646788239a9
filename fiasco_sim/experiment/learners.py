"""Build an episode's learner and ACS strategy from its ``[learner]`` section, seeded."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from fiasco_sim.errors import ConfigError
from fiasco_sim.experiment.config import LearnerConfig
from fiasco_sim.seeding import derive_rng

if TYPE_CHECKING:
    from fiasco_sim.contracts import Learner, Ranker
    from fiasco_sim.experiment.instances import FeatureInstances


class StreamingParams(Protocol):
    """The hyper-parameters SLDA, CEC and FACT are built from (LearnerConfig's names; read only)."""

    @property
    def learner(self) -> str: ...
    @property
    def shrinkage(self) -> float: ...
    @property
    def hidden_dim(self) -> int: ...
    @property
    def epochs(self) -> int: ...
    @property
    def lr(self) -> float: ...
    @property
    def episodes(self) -> int: ...
    @property
    def n_virtual(self) -> int: ...


def backbone_name(cfg: LearnerConfig) -> str:
    """The backbone of ``cfg`` (the package default when unset)."""
    from fiasco_sim.perception.backbones import DEFAULT_BACKBONE

    return cfg.backbone or DEFAULT_BACKBONE


def distance_threshold(
    cfg: LearnerConfig, dataset_family: str, instances: FeatureInstances | None = None
) -> tuple[float, str]:
    """FIASco's D and where it came from: ``learner.D``, the backbone's calibrated table, or
    calibrated here on the scene's training pool (cached on disk, keyed by the features)."""
    if cfg.D is not None:
        return float(cfg.D), "given"
    from fiasco_sim.perception.backbones import EPISODE_DISTANCE_THRESHOLD, distance_threshold_for

    if dataset_family == "grocery" and backbone_name(cfg) in EPISODE_DISTANCE_THRESHOLD:
        return float(
            EPISODE_DISTANCE_THRESHOLD[backbone_name(cfg)]
        ), "calibrated default (episode regime)"
    table = distance_threshold_for(backbone_name(cfg), dataset_family)
    if table is not None:
        return float(table), "calibrated default"
    if instances is None:
        raise ConfigError(
            f"learner.D: backbone {backbone_name(cfg)} has no calibrated D; set learner.D"
        )
    return _calibrated(cfg, instances), "calibrated on the scene's training pool"


def records_distance_threshold(cfg: LearnerConfig) -> bool:
    """Whether a run's record reports D and its origin (``distance_threshold``): FIASco's, whose
    model is its cluster space (the other learners' D only shapes the ACS statistics)."""
    return cfg.learner == "fiasco"


def calibrates_on_pool(cfg: LearnerConfig) -> bool:
    """Whether the run builds the dataset pool for the learner even when the instance source
    does not use it: FIASco without a given D, whose D may be calibrated on the scene's photos
    (:func:`distance_threshold`)."""
    return cfg.learner == "fiasco" and cfg.D is None


def _calibrated(cfg: LearnerConfig, instances: FeatureInstances) -> float:
    import hashlib
    import json

    import numpy as np

    from fiasco_sim.learning import calibrate_threshold
    from fiasco_sim.settings import cache_dir
    from fiasco_sim.storage import write_json

    X, y = instances.training_pool()
    digest = hashlib.sha256(
        np.ascontiguousarray(X).tobytes() + np.ascontiguousarray(y).tobytes()
    ).hexdigest()[:24]
    path = cache_dir() / "thresholds" / f"{digest}-np{cfg.n_pseudo}.json"
    try:
        return float(json.loads(path.read_text())["D"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    cal = calibrate_threshold(X, y, n_pseudo=cfg.n_pseudo, random_state=0)
    write_json(path, {"D": float(cal.threshold), "n_pseudo": cfg.n_pseudo, "n": int(X.shape[0])})
    return float(cal.threshold)


#: the paper's ACS strategies that read cluster statistics (a learner without its own clusters
#: keeps a ClusterSpace beside its model for them, as the batch SVM does); any registered
#: strategy that needs only the cluster space gets one too (:func:`needs_cluster_space`)
CLUSTER_STRATEGIES = ("low_cluster_weight", "low_cluster_variance", "high_cluster_variance")


#: what SLDA, CEC and FACT offer without a cluster space
_STREAMING_CAPABILITIES = frozenset({"class_counts", "decision_function", "timed_update"})


def needs_cluster_space(cfg: LearnerConfig) -> bool:
    """Whether the strategy of ``cfg`` needs a cluster space of SLDA / CEC / FACT (a capability
    group that only the cluster space meets for them)."""
    from fiasco_sim.learning.strategy_registry import strategy_spec

    needs, _ = strategy_spec(cfg.acs).requirements(cfg.acs_options)
    return any(
        "cluster_space" in group and not set(group) & _STREAMING_CAPABILITIES for group in needs
    )


def make_learner(
    cfg: LearnerConfig, seed: int, dataset_family: str, instances: FeatureInstances | None = None
) -> Learner:
    """A fresh learner of ``cfg.learner``; its random draws are seeded by ``seed``.

    The batch SVM keeps an Agg-Var cluster space with the same D beside its stored data (it
    does not change the SVM), so the cluster-statistic ACS strategies rank its classes too.
    SLDA, CEC and FACT keep one only when ``cfg.acs`` reads cluster statistics (otherwise
    ``low_class_weight`` reads their class counts and ``uniform`` nothing), so by default
    they hold no per-example state.
    """
    from fiasco_sim.learning import BatchSVMClassifier, FIAScoClassifier

    if cfg.learner in ("slda", "cec", "fact"):
        D = (
            distance_threshold(cfg, dataset_family, instances)[0]
            if needs_cluster_space(cfg)
            else None
        )
        return make_streaming_learner(cfg, seed, D)
    D, _ = distance_threshold(cfg, dataset_family, instances)
    if cfg.learner == "svm":
        return BatchSVMClassifier(distance_threshold=D, variance_update=cfg.variance_update)
    rs = int(derive_rng(seed, "learner", "fiasco").integers(2**31))
    return FIAScoClassifier(
        distance_threshold=D,
        n_pseudo=cfg.n_pseudo,
        random_state=rs,
        pseudo_exemplars=cfg.pseudo_exemplars,
        variance_update=cfg.variance_update,
    )


def make_streaming_learner(cfg: StreamingParams, seed: int, D: float | None = None) -> Learner:
    """SLDA, CEC or FACT with the hyper-parameters of ``cfg`` (a LearnerConfig or alike)."""
    from fiasco_sim.learning import CECClassifier, FACTClassifier, StreamingLDAClassifier

    if cfg.learner == "slda":
        return StreamingLDAClassifier(shrinkage=cfg.shrinkage, distance_threshold=D)
    import torch  # noqa: F401  (imported here, so that the first update's time does not include it)

    rs = int(derive_rng(seed, "learner", cfg.learner).integers(2**31))
    if cfg.learner == "cec":
        return CECClassifier(
            episodes=cfg.episodes,
            hidden_dim=cfg.hidden_dim,
            epochs=cfg.epochs,
            lr=cfg.lr,
            random_state=rs,
            distance_threshold=D,
        )
    if cfg.learner == "fact":
        return FACTClassifier(
            n_virtual=cfg.n_virtual,
            hidden_dim=cfg.hidden_dim,
            epochs=cfg.epochs,
            lr=cfg.lr,
            random_state=rs,
            distance_threshold=D,
        )
    raise ConfigError(f"learner.learner: unknown learner {cfg.learner!r}")


def make_ranker(cfg: LearnerConfig, seed: int) -> Ranker:
    """The ACS strategy with its own seeded stream (never the environment's)."""
    from fiasco_sim.learning.strategy_registry import make_strategy, strategy_spec

    rs = int(derive_rng(seed, "acs", cfg.acs).integers(2**31))
    options = dict(cfg.acs_options)
    if "unseen" in strategy_spec(cfg.acs).options:
        options.setdefault("unseen", cfg.unseen)
    return make_strategy(cfg.acs, random_state=rs, **options)
