"""Arenas: one class per layout, in the manner of dm_control's ``locomotion/arenas``.

An :class:`Arena` owns everything the scene builder must know about a layout:

- ``_build()`` makes the fixed floor plan (:class:`~fiasco_sim.world.layouts.FloorPlan`:
  rooms, walls, furniture, floor paths, bounds, start point);
- :meth:`Arena.regenerate` draws, for a world seed, which class each container holds and how
  many items it gets (and, in the lab, where each class's patch lies on the tables);
- :meth:`Arena.add_fixtures` adds the layout's furniture to the MJCF model;
- :meth:`Arena.item_cells` lays out one container's items on its surface;
- :meth:`Arena.check_fits` checks a config without building anything (task validation).

Handles (:attr:`~Arena.walls`, :attr:`~Arena.furniture`, :attr:`~Arena.bounds`, ...) expose
the result; bounds are ``(xmin, ymin, xmax, ymax)`` everywhere. :func:`build_scene
<fiasco_sim.world.scene.build_scene>` looks the arena up in :data:`ARENAS` by
``world.layout``, so a third layout is a new class registered with :func:`register_arena`
(and its name allowed in ``WorldConfig.layout``), not an edit of the builder.

Plain geometry and seeded choices: no MuJoCo import (MJCF elements are passed in).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, TypeVar

from fiasco_sim.errors import ConfigError
from fiasco_sim.seeding import derive_rng
from fiasco_sim.world.catalog import Catalog, ItemClass
from fiasco_sim.world.config import N_BUILDINGS, WorldConfig
from fiasco_sim.world.layouts import Box, Building, FloorPlan, Place, lab_plan, store_plan
from fiasco_sim.world.parts import WORLD_GROUP, MjcfRoot, add_box, add_table
from fiasco_sim.world.placement import footprint, grid, lab_grid, lab_places, store_assignment

if TYPE_CHECKING:
    import numpy as np

Cells = tuple[
    list[tuple[float, float]], bool
]  # item centres on a surface (local x, y), turned by 90 deg


class Arena(ABC):
    """A layout for one world config and class catalog; call :meth:`regenerate` before reading
    :attr:`places`, :attr:`labels` or :attr:`counts`."""

    name: ClassVar[str]
    """The ``world.layout`` value this arena builds."""

    def __init__(self, config: WorldConfig, catalog: Catalog) -> None:
        self._config = config
        self._catalog = catalog
        self._plan = self._build()
        self._places: list[Place] = []
        self._labels: list[int] = []
        self._counts: list[int] = []
        self._seed: int | None = None

    # ------------------------------------------------------------------ per layout
    @abstractmethod
    def _build(self) -> FloorPlan:
        """The fixed floor plan (no seed involved)."""

    @abstractmethod
    def regenerate(self, random_state: int) -> None:
        """Draw the containers' classes and item counts for the world seed ``random_state``
        (each draw from its own named stream of it, so the same seed gives the same world)."""

    @abstractmethod
    def add_fixtures(self, root: MjcfRoot) -> None:
        """Add the layout's furniture (and layout-only decoration) to the MJCF ``root``."""

    @abstractmethod
    def item_cells(self, n: int, place: Place, cell: tuple[float, float], cls: ItemClass) -> Cells:
        """Centres (container frame) of ``n`` items of ``cls`` with footprint ``cell`` on
        ``place``."""

    @classmethod
    @abstractmethod
    def check_fits(cls, config: WorldConfig, catalog: Catalog) -> None:
        """Raise :class:`ConfigError` (naming the key) unless the most items per container fit."""

    # ------------------------------------------------------------------ handles
    @property
    def config(self) -> WorldConfig:
        return self._config

    @property
    def plan(self) -> FloorPlan:
        """The fixed floor plan."""
        return self._plan

    @property
    def walls(self) -> list[Box]:
        return list(self._plan.walls)

    @property
    def furniture(self) -> list[Box]:
        """Solid furniture boxes (cabinets / tables), as the navigation prior map sees them."""
        return list(self._plan.furniture)

    @property
    def decor(self) -> list[Box]:
        """Visual-only floor paths."""
        return list(self._plan.decor)

    @property
    def buildings(self) -> list[Building]:
        return list(self._plan.buildings)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the walled space."""
        return self._plan.bounds

    @property
    def start(self) -> tuple[float, float, float]:
        """Robot start pose: ``world.start`` if set, else the layout's start point."""
        start = self._config.start if self._config.start is not None else self._plan.start
        return (float(start[0]), float(start[1]), float(start[2]))

    @property
    def places(self) -> list[Place]:
        """One place per container (after :meth:`regenerate`)."""
        self._check_generated()
        return list(self._places)

    @property
    def labels(self) -> list[int]:
        """Fine class id per container (after :meth:`regenerate`)."""
        self._check_generated()
        return list(self._labels)

    @property
    def counts(self) -> list[int]:
        """Item count per container (after :meth:`regenerate`)."""
        self._check_generated()
        return list(self._counts)

    def _check_generated(self) -> None:
        if self._seed is None:
            raise ConfigError(
                f"{type(self).__name__}: call regenerate(seed) before reading its containers"
            )

    def _set_containers(
        self, seed: int, places: list[Place], labels: list[int], counts: list[int]
    ) -> None:
        self._seed, self._places, self._labels, self._counts = int(seed), places, labels, counts


