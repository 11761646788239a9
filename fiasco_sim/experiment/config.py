"""Config sections of an episode: the protocol (``[protocol]``) and the learner (``[learner]``).

Both are frozen dataclasses validated by :func:`fiasco_sim.config.from_mapping`; ``validate``
checks value ranges and names the dotted key of a bad value (``protocol.d_close: must be > 0``).
Defaults follow the paper's protocols (docs/design.md): 30 intervals of 120 s of simulated time,
5–9 examples per container, d_close 1 m; 60 requests of 10 examples, evaluation every 3.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from fiasco_sim.constraints import Interval, Options, Pair, check_constraints, check_values
from fiasco_sim.errors import ConfigError

LEARNERS = ("fiasco", "svm", "slda", "cec", "fact")
#: the learners of fiasco_sim.learning.prototypes (a torch head trained in the first session)
DEEP_LEARNERS = ("cec", "fact")


def _key(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


_POSITIVE = Interval(float, 0, None, closed="neither")
#: the open-set test's scale per instance source when ``protocol.novelty_scale`` is unset: for
#: photos and for the robot's own crops, each where the views of learned and of unseen classes
#: separated best (docs/perception.md, "Open set")
NOVELTY_SCALES = {"dataset": 1.5, "camera": 1.75}
_AT_LEAST_0 = Interval(int, 0, None, closed="left")
_AT_LEAST_1 = Interval(int, 1, None, closed="left")

#: Ranges of the SLDA / CEC / FACT hyper-parameters (shared with ``fscil``'s settings).
LEARNER_PARAMS: dict[str, list[Any]] = {
    "shrinkage": [Interval(float, 0, 1, closed="right")],
    "lr": [Interval(float, 0, None, closed="neither", text="a finite number > 0")],
    "hidden_dim": [Interval(int, 1, None, closed="left", text="an integer >= 1")],
    "epochs": [Interval(int, 1, None, closed="left", text="an integer >= 1")],
    "episodes": [Interval(int, 0, None, closed="left", text="an integer >= 0")],
    "n_virtual": [Interval(int, 1, None, closed="left", text="an integer >= 1")],
}


@dataclass(frozen=True)
class ProtocolConfig:
    """How an episode runs: which protocol, how long, where examples come from.

    ``interval``: explore for ``interval_s`` seconds of simulated time, ``n_intervals`` times;
    examples are collected at containers within ``navigation.d_close`` (each holds a random
    ``container_examples`` = (lo, hi) count, inclusive, restocked every interval); containers
    within ``navigation.d_far`` are observed by the navigator (one setting for both stages) —
    with ``line_of_sight`` only those not hidden behind a wall (a robot cannot see through
    walls; ``false``: every container within the radius, through walls). ``request``:
    ``n_requests`` requests of ``request_examples`` examples each, evaluated at the start and
    every ``eval_every`` requests. The initial training set covers ``initial_classes`` classes
    with a random (lo, hi) ``initial_examples`` count each (small and uneven, as in the paper).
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
    ``per_seed`` (drawn once per seed, restocked to it every interval). ``stock_split``: ``none``
    (every container — one class patch — draws its own count) or ``by_items`` (one count per
    scene container, shared among its class patches by their items, so clutter's mixed
    containers and misplaced items add no examples; the same draws without clutter;
    :mod:`~fiasco_sim.experiment.stock`). Left out of the record's config at ``none``.

    ``perception`` — what the interval protocol's field knows (docs/perception.md, "The
    perceived field"): ``oracle`` (the paper's simulation: the true class and stock of every
    container in view) or ``detected`` (``perception_hz`` head-camera frames per simulated
    second go through the detector, the backbone and the current learner into a per-container
    belief; the forces follow the believed classes; 1 by default, chosen against 2 at ten paired
    seeds with and without clutter, docs/experiments.md, "Third pass"). The request protocol
    always classifies its own detections, so ``detected`` is an interval-protocol setting.
    ``novelty`` — the detected belief's open-set test (docs/perception.md, "Open set"): ``none``
    (a view is always one of the learned classes) or ``distance`` (the default: a view farther
    than ``novelty_scale`` × D from every centroid of the learner's cluster space is novel; a
    container whose views are mostly novel is believed to hold an unseen class and gets the
    force of the most wanted unseen class). ``novelty_scale`` unset: the source's own scale
    (:data:`NOVELTY_SCALES`, each chosen from the views' distances measured there; read it
    resolved from :attr:`novelty_scale_used`). Read only with ``perception = "detected"``.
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
    stock_split: Literal["none", "by_items"] = field(
        default="none", metadata={"omit_if_default": True}
    )
    perception: Literal["oracle", "detected"] = "oracle"
    perception_hz: float = 1.0
    novelty: Literal["none", "distance"] = "distance"
    novelty_scale: float | None = None

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "seed": [_AT_LEAST_0],
        "interval_s": [_POSITIVE],
        "perception_hz": [_POSITIVE],
        "novelty_scale": [_POSITIVE, None],
        "request_timeout_s": [_POSITIVE],
        **{
            name: [_AT_LEAST_1]
            for name in (
                "n_intervals",
                "n_requests",
                "request_examples",
                "eval_every",
                "procedural_train_per_class",
                "procedural_test_per_class",
            )
        },
        "container_examples": [Pair(0)],
        "initial_classes": [_AT_LEAST_0],
        "initial_examples": [Pair(1)],
        "test_per_class": [_AT_LEAST_1, None],
        "procedural_image_size": [Interval(int, 16, 512)],
        "initial_total": [_AT_LEAST_0, None],
        "initial_weights": [Pair(1)],
        "initial_bonus": [_AT_LEAST_0],
    }

    @property
    def novelty_scale_used(self) -> float:
        """The open-set test's scale: ``novelty_scale``, or the source's own when unset."""
        if self.novelty_scale is not None:
            return float(self.novelty_scale)
        return NOVELTY_SCALES[self.source]

    def validate(self, prefix: str = "protocol") -> None:
        """Check the constraint table, then the rules between keys; the error names the dotted
        key."""
        check_constraints(self, prefix)
        if self.perception == "detected" and self.protocol != "interval":
            raise ConfigError(
                f'{_key(prefix, "perception")}: "detected" needs protocol.protocol = "interval" '
                "(the request protocol always classifies its own detections)"
            )
        if self.source == "camera":
            for name, value, default in (
                ("split", self.split, "official"),
                ("reuse_photos", self.reuse_photos, True),
            ):
                if value != default:
                    raise ConfigError(
                        f'{_key(prefix, name)}: {value!r} needs protocol.source = "dataset" '
                        f"(camera examples are rendered views)"
                    )


