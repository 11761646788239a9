"""Navigation on plain numpy arrays (plus OMPL): potential field, grids, A*, planners. No MuJoCo.

Entry point: :func:`~fiasco_sim.navigation.registry.make_navigator` builds the
:class:`~fiasco_sim.navigation.navigator.Navigator` with the strategy registered for the mode
(``potential_field``, ``astar``, ``ompl``, ``hybrid``; one
:class:`~fiasco_sim.navigation.context.NavigationMode` class each in ``navigation/modes``,
handed the shared :class:`~fiasco_sim.navigation.context.ModeContext`) configured by
:class:`~fiasco_sim.navigation.config.NavigationConfig`; see ``docs/navigation.md``. Importing
this package (any of its modules) registers those modes in
:data:`~fiasco_sim.navigation.registry.MODES`.
"""

from fiasco_sim.navigation import modes as _modes  # noqa: F401  (registers the modes in MODES)
from fiasco_sim.navigation.command import CommandState
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.context import ModeContext, NavigationMode
from fiasco_sim.navigation.navigator import (
    NavCommand,
    Navigator,
    Observation,
    items_in_odometry_frame,
)
from fiasco_sim.navigation.potential_field import FORCE_TABLES, quartile_forces
from fiasco_sim.navigation.prior_map import PriorMap
from fiasco_sim.navigation.registry import MODES, make_navigator, register_mode

__all__ = [
    "FORCE_TABLES",
    "MODES",
    "CommandState",
    "ModeContext",
    "NavCommand",
    "NavigationConfig",
    "NavigationMode",
    "Navigator",
    "Observation",
    "PriorMap",
    "items_in_odometry_frame",
    "make_navigator",
    "quartile_forces",
    "register_mode",
]
