"""Arenas: one class per layout, looked up by name; one bounds convention; seeded regeneration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fiasco_sim.errors import ConfigError
from fiasco_sim.world import WorldConfig, build_scene
from fiasco_sim.world.arenas import (
    ARENAS,
    LabArena,
    StoreArena,
    arena_class,
    make_arena,
    register_arena,
)
from fiasco_sim.world.catalog import resolve_catalog
from fiasco_sim.world.layouts import FloorPlan, lab_plan

LAB = WorldConfig(
    layout="lab",
    class_subset="produce",
    n_classes=6,
    n_tables=2,
    items_per_container=(2, 3),
    textures_per_class=1,
    texture_size=32,
    robot=False,
)


def test_registry_holds_both_layouts_and_names_unknown_ones() -> None:
    assert ARENAS["store"] is StoreArena and ARENAS["lab"] is LabArena
    with pytest.raises(
        ConfigError, match=r"world.layout: unknown layout 'maze' \(known: lab, store\)"
    ):
        arena_class("maze")


@pytest.mark.parametrize(
    "config", [WorldConfig(n_classes=8, n_containers=8), LAB], ids=["store", "lab"]
)
def test_bounds_are_xmin_ymin_xmax_ymax_and_hold_every_wall(config: WorldConfig) -> None:
    arena = make_arena(config, resolve_catalog(config))
    xmin, ymin, xmax, ymax = arena.bounds
    assert xmin < xmax and ymin < ymax
    # The outermost wall faces are the bounds, on every side.
    corners = np.array(
        [
            (
                w.center[0] + math.cos(w.yaw) * sx * w.half[0] - math.sin(w.yaw) * sy * w.half[1],
                w.center[1] + math.sin(w.yaw) * sx * w.half[0] + math.cos(w.yaw) * sy * w.half[1],
            )
            for w in arena.walls
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
    )
    assert np.allclose([*corners.min(0), *corners.max(0)], arena.bounds, atol=1e-6)


@pytest.mark.parametrize(
    "config", [WorldConfig(n_classes=8, n_containers=12), LAB], ids=["store", "lab"]
)
def test_regenerate_is_seeded(config: WorldConfig) -> None:
    catalog = resolve_catalog(config)
    arena = make_arena(config, catalog)
    with pytest.raises(ConfigError, match="call regenerate"):
        _ = arena.places
    draws = []
    for seed in (0, 0, 1, 2, 3):
        arena.regenerate(seed)
        draws.append((arena.labels, arena.counts, [p.center for p in arena.places]))
    assert draws[0] == draws[1]
    assert any(d != draws[0] for d in draws[2:])
    lo, hi = config.items_per_container
    assert all(lo <= n <= hi for _, counts, _ in draws for n in counts)
    assert {c.fine_id for c in catalog.classes} <= set(draws[0][0])  # every class has a container


def test_scene_takes_layout_and_bounds_from_the_arena() -> None:
    scene = build_scene(LAB, seed=4)
    arena = make_arena(LAB, resolve_catalog(LAB))
    arena.regenerate(4)
    assert scene.bounds == arena.bounds and scene.layout == "lab"
    assert [c.fine_id for c in scene.containers] == arena.labels
    assert [len(c.items) for c in scene.containers] == arena.counts


def test_a_third_layout_is_a_new_class_not_an_edit_of_the_builder() -> None:
    @register_arena
    class CornerLab(LabArena):
        """The lab room with one table, robot in a corner."""

        name = "corner_lab"

        def _build(self) -> FloorPlan:
            plan = lab_plan(1, self._config.cloth)
            plan.start = (-3.5, -2.5, 0.5)
            return plan

    try:
        config = WorldConfig(
            layout="corner_lab",
            class_subset="produce",
            n_classes=2,
            n_tables=1,  # type: ignore[arg-type]
            items_per_container=(2, 2),
            textures_per_class=1,
            texture_size=32,
        )
        scene = build_scene(config, seed=0)
        model = scene.compile()
        assert scene.layout == "corner_lab" and scene.start_pose == (-3.5, -2.5, 0.5)
        assert len(scene.furniture) == 1 and len(scene.items) == 4
        assert model.body("table_0").id > 0 and model.body("robot/").id > 0
    finally:
        del ARENAS["corner_lab"]
