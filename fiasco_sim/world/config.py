"""``[world]`` section of a task file: layout, classes, textures, item counts, robot start.

Importing this module does not import MuJoCo, so task files validate quickly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from fiasco_sim.errors import ConfigError

N_BUILDINGS = 4
"""The store has four buildings (the paper's simulation map)."""
MAX_CONTAINERS_PER_BUILDING = 36
"""Six rows of six containers fill a 12 m x 12 m building."""
MAX_ITEMS_PER_CONTAINER = 12
"""A container top (1.0 m x 0.5 m) holds up to 12 items of any template."""
MAX_LAB_TABLES = 8
"""Table places along the walls of the lab room."""


@dataclass(frozen=True)
class WorldConfig:
    """What the world contains; the scene builder turns it (and a seed) into MJCF."""

    layout: Literal["store", "lab"] = "store"
    """``store``: four buildings of containers; ``lab``: one room of cloth-covered tables."""
    texture_source: Literal["procedural", "grocery"] = "procedural"
    """``procedural``: embedded class generator; ``grocery``: Grocery Store photos."""
    grocery_root: str | None = None
    """Grocery Store dataset root (default: ``$FIASCO_GROCERY_ROOT``); grocery source only."""
    class_subset: Literal["all", "produce"] = "all"
    """Which classes of the source are eligible: all, or fruit and vegetables only."""
    n_classes: int | None = None
    """Number of classes (the first ``n`` of the subset, by fine id). Default: grocery, all of
    the subset; procedural, 81 (``all``) or 41 (``produce``), mirroring the paper."""
    classes: tuple[str, ...] = ()
    """Explicit class names (overrides ``n_classes``); names as the source spells them."""
    procedural_seed: int = 0
    """Seed of the procedural class generator (class appearance; independent of the layout seed)."""
    n_containers: int = 120
    """Store: containers in all four buildings together (the paper: 4 x 30)."""
    items_per_container: tuple[int, int] = (5, 9)
    """Inclusive range of items per container (store) or per class patch (lab)."""
    test_fraction: float = 0.2
    """Fraction of each container's items flagged ``test`` (they carry test-split textures)."""
    n_tables: int = 6
    """Lab: number of tables along the room's walls (1..8)."""
    cloth: bool = True
    """Lab: tables covered with a dark cloth (as in the paper's lab)."""
    textures_per_class: int = 3
    """Texture variants per class and split (train / test); items pick one at random."""
    texture_size: int = 128
    """Side of each square item texture (pixels)."""
    size_jitter: float = 0.05
    """Relative per-item size variation (uniform in +-jitter)."""
    start: tuple[float, float, float] | None = None
    """Robot start pose (x, y, yaw in radians); default: the layout's start point."""
    seed: int = 0
    """Layout seed (class-to-container assignment, item counts, textures picked, jitter)."""
    robot: bool = True
    """Include the robot (``models/robot/robot.xml``) in the scene."""

    def validate(self, prefix: str = "world") -> None:
        """Check value ranges and combinations; raise :class:`ConfigError` naming the key."""
        def key(name: str) -> str:
            return f"{prefix}.{name}" if prefix else name

        if self.n_classes is not None and self.n_classes < 2:
            raise ConfigError(f"{key('n_classes')}: need at least 2 classes, got {self.n_classes}")
        if len(set(self.classes)) != len(self.classes):
            dup = next(c for c in self.classes if self.classes.count(c) > 1)
            raise ConfigError(f"{key('classes')}: class {dup!r} listed twice")
        if self.classes and len(self.classes) < 2:
            raise ConfigError(f"{key('classes')}: need at least 2 classes, got {len(self.classes)}")
        if self.procedural_seed < 0:
            raise ConfigError(f"{key('procedural_seed')}: must be >= 0, got {self.procedural_seed}")
        if self.seed < 0:
            raise ConfigError(f"{key('seed')}: must be >= 0, got {self.seed}")
        lo, hi = self.items_per_container
        if not 1 <= lo <= hi <= MAX_ITEMS_PER_CONTAINER:
            raise ConfigError(
                f"{key('items_per_container')}: need 1 <= min <= max <= {MAX_ITEMS_PER_CONTAINER}, got [{lo}, {hi}]"
            )
        if not (math.isfinite(self.test_fraction) and 0.0 <= self.test_fraction < 1.0):
            raise ConfigError(f"{key('test_fraction')}: must be in [0, 1), got {self.test_fraction}")
        if not 1 <= self.textures_per_class <= 16:
            raise ConfigError(f"{key('textures_per_class')}: must be in 1..16, got {self.textures_per_class}")
        if not 16 <= self.texture_size <= 512:
            raise ConfigError(f"{key('texture_size')}: must be in 16..512 pixels, got {self.texture_size}")
        if not (math.isfinite(self.size_jitter) and 0.0 <= self.size_jitter <= 0.3):
            raise ConfigError(f"{key('size_jitter')}: must be in [0, 0.3], got {self.size_jitter}")
        if self.start is not None and not all(math.isfinite(v) for v in self.start):
            raise ConfigError(f"{key('start')}: must be finite numbers, got {self.start}")
        if self.layout == "store":
            most = N_BUILDINGS * MAX_CONTAINERS_PER_BUILDING
            if not N_BUILDINGS <= self.n_containers <= most:
                raise ConfigError(f"{key('n_containers')}: must be in {N_BUILDINGS}..{most} for the store, got {self.n_containers}")
            n = len(self.classes) or self.n_classes
            if n is not None and n > self.n_containers:
                which = "classes" if self.classes else "n_classes"
                raise ConfigError(
                    f"{key(which)}: {n} classes but only {self.n_containers} containers "
                    f"({key('n_containers')}); every class needs a container"
                )
        if not 1 <= self.n_tables <= MAX_LAB_TABLES:
            raise ConfigError(f"{key('n_tables')}: must be in 1..{MAX_LAB_TABLES}, got {self.n_tables}")
        if self.texture_source == "procedural" and self.grocery_root is not None:
            raise ConfigError(f"{key('grocery_root')}: only used with texture_source = \"grocery\"")
