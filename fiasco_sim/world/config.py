"""``[world]`` section of a task file: layout, classes, textures, item counts, robot start.

Importing this module does not import MuJoCo, so task files validate quickly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from fiasco_sim.constraints import Constraint, Finite, Interval, Pair, check_constraints
from fiasco_sim.errors import ConfigError

N_BUILDINGS = 4
"""The store has four buildings (the paper's simulation map)."""
MAX_CONTAINERS_PER_BUILDING = 36
"""Six rows of six containers fill a 12 m x 12 m building."""
MAX_ITEMS_PER_CONTAINER = 12
"""A container top (1.0 m x 0.5 m) holds up to 12 items of any template."""
MAX_LAB_TABLES = 8
"""Table places along the walls of the lab room."""


_FRACTION = Interval(float, 0.0, 1.0)


@dataclass(frozen=True)
class ClutterConfig:
    """``[world.clutter]``: a less tidy world (docs/world.md, "Clutter"); all zero: none.

    ``misplaced``: the share of all items that stand in a container of another class (each
    takes the class of a randomly drawn other container). ``mixed``: the share of containers
    holding ``mixed_classes`` = (lo, hi) classes (their own and lo..hi - 1 others, drawn at
    random), the items split as evenly as the count allows. ``occluders``: the share of
    containers with a board along the front edge of their top (``occluder_height`` m high,
    covering 40-80 % of the edge at a random place) that hides part of their items.
    """

    misplaced: float = 0.0
    mixed: float = 0.0
    mixed_classes: tuple[int, int] = (2, 3)
    occluders: float = 0.0
    occluder_height: float = 0.1

    _parameter_constraints: ClassVar[dict[str, list[Constraint | None]]] = {
        "misplaced": [_FRACTION],
        "mixed": [_FRACTION],
        "occluders": [_FRACTION],
        "mixed_classes": [Pair(2, 3)],
        "occluder_height": [Interval(float, 0.0, 0.5, closed="right")],
    }

    def validate(self, prefix: str = "world.clutter") -> None:
        check_constraints(self, prefix)

    #: the clutter parts, in the order they are named
    PARTS: ClassVar[tuple[str, ...]] = ("misplaced", "mixed", "occluders")

    @property
    def active(self) -> bool:
        """Whether any clutter is asked for."""
        return bool(self.parts_on())

    def parts_on(self) -> dict[str, float]:
        """The clutter parts asked for (share above 0) with their shares, in :attr:`PARTS` order."""
        # PARTS names fields of this class; reading them by name keeps one list of the parts
        return {name: getattr(self, name) for name in self.PARTS if getattr(self, name) > 0}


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
    clutter: ClutterConfig = ClutterConfig()
    """Misplaced items, mixed containers and shelf occluders (default: none)."""

    _parameter_constraints: ClassVar[dict[str, list[Constraint | None]]] = {
        "n_classes": [Interval(int, 2, None, closed="left"), None],
        "procedural_seed": [Interval(int, 0, None, closed="left")],
        "seed": [Interval(int, 0, None, closed="left")],
        "items_per_container": [Pair(1, MAX_ITEMS_PER_CONTAINER)],
        "test_fraction": [Interval(float, 0.0, 1.0, closed="left")],
        "textures_per_class": [Interval(int, 1, 16)],
        "texture_size": [Interval(int, 16, 512, unit="pixels")],
        "size_jitter": [Interval(float, 0.0, 0.3)],
        "start": [Finite(), None],
        "n_tables": [Interval(int, 1, MAX_LAB_TABLES)],
    }

    def validate(self, prefix: str = "world") -> None:
        """Check the constraint table, then the rules between keys; raise :class:`ConfigError`
        naming the key."""

        def key(name: str) -> str:
            return f"{prefix}.{name}" if prefix else name

        check_constraints(self, prefix)
        if len(set(self.classes)) != len(self.classes):
            dup = next(c for c in self.classes if self.classes.count(c) > 1)
            raise ConfigError(f"{key('classes')}: class {dup!r} listed twice")
        if self.classes and len(self.classes) < 2:
            raise ConfigError(f"{key('classes')}: need at least 2 classes, got {len(self.classes)}")
        if self.layout == "store":
            most = N_BUILDINGS * MAX_CONTAINERS_PER_BUILDING
            if not N_BUILDINGS <= self.n_containers <= most:
                raise ConfigError(
                    f"{key('n_containers')}: must be in {N_BUILDINGS}..{most} for the store, "
                    f"got {self.n_containers}"
                )
            n = len(self.classes) or self.n_classes
            if n is not None and n > self.n_containers:
                which = "classes" if self.classes else "n_classes"
                raise ConfigError(
                    f"{key(which)}: {n} classes but only {self.n_containers} containers "
                    f"({key('n_containers')}); every class needs a container"
                )
        if self.texture_source == "procedural" and self.grocery_root is not None:
            raise ConfigError(f'{key("grocery_root")}: only used with texture_source = "grocery"')
