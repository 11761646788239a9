"""Run-time checks that an implementation keeps its contract (:mod:`fiasco_sim.contracts`).

As Gymnasium ships ``check_env``, this module ships one checker per contract:

* :func:`check_learner` — scikit-learn's ``check_estimator`` (with the project's declared
  departures from scikit-learn's conventions, :data:`SKLEARN_DEPARTURES`) plus the incremental
  contract: ``partial_fit`` grows ``classes_``, predictions come from it, ``fit`` forgets,
  equal seeds give equal models, bad input and bad hyper-parameters are one-line errors;
* :func:`check_instance_source` — test set and example shapes, labels, ``remaining``,
  equal seeds give equal draws;
* :func:`check_detector` — boxes inside the frame, scores in [0, 1], item ids, determinism,
  the frame left untouched, a bad frame rejected;
* :func:`check_navigator` — commands finite and within the speed limits, forces for the
  ordering, counters and time per state, determinism;
* :func:`check_strategy` — an ACS strategy ranks every class exactly once, is deterministic
  for a seed, fails clearly (one-line FiascoError) on a learner without what it needs, and does
  not read the test set (its orders do not change when the test labels are permuted or the
  test features redrawn) unless it declares so.

Each raises :class:`ContractError` naming the implementation and the broken contract. The
tests run every checker over every registered implementation (``tests/test_contracts.py``).
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from fiasco_sim.contracts import Detector, InstanceSource, Learner, Navigator, Strategy

__all__ = [
    "SKLEARN_DEPARTURES",
    "TORCH_DEPARTURES",
    "ContractError",
    "check_detector",
    "check_instance_source",
    "check_learner",
    "check_navigator",
    "check_strategy",
]


class ContractError(FiascoError):
    """An implementation breaks a contract of :mod:`fiasco_sim.contracts`."""


def _fail(obj: object, contract: str, what: str) -> ContractError:
    return ContractError(f"{type(obj).__name__} breaks the {contract} contract: {what}")


def _expect_error(
    obj: object, contract: str, what: str, call: Callable[[], object], mentions: str | None = None
) -> None:
    """``call()`` must raise a FiascoError (whose message names ``mentions``, when given)."""
    try:
        call()
    except FiascoError as exc:
        if mentions is not None and mentions not in str(exc):
            raise _fail(
                obj, contract, f"{what}: the error does not name {mentions!r}: {exc}"
            ) from None
        if "\n" in str(exc).strip():
            raise _fail(obj, contract, f"{what}: the error is not one line: {exc!r}") from None
        return
    except Exception as exc:  # noqa: BLE001  (any other exception breaks the contract)
        raise _fail(
            obj, contract, f"{what}: raised {type(exc).__name__} ({exc}), not a FiascoError"
        ) from None
    raise _fail(obj, contract, f"{what}: no error was raised")


# ---------------------------------------------------------------------------------- learners

#: scikit-learn estimator checks the project's learners fail on purpose, with the reason
#: (passed to ``check_estimator(expected_failed_checks=...)``; any other failure breaks the
#: contract).
SKLEARN_DEPARTURES: dict[str, str] = {
    "check_n_features_in_after_fitting": (
        "a width mismatch is a one-line FiascoError in the project's words"
    ),
    "check_complex_data": "bad input is a one-line FiascoError in the project's words",
    "check_dtype_object": "bad input is a one-line FiascoError in the project's words",
    "check_estimators_empty_data_messages": (
        "bad input is a one-line FiascoError in the project's words"
    ),
    "check_fit2d_predict1d": "bad input is a one-line FiascoError in the project's words",
    "check_requires_y_none": "bad input is a one-line FiascoError in the project's words",
    "check_classifiers_regression_target": (
        "bad labels are a one-line FiascoError in the project's words"
    ),
    "check_supervised_y_2d": "a column y is accepted without a DataConversionWarning",
    "check_estimator_sparse_tag": "features are dense vectors; sparse input is not supported",
    "check_estimator_sparse_array": "features are dense vectors; sparse input is not supported",
    "check_estimator_sparse_matrix": "features are dense vectors; sparse input is not supported",
    "check_classifiers_classes": (
        "decision_function is (n, n_classes) also for two classes (one score per class)"
    ),
    "check_classifiers_train": (
        "decision_function is (n, n_classes) also for two classes (one score per class)"
    ),
}

#: further departures of the torch learners (CEC, FACT)
TORCH_DEPARTURES: dict[str, str] = {
    "check_estimators_pickle": (
        "the torch head is a class made inside make_head (learning/prototypes.py)"
    ),
    "check_methods_subset_invariance": (
        "float32 torch batches differ from single rows in the last digits"
    ),
    "check_methods_sample_order_invariance": (
        "float32 torch batches differ in the last digits when reordered"
    ),
}


def _blobs(
    seed: int = 0, n_per_class: int = 20, n_classes: int = 3, dim: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.normal(0.0, 4.0, size=(n_classes, dim))
    X = np.concatenate([c + rng.normal(0.0, 0.5, size=(n_per_class, dim)) for c in centres])
    y = np.repeat(np.arange(n_classes), n_per_class)
    order = rng.permutation(y.size)
    return X[order], y[order]


def check_learner(
    learner: Learner,
    *,
    invalid_params: Mapping[str, object] | None = None,
    sklearn: bool = True,
    expected_failed_checks: Mapping[str, str] | None = None,
    min_train_accuracy: float = 0.8,
    capabilities: Sequence[str] = (),
) -> None:
    """Check ``learner`` (unfitted; it is cloned, never changed) against the learner contract.

    ``invalid_params``: hyper-parameters each of which alone must make the first
    ``partial_fit`` raise a one-line FiascoError naming it. ``sklearn``: also run
    scikit-learn's ``check_estimator``; its checks named in :data:`SKLEARN_DEPARTURES` and
    ``expected_failed_checks`` may fail, any other failure breaks the contract.
    ``capabilities``: names of :data:`fiasco_sim.contracts.CAPABILITIES` the learner declares;
    each must hold once it is fitted, and every capability it has (declared or not) must keep
    its promise (cluster space and counts cover ``classes_``, stored data and timings add up).
    """
    from fiasco_sim.contracts import CAPABILITIES, HasDecisionFunction

    unknown = [c for c in capabilities if c not in CAPABILITIES]
    if unknown:
        raise FiascoError(
            f"unknown learner capability {unknown[0]!r}; choose from {', '.join(CAPABILITIES)}"
        )
    from sklearn.base import clone

    from fiasco_sim.learning.validation import NotFittedFiascoError

    contract = "learner"
    try:
        est: Learner = clone(learner)
    except Exception as exc:  # noqa: BLE001
        raise _fail(learner, contract, f"clone(get_params()) failed: {exc}") from None
    X, y = _blobs()
    first, second = np.isin(y, [0, 1]), np.isin(y, [1, 2])
    try:
        est.predict(X)
    except NotFittedFiascoError:
        pass
    except Exception as exc:  # noqa: BLE001
        raise _fail(
            learner,
            contract,
            f"predict before any fit raised {type(exc).__name__}, not NotFittedFiascoError",
        ) from None
    else:
        raise _fail(learner, contract, "predict before any fit did not raise NotFittedFiascoError")
    if est.partial_fit(X[first], y[first]) is not est:
        raise _fail(learner, contract, "partial_fit does not return the learner")
    _check_classes(learner, est, [0, 1], "after the first increment")
    _check_predictions(learner, est, X)
    for name in capabilities:
        if not isinstance(est, CAPABILITIES[name]):
            raise _fail(
                learner,
                contract,
                f"declares the capability {name} "
                f"({CAPABILITIES[name].__name__}) but lacks it once fitted",
            )
    _check_capabilities(learner, est, int(first.sum()), 0)
    est.partial_fit(X[second], y[second])  # class 1 returns, class 2 is new
    _check_classes(learner, est, [0, 1, 2], "after an increment with a new and a returning class")
    pred = _check_predictions(learner, est, X)
    _check_capabilities(learner, est, int(first.sum() + second.sum()), int(first.sum()))
    accuracy = float(np.mean(pred == y))
    if accuracy < min_train_accuracy:
        raise _fail(
            learner,
            contract,
            f"training accuracy {accuracy:.2f} on separable blobs is below {min_train_accuracy}",
        )
    twin: Learner = clone(learner)
    twin.partial_fit(X[first], y[first])
    twin.partial_fit(X[second], y[second])
    if not np.array_equal(twin.predict(X), pred):
        raise _fail(
            learner,
            contract,
            "two clones fed the same increments predict differently (not deterministic)",
        )
    if isinstance(est, HasDecisionFunction) and isinstance(twin, HasDecisionFunction):
        a, b = np.asarray(est.decision_function(X)), np.asarray(twin.decision_function(X))
        if not np.array_equal(a, b):
            raise _fail(learner, contract, "two clones fed the same increments score differently")
    _expect_error(
        learner, contract, "predict with the wrong feature width", lambda: est.predict(X[:, :-1])
    )
    _expect_error(
        learner,
        contract,
        "partial_fit with NaN features",
        lambda: clone(learner).partial_fit(np.full((2, X.shape[1]), np.nan), [0, 1]),
    )
    est.fit(X[second], y[second])
    _check_classes(learner, est, [1, 2], "after fit (fit must forget earlier increments)")
    for name, value in (invalid_params or {}).items():
        bad: Learner = clone(learner).set_params(**{name: value})
        _expect_error(
            learner,
            contract,
            f"partial_fit with {name}={value!r}",
            functools.partial(bad.partial_fit, X[first], y[first]),
            mentions=name,
        )
    if sklearn:
        _sklearn_checks(learner, {**SKLEARN_DEPARTURES, **(expected_failed_checks or {})})


def _check_capabilities(learner: object, est: Learner, n_learned: int, n_before: int) -> None:
    """Every capability ``est`` has keeps its promise, ``n_learned`` examples in (``n_before``
    of them before the latest increment)."""
    from fiasco_sim.contracts import (
        HasClassCounts,
        HasClusterSpace,
        HasMargins,
        StoresTrainingData,
        TimedUpdate,
    )

    contract = "learner"
    classes = np.asarray(est.classes_)
    if isinstance(est, HasClusterSpace):
        space = np.sort(np.asarray(list(est.cluster_space_.classes)))
        if not np.array_equal(space, classes):
            raise _fail(
                learner,
                contract,
                f"cluster_space_ holds classes {space.tolist()}, classes_ is {classes.tolist()}",
            )
    if isinstance(est, HasClassCounts):
        counts = np.asarray(est.counts_)
        if counts.shape != classes.shape or int(counts.sum()) != n_learned:
            raise _fail(
                learner,
                contract,
                f"counts_ {counts.tolist()} do not count the {n_learned} examples "
                f"learned per class of classes_",
            )
    if isinstance(est, StoresTrainingData):
        if (
            est.X_.shape[0] != n_learned
            or est.y_.shape != (n_learned,)
            or int(est.n_before_update_) != n_before
        ):
            raise _fail(
                learner,
                contract,
                f"stores {est.X_.shape[0]} examples ({int(est.n_before_update_)} before "
                f"the latest increment), expected {n_learned} ({n_before})",
            )
    if isinstance(est, HasMargins):
        X, y = _blobs()
        keep = np.isin(y, classes)
        margin = np.asarray(est.margins(X[keep], y[keep]))
        if margin.shape != (int(keep.sum()),) or not np.isfinite(margin).all():
            raise _fail(
                learner, contract, f"margins returned shape {margin.shape} or non-finite values"
            )
        if np.any(np.asarray(est.predict(X[keep]))[margin > 0] != y[keep][margin > 0]):
            raise _fail(learner, contract, "a positive margin for a row not predicted as its label")
    if isinstance(est, TimedUpdate):
        times = (est.last_update_seconds_, est.last_update_cpu_seconds_)
        if not all(isinstance(t, float) and math.isfinite(t) and t >= 0 for t in times):
            raise _fail(learner, contract, f"update timings {times} are not finite seconds >= 0")


def _check_classes(learner: object, est: Learner, expected: list[int], when: str) -> None:
    classes = est.classes_ if hasattr(est, "classes_") else None  # the contract: set once fitted
    if classes is None or not np.array_equal(np.asarray(classes), expected):
        raise _fail(learner, "learner", f"classes_ is {classes!r} {when}, expected {expected}")


def _check_predictions(learner: object, est: Learner, X: np.ndarray) -> np.ndarray:
    from fiasco_sim.contracts import HasDecisionFunction

    pred = np.asarray(est.predict(X))
    if pred.shape != (X.shape[0],):
        raise _fail(
            learner, "learner", f"predict returned shape {pred.shape} for {X.shape[0]} rows"
        )
    if not np.isin(pred, est.classes_).all():
        raise _fail(learner, "learner", "predict returned labels that are not in classes_")
    if isinstance(est, HasDecisionFunction):
        scores = np.asarray(est.decision_function(X))
        if scores.shape != (X.shape[0], est.classes_.size):
            raise _fail(
                learner,
                "learner",
                f"decision_function returned shape {scores.shape}, "
                f"expected {(X.shape[0], est.classes_.size)}",
            )
    return pred


def _sklearn_checks(learner: object, expected: Mapping[str, str]) -> None:
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = check_estimator(learner, expected_failed_checks=dict(expected), on_fail=None)
    failed = [r for r in results if r["status"] == "failed"]
    if failed:
        first = failed[0]
        names = sorted({r["check_name"] for r in failed})
        raise _fail(
            learner,
            "learner (scikit-learn API)",
            f"{', '.join(names)} failed ({first['check_name']}: "
            f"{type(first['exception']).__name__}: "
            f"{str(first['exception']).splitlines()[0][:200]})",
        )


# ---------------------------------------------------------------------------- instance sources


def check_instance_source(
    source: InstanceSource,
    *,
    env: object = None,
    container: int = 0,
    twin: InstanceSource | None = None,
) -> None:
    """Check ``source`` against the instance-source contract (it draws a few examples).

    ``env`` and ``container`` are passed to ``examples`` / ``detection_features`` (the
    camera source needs the episode's environment and a container of the first class).
    ``twin``: a second source built the same way (same seed); its draws must be equal.
    """
    from fiasco_sim.contracts import InstanceSource

    contract = "instance source"
    if not isinstance(source, InstanceSource):
        missing = [
            n
            for n in (
                "classes",
                "test_X",
                "test_y",
                "needs_rgb",
                "initial_examples",
                "examples",
                "detection_features",
                "remaining",
            )
            if not hasattr(source, n)
        ]
        raise _fail(source, contract, f"missing {', '.join(missing)}")
    classes = np.asarray(source.classes)
    if (
        classes.ndim != 1
        or classes.size == 0
        or classes.dtype != np.int64
        or not np.array_equal(classes, np.unique(classes))
    ):
        raise _fail(source, contract, f"classes must be sorted distinct int64 ids, got {classes!r}")
    tX, ty = np.asarray(source.test_X), np.asarray(source.test_y)
    if tX.ndim != 2 or tX.dtype != np.float32 or tX.shape[0] == 0:
        raise _fail(
            source,
            contract,
            f"test_X must be a non-empty float32 (n, dim) array, got {tX.shape} {tX.dtype}",
        )
    if ty.shape != (tX.shape[0],) or ty.dtype != np.int64:
        raise _fail(
            source,
            contract,
            f"test_y must be int64 of shape ({tX.shape[0]},), got {ty.shape} {ty.dtype}",
        )
    if not np.isin(ty, classes).all():
        raise _fail(source, contract, "test_y holds labels that are not in classes")
    if not isinstance(source.needs_rgb, bool):
        raise _fail(source, contract, f"needs_rgb must be a bool, got {source.needs_rgb!r}")
    dim = tX.shape[1]
    c = int(classes[0])

    def rows(what: str, arr: object, most: int) -> np.ndarray:
        a = np.asarray(arr)
        if a.ndim != 2 or a.shape[1] != dim or a.dtype != np.float32 or a.shape[0] > most:
            raise _fail(
                source,
                contract,
                f"{what} must be float32 (k <= {most}, {dim}), got {a.shape} {a.dtype}",
            )
        return a

    before = source.remaining(c)
    if before is not None and (
        isinstance(before, bool) or not isinstance(before, int) or before < 0
    ):
        raise _fail(source, contract, f"remaining must be None or an int >= 0, got {before!r}")
    draws = [
        rows("initial_examples(c, 3)", source.initial_examples(c, 3), 3),
        rows("examples(env, container, c, 2)", source.examples(env, container, c, 2), 2),
    ]
    after = source.remaining(c)
    if (before is None) != (after is None):
        raise _fail(source, contract, "remaining changed between None and a count")
    if before is not None and after != before - sum(d.shape[0] for d in draws):
        raise _fail(
            source,
            contract,
            f"remaining went from {before} to {after} after handing out "
            f"{sum(d.shape[0] for d in draws)} examples",
        )
    rgb = np.full((96, 128, 3), 127, np.uint8)
    rgb[30:70, 40:90] = (200, 60, 40)
    draws.append(
        rows(
            "detection_features(...)",
            source.detection_features(env, container, c, rgb, (40.0, 30.0, 90.0, 70.0)),
            1,
        )
    )
    if twin is not None:
        other = [
            twin.initial_examples(c, 3),
            twin.examples(env, container, c, 2),
            twin.detection_features(env, container, c, rgb, (40.0, 30.0, 90.0, 70.0)),
        ]
        same = all(np.array_equal(a, b) for a, b in zip(draws, other, strict=True))
        if not same or not np.array_equal(np.asarray(twin.test_X), tX):
            raise _fail(
                source,
                contract,
                "two sources built the same way draw different examples (not deterministic)",
            )


# ---------------------------------------------------------------------------------- detectors


def _test_frame(h: int = 120, w: int = 160) -> tuple[np.ndarray, np.ndarray]:
    """A grey frame with two coloured boxes and its item-id map (items 3 and 7)."""
    rgb = np.full((h, w, 3), 110, np.uint8)
    seg = np.full((h, w), -1, np.int64)
    rgb[20:60, 20:70] = (220, 40, 40)
    seg[20:60, 20:70] = 3
    rgb[50:110, 90:150] = (40, 200, 60)
    seg[50:110, 90:150] = 7
    return rgb, seg


def check_detector(
    detector: Detector, *, frame: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """Check ``detector`` against the detector contract on ``frame`` = (rgb, item-id map)
    (default: a grey frame with two coloured boxes)."""
    from fiasco_sim.contracts import Detection, Detector

    contract = "detector"
    if not isinstance(detector, Detector):
        raise _fail(detector, contract, "needs a `name` and a `detect(rgb, seg=None)` method")
    if not isinstance(detector.name, str) or not detector.name:
        raise _fail(detector, contract, f"name must be a non-empty string, got {detector.name!r}")
    rgb, seg = frame if frame is not None else _test_frame()
    rgb_copy, seg_copy = rgb.copy(), seg.copy()
    found = detector.detect(rgb, seg)
    if not isinstance(found, list) or not all(isinstance(d, Detection) for d in found):
        raise _fail(
            detector,
            contract,
            f"detect must return a list of Detection, got {type(found).__name__}",
        )
    h, w = rgb.shape[:2]
    for d in found:
        x0, y0, x1, y1 = (float(v) for v in d.box)
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or not (
            0 <= x0 <= x1 <= w and 0 <= y0 <= y1 <= h
        ):
            raise _fail(
                detector, contract, f"box {d.box} is not (x0, y0, x1, y1) inside the {w}x{h} frame"
            )
        if not (math.isfinite(d.score) and 0.0 <= d.score <= 1.0):
            raise _fail(detector, contract, f"score {d.score!r} is not in [0, 1]")
        if d.item_id is not None and (
            isinstance(d.item_id, bool) or not isinstance(d.item_id, int)
        ):
            raise _fail(detector, contract, f"item_id must be an int or None, got {d.item_id!r}")
    if not (np.array_equal(rgb, rgb_copy) and np.array_equal(seg, seg_copy)):
        raise _fail(detector, contract, "detect changed its input frame")
    if detector.detect(rgb, seg) != found:
        raise _fail(
            detector, contract, "the same frame twice gave different detections (not deterministic)"
        )
    bad = np.zeros((h // 2, w, 2), np.uint8)
    _expect_error(
        detector, contract, f"detect on a {bad.shape} frame", lambda: detector.detect(bad, seg)
    )


# --------------------------------------------------------------------------------- navigators


def _observations(n_steps: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A room-free world: 72 max-range beams, four items of classes 0..3 around the start."""
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    positions = np.array([[3.0, 0.5], [-2.0, 2.5], [1.0, -3.0], [4.5, 4.0]])
    return angles, positions, np.arange(4, dtype=np.int64)


def check_navigator(
    navigator: Navigator,
    *,
    max_linear_speed: float,
    max_angular_speed: float,
    twin: Navigator | None = None,
    n_steps: int = 40,
    dt: float = 0.1,
) -> None:
    """Check ``navigator`` (fresh) against the navigator contract: drive it ``n_steps`` control
    steps in open space (the pose integrates its commands) towards four items.

    ``twin``: a second navigator built the same way (same seed); its commands must be equal.
    """
    from fiasco_sim.contracts import Navigator
    from fiasco_sim.navigation.navigator import CommandState, NavCommand, Observation

    contract = "navigator"
    if not isinstance(navigator, Navigator):
        raise _fail(
            navigator,
            contract,
            "needs reset, set_ordering, step, forces, counters and time_in_state",
        )
    angles, positions, classes = _observations(n_steps, dt)
    ordering = [2, 0, 3, 1]

    def drive(nav: Navigator) -> list[tuple[float, float, float, str]]:
        pose = np.zeros(3)
        nav.reset(pose, 0.0)
        forces = nav.set_ordering(ordering)
        if (
            not isinstance(forces, dict)
            or set(forces) != set(ordering)
            or not all(math.isfinite(float(v)) for v in forces.values())
        ):
            raise _fail(
                navigator,
                contract,
                f"set_ordering must return a finite force per class, got {forces!r}",
            )
        if dict(nav.forces) != forces:
            raise _fail(navigator, contract, "forces differ from what set_ordering returned")
        out = []
        for k in range(n_steps):
            obs = Observation(
                k * dt, pose.copy(), np.full(angles.size, 8.0), angles, positions, classes
            )
            cmd = nav.step(obs)
            if not isinstance(cmd, NavCommand):
                raise _fail(
                    navigator, contract, f"step must return a NavCommand, got {type(cmd).__name__}"
                )
            v = (float(cmd.vx), float(cmd.vy), float(cmd.wz))
            if not all(math.isfinite(x) for x in v):
                raise _fail(navigator, contract, f"step {k}: command {v} is not finite")
            if math.hypot(v[0], v[1]) > max_linear_speed * (1 + 1e-6) or abs(
                v[2]
            ) > max_angular_speed * (1 + 1e-6):
                raise _fail(
                    navigator,
                    contract,
                    f"step {k}: command {v} exceeds the speed limits "
                    f"({max_linear_speed} m/s, {max_angular_speed} rad/s)",
                )
            if not isinstance(cmd.state, CommandState):
                raise _fail(
                    navigator,
                    contract,
                    f"step {k}: state must be a CommandState, got {cmd.state!r}",
                )
            out.append((*v, str(cmd.state)))
            c, s = math.cos(pose[2]), math.sin(pose[2])
            pose = pose + dt * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
        return out

    commands = drive(navigator)
    if not all(
        isinstance(k, str) and isinstance(v, int) and v >= 0 for k, v in navigator.counters.items()
    ):
        raise _fail(
            navigator,
            contract,
            f"counters must map names to counts >= 0, got {navigator.counters!r}",
        )
    spent = navigator.time_in_state
    if not all(isinstance(k, CommandState) for k in spent):
        raise _fail(
            navigator, contract, f"time_in_state must be keyed by CommandState, got {list(spent)!r}"
        )
    if any(v < 0 for v in spent.values()) or not math.isclose(
        sum(spent.values()), (n_steps - 1) * dt, rel_tol=1e-6
    ):
        raise _fail(
            navigator,
            contract,
            f"time_in_state must add up to the {(n_steps - 1) * dt:.2f} s driven, got {spent!r}",
        )
    if twin is not None and drive(twin) != commands:
        raise _fail(
            navigator,
            contract,
            "two navigators built the same way gave different commands (not deterministic)",
        )
    _expect_error(
        navigator,
        contract,
        "step with a NaN pose",
        lambda: navigator.step(
            Observation(
                n_steps * dt,
                np.full(3, np.nan),
                np.full(angles.size, 8.0),
                angles,
                positions,
                classes,
            )
        ),
    )


# ----------------------------------------------------------------------------- ACS strategies


class _BareLearner:
    """A learner with the Learner contract only (no capability): what a strategy may assume of
    any learner. Wraps a nearest-class-mean classifier."""

    def __init__(self) -> None:
        from fiasco_sim.learning import NearestClassMeanClassifier

        self._inner = NearestClassMeanClassifier()

    def fit(self, X: ArrayLike, y: ArrayLike) -> _BareLearner:
        self._inner.fit(X, y)
        self.classes_ = self._inner.classes_
        return self

    def partial_fit(
        self, X: ArrayLike, y: ArrayLike, classes: ArrayLike | None = None
    ) -> _BareLearner:
        self._inner.partial_fit(X, y, classes)
        self.classes_ = self._inner.classes_
        return self

    def predict(self, X: ArrayLike) -> np.ndarray:
        return self._inner.predict(X)

    def get_params(self, deep: bool = True) -> dict[str, object]:
        return {}

    def set_params(self, **params: object) -> _BareLearner:
        return self


def _strategy_episode(
    make: Callable[[], Strategy],
    learner: Learner,
    test: tuple[np.ndarray, np.ndarray],
    rounds: int,
    seed: int,
) -> list[list[object]]:
    """A small closed loop: rank, collect 4 examples of each of the 3 most wanted classes,
    predict them (prequential feedback), learn them; the orderings of every round."""
    from fiasco_sim.contracts import Feedback, StrategyContext
    from fiasco_sim.learning import SyntheticFeatures

    gen = SyntheticFeatures(n_classes=8, dim=12, fine_scale=1.0, seed=seed)
    rng = np.random.default_rng(seed)
    classes = np.arange(8)
    y0 = np.repeat([0, 1, 2], 3)
    learner.partial_fit(gen.sample(y0, rng), y0)
    strategy = make()
    feedback: list[Feedback] = []
    history: list[np.ndarray] = []
    orders = []
    for step in range(1, rounds + 1):
        context = StrategyContext(classes, tuple(feedback), tuple(history), test[0], test[1])
        order = np.asarray(strategy.rank(learner, classes, context))
        if order.ndim != 1 or sorted(order.tolist()) != classes.tolist():
            raise _fail(
                strategy,
                "strategy",
                f"rank must order every class exactly once, got {order.tolist()} "
                f"for classes {classes.tolist()}",
            )
        orders.append(order.tolist())
        history.append(order.copy())
        y = np.repeat(order[:3].astype(np.int64), 4)
        X = gen.sample(y, rng)
        feedback.append(Feedback(step, float(step), y, np.asarray(learner.predict(X))))
        learner.partial_fit(X, y)
    return orders


def check_strategy(
    strategy: str | Callable[[int], Strategy],
    *,
    learner: Callable[[], Learner] | None = None,
    seed: int = 0,
    rounds: int = 4,
) -> None:
    """Check an ACS strategy against the strategy contract.

    ``strategy``: a registered name, or a factory ``seed -> strategy``. ``learner``: a factory
    of the learner to rank for (default: the batch SVM with a cluster space, which has every
    capability but class counts). A closed loop of ``rounds`` rankings (the strategy's top
    classes are collected, predicted first, then learned) is run four times: twice alike (the
    orders must be equal: deterministic), once with the test labels permuted and once with the
    test features redrawn (the orders must be equal again, unless the strategy declares
    ``reads_test_set``; a registered one that does must be out of ``--acs all``). Then it ranks
    with no context, and for a learner with no capability (it must rank, or raise a one-line
    FiascoError, and must rank when it declares no needs).
    """
    from fiasco_sim.learning import BatchSVMClassifier, SyntheticFeatures
    from fiasco_sim.learning.strategy_registry import make_strategy, strategy_spec

    spec = strategy_spec(strategy) if isinstance(strategy, str) else None
    build: Callable[[int], Strategy]
    if isinstance(strategy, str):

        def build(s: int) -> Strategy:
            return make_strategy(strategy, s)
    else:
        build = strategy
    probe = build(seed)
    contract = "strategy"
    from fiasco_sim.contracts import Strategy

    if not isinstance(probe, Strategy):
        raise _fail(
            probe,
            contract,
            "needs name, uses_feedback, reads_test_set and rank(learner, classes, context)",
        )
    reads = bool(probe.reads_test_set)
    if spec is not None and spec.reads_test_set != reads:
        raise _fail(
            probe,
            contract,
            f"reads_test_set is {reads} but it is registered with {spec.reads_test_set}",
        )
    if spec is not None and reads and spec.in_all:
        raise _fail(probe, contract, "reads the test set but is in --acs all")

    def make_learner() -> Learner:
        return learner() if learner is not None else BatchSVMClassifier(distance_threshold=3.0)

    gen = SyntheticFeatures(n_classes=8, dim=12, fine_scale=1.0, seed=seed + 1)
    rng = np.random.default_rng(seed + 1)
    test_y = np.repeat(np.arange(8), 6)
    test_X = gen.sample(test_y, rng)
    permuted = rng.permutation(test_y)
    while np.array_equal(permuted, test_y):
        permuted = rng.permutation(test_y)
    redrawn = gen.sample(test_y, rng) + rng.normal(0.0, 3.0, test_X.shape)

    def episode(test: tuple[np.ndarray, np.ndarray]) -> list[list[object]]:
        try:
            return _strategy_episode(lambda: build(seed), make_learner(), test, rounds, seed)
        except ContractError:
            raise
        except FiascoError as exc:
            raise _fail(
                probe, contract, f"raised on a learner that has what it needs: {exc}"
            ) from None

    first = episode((test_X, test_y))
    if episode((test_X, test_y)) != first:
        raise _fail(
            probe,
            contract,
            "two strategies built with the same seed ranked differently (not deterministic)",
        )
    if not reads:
        if episode((test_X, permuted)) != first:
            raise _fail(
                probe,
                contract,
                "its orders change when the test labels are permuted: it reads the test set "
                "(declare reads_test_set, an analysis ceiling kept out of --acs all)",
            )
        if episode((redrawn, test_y)) != first:
            raise _fail(
                probe,
                contract,
                "its orders change when the test features are redrawn: it reads the test set",
            )
    fitted = make_learner()
    fitted.partial_fit(gen.sample(np.array([0, 1, 1, 2]), rng), np.array([0, 1, 1, 2]))
    if not reads:
        order = np.asarray(build(seed).rank(fitted, np.arange(8)))
        if sorted(order.tolist()) != list(range(8)):
            raise _fail(probe, contract, f"rank with no context returned {order.tolist()}")
    bare = _BareLearner().partial_fit(gen.sample(np.array([0, 1, 2]), rng), np.array([0, 1, 2]))
    try:
        order = np.asarray(build(seed).rank(bare, np.arange(8)))
    except FiascoError as exc:
        if "\n" in str(exc).strip():
            raise _fail(
                probe,
                contract,
                f"its error for a learner without what it needs is not one line: {exc!r}",
            ) from None
        if spec is not None and not spec.requirements()[0] and not reads:
            raise _fail(
                probe,
                contract,
                f"declares no learner needs but fails on a learner with none: {exc}",
            ) from None
        return
    except Exception as exc:  # noqa: BLE001  (any other exception breaks the contract)
        raise _fail(
            probe,
            contract,
            f"a learner without capabilities made it raise {type(exc).__name__} ({exc}), "
            "not a one-line FiascoError",
        ) from None
    if sorted(order.tolist()) != list(range(8)):
        raise _fail(
            probe, contract, f"rank for a learner without capabilities returned {order.tolist()}"
        )
