"""The navigation modes, one class each, registered by name in
:data:`fiasco_sim.navigation.navigator.MODES` (importing this package registers them)."""

from fiasco_sim.navigation.modes.field import FieldNavigator
from fiasco_sim.navigation.modes.hybrid import HybridNavigator
from fiasco_sim.navigation.modes.planned import PlannedNavigator

__all__ = ["FieldNavigator", "HybridNavigator", "PlannedNavigator"]
