"""The offline FSCIL benchmark: the paper's "pure FSCIL" setting, no simulation.

Per seed the classes are shuffled and cut into sessions of ``ways`` classes (the last session
takes the remainder); session ``t`` shows each of its classes through ``shots`` training
examples drawn at random from the train split, starting with the first session (no large
base session). With ``base_classes`` = B > 0 it is the *traditional* setting instead: the
first session holds the first B shuffled classes with *all* their training examples, then
sessions of ``ways`` classes × ``shots`` follow. After every increment each learner is scored on the
test split restricted to the classes seen so far; its *average incremental accuracy* is the mean
over increments. Every random choice draws from ``derive_rng(seed, "fscil", ...)``, so the same seed
gives the same class order, the same shots and the same learners' draws.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal, NotRequired, TypedDict

import numpy as np

from fiasco_sim.contracts import TimedUpdate
from fiasco_sim.errors import FiascoError
from fiasco_sim.seeding import derive_rng
from fiasco_sim.storage import atomic_path, write_csv, write_json

if TYPE_CHECKING:
    from fiasco_sim.contracts import Learner
    from fiasco_sim.datasets.base import LabelledImages
    from fiasco_sim.perception.backbones import Backbone


class FSCILRow(TypedDict):
    """One increment of one learner and seed (a row of ``fscil.csv``)."""

    learner: str
    seed: int
    increment: int
    n_classes_seen: int
    accuracy: float


class TimingRow(TypedDict):
    """The wall and CPU seconds of one update (kept apart from the deterministic rows)."""

    learner: str
    seed: int
    increment: int
    update_s: float
    update_cpu_s: float


class SummaryRow(TypedDict):
    """One learner's row of ``summary.csv`` (:func:`summarise`; D added by the benchmark)."""

    learner: str
    mean: float
    std: float
    n_seeds: int
    ci95: float
    last: float
    first_update_s: float
    later_update_s: float
    first_update_cpu_s: float
    later_update_cpu_s: float
    distance_threshold: NotRequired[float | str]


DATASETS = ("procedural", "grocery")
LEARNERS = ("fiasco", "batch_svm", "ncm", "slda", "cec", "fact")
DEFAULT_LEARNERS = ("fiasco", "batch_svm", "ncm")
ALIASES = {"svm": "batch_svm"}  # the episode config's name of the batch SVM
LEARNER_LABELS = {
    "fiasco": "FIASco",
    "batch_svm": "batch SVM",
    "ncm": "nearest class mean",
    "slda": "SLDA",
    "cec": "CEC",
    "fact": "FACT",
}


