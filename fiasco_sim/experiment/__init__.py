"""Experiments: offline FSCIL benchmark, episode protocols, runs, sweeps, videos, reports.

Importing this package registers the shipped protocols (``interval``, ``request``) and
instance sources (``dataset``, ``camera``) in :mod:`fiasco_sim.experiment.assembly`'s
registries; their modules import the registry, never the other way round.
"""

from fiasco_sim.experiment import camera, features, interval, request  # noqa: F401  (register them)