ARENAS: dict[str, type[Arena]] = {}
"""Arena class per ``world.layout`` name."""

A = TypeVar("A", bound=type[Arena])


def register_arena(cls: A) -> A:
    """Class decorator: make ``cls`` the arena of layout ``cls.name``."""
    ARENAS[cls.name] = cls
    return cls


def arena_class(layout: str) -> type[Arena]:
    """The arena class of ``layout`` (one-line error listing the known layouts)."""
    try:
        return ARENAS[layout]
    except KeyError:
        raise ConfigError(
            f"world.layout: unknown layout {layout!r} (known: {', '.join(sorted(ARENAS))})"
        ) from None


def make_arena(config: WorldConfig, catalog: Catalog) -> Arena:
    """The arena of ``config.layout`` for ``catalog`` (not yet regenerated)."""
    return arena_class(config.layout)(config, catalog)


def check_fits(config: WorldConfig, catalog: Catalog) -> None:
    """Raise :class:`ConfigError` (naming the key) unless the most items per container fit in
    ``config``'s layout, for any seed (no scene is built)."""
    arena_class(config.layout).check_fits(config, catalog)


def _count(rng: np.random.Generator, config: WorldConfig) -> int:
    lo, hi = config.items_per_container
    return int(rng.integers(lo, hi + 1))


@register_arena
class StoreArena(Arena):
    """The paper's simulation map: four buildings of display cabinets around a plaza
    (:func:`~fiasco_sim.world.layouts.store_plan`)."""

    name = "store"

    def _build(self) -> FloorPlan:
        if len(self._catalog) > self._config.n_containers:
            raise ConfigError(
                f"world.n_classes: {len(self._catalog)} classes but only "
                f"{self._config.n_containers} containers"
            )
        return store_plan(self._config.n_containers)

    def regenerate(self, random_state: int) -> None:
        count_rng = derive_rng(random_state, "world", "counts")
        labels = store_assignment(self._catalog, self._plan, random_state)
        places = list(self._plan.places)
        self._set_containers(
            random_state, places, labels, [_count(count_rng, self._config) for _ in places]
        )

    def add_fixtures(self, root: MjcfRoot) -> None:
        root.worldbody.add(
            "geom",
            name="plaza",
            type="cylinder",
            size=[3.0, 0.001],
            pos=[0, 0, 0.001],
            material="path",
            contype=0,
            conaffinity=0,
            group=WORLD_GROUP,
        )
        for box in self._plan.furniture:
            add_box(root.worldbody, box, "container")

    def item_cells(self, n: int, place: Place, cell: tuple[float, float], cls: ItemClass) -> Cells:
        return grid(n, place.half, cell, cls.name)

    @classmethod
    def check_fits(cls, config: WorldConfig, catalog: Catalog) -> None:
        most = config.items_per_container[1]
        shelf_half = store_plan(N_BUILDINGS).places[0].half
        for item_class in catalog.classes:
            grid(most, shelf_half, footprint(item_class, config.size_jitter), item_class.name)


@register_arena
class LabArena(Arena):
    """The paper's real-robot lab: one closed room, class patches on tables along the walls
    (:func:`~fiasco_sim.world.layouts.lab_plan`)."""

    name = "lab"

    def _build(self) -> FloorPlan:
        return lab_plan(self._config.n_tables, self._config.cloth)

    def regenerate(self, random_state: int) -> None:
        count_rng = derive_rng(random_state, "world", "counts")
        drawn = {c.fine_id: _count(count_rng, self._config) for c in self._catalog.classes}
        places, labels = lab_places(
            self._catalog, self._plan, drawn, self._config.cloth, self._config.size_jitter
        )
        self._set_containers(random_state, places, labels, [drawn[f] for f in labels])

    def add_fixtures(self, root: MjcfRoot) -> None:
        for i, (xy, yaw) in enumerate(self._plan.tables):
            add_table(root, f"table_{i}", xy, yaw, self._config.cloth)

    def item_cells(self, n: int, place: Place, cell: tuple[float, float], cls: ItemClass) -> Cells:
        return lab_grid(n, place.half, cell)

    @classmethod
    def check_fits(cls, config: WorldConfig, catalog: Catalog) -> None:
        most = config.items_per_container[1]
        plan = lab_plan(config.n_tables, config.cloth)
        lab_places(
            catalog,
            plan,
            {c.fine_id: most for c in catalog.classes},
            config.cloth,
            config.size_jitter,
        )
