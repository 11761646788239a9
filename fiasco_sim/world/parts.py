"""MJCF parts the scene builder and the arenas share: boxes, template geoms, tables.

Each function adds elements to a ``dm_control.mjcf`` element it is given (duck-typed: this
module imports neither dm_control nor MuJoCo). Numbers are rounded to 6 decimals so that the
same layout writes the same XML.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from fiasco_sim.world.layouts import Box
from fiasco_sim.world.templates import GeomSpec, load_template

WORLD_GROUP = 0  # geom group of floor, walls, furniture and items (the robot uses 1-2)


class MjcfElement(Protocol):
    """What these functions use of a ``dm_control.mjcf`` element: ``add`` a child element."""

    def add(self, element_name: str, **attributes: object) -> MjcfElement: ...


class MjcfRoot(Protocol):
    """What these functions use of a ``dm_control.mjcf.RootElement``: its ``worldbody``."""

    @property
    def worldbody(self) -> MjcfElement: ...


def fmt(values: Sequence[float] | np.ndarray) -> list[float]:
    """``values`` rounded to 6 decimals, as a list (MJCF attribute)."""
    return [round(float(v), 6) for v in values]


def add_box(parent: MjcfElement, box: Box, material: str, **kw: object) -> None:
    """A box geom for ``box`` under ``parent`` (a wall, cabinet or visual-only path)."""
    parent.add(
        "geom",
        name=box.name,
        type="box",
        size=fmt(box.half),
        pos=fmt(box.center),
        euler=[0, 0, round(box.yaw, 6)],
        material=material,
        group=WORLD_GROUP,
        **kw,
    )


def add_geom(
    body: MjcfElement,
    spec: GeomSpec,
    name: str,
    scale: float,
    material: str | None,
    contacts: bool = True,
) -> None:
    """One template geom, scaled, under ``body``; ``material`` or else the template's colour.

    ``contacts=False`` makes it a visual and ray-cast geom only (``contype = conaffinity =
    0``): MuJoCo's collision detection never pairs it with anything.
    """
    kw: dict[str, object] = {}
    if not contacts:
        kw.update(contype=0, conaffinity=0)
    if spec.euler is not None:
        kw["euler"] = fmt(np.radians(spec.euler))
    if material is not None:
        kw["material"] = material
    else:
        kw["rgba"] = list(spec.rgba)
    body.add(
        "geom",
        name=name,
        type=spec.type,
        size=fmt(np.array(spec.size) * scale),
        pos=fmt(np.array(spec.pos) * scale),
        group=WORLD_GROUP,
        **kw,
    )


def add_table(root: MjcfRoot, name: str, xy: tuple[float, float], yaw: float, cloth: bool) -> None:
    """A lab table (``furniture/table`` template) as a static body, with or without its cloth."""
    table = load_template("furniture", "table", "table")
    body = root.worldbody.add(
        "body", name=name, pos=[round(xy[0], 6), round(xy[1], 6), 0], euler=[0, 0, round(yaw, 6)]
    )
    for g in table.geoms:
        if g.name == "cloth" and not cloth:
            continue
        add_geom(body, g, f"{name}_{g.name}", 1.0, None)