@dataclass(frozen=True)
class FSCILSettings:
    """What one benchmark run does. ``validate()`` checks it without touching the disk."""

    dataset: str = "procedural"
    backbone: str | None = None  # None: backbones.DEFAULT_BACKBONE
    ways: int = 10
    shots: int = 5
    seeds: int = 10
    first_seed: int = 0
    n_classes: int = 40  # procedural only
    n_per_class: int = 15  # procedural only: training pool per class (shots are drawn from it)
    n_test_per_class: int = 10  # procedural only
    image_size: int = 128  # procedural only
    dataset_seed: int = 0  # procedural only: which generated world of classes
    grocery_root: str | None = None
    distance_threshold: float | None = None  # None: the calibrated default of the backbone
    n_pseudo: int = 40
    threads: int | None = None
    learners: tuple[str, ...] = DEFAULT_LEARNERS
    base_classes: int = (
        0  # > 0: the traditional setting (a base session of this many classes, all shots)
    )
    # SLDA / CEC / FACT hyper-parameters (as in the episode's [learner] section)
    shrinkage: float = 1e-4
    hidden_dim: int = 256
    epochs: int = 50
    lr: float = 0.1
    episodes: int = 100
    n_virtual: int = 40

    def validate(self) -> None:
        """Raise a one-line FiascoError naming the first bad value."""
        from fiasco_sim.perception.backbones import backbone_spec

        if self.dataset not in DATASETS:
            raise FiascoError(
                f"unknown dataset {self.dataset!r}; choose one of: {', '.join(DATASETS)}"
            )
        if self.backbone is not None:
            backbone_spec(self.backbone)
        for name, value in (
            ("ways", self.ways),
            ("shots", self.shots),
            ("seeds", self.seeds),
            ("n_classes", self.n_classes),
            ("n_per_class", self.n_per_class),
            ("n_test_per_class", self.n_test_per_class),
            ("n_pseudo", self.n_pseudo),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise FiascoError(
                    f"{name.replace('_', '-')} must be an integer >= 1, got {value!r}"
                )
        if self.first_seed < 0:
            raise FiascoError(f"first seed must be >= 0, got {self.first_seed}")
        if self.distance_threshold is not None and not (
            math.isfinite(self.distance_threshold) and self.distance_threshold > 0
        ):
            raise FiascoError(
                f"distance threshold D must be a finite number > 0, got {self.distance_threshold}"
            )
        bad = [n for n in self.learners if n not in LEARNERS and n not in ALIASES]
        if bad or not self.learners:
            raise FiascoError(
                f"unknown learners {bad or list(self.learners)}; choose from: {', '.join(LEARNERS)}"
            )
        if self.dataset == "procedural" and self.ways > self.n_classes:
            raise FiascoError(
                f"ways ({self.ways}) exceeds the number of classes ({self.n_classes})"
            )
        if (
            isinstance(self.base_classes, bool)
            or not isinstance(self.base_classes, (int, np.integer))
            or self.base_classes < 0
        ):
            raise FiascoError(f"base-classes must be an integer >= 0, got {self.base_classes!r}")
        if self.dataset == "procedural" and self.base_classes >= self.n_classes:
            raise FiascoError(
                f"base-classes ({self.base_classes}) must be below the number of classes "
                f"({self.n_classes})"
            )
        from fiasco_sim.experiment.config import check_learner_params

        check_learner_params(self, prefix="")
        if self.dataset == "grocery":
            from fiasco_sim.settings import grocery_root

            grocery_root(self.grocery_root)  # raises a MissingResourceError naming the path

    @property
    def backbone_name(self) -> str:
        from fiasco_sim.perception.backbones import DEFAULT_BACKBONE

        return self.backbone or DEFAULT_BACKBONE


@dataclass
class FeatureSplits:
    """Train and test features of one dataset under one backbone."""

    X_train: np.ndarray
    y_train: np.ndarray
    X_test: np.ndarray
    y_test: np.ndarray
    class_names: tuple[str, ...]
    description: str


def _datasets(settings: FSCILSettings) -> tuple[LabelledImages, LabelledImages, str]:
    if settings.dataset == "procedural":
        from fiasco_sim.datasets.procedural import ProceduralGrocery

        gen = ProceduralGrocery(settings.n_classes, settings.dataset_seed)
        n_train = max(settings.n_per_class, settings.shots)
        train = gen.dataset("train", n_train, settings.image_size)
        test = gen.dataset("test", settings.n_test_per_class, settings.image_size)
        return (
            train,
            test,
            (
                f"procedural grocery, {settings.n_classes} classes (seed {settings.dataset_seed}), "
                f"{n_train} train / {settings.n_test_per_class} test images per class"
            ),
        )
    from fiasco_sim.datasets import load_dataset

    grocery_train = load_dataset("grocery", "train", root=settings.grocery_root)
    grocery_test = load_dataset("grocery", "test", root=settings.grocery_root)
    return (
        grocery_train,
        grocery_test,
        f"Grocery Store, official train ({len(grocery_train)}) / test ({len(grocery_test)}) splits",
    )


def load_features(
    settings: FSCILSettings, backbone: Backbone | None = None, *, progress: bool = True
) -> FeatureSplits:
    """Feature banks of the train and test splits (cached on disk by the feature bank)."""
    from fiasco_sim.perception.backbones import load_backbone
    from fiasco_sim.perception.feature_bank import feature_bank

    if backbone is None:
        backbone = load_backbone(settings.backbone_name, threads=settings.threads)
    train, test, description = _datasets(settings)
    X_train, y_train = feature_bank(train, backbone, progress=progress)
    X_test, y_test = feature_bank(test, backbone, progress=progress)
    return FeatureSplits(X_train, y_train, X_test, y_test, tuple(train.class_names), description)


def choose_distance_threshold(
    settings: FSCILSettings, features: FeatureSplits | None = None
) -> tuple[float, str]:
    """D for FIASco and where it came from: given, the backbone's table, or calibrated here.

    Without a table entry (a backbone not calibrated in ``docs/perception.md``) D is calibrated
    on the *train* features by :func:`fiasco_sim.learning.calibration.calibrate_threshold`.
    """
    if settings.distance_threshold is not None:
        return float(settings.distance_threshold), "given"
    from fiasco_sim.perception.backbones import distance_threshold_for

    table = distance_threshold_for(settings.backbone_name, settings.dataset)
    if table is not None:
        return table, "calibrated default"
    if features is None:
        raise FiascoError(
            f"no default D for backbone {settings.backbone_name}; pass --distance-threshold"
        )
    from fiasco_sim.learning.calibration import calibrate_threshold

    cal = calibrate_threshold(
        features.X_train, features.y_train, n_pseudo=settings.n_pseudo, random_state=0
    )
    return cal.threshold, "calibrated on the train split"


LearnerFactory = Callable[[int], "Learner"]


def make_learners(settings: FSCILSettings, D: float) -> dict[str, LearnerFactory]:
    """``name -> (random_state -> fresh estimator)`` for the learners of ``settings``; FIASco uses
    ``D``."""
    from fiasco_sim.experiment.learners import make_streaming_learner
    from fiasco_sim.learning.baselines import BatchSVMClassifier, NearestClassMeanClassifier
    from fiasco_sim.learning.fiasco import FIAScoClassifier

    def streaming(name: str) -> LearnerFactory:
        return lambda rs: make_streaming_learner(_AsLearner(settings, name), rs)

    factories: dict[str, LearnerFactory] = {
        "fiasco": lambda rs: FIAScoClassifier(
            distance_threshold=D, n_pseudo=settings.n_pseudo, random_state=rs
        ),
        "batch_svm": lambda rs: BatchSVMClassifier(),
        "ncm": lambda rs: NearestClassMeanClassifier(),
        "slda": streaming("slda"),
        "cec": streaming("cec"),
        "fact": streaming("fact"),
    }
    return {name: factories[name] for name in settings.learners}


class _AsLearner:
    """The hyper-parameters of FSCILSettings under LearnerConfig's names, for one learner."""

    shrinkage: float
    hidden_dim: int
    epochs: int
    lr: float
    episodes: int
    n_virtual: int

    def __init__(self, settings: FSCILSettings, learner: str) -> None:
        self.learner = learner
        self.shrinkage = settings.shrinkage
        self.hidden_dim = settings.hidden_dim
        self.epochs = settings.epochs
        self.lr = settings.lr
        self.episodes = settings.episodes
        self.n_virtual = settings.n_virtual


def sessions(classes: np.ndarray, ways: int, seed: int, base_classes: int = 0) -> list[np.ndarray]:
    """The classes of ``seed`` in shuffled order, cut into sessions of ``ways`` (last: remainder);
    with ``base_classes`` > 0 the first session holds that many classes instead."""
    order = derive_rng(seed, "fscil", "class-order").permutation(np.asarray(classes))
    head = [order[:base_classes]] if base_classes > 0 else []
    return head + [order[i : i + ways] for i in range(base_classes, order.size, ways)]


def draw_shots(
    y: np.ndarray, session_classes: np.ndarray, shots: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of ``shots`` training examples of each class of the session (no repeats)."""
    picks = []
    for c in session_classes:
        pool = np.flatnonzero(y == c)
        if pool.size < shots:
            raise FiascoError(
                f"class {c} has only {pool.size} training examples, fewer than shots={shots}"
            )
        picks.append(rng.choice(pool, size=shots, replace=False))
    return np.concatenate(picks)


def run_fscil(
    features: FeatureSplits,
    learners: Mapping[str, LearnerFactory],
    *,
    ways: int,
    shots: int,
    seeds: Sequence[int],
    progress: bool = True,
    base_classes: int = 0,
    timings: list[TimingRow] | None = None,
) -> list[FSCILRow]:
    """Rows ``(learner, seed, increment, n_classes_seen, accuracy)`` of every increment.

    ``base_classes`` > 0: the traditional setting (first session = that many classes, with all
    their training examples). ``timings``, when given, receives one ``(learner, seed,
    increment, update_s, update_cpu_s)`` row per update (kept apart: rows are deterministic).
    """
    from tqdm.auto import tqdm

    classes = np.unique(features.y_train)
    if ways > classes.size:
        raise FiascoError(f"ways ({ways}) exceeds the number of classes ({classes.size})")
    if base_classes >= classes.size:
        raise FiascoError(
            f"base classes ({base_classes}) must be below the number of classes ({classes.size})"
        )
    missing = np.setdiff1d(classes, np.unique(features.y_test))
    if missing.size:
        raise FiascoError(f"classes {missing[:5].tolist()} have training but no test examples")
    n_sessions = (1 if base_classes else 0) + math.ceil((classes.size - base_classes) / ways)
    rows: list[FSCILRow] = []
    bar = tqdm(
        total=len(seeds) * n_sessions * len(learners),
        desc="fscil",
        unit="update",
        disable=not progress,
    )
    with bar:
        for seed in seeds:
            plan = sessions(classes, ways, seed, base_classes)
            shot_rng = derive_rng(seed, "fscil", "shots")
            batches = [
                np.flatnonzero(np.isin(features.y_train, s))
                if base_classes and t == 0
                else draw_shots(features.y_train, s, shots, shot_rng)
                for t, s in enumerate(plan)
            ]
            for name, factory in learners.items():
                learner = factory(int(derive_rng(seed, "fscil", "learner", name).integers(2**31)))
                seen = np.empty(0, dtype=classes.dtype)
                for t, (session_classes, idx) in enumerate(zip(plan, batches, strict=True)):
                    learner.partial_fit(features.X_train[idx], features.y_train[idx])
                    seen = np.concatenate([seen, session_classes])
                    test = np.isin(features.y_test, seen)
                    pred = learner.predict(features.X_test[test])
                    rows.append(
                        {
                            "learner": name,
                            "seed": int(seed),
                            "increment": t + 1,
                            "n_classes_seen": int(seen.size),
                            "accuracy": float(np.mean(pred == features.y_test[test])),
                        }
                    )
                    if timings is not None:
                        if isinstance(learner, TimedUpdate):
                            update_s = float(learner.last_update_seconds_)
                            update_cpu_s = float(learner.last_update_cpu_seconds_)
                        else:
                            update_s = update_cpu_s = float("nan")
                        timings.append(
                            {
                                "learner": name,
                                "seed": int(seed),
                                "increment": t + 1,
                                "update_s": update_s,
                                "update_cpu_s": update_cpu_s,
                            }
                        )
                    bar.update(1)
    return rows


def summarise(rows: Sequence[FSCILRow], timings: Sequence[TimingRow] = ()) -> list[SummaryRow]:
    """Per learner: mean, sample std (ddof=1; 0 for one seed) and the half-width of the 95 %
    Student-t confidence interval of the mean (``ci95``; 0 for one seed) of the average
    incremental accuracy, the mean accuracy after the last increment (``last``) and, from
    ``timings``, mean wall / CPU seconds of the first update and of the later ones."""
    from scipy.stats import t as student_t

    out: list[SummaryRow] = []
    for name in dict.fromkeys(r["learner"] for r in rows):
        per_seed: dict[int, list[float]] = {}
        for r in rows:
            if r["learner"] == name:
                per_seed.setdefault(r["seed"], []).append(r["accuracy"])
        avg = np.array([np.mean(v) for v in per_seed.values()])
        std = float(np.std(avg, ddof=1)) if avg.size > 1 else 0.0
        ci = (
            float(student_t.ppf(0.975, avg.size - 1) * std / np.sqrt(avg.size))
            if avg.size > 1
            else 0.0
        )
        last = float(np.mean([v[-1] for v in per_seed.values()]))
        first_s, later_s = _update_means(timings, name, "update_s")
        first_cpu_s, later_cpu_s = _update_means(timings, name, "update_cpu_s")
        out.append(
            {
                "learner": name,
                "mean": float(avg.mean()),
                "std": std,
                "n_seeds": int(avg.size),
                "ci95": ci,
                "last": last,
                "first_update_s": first_s,
                "later_update_s": later_s,
                "first_update_cpu_s": first_cpu_s,
                "later_update_cpu_s": later_cpu_s,
            }
        )
    return out


def _update_means(
    timings: Sequence[TimingRow], name: str, key: Literal["update_s", "update_cpu_s"]
) -> tuple[float, float]:
    """Mean ``key`` seconds of learner ``name``'s first update and of its later ones (NaN when
    there are none)."""
    times = [(r["increment"], r[key]) for r in timings if r["learner"] == name]
    first = [t for i, t in times if i == 1]
    later = [t for i, t in times if i > 1]
    return (
        float(np.mean(first)) if first else float("nan"),
        float(np.mean(later)) if later else float("nan"),
    )


def plot_curves(path: Path, rows: Sequence[FSCILRow], title: str) -> None:
    """Accuracy after each increment, mean over seeds with a ±1σ band, one line per learner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    styles = ("-", "--", ":", "-.")
    for k, name in enumerate(dict.fromkeys(r["learner"] for r in rows)):
        mine = [r for r in rows if r["learner"] == name]
        seen = sorted({r["n_classes_seen"] for r in mine})
        acc = np.array(
            [[r["accuracy"] for r in mine if r["n_classes_seen"] == s] for s in seen], dtype=float
        )
        mean = 100 * acc.mean(1)
        std = 100 * acc.std(1, ddof=1) if acc.shape[1] > 1 else np.zeros_like(mean)
        ax.plot(
            seen,
            mean,
            styles[k % len(styles)],
            marker="o",
            ms=3,
            label=LEARNER_LABELS.get(name, name),
        )
        ax.fill_between(seen, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("classes seen")
    ax.set_ylabel("test accuracy on seen classes (%)")
    ax.set_ylim(0, 100)
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def write_outputs(
    out_dir: Path,
    rows: Sequence[FSCILRow],
    summary: Sequence[SummaryRow],
    title: str,
) -> dict[str, Path]:
    """``fscil.csv``, ``summary.csv`` and ``fscil.png`` under ``out_dir``, each written
    atomically."""
    paths = {
        "curves": out_dir / "fscil.csv",
        "summary": out_dir / "summary.csv",
        "plot": out_dir / "fscil.png",
    }
    write_csv(paths["curves"], rows, ("learner", "seed", "increment", "n_classes_seen", "accuracy"))
    write_csv(
        paths["summary"],
        summary,
        (
            "learner",
            "mean",
            "std",
            "n_seeds",
            "distance_threshold",
            "ci95",
            "last",
            "first_update_s",
            "later_update_s",
            "first_update_cpu_s",
            "later_update_cpu_s",
        ),
    )
    plot_curves(paths["plot"], rows, title)
    return paths


def run_benchmark(
    settings: FSCILSettings, out_dir: Path | None = None, *, progress: bool = True
) -> tuple[list[FSCILRow], list[SummaryRow], dict[str, Path]]:
    """Validate, extract (or read cached) features, run all seeds, write outputs when
    ``out_dir``."""
    settings.validate()
    from fiasco_sim.perception.backbones import load_backbone

    backbone = load_backbone(
        settings.backbone_name, threads=settings.threads
    )  # weights checked here
    features = load_features(settings, backbone, progress=progress)
    D, D_source = choose_distance_threshold(settings, features)
    learners = make_learners(settings, D)
    seeds = list(range(settings.first_seed, settings.first_seed + settings.seeds))
    timings: list[TimingRow] = []
    rows = run_fscil(
        features,
        learners,
        ways=settings.ways,
        shots=settings.shots,
        seeds=seeds,
        progress=progress,
        base_classes=settings.base_classes,
        timings=timings,
    )
    summary = summarise(rows, timings)
    for r in summary:
        r["distance_threshold"] = D if r["learner"] == "fiasco" else ""
    paths: dict[str, Path] = {}
    if out_dir is not None:
        setting = f"base {settings.base_classes} classes, then " if settings.base_classes else ""
        title = (
            f"{setting}{settings.ways}-way {settings.shots}-shot FSCIL · {settings.backbone_name} "
            f"· D={D:.4g} ({D_source}) · {len(seeds)} seeds\n{features.description}"
        )
        paths = write_outputs(Path(out_dir), rows, summary, title)
        paths["run"] = Path(out_dir) / "run.json"
        write_json(
            paths["run"],
            {
                "settings": dataclasses.asdict(settings),
                "backbone": backbone.name,
                "weights_sha256": backbone.weights_hash,
                "distance_threshold": D,
                "distance_threshold_source": D_source,
                "features": features.description,
                "seeds": seeds,
                "summary": summary,
            },
        )
    return rows, summary, paths
