"""The detector registry: detector name -> how to build it (``protocol.detector``,
``make_detector``).

A detector module does not register itself on import: the ``grid`` and ``onnx`` detectors
import torch / onnxruntime, which ``oracle`` runs must not pay for. Each entry is a *loader*
that imports its module when the detector is built and returns its factory (a class or a
``load`` classmethod). Adding a detector is one :func:`register_detector` call here (and its name
in ``ProtocolConfig.detector``); the detector modules import only
:mod:`fiasco_sim.perception.detection`, so registry and detectors form no import circle.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

from fiasco_sim.contracts import Detector
from fiasco_sim.errors import FiascoError

#: A detector's factory (``factory(**options) -> Detector``).
DetectorFactory = Callable[..., Detector]

#: Detector name -> loader (imports the detector's module, returns its factory).
DETECTORS: dict[str, Callable[[], DetectorFactory]] = {}


def register_detector(name: str, loader: Callable[[], DetectorFactory]) -> None:
    """Make ``loader()`` (called when a detector ``name`` is built) the factory of ``name``."""
    if name in DETECTORS and DETECTORS[name] is not loader:
        raise FiascoError(f"detector {name!r} is registered twice")
    DETECTORS[name] = loader


def make_detector(name: str, **kwargs: object) -> Detector:
    """A detector by name (:data:`DETECTORS`): ``oracle`` (segmentation), ``grid`` (shipped torch
    model), ``onnx`` (a user's model file); options the factory does not take are a one-line
    error."""
    if name not in DETECTORS:
        raise FiascoError(f"unknown detector {name!r}; choose one of: {', '.join(DETECTORS)}")
    factory = DETECTORS[name]()
    try:
        inspect.signature(factory).bind(**kwargs)
    except TypeError as exc:
        raise FiascoError(f"bad options for detector {name!r}: {exc}") from None
    return factory(**kwargs)


def _oracle() -> DetectorFactory:
    from fiasco_sim.perception.oracle_detector import OracleDetector

    return OracleDetector


def _grid() -> DetectorFactory:
    from fiasco_sim.perception.grid_detector import GridDetector

    return GridDetector.load


def _onnx() -> DetectorFactory:
    from fiasco_sim.perception.onnx_detector import OnnxDetector

    return OnnxDetector


register_detector("oracle", _oracle)
register_detector("grid", _grid)
register_detector("onnx", _onnx)
