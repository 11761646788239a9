"""Config sections of an episode: the protocol (``[protocol]``) and the learner (``[learner]``).

Both are frozen dataclasses validated by :func:`fiasco_sim.config.from_mapping`; ``validate``
checks value ranges and names the dotted key of a bad value (``protocol.d_close: must be > 0``).
Defaults follow the paper's protocols (docs/design.md): 30 intervals of 120 s of simulated time,
5–9 examples per container, d_close 1 m; 60 requests of 10 examples, evaluation every 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from fiasco_sim.errors import ConfigError

PROTOCOLS = ("interval", "request")
SOURCES = ("dataset", "camera")
LEARNERS = ("fiasco", "svm", "slda", "cec", "fact")
#: the learners of fiasco_sim.learning.prototypes (a torch head trained in the first session)
DEEP_LEARNERS = ("cec", "fact")


def _key(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


@dataclass(frozen=True)
class ProtocolConfig:
    """How an episode runs: which protocol, how long, where examples come from.

    ``interval``: explore for ``interval_s`` seconds of simulated time, ``n_intervals`` times;
    examples are collected at containers within ``navigation.d_close`` (each holds a random
    ``container_examples`` = (lo, hi) count, inclusive, restocked every interval); containers
    within ``navigation.d_far`` are observed by the navigator (one setting for both stages) —
    with ``line_of_sight`` only those not hidden behind a wall (a robot cannot see through
    walls; ``false``: every container within the radius, through walls). ``request``: ``n_requests`` requests of
    ``request_examples`` examples each, evaluated at the start and every ``eval_every``
    requests. The initial training set covers ``initial_classes`` classes with a random
    (lo, hi) ``initial_examples`` count each (small and uneven, as in the paper).
    ``seed`` is the run seed: every random stream of the episode (initial set, container
    stocks, learner, ACS, navigator, sensor noise) derives from it; the layout is ``world.seed``'s.
    ``test_per_class`` caps the test examples per class (``None``: the whole test split).
    ``detector`` finds items in camera frames in ``camera`` mode (``dataset`` mode uses the
    oracle on the segmentation render: it needs item identities, not pixels).
    ``procedural_*``: images per class generated for the train/test pools of procedural tasks.

    Published-protocol settings (docs/reproduction.md; each switches back alone):
    ``initial_set``: ``classes`` (``initial_classes`` random classes × ``initial_examples``) or
    ``published`` (``initial_total`` examples — default: one per scene class — spread unevenly:
    weight ``randint(initial_weights)`` per class, count ``rint(w/Σw·total)``, ±1 at random
    classes until the sum is right; then ``initial_bonus`` more for every class, 1 in the
    published real-robot code). ``split``: ``official`` (the dataset's train / test split) or
    ``pooled_90_10`` (all photos of a class pooled, then a per-seed stratified 90:10 split).
    ``reuse_photos``: ``false`` hands each photo out once; a class whose photos are used up is
    no longer offered (its containers count as empty). ``spare_containers``: ``duplicate``
    (the world's spare slots hold second containers of some classes) or ``empty`` (one
    container per class is stocked; the others stay empty, as the published map's spare
    slots). ``stock``: ``per_interval`` (a fresh 5–9 count per container every interval) or
    ``per_seed`` (drawn once per seed, restocked to it every interval).
    """

    protocol: Literal["interval", "request"] = "interval"
    seed: int = 0
    interval_s: float = 120.0
    n_intervals: int = 30
    container_examples: tuple[int, int] = (5, 9)
    line_of_sight: bool = True
    initial_classes: int = 5
    initial_examples: tuple[int, int] = (1, 5)
    n_requests: int = 60
    request_examples: int = 10
    eval_every: int = 3
    request_timeout_s: float = 90.0
    source: Literal["dataset", "camera"] = "dataset"
    detector: Literal["oracle", "grid", "onnx"] = "grid"
    test_split: Literal["test", "val"] = "test"
    test_per_class: int | None = None
    procedural_train_per_class: int = 30
    procedural_test_per_class: int = 10
    procedural_image_size: int = 128
    initial_set: Literal["classes", "published"] = "classes"
    initial_total: int | None = None
    initial_weights: tuple[int, int] = (1, 10)
    initial_bonus: int = 0
    split: Literal["official", "pooled_90_10"] = "official"
    reuse_photos: bool = True
    spare_containers: Literal["duplicate", "empty"] = "duplicate"
    stock: Literal["per_interval", "per_seed"] = "per_interval"

    def validate(self, prefix: str = "protocol") -> None:
        """Check value ranges; the error names the dotted key."""
        wl, wh = self.initial_weights
        if not 1 <= wl <= wh:
            raise ConfigError(f"{_key(prefix, 'initial_weights')}: expected [lo, hi] with 1 <= lo <= hi, got [{wl}, {wh}]")
        if self.initial_total is not None and self.initial_total < 0:
            raise ConfigError(f"{_key(prefix, 'initial_total')}: must be >= 0, got {self.initial_total}")
        if self.initial_bonus < 0:
            raise ConfigError(f"{_key(prefix, 'initial_bonus')}: must be >= 0, got {self.initial_bonus}")
        if self.source == "camera":
            for name, value, default in (("split", self.split, "official"),
                                         ("reuse_photos", self.reuse_photos, True)):
                if value != default:
                    raise ConfigError(
                        f"{_key(prefix, name)}: {value!r} needs protocol.source = \"dataset\" (camera examples are rendered views)"
                    )
        positive = {
            "interval_s": self.interval_s, "request_timeout_s": self.request_timeout_s,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f"{_key(prefix, name)}: must be > 0, got {value!r}")
        at_least_one = {
            "n_intervals": self.n_intervals, "n_requests": self.n_requests,
            "request_examples": self.request_examples, "eval_every": self.eval_every,
            "procedural_train_per_class": self.procedural_train_per_class,
            "procedural_test_per_class": self.procedural_test_per_class,
        }
        for name, value in at_least_one.items():
            if value < 1:
                raise ConfigError(f"{_key(prefix, name)}: must be >= 1, got {value!r}")
        if not 16 <= self.procedural_image_size <= 512:
            raise ConfigError(
                f"{_key(prefix, 'procedural_image_size')}: must be in 16..512, got {self.procedural_image_size}"
            )
        if self.seed < 0:
            raise ConfigError(f"{_key(prefix, 'seed')}: must be >= 0, got {self.seed}")
        if self.initial_classes < 0:
            raise ConfigError(f"{_key(prefix, 'initial_classes')}: must be >= 0, got {self.initial_classes}")
        for name in ("container_examples", "initial_examples"):
            lo, hi = getattr(self, name)
            minimum = 1 if name == "initial_examples" else 0
            if lo < minimum or hi < lo:
                raise ConfigError(
                    f"{_key(prefix, name)}: expected [lo, hi] with {minimum} <= lo <= hi, got [{lo}, {hi}]"
                )
        if self.test_per_class is not None and self.test_per_class < 1:
            raise ConfigError(f"{_key(prefix, 'test_per_class')}: must be >= 1, got {self.test_per_class}")


@dataclass(frozen=True)
class LearnerConfig:
    """Which learner learns and which ACS strategy ranks its classes.

    ``D`` is FIASco's cluster distance threshold (``None``: the calibrated default of the
    backbone), ``n_pseudo`` its pseudo-exemplars per class (N_P, 40 for Grocery in the paper).
    ``backbone`` names the feature extractor (``None``: the package default).
    ``shrinkage``: SLDA's covariance shrinkage ε. ``hidden_dim``, ``epochs``, ``lr``: the
    first-session head of CEC and FACT; ``episodes``: CEC's pseudo-incremental episodes;
    ``n_virtual``: FACT's virtual classes (defaults and sources: docs/learning.md).
    ``unseen``: ``first`` (unseen classes lead every statistic ranking) or ``extreme`` (the
    published rule: an unseen class takes the extreme seen value — the smallest positive
    value of the statistic — so it ties with the most wanted class under the ``low_*``
    strategies and with the least wanted under ``high_cluster_variance``).
    ``pseudo_exemplars``: ``weighted`` (N_P per old class shared by cluster weight, singletons
    replicated) or ``published`` (each singleton once; N_P minus the singletons split equally
    among the other clusters). ``variance_update``: ``welford`` (exact) or ``published`` (the
    published code's update, which reuses the variance as the sum of squares and so shrinks
    like 1/n: an ablation only).
    """

    learner: Literal["fiasco", "svm", "slda", "cec", "fact"] = "fiasco"
    acs: str = "low_class_weight"
    D: float | None = None
    n_pseudo: int = 40
    backbone: str | None = None
    allow_random_backbone: bool = False
    shrinkage: float = 1e-4
    hidden_dim: int = 256
    epochs: int = 50
    lr: float = 0.1
    episodes: int = 100
    n_virtual: int = 40
    unseen: Literal["first", "extreme"] = "first"
    pseudo_exemplars: Literal["weighted", "published"] = "weighted"
    variance_update: Literal["welford", "published"] = "welford"

    def validate(self, prefix: str = "learner") -> None:
        """Check value ranges and names; the error names the dotted key."""
        check_learner_params(self, prefix)
        if self.D is not None and not self.D > 0:
            raise ConfigError(f"{_key(prefix, 'D')}: must be > 0, got {self.D!r}")
        if self.n_pseudo < 1:
            raise ConfigError(f"{_key(prefix, 'n_pseudo')}: must be >= 1, got {self.n_pseudo}")
        names = known_strategies()
        if names is not None and self.acs not in names:
            raise ConfigError(
                f"{_key(prefix, 'acs')}: unknown ACS strategy {self.acs!r}; choose one of: {', '.join(names)}"
            )
        if not compatible(self.learner, self.acs):
            raise ConfigError(
                f"{_key(prefix, 'acs')}: {self.acs!r} needs the batch learner (learner = \"svm\")"
            )
        if self.backbone is not None:
            from fiasco_sim.perception.backbones import BACKBONE_NAMES

            if self.backbone not in BACKBONE_NAMES:
                raise ConfigError(
                    f"{_key(prefix, 'backbone')}: unknown backbone {self.backbone!r}; "
                    f"choose one of: {', '.join(BACKBONE_NAMES)}"
                )


def check_learner_params(values: object, prefix: str = "learner") -> None:
    """Ranges of the SLDA / CEC / FACT hyper-parameters of ``values`` (attributes as in LearnerConfig)."""
    import math

    shrinkage = values.shrinkage  # type: ignore[attr-defined]
    if not (isinstance(shrinkage, (int, float)) and math.isfinite(shrinkage) and 0 < shrinkage <= 1):
        raise ConfigError(f"{_key(prefix, 'shrinkage')}: must be in (0, 1], got {shrinkage!r}")
    lr = values.lr  # type: ignore[attr-defined]
    if not (isinstance(lr, (int, float)) and math.isfinite(lr) and lr > 0):
        raise ConfigError(f"{_key(prefix, 'lr')}: must be a finite number > 0, got {lr!r}")
    for name, minimum in (("hidden_dim", 1), ("epochs", 1), ("episodes", 0), ("n_virtual", 1)):
        value = getattr(values, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(f"{_key(prefix, name)}: must be an integer >= {minimum}, got {value!r}")


#: Strategies that need the stored data of the batch learner (SVM only). The cluster-statistic
#: strategies work for both learners: the batch SVM keeps a cluster space beside its data.
BATCH_STRATEGIES = ("redistrict",)


def compatible(learner: str, acs: str) -> bool:
    """Whether ACS strategy ``acs`` can rank the classes of learner ``learner``."""
    if acs in BATCH_STRATEGIES:
        return learner == "svm"
    return True


def known_strategies() -> tuple[str, ...] | None:
    """Names of the ACS strategies of :mod:`fiasco_sim.learning` (``None`` if it has none yet)."""
    try:
        from fiasco_sim.learning import acs  # type: ignore[attr-defined]
    except ImportError:
        try:
            from fiasco_sim import learning as acs  # type: ignore[no-redef]
        except ImportError:
            return None
    names = getattr(acs, "STRATEGIES", None)
    if names is None:
        return None
    return tuple(names)
