"""What a run is assembled from: its typed parts and the registries of protocols and sources.

:class:`ResolvedRun` (a validated task), :class:`EpisodeWorld` (what a run builds whatever its
seed) and :class:`EpisodeParts` (a built episode) are the types
:mod:`~fiasco_sim.experiment.runner` passes between its steps. The registries name the
pieces a task chooses by string, as navigation's ``MODES`` and the world's ``ARENAS`` do:

- :data:`PROTOCOLS` (``protocol.protocol``): name -> a :class:`ProtocolEntry`, a function
  that runs an :class:`~fiasco_sim.experiment.episode.Episode` and returns its
  :class:`~fiasco_sim.experiment.record.EpisodeLog`, plus its progress unit and length.
  ``@register_protocol("interval", unit="interval", length=...)`` on
  :func:`~fiasco_sim.experiment.interval.run_interval`, ``"request"`` on
  :func:`~fiasco_sim.experiment.request.run_request`.
- :data:`INSTANCE_SOURCES` (``protocol.source``): name -> a :class:`SourceEntry`, a factory
  ``SourceInputs -> InstanceSource`` plus what the run builds for it: ``uses_pool`` (the
  dataset pool, the scene's photos as cached features, is built first and handed over in
  :attr:`SourceInputs.pool`) and ``uses_detector`` (its detections come from
  ``protocol.detector``; otherwise from the oracle on the segmentation render).
  ``@register_source("dataset", uses_pool=True)`` in :mod:`~fiasco_sim.experiment.features`,
  ``@register_source("camera", uses_detector=True)`` in :mod:`~fiasco_sim.experiment.camera`.

A new protocol or source is a decorated function in its own module plus its name in the
``Literal`` of :class:`~fiasco_sim.experiment.config.ProtocolConfig` (so a task file is
validated before anything is built); the shipped ones register when
:mod:`fiasco_sim.experiment` is imported (its ``__init__`` imports their modules).
This module imports no protocol or source (they import it), so there is no import circle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from fiasco_sim.config import Override
    from fiasco_sim.contracts import InstanceSource
    from fiasco_sim.experiment.config import LearnerConfig, ProtocolConfig
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.episode import Episode
    from fiasco_sim.experiment.instances import FeatureInstances
    from fiasco_sim.experiment.record import EpisodeLog
    from fiasco_sim.experiment.task import Task
    from fiasco_sim.navigation.config import NavigationConfig
    from fiasco_sim.perception.backbones import Backbone
    from fiasco_sim.world.catalog import Catalog
    from fiasco_sim.world.scene import Scene


@dataclass(frozen=True)
class ResolvedRun:
    """A validated run: the task (all sections) and the pieces this package reads."""

    task: Task
    task_name: str
    seed: int
    protocol: ProtocolConfig
    learner: LearnerConfig
    navigation: NavigationConfig
    overrides: tuple[Override, ...]  # as given (the record keeps their text)

    def labels(self) -> dict[str, str]:
        return {
            "protocol": self.protocol.protocol,
            "learner": self.learner.learner,
            "acs": self.learner.acs,
            "nav": self.navigation.mode,
            "source": self.protocol.source,
        }


@dataclass
class EpisodeWorld:
    """What a run builds whatever its seed: the classes, the backbone and the scene."""

    catalog: Catalog
    backbone: Backbone
    family: str
    scene: Scene


@dataclass
class EpisodeParts:
    """A built episode of a run and the pieces its record reads."""

    ep: Episode
    instances: InstanceSource
    pool: (
        FeatureInstances | None
    )  # the dataset pool (dataset source, or FIASco's D calibration), or None


# ------------------------------------------------------------------ protocols
#: Runs an episode under a protocol; returns the filled log.
ProtocolRunner = Callable[["Episode"], "EpisodeLog"]


@dataclass(frozen=True)
class ProtocolEntry:
    """A registered protocol: its runner, and how a progress bar counts it (``length(protocol)``
    steps of ``unit``, e.g. ``n_intervals`` intervals; the runner reports each through
    :meth:`~fiasco_sim.experiment.episode.Episode.progress`)."""

    run: ProtocolRunner
    unit: str
    length: Callable[[ProtocolConfig], int]


#: Protocol name (``protocol.protocol``) -> its entry; filled by :func:`register_protocol`.
PROTOCOLS: dict[str, ProtocolEntry] = {}


def register_protocol(
    name: str, *, unit: str, length: Callable[[ProtocolConfig], int]
) -> Callable[[ProtocolRunner], ProtocolRunner]:
    """Function decorator: make ``run(ep) -> EpisodeLog`` the protocol ``name``, whose progress
    is ``length(protocol_config)`` steps of ``unit``."""

    def add(run: ProtocolRunner) -> ProtocolRunner:
        if name in PROTOCOLS and PROTOCOLS[name].run is not run:
            raise FiascoError(f"protocol {name!r} is registered twice")
        PROTOCOLS[name] = ProtocolEntry(run, unit, length)
        return run

    return add


def protocol_entry(name: str) -> ProtocolEntry:
    """The registered entry of protocol ``name`` (a one-line error naming the known ones)."""
    try:
        return PROTOCOLS[name]
    except KeyError:
        raise FiascoError(
            f"unknown protocol {name!r} (known: {', '.join(sorted(PROTOCOLS))})"
        ) from None


# ------------------------------------------------------------------ instance sources
@dataclass(frozen=True)
class SourceInputs:
    """What an instance source is built from: the run, its world, the episode's view of the
    simulation, the source's seeded stream (``episode/instances``), whether to show progress
    bars, and the dataset pool (built before the source when the entry ``uses_pool`` or the
    learner calibrates D on it; else ``None``)."""

    run: ResolvedRun
    world: EpisodeWorld
    env: SimEnvironment
    rng: np.random.Generator
    progress: bool
    pool: FeatureInstances | None


#: Builds an episode's instance source.
SourceFactory = Callable[[SourceInputs], "InstanceSource"]


@dataclass(frozen=True)
class SourceEntry:
    """A registered instance source: its factory and what the run builds for it."""

    factory: SourceFactory
    uses_pool: bool = False
    uses_detector: bool = False


#: Source name (``protocol.source``) -> its entry; filled by :func:`register_source`.
INSTANCE_SOURCES: dict[str, SourceEntry] = {}


def register_source(
    name: str, *, uses_pool: bool = False, uses_detector: bool = False
) -> Callable[[SourceFactory], SourceFactory]:
    """Function decorator: make ``factory(inputs) -> InstanceSource`` the source ``name``.

    ``uses_pool``: the factory reads :attr:`SourceInputs.pool` (always built then).
    ``uses_detector``: the protocols' detections come from ``protocol.detector`` (else the
    oracle)."""

    def add(factory: SourceFactory) -> SourceFactory:
        entry = SourceEntry(factory, uses_pool, uses_detector)
        if name in INSTANCE_SOURCES and INSTANCE_SOURCES[name].factory is not factory:
            raise FiascoError(f"instance source {name!r} is registered twice")
        INSTANCE_SOURCES[name] = entry
        return factory

    return add


def source_entry(name: str) -> SourceEntry:
    """The registered entry of instance source ``name`` (a one-line error naming the known ones)."""
    try:
        return INSTANCE_SOURCES[name]
    except KeyError:
        raise FiascoError(
            f"unknown instance source {name!r} (known: {', '.join(sorted(INSTANCE_SOURCES))})"
        ) from None
