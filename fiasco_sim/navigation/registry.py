"""The navigation mode registry: mode name -> :class:`~fiasco_sim.navigation.navigator.Navigator`
subclass (``NavigationConfig.mode``), and :func:`make_navigator`, which builds the configured one.

A mode registers itself with ``@register_mode("name")`` (as dm_control's suite registers
tasks); the modes live in ``navigation/modes/`` and import this module and the base class,
never the other way round, so there is no import circle. Importing any part of
:mod:`fiasco_sim.navigation` registers the shipped modes (the package's ``__init__`` imports
``navigation.modes``); a mode outside the package registers when its module is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.config import NavigationConfig

if TYPE_CHECKING:
    from fiasco_sim.navigation.navigator import Navigator
    from fiasco_sim.navigation.prior_map import PriorMap

#: Mode name → navigator class; filled by :func:`register_mode` (see ``navigation/modes``).
MODES: dict[str, type[Navigator]] = {}


def register_mode(*names: str) -> Callable[[type[Navigator]], type[Navigator]]:
    """Class decorator: make a :class:`Navigator` subclass the implementation of ``names``."""

    def add(cls: type[Navigator]) -> type[Navigator]:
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
    """The navigator for ``config.mode`` (the registered class), ready for :meth:`Navigator.reset`."""
    if not isinstance(config, NavigationConfig):
        raise FiascoError(f"a navigator needs a NavigationConfig, got {type(config).__name__}")
    try:
        cls = MODES[config.mode]
    except KeyError:
        raise FiascoError(f"unknown navigation mode {config.mode!r} (known: {', '.join(sorted(MODES))})") from None
    return cls(config, rng, forces=forces, prior_map=prior_map)
