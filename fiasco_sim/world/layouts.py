"""Floor plans of the two layouts, as plain geometry (no MuJoCo): rooms, walls, furniture,
container places.

``store`` (the paper's simulation map): four square buildings, 12 m x 12 m inside, whose
centres lie 13 m east, north, west and south of the start point at the origin. Each has a
2 m doorway in the wall facing the centre, reached by a path from a central plaza. Short
walls join neighbouring buildings' door-wall corners, so the plaza is closed and the four
doorways are its only exits (the ~1 m gaps between corners otherwise led to the open ground
behind the buildings, where a 0.6 m robot could squeeze through but its planners, which keep
0.4 m from walls, could not plan back). Inside,
containers (display cabinets, 1.0 m x 0.5 m, top at 0.70 m) stand in rows of six, 1.6 m apart
along a row, rows 1.7 m apart, the first row 3 m inside the door wall; the robot approaches a
container from the aisle on its door side.

``lab`` (the paper's real-robot room): one closed room, 9 m x 7 m inside, with up to eight
tables (1.6 m x 0.8 m, top at 0.75 m) along the walls: three on the north wall, three on
the south, one east and one west, filled in that order so that neighbouring class patches
sit on the same or the next table. The robot starts in the middle.

Frames: x east, y north, yaw counter-clockwise from +x, metres and radians. Bounds are
``(xmin, ymin, xmax, ymax)`` here, in the arenas, the scene and the navigation prior map.
Each layout is built by its arena (:mod:`fiasco_sim.world.arenas`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fiasco_sim.geometry import wrap_angle
from fiasco_sim.world.templates import load_template, wall_dims

STORE_ROOM_SIDE = 12.0
STORE_BUILDING_DISTANCE = 13.0
STORE_COLUMNS = 6
STORE_COLUMN_PITCH = 1.6
STORE_ROW_PITCH = 1.7
STORE_FIRST_ROW = -3.0  # local y of the first row's centre (door wall at -6)
STORE_PLAZA_RADIUS = 3.0
APPROACH_CLEARANCE = 0.6  # robot centre to the furniture edge at an approach point

LAB_ROOM = (9.0, 7.0)
LAB_WALL_GAP = 0.3  # between a table's cloth and the wall behind it
LAB_TABLE_GAP = 0.6  # between neighbouring tables on one wall


@dataclass(frozen=True)
class Box:
    """A solid (or visual-only) box: centre (x, y, z), half sizes, yaw; used for maps and tests."""

    name: str
    kind: str  # wall | container | table | path
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class Place:
    """Where a container stands: its top surface, orientation, and where the robot stops to look."""

    center: tuple[float, float, float]  # centre of the top surface (z = surface height)
    yaw: float  # the container's local +x axis; local -y faces the approach side
    half: tuple[float, float]  # usable half size of the top surface (local x, y)
    approach: tuple[float, float, float]  # robot pose (x, y, yaw facing the container)
    group: int  # building (store) or table (lab) index


@dataclass(frozen=True)
class Building:
    """A room: centre, yaw of its local frame, inside half size, doorway centre (store) or None."""

    id: int
    center: tuple[float, float]
    yaw: float
    half: tuple[float, float]
    door: tuple[float, float] | None


@dataclass
class FloorPlan:
    """Everything fixed by a layout before classes are assigned."""

    layout: str
    buildings: list[Building]
    walls: list[Box] = field(default_factory=list)
    furniture: list[Box] = field(default_factory=list)  # container cabinets / tables (solid)
    decor: list[Box] = field(default_factory=list)  # floor paths (visual only)
    tables: list[tuple[tuple[float, float], float]] = field(default_factory=list)  # lab: (xy, yaw)
    places: list[Place] = field(default_factory=list)  # store containers (lab: filled later)
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # xmin, ymin, xmax, ymax
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _to_world(origin: tuple[float, float], yaw: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return origin[0] + c * x - s * y, origin[1] + s * x + c * y


def _room_walls(
    name: str, center: tuple[float, float], yaw: float, half: tuple[float, float], door: bool
) -> list[Box]:
    """Four walls around a room (inside half size ``half``); a doorway in the local -y wall."""
    dims = wall_dims()
    t, h = dims.thickness, dims.height
    hx, hy = half
    z = h / 2
    walls = []

    def add(
        label: str,
        lx: float,
        ly: float,
        half_x: float,
        half_y: float,
        half_z: float = h / 2,
        cz: float = z,
    ) -> None:
        wx, wy = _to_world(center, yaw, lx, ly)
        walls.append(Box(f"{name}_{label}", "wall", (wx, wy, cz), (half_x, half_y, half_z), yaw))

    add("back", 0.0, hy + t / 2, hx + t, t / 2)
    add("left", -hx - t / 2, 0.0, t / 2, hy)
    add("right", hx + t / 2, 0.0, t / 2, hy)
    if door:
        w = dims.door_width
        seg = (hx + t - w / 2) / 2
        add("front_left", -(w / 2 + seg), -hy - t / 2, seg, t / 2)
        add("front_right", w / 2 + seg, -hy - t / 2, seg, t / 2)
        lintel_half = (h - dims.lintel_bottom) / 2
        add("lintel", 0.0, -hy - t / 2, w / 2, t / 2, lintel_half, dims.lintel_bottom + lintel_half)
    else:
        add("front", 0.0, -hy - t / 2, hx + t, t / 2)
    return walls


def _plaza_corner_walls(buildings: list[Building], side: float, t: float) -> list[Box]:
    """One wall per pair of neighbouring buildings, joining the nearest ends of their door walls."""
    h = wall_dims().height
    ends = [
        np.array([_to_world(b.center, b.yaw, sx * (side + t), -side - t / 2) for sx in (-1.0, 1.0)])
        for b in buildings
    ]
    walls = []
    for b, here in enumerate(ends):
        there = ends[(b + 1) % len(ends)]
        gaps = np.linalg.norm(here[:, None, :] - there[None, :, :], axis=2)
        i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        a, c = here[i], there[j]
        mid = (a + c) / 2
        yaw = math.atan2(c[1] - a[1], c[0] - a[0])
        walls.append(
            Box(
                f"plaza_corner{b}",
                "wall",
                (float(mid[0]), float(mid[1]), h / 2),
                (float(gaps[i, j]) / 2 + t / 2, t / 2, h / 2),
                yaw,
            )
        )
    return walls


def store_plan(n_containers: int) -> FloorPlan:
    """The store: four buildings, ``n_containers`` split as evenly as possible among them."""
    shelf = load_template("furniture", "shelf", "container")
    lo, hi = shelf.bounds()
    cab_half = ((hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2)
    top = float(hi[2])
    side = STORE_ROOM_SIDE / 2
    per = [n_containers // 4 + (1 if b < n_containers % 4 else 0) for b in range(4)]
    plan = FloorPlan("store", [])
    t = wall_dims().thickness
    path_len = STORE_BUILDING_DISTANCE - side - STORE_PLAZA_RADIUS
    for b in range(4):
        theta = b * math.pi / 2  # east, north, west, south
        center = (
            STORE_BUILDING_DISTANCE * math.cos(theta),
            STORE_BUILDING_DISTANCE * math.sin(theta),
        )
        yaw = theta - math.pi / 2  # local +y points away from the start point
        door = _to_world(center, yaw, 0.0, -side - t / 2)
        plan.buildings.append(Building(b, center, yaw, (side, side), door))
        plan.walls += _room_walls(f"building{b}", center, yaw, (side, side), door=True)
        mid = STORE_PLAZA_RADIUS + path_len / 2
        plan.decor.append(
            Box(
                f"path{b}",
                "path",
                (mid * math.cos(theta), mid * math.sin(theta), 0.001),
                (path_len / 2 + 0.2, wall_dims().door_width / 2, 0.001),
                wrap_angle(theta),
            )
        )
        n = per[b]
        rows = math.ceil(n / STORE_COLUMNS)
        k = 0
        for r in range(rows):
            in_row = min(STORE_COLUMNS, n - r * STORE_COLUMNS)
            ly = STORE_FIRST_ROW + r * STORE_ROW_PITCH
            for c in range(in_row):
                lx = (c - (in_row - 1) / 2) * STORE_COLUMN_PITCH
                wx, wy = _to_world(center, yaw, lx, ly)
                ax, ay = _to_world(center, yaw, lx, ly - cab_half[1] - APPROACH_CLEARANCE)
                name = f"container_{sum(per[:b]) + k:03d}"
                plan.furniture.append(
                    Box(
                        name,
                        "container",
                        (wx, wy, top / 2),
                        (cab_half[0], cab_half[1], top / 2),
                        wrap_angle(yaw),
                    )
                )
                plan.places.append(
                    Place(
                        (wx, wy, top),
                        wrap_angle(yaw),
                        (cab_half[0] - 0.02, cab_half[1] - 0.02),
                        (ax, ay, wrap_angle(yaw + math.pi / 2)),
                        b,
                    )
                )
                k += 1
    plan.walls += _plaza_corner_walls(plan.buildings, side, t)
    reach = STORE_BUILDING_DISTANCE + side + t
    plan.bounds = (-reach, -reach, reach, reach)
    plan.start = (0.0, 0.0, 0.0)
    return plan


def lab_table_slots() -> list[tuple[tuple[float, float], float]]:
    """The eight table places (centre, yaw); local -y faces the room centre.

    North wall west to east, south wall east to west (the nearest places to the centre, so
    the start sees them best), then east and west.
    """
    table = load_template("furniture", "table", "table")
    lo, hi = table.bounds()  # with the cloth: the outer size
    half_x, half_y = (hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2
    rx, ry = LAB_ROOM[0] / 2, LAB_ROOM[1] / 2
    pitch = 2 * half_x + LAB_TABLE_GAP
    north_y = ry - LAB_WALL_GAP - half_y
    east_x = rx - LAB_WALL_GAP - half_y
    slots = [((x, north_y), 0.0) for x in (-pitch, 0.0, pitch)]
    slots += [((x, -north_y), math.pi) for x in (pitch, 0.0, -pitch)]
    slots.append(((east_x, 0.0), -math.pi / 2))
    slots.append(((-east_x, 0.0), math.pi / 2))
    return slots


def lab_plan(n_tables: int, cloth: bool) -> FloorPlan:
    """The lab room with ``n_tables`` tables (class patches are placed by the scene builder)."""
    table = load_template("furniture", "table", "table")
    exclude = () if cloth else ("cloth",)
    lo, hi = table.bounds(exclude)
    half = ((hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, hi[2] / 2)
    plan = FloorPlan(
        "lab", [Building(0, (0.0, 0.0), 0.0, (LAB_ROOM[0] / 2, LAB_ROOM[1] / 2), None)]
    )
    plan.walls = _room_walls("lab", (0.0, 0.0), 0.0, (LAB_ROOM[0] / 2, LAB_ROOM[1] / 2), door=False)
    for i, (xy, yaw) in enumerate(lab_table_slots()[:n_tables]):
        plan.tables.append((xy, yaw))
        plan.furniture.append(
            Box(f"table_{i}", "table", (xy[0], xy[1], half[2]), half, wrap_angle(yaw))
        )
    t = wall_dims().thickness
    plan.bounds = (
        -LAB_ROOM[0] / 2 - t,
        -LAB_ROOM[1] / 2 - t,
        LAB_ROOM[0] / 2 + t,
        LAB_ROOM[1] / 2 + t,
    )
    plan.start = (0.0, 0.0, 0.0)
    return plan


def table_surface(cloth: bool) -> tuple[float, tuple[float, float]]:
    """Height and usable half size (x, y) of a lab table's top (cloth top when covered)."""
    table = load_template("furniture", "table", "table")
    lo, hi = table.bounds(() if cloth else ("cloth",))
    return float(hi[2]), ((hi[0] - lo[0]) / 2 - 0.02, (hi[1] - lo[1]) / 2 - 0.02)
