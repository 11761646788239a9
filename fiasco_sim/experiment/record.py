"""The run record: one self-describing JSON file per run (``DIR/record.json``).

A record holds the full resolved config, package versions, the GL backend, the accuracy
curve over simulated time (interval protocol) or requests (request protocol), final and
average incremental accuracy, train time per update, distance driven, collisions, escapes,
examples per class and wall time. It is written atomically (complete or absent), and
:func:`check_record` is the schema check tests and sweeps use to tell a valid record from a
stale or foreign file.

Everything that measures wall-clock time lives under ``timings`` so that two runs with the
same seed can be compared exactly with :func:`without_timings`.
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import math
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NotRequired, TypedDict, cast

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.storage import write_json

SCHEMA = "fiasco-sim/run-record/2"  # 2: time_escaping_s / time_exploring_s replace time_stuck_s
RECORD_NAME = "record.json"
X_UNITS = ("s", "requests")
PACKAGES = (
    "fiasco-sim",
    "numpy",
    "scipy",
    "scikit-learn",
    "torch",
    "torchvision",
    "mujoco",
    "dm-control",
    "ompl",
    "opencv-python-headless",
    "imageio",
    "matplotlib",
)

#: Required top-level keys and their JSON types.
_REQUIRED: dict[str, type | tuple[type, ...]] = {
    "schema": str,
    "task": str,
    "seed": int,
    "labels": dict,
    "config": dict,
    "environment": dict,
    "curve": dict,
    "final_accuracy": (int, float),
    "average_incremental_accuracy": (int, float),
    "updates": list,
    "distance_driven_m": (int, float),
    "collisions": int,
    "escapes": int,
    "time_escaping_s": (int, float),
    "time_exploring_s": (int, float),
    "examples_per_class": dict,
    "sim_time_s": (int, float),
    "timings": dict,
}
_LABELS = ("protocol", "learner", "acs", "nav", "source")

#: A JSON object whose values are only passed on (written, compared) or checked with isinstance.
JsonObject = dict[str, object]


class Curve(TypedDict):
    """A record's ``curve``: the evaluation points and their accuracy (and classes collected)."""

    x: list[float]
    x_unit: str
    accuracy: list[float]
    classes_collected: NotRequired[list[int]]


class Timings(TypedDict):
    """A record's wall-clock measurements (left out by :func:`without_timings`)."""

    wall_time_s: float
    train_time_per_update_s: float
    train_times_s: list[float]
    setup_s: NotRequired[float]
    episode_s: NotRequired[float]


class Record(TypedDict):
    """A run record (the JSON file's object; :func:`check_record` checks it)."""

    schema: str
    task: str
    seed: int
    labels: dict[str, str | None]
    config: JsonObject
    environment: JsonObject
    curve: Curve
    final_accuracy: float
    average_incremental_accuracy: float
    updates: list[dict[str, float]]
    distance_driven_m: float
    collisions: int
    escapes: int
    time_escaping_s: float
    time_exploring_s: float
    examples_per_class: dict[str, int]
    sim_time_s: float
    extra: JsonObject
    timings: Timings
    #: the sweep's run spec (a sweep's records only)
    run_spec: NotRequired[JsonObject]


_TIMINGS = ("wall_time_s", "train_time_per_update_s", "train_times_s")


@functools.cache
def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages a result depends on (``None`` when absent)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def environment_info(gl: Mapping[str, object] | None = None) -> JsonObject:
    """Versions, platform and the GL backend/renderer (``gl``: from
    :func:`fiasco_sim.gl.gl_info`)."""
    return {
        "packages": package_versions(),
        "platform": platform.platform(),
        "gl": dict(gl) if gl is not None else {"backend": None, "renderer": None},
    }


