"""The navigation modes, one strategy class each, registered by name in
:data:`fiasco_sim.navigation.registry.MODES` (importing this package registers them; the
navigation package's ``__init__`` does)."""

from fiasco_sim.navigation.modes.field import FieldMode
from fiasco_sim.navigation.modes.hybrid import HybridMode
from fiasco_sim.navigation.modes.planned import PlannedMode

__all__ = ["FieldMode", "HybridMode", "PlannedMode"]
