"""The navigation mode registry: mode name -> :class:`~fiasco_sim.navigation.context.
NavigationMode` class (``NavigationConfig.mode``), and :func:`make_navigator`, which builds a
:class:`~fiasco_sim.navigation.navigator.Navigator` with the configured one.

A mode registers itself with ``@register_mode("name")`` (as dm_control's suite registers
tasks); the modes live in ``navigation/modes/`` and import this module and the shared
context, never the other way round, so there is no import circle. Importing any part of
:mod:`fiasco_sim.navigation` registers the shipped modes (the package's ``__init__`` imports
``navigation.modes``); a mode outside the package registers when its module is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.navigator import Navigator

if TYPE_CHECKING:
    from fiasco_sim.navigation.context import NavigationMode
    from fiasco_sim.navigation.prior_map import PriorMap

#: Mode name → mode strategy class; filled by :func:`register_mode` (see ``navigation/modes``).
MODES: dict[str, type[NavigationMode]] = {}


def register_mode(*names: str) -> Callable[[type[NavigationMode]], type[NavigationMode]]:
    """Class decorator: make a :class:`NavigationMode` subclass the implementation of ``names``."""

    def add(cls: type[NavigationMode]) -> type[NavigationMode]:
        for name in names:
            if name in MODES and MODES[name] is not cls:
                raise FiascoError(f"navigation mode {name!r} is registered twice")
            MODES[name] = cls
        return cls

    return add


def make_navigator(
    config: NavigationConfig,
    rng: np.random.Generator,
    forces: Mapping[int, float] | None = None,
    prior_map: PriorMap | None = None,
) -> Navigator:
    """The navigator for ``config.mode`` (its registered mode), ready for
    :meth:`Navigator.reset`."""
    if not isinstance(config, NavigationConfig):
        raise FiascoError(f"a navigator needs a NavigationConfig, got {type(config).__name__}")
    try:
        mode = MODES[config.mode]
    except KeyError:
        known = ", ".join(sorted(MODES))
        raise FiascoError(f"unknown navigation mode {config.mode!r} (known: {known})") from None
    return Navigator(config, rng, mode, forces=forces, prior_map=prior_map)