@dataclass
class EpisodeLog:
    """What an episode accumulates while it runs; :meth:`to_record` turns it into a record."""

    x_unit: str
    curve_x: list[float] = field(default_factory=list)
    curve_accuracy: list[float] = field(default_factory=list)
    updates: list[dict[str, float]] = field(default_factory=list)
    train_times_s: list[float] = field(default_factory=list)
    examples_per_class: dict[str, int] = field(default_factory=dict)
    distance_driven_m: float = 0.0
    collisions: int = 0
    escapes: int = 0
    time_escaping_s: float = 0.0
    time_exploring_s: float = 0.0
    curve_classes_collected: list[int] = field(default_factory=list)
    sim_time_s: float = 0.0
    extra: JsonObject = field(default_factory=dict)

    def add_point(self, x: float, accuracy: float) -> None:
        """Append one evaluation to the accuracy curve."""
        self.curve_x.append(round(float(x), 6))  # simulated time carries float step noise
        self.curve_accuracy.append(float(accuracy))

    def add_update(
        self, x: float, n_new: int, n_total: int, train_time_s: float, **info: float
    ) -> None:
        """Record one learner update (its wall time goes under ``timings``)."""
        self.updates.append(
            {"x": round(float(x), 6), "n_new": int(n_new), "n_total": int(n_total), **info}
        )
        self.train_times_s.append(float(train_time_s))

    def add_collected(self, x: float, n_classes: int) -> None:
        """Append the number of distinct classes collected so far, at the curve's point ``x``."""
        if len(self.curve_classes_collected) >= len(self.curve_x) or not math.isclose(
            self.curve_x[len(self.curve_classes_collected)], round(float(x), 6)
        ):
            raise FiascoError(f"classes-collected point at {x} does not match the accuracy curve")
        self.curve_classes_collected.append(int(n_classes))

    def count_examples(self, class_name: str, n: int) -> None:
        """Add ``n`` training examples of ``class_name`` to the per-class count."""
        self.examples_per_class[class_name] = self.examples_per_class.get(class_name, 0) + int(n)

    def to_record(
        self,
        *,
        task: str,
        seed: int,
        labels: Mapping[str, str | None],
        config: Mapping[str, object],
        environment: Mapping[str, object],
        wall_time_s: float,
    ) -> Record:
        """The finished record (see :func:`check_record` for the schema)."""
        if not self.curve_accuracy:
            raise FiascoError(
                "episode produced no evaluation: cannot write a record without a curve"
            )
        acc = np.asarray(self.curve_accuracy, dtype=float)
        train = np.asarray(self.train_times_s, dtype=float)
        curve: Curve = {
            "x": list(self.curve_x),
            "x_unit": self.x_unit,
            "accuracy": acc.tolist(),
        }
        if self.curve_classes_collected:
            curve["classes_collected"] = list(self.curve_classes_collected)
        return {
            "schema": SCHEMA,
            "task": task,
            "seed": int(seed),
            "labels": {k: labels.get(k) for k in _LABELS},
            "config": dict(config),
            "environment": dict(environment),
            "curve": curve,
            "final_accuracy": float(acc[-1]),
            "average_incremental_accuracy": float(acc.mean()),
            "updates": list(self.updates),
            "distance_driven_m": float(self.distance_driven_m),
            "collisions": int(self.collisions),
            "escapes": int(self.escapes),
            "time_escaping_s": float(self.time_escaping_s),
            "time_exploring_s": float(self.time_exploring_s),
            "examples_per_class": dict(sorted(self.examples_per_class.items())),
            "sim_time_s": float(self.sim_time_s),
            "extra": dict(self.extra),
            "timings": {
                "wall_time_s": float(wall_time_s),
                "train_time_per_update_s": float(train.mean()) if train.size else 0.0,
                "train_times_s": train.tolist(),
            },
        }


