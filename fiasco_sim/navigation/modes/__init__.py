"""The navigation modes, one class each, registered by name in
:data:`fiasco_sim.navigation.registry.MODES` (importing this package registers them; the
navigation package's ``__init__`` does)."""

from fiasco_sim.navigation.modes.field import FieldNavigator
from fiasco_sim.navigation.modes.hybrid import HybridNavigator
from fiasco_sim.navigation.modes.planned import PlannedNavigator

__all__ = ["FieldNavigator", "HybridNavigator", "PlannedNavigator"]
