"""Input checks shared by the learners: bad arrays become one-line FiascoErrors, not numpy
tracebacks."""

from __future__ import annotations

import numbers

import numpy as np

from fiasco_sim.errors import FiascoError


def check_features(X: object, n_features: int | None = None, *, what: str = "X") -> np.ndarray:
    """``X`` as a finite float64 (n, d) array with n >= 1 (and d == ``n_features`` when given)."""
    try:
        arr = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise FiascoError(
            f"{what} must be a numeric (n_samples, n_features) array: {exc}"
        ) from None
    if arr.ndim != 2:
        raise FiascoError(f"{what} must be 2-D (n_samples, n_features), got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise FiascoError(f"{what} is an empty batch (0 samples)")
    if arr.shape[1] == 0:
        raise FiascoError(f"{what} has 0 features")
    if n_features is not None and arr.shape[1] != n_features:
        raise FiascoError(
            f"{what} has {arr.shape[1]} features per sample, but the learner was trained on "
            f"{n_features}"
        )
    if not np.isfinite(arr).all():
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=1)))
        raise FiascoError(f"{what} contains NaN or inf values (in {bad} of {arr.shape[0]} samples)")
    return arr


def check_labels(y: object, n_samples: int, *, what: str = "y") -> np.ndarray:
    """``y`` as a 1-D label array of length ``n_samples`` (ints or strings, no NaN)."""
    arr = np.asarray(y)
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr.ravel()
    if arr.ndim != 1:
        raise FiascoError(f"{what} must be a 1-D array of class labels, got shape {arr.shape}")
    if arr.shape[0] != n_samples:
        raise FiascoError(f"{what} has {arr.shape[0]} labels but X has {n_samples} samples")
    if arr.dtype.kind == "f":
        if not np.isfinite(arr).all():
            raise FiascoError(f"{what} contains NaN or inf labels")
        if not np.all(arr == np.round(arr)):
            raise FiascoError(
                f"{what} must hold class labels (integers or strings), got non-integer floats"
            )
        arr = arr.astype(np.int64)
    elif arr.dtype.kind == "b":
        arr = arr.astype(np.int64)
    elif arr.dtype.kind not in "iuUSO":
        raise FiascoError(f"{what} must hold integer or string class labels, got dtype {arr.dtype}")
    return arr


def check_positive(value: object, name: str) -> float:
    """A finite number > 0 (e.g. the distance threshold D)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not np.isfinite(float(value))
    ):
        raise FiascoError(f"{name} must be a finite positive number, got {value!r}")
    if float(value) <= 0:
        raise FiascoError(f"{name} must be > 0, got {value!r}")
    return float(value)


def check_count(value: object, name: str, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (e.g. N_P, the pseudo-exemplars per class)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FiascoError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise FiascoError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def label_key(label: object) -> object:
    """A hashable Python scalar for a numpy label (so 3, np.int64(3) and np.int32(3) agree)."""
    return label.item() if isinstance(label, np.generic) else label


try:  # scikit-learn's NotFittedError, so its tools recognise an unfitted learner
    from sklearn.exceptions import NotFittedError as _SkNotFitted
except ImportError:  # pragma: no cover
    _SkNotFitted = AttributeError


class NotFittedFiascoError(FiascoError, _SkNotFitted):
    """A learner was asked to predict (or rank) before any training data reached it."""


def check_fitted(estimator: object, attribute: str = "classes_") -> None:
    """Raise :class:`NotFittedFiascoError` naming the estimator when it has not been fitted."""
    if not hasattr(estimator, attribute):
        name = type(estimator).__name__
        raise NotFittedFiascoError(
            f"{name} is not fitted yet: call partial_fit(X, y) or fit(X, y) first"
        )