def check_record(record: object) -> list[str]:
    """Schema problems of a record (empty list: valid). Used by tests and by sweeps."""
    if not isinstance(record, Mapping):
        return [f"record is a {type(record).__name__}, not an object"]
    problems = []
    for key, tp in _REQUIRED.items():
        if key not in record:
            problems.append(f"missing key {key}")
        elif isinstance(record[key], bool) or not isinstance(record[key], tp):
            problems.append(f"{key}: wrong type {type(record[key]).__name__}")
    if problems:
        return problems
    if record["schema"] != SCHEMA:
        problems.append(f"schema: expected {SCHEMA!r}, got {record['schema']!r}")
    for key in _LABELS:
        if key not in record["labels"]:
            problems.append(f"labels.{key}: missing")
    curve = record["curve"]
    x, acc = curve.get("x"), curve.get("accuracy")
    if curve.get("x_unit") not in X_UNITS:
        problems.append(f"curve.x_unit: expected one of {X_UNITS}, got {curve.get('x_unit')!r}")
    if not isinstance(x, list) or not isinstance(acc, list) or not acc or len(x) != len(acc):
        problems.append("curve: x and accuracy must be non-empty lists of equal length")
    else:
        if any(not _finite(a) or not 0.0 <= a <= 1.0 for a in acc):
            problems.append("curve.accuracy: values must be finite and in [0, 1]")
        if any(not _finite(v) for v in x) or any(b < a for a, b in zip(x, x[1:], strict=False)):
            problems.append("curve.x: values must be finite and non-decreasing")
        elif not problems:
            collected = curve.get("classes_collected")
            if collected is not None and (
                not isinstance(collected, list)
                or len(collected) != len(acc)
                or any(not isinstance(v, int) or isinstance(v, bool) or v < 0 for v in collected)
                or any(b < a for a, b in zip(collected, collected[1:], strict=False))
            ):
                problems.append(
                    "curve.classes_collected: must be non-decreasing counts, one per point"
                )
            if not math.isclose(record["final_accuracy"], acc[-1], abs_tol=1e-12):
                problems.append("final_accuracy: differs from the last point of the curve")
            if not math.isclose(
                record["average_incremental_accuracy"], float(np.mean(acc)), abs_tol=1e-9
            ):
                problems.append("average_incremental_accuracy: differs from the mean of the curve")
    for key in _TIMINGS:
        if key not in record["timings"]:
            problems.append(f"timings.{key}: missing")
    if any(not isinstance(v, int) or v < 0 for v in record["examples_per_class"].values()):
        problems.append("examples_per_class: counts must be non-negative integers")
    for key in (
        "distance_driven_m",
        "collisions",
        "escapes",
        "time_escaping_s",
        "time_exploring_s",
        "sim_time_s",
    ):
        if record[key] < 0:
            problems.append(f"{key}: must be >= 0")
    return problems


def _finite(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def write_record(directory: str | Path, record: Record) -> Path:
    """Check ``record`` and write it atomically to ``directory/record.json``."""
    problems = check_record(record)
    if problems:
        raise FiascoError(f"refusing to write an invalid run record: {problems[0]}")
    path = Path(directory) / RECORD_NAME
    write_json(path, record)
    return path


def read_record(path: str | Path) -> Record | None:
    """The record at ``path`` (a record.json or its directory) if it exists and is valid, else
    ``None``."""
    path = Path(path)
    if path.is_dir():
        path = path / RECORD_NAME
    try:
        with open(path, encoding="utf-8") as fh:
            record = json.load(fh)
    except (OSError, ValueError):
        return None
    return cast(Record, record) if not check_record(record) else None


def without_timings(record: Mapping[str, object]) -> JsonObject:
    """The record minus everything wall-clock dependent (for same-seed comparisons)."""
    out = {k: v for k, v in record.items() if k not in ("timings", "environment")}
    result: JsonObject = json.loads(json.dumps(out))
    return result


def curve_arrays(records: Sequence[Record], key: str = "accuracy") -> tuple[np.ndarray, np.ndarray]:
    """Stack the curves of records that share their x grid: (x, values[n_records, n_points]);
    ``key`` is ``accuracy`` or ``classes_collected`` (records without that curve are an error)."""
    if not records:
        raise FiascoError("no records to stack")
    missing = [r["seed"] for r in records if key not in r["curve"]]
    if missing:
        raise FiascoError(f"records of seeds {missing} have no {key!r} curve")
    xs = [tuple(r["curve"]["x"]) for r in records]
    n = min(len(x) for x in xs)
    x = np.asarray(xs[0][:n], dtype=float)
    curves: list[Mapping[str, object]] = [r["curve"] for r in records]
    values = np.asarray([cast(list[float], c[key])[:n] for c in curves], dtype=float)
    return x, values