@dataclass(frozen=True)
class LearnerConfig:
    """Which learner learns and which ACS strategy ranks its classes.

    ``D`` is FIASco's cluster distance threshold (``None``: the calibrated default of the
    backbone), ``n_pseudo`` its pseudo-exemplars per class (N_P, 40 for Grocery in the paper).
    ``backbone`` names the feature extractor (``None``: the package default).
    ``shrinkage``: SLDA's covariance shrinkage ε. ``hidden_dim``, ``epochs``, ``lr``: the
    first-session head of CEC and FACT; ``episodes``: CEC's pseudo-incremental episodes;
    ``n_virtual``: FACT's virtual classes (defaults and sources: docs/learning.md).
    ``acs_options``: settings of the ACS strategy (its registered options, docs/learning.md;
    empty: its defaults; left out of the record's config when empty).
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
    acs_options: dict[str, object] = field(default_factory=dict, metadata={"omit_if_empty": True})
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

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **LEARNER_PARAMS,
        "D": [_POSITIVE, None],
        "n_pseudo": [_AT_LEAST_1],
        "acs": [Options(lambda: known_strategies(), "ACS strategy")],
        "backbone": [Options(lambda: _backbone_names(), "backbone"), None],
    }

    def validate(self, prefix: str = "learner") -> None:
        """Check the constraint table, then the learner / strategy pairing; the error names the
        dotted key."""
        check_constraints(self, prefix)
        from fiasco_sim.learning.strategy_registry import strategy_spec

        strategy_spec(self.acs).settings(self.acs_options, _key(prefix, "acs_options"))
        if not compatible(self.learner, self.acs, self.acs_options):
            raise ConfigError(
                f'{_key(prefix, "acs")}: {self.acs!r} needs the batch learner (learner = "svm")'
            )


def check_learner_params(values: object, prefix: str = "learner") -> None:
    """Ranges of the SLDA / CEC / FACT hyper-parameters of ``values`` (attributes as in
    LearnerConfig)."""
    check_values(values, LEARNER_PARAMS, prefix)


def _backbone_names() -> Sequence[str]:
    from fiasco_sim.perception.backbones import BACKBONE_NAMES

    return BACKBONE_NAMES


#: Strategies that need the stored data of the batch learner (SVM only). The cluster-statistic
#: strategies work for both learners: the batch SVM keeps a cluster space beside its data.
BATCH_STRATEGIES = ("redistrict",)


def compatible(learner: str, acs: str, options: Mapping[str, object] | None = None) -> bool:
    """Whether ACS strategy ``acs`` (with its settings ``options``) can rank the classes of
    learner ``learner``: one that needs the stored training data (``redistrict``, or a
    combination with it) needs the batch SVM."""
    if acs in BATCH_STRATEGIES:
        return learner == "svm"
    from fiasco_sim.learning.strategy_registry import strategy_spec

    needs, _ = strategy_spec(acs).requirements(options)
    return learner == "svm" or ("training_data",) not in needs


def known_strategies() -> tuple[str, ...]:
    """Names of every registered ACS strategy (:mod:`fiasco_sim.learning.strategy_registry`),
    the test-set ceiling included."""
    from fiasco_sim.learning.strategy_registry import strategy_names

    return strategy_names(every=True)
