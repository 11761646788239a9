"""MJCF templates of items and furniture: the one source of truth for their sizes.

The files under ``models/items/`` and ``models/furniture/`` are standalone, loadable MJCF
models. The scene builder does not attach them (hundreds of attachments would be slow); it
reads the geoms of their named body with :mod:`xml.etree` and copies them into the scene, so
changing a size in a template file changes it everywhere.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fiasco_sim.errors import MissingResourceError
from fiasco_sim.settings import MODELS_DIR

ITEM_SHAPES = (
    "box",
    "can",
    "bottle",
    "fruit_sphere",
    "fruit_ellipsoid",
    "vegetable_capsule",
    "bag",
)
"""Item template names (files ``models/items/<name>.xml``)."""

SHAPE_ALIASES = {
    "sphere": "fruit_sphere",
    "ellipsoid": "fruit_ellipsoid",
    "capsule": "vegetable_capsule",
}
"""Shape kinds of :class:`fiasco_sim.datasets.procedural.ClassInfo` -> item template names."""


@dataclass(frozen=True)
class GeomSpec:
    """One geom of a template, in the template body's frame (metres, degrees)."""

    name: str
    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    euler: tuple[float, float, float] | None
    rgba: tuple[float, float, float, float]
    mass: float | None

    def half_extent(self) -> np.ndarray:
        """Half sizes of the geom's axis-aligned bounding box in the template frame."""
        t, s = self.type, self.size
        if t == "box":
            h = np.array(s[:3])
        elif t == "ellipsoid":
            h = np.array(s[:3])
        elif t == "sphere":
            h = np.array([s[0]] * 3)
        elif t == "cylinder":
            h = np.array([s[0], s[0], s[1]])
        elif t == "capsule":
            h = np.array([s[0], s[0], s[1] + s[0]])
        else:
            raise MissingResourceError(f"template geom {self.name}: unsupported type {t}")
        if self.euler is not None and abs(self.euler[1]) == 90:
            h = h[[2, 1, 0]]
        elif self.euler is not None and abs(self.euler[0]) == 90:
            h = h[[0, 2, 1]]
        return h


@dataclass(frozen=True)
class Template:
    """The geoms of one template body and its bounding box (origin at the bottom centre)."""

    name: str
    path: Path
    geoms: tuple[GeomSpec, ...]

    def geom(self, name: str) -> GeomSpec:
        """The geom called ``name`` (e.g. ``"cloth"`` of the table)."""
        for g in self.geoms:
            if g.name == name:
                return g
        raise MissingResourceError(f"{self.path}: template has no geom {name!r}")

    def bounds(self, exclude: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """(min corner, max corner) of the template's geoms, in its body frame."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for g in self.geoms:
            if g.name in exclude:
                continue
            h = g.half_extent()
            lo = np.minimum(lo, np.array(g.pos) - h)
            hi = np.maximum(hi, np.array(g.pos) + h)
        return lo, hi

    def extent(self) -> np.ndarray:
        """Full size (x, y, z) of the bounding box."""
        lo, hi = self.bounds()
        return hi - lo


def _floats(text: str | None, default: tuple[float, ...] | None = None) -> tuple[float, ...] | None:
    if text is None:
        return default
    return tuple(float(v) for v in text.split())


@functools.cache
def load_template(kind: str, name: str, body: str) -> Template:
    """Read body ``body`` of ``models/<kind>/<name>.xml`` (cached)."""
    path = MODELS_DIR / kind / f"{name}.xml"
    if not path.is_file():
        raise MissingResourceError(f"model template not found: {path}")
    root = ET.parse(path).getroot()
    node = root.find(f".//body[@name='{body}']")
    if node is None:
        raise MissingResourceError(f"{path}: no body named {body!r}")
    geoms = []
    for g in node.iter("geom"):
        geoms.append(
            GeomSpec(
                name=g.get("name", ""),
                type=g.get("type", "sphere"),
                size=_floats(g.get("size")) or (0.0,),
                pos=_floats(g.get("pos"), (0.0, 0.0, 0.0)),  # type: ignore[arg-type]
                euler=_floats(g.get("euler")),  # type: ignore[arg-type]
                rgba=_floats(g.get("rgba"), (0.5, 0.5, 0.5, 1.0)),  # type: ignore[arg-type]
                mass=float(mass) if (mass := g.get("mass")) is not None else None,
            )
        )
    return Template(name=name, path=path, geoms=tuple(geoms))


def item_template(shape: str) -> Template:
    """The item template for a shape name (``box``, ``can``, ``sphere`` / ``fruit_sphere`` ...)."""
    name = SHAPE_ALIASES.get(shape, shape)
    if name not in ITEM_SHAPES:
        raise MissingResourceError(
            f"no item template for shape {shape!r}; known: {', '.join(ITEM_SHAPES)}"
        )
    return load_template("items", name, "item")


@dataclass(frozen=True)
class WallDims:
    """Wall thickness, height, doorway width and lintel from ``models/furniture/wall.xml``."""

    thickness: float
    height: float
    door_width: float
    lintel_bottom: float
    rgba: tuple[float, float, float, float]


def wall_dims() -> WallDims:
    """Dimensions of walls and doorways (read from the wall template)."""
    wall = load_template("furniture", "wall", "wall").geom("segment")
    door = load_template("furniture", "wall", "doorway")
    left, right, lintel = door.geom("jamb_left"), door.geom("jamb_right"), door.geom("lintel")
    door_width = (right.pos[0] - right.size[0]) - (left.pos[0] + left.size[0])
    return WallDims(
        thickness=2 * wall.size[1],
        height=2 * wall.size[2],
        door_width=door_width,
        lintel_bottom=lintel.pos[2] - lintel.size[2],
        rgba=wall.rgba,
    )
