"""Where classes and items go: buildings by coarse category, containers at random, item grids.

Pure geometry and seeded choices (no MuJoCo), so task validation can check that the items
fit (:func:`fiasco_sim.world.arenas.check_fits`) without building a scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fiasco_sim.errors import ConfigError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.seeding import derive_rng
from fiasco_sim.world.catalog import Catalog, ItemClass
from fiasco_sim.world.config import N_BUILDINGS
from fiasco_sim.world.layouts import (
    APPROACH_CLEARANCE,
    FloorPlan,
    Place,
    table_surface,
)
from fiasco_sim.world.templates import item_template

ITEM_GAP = 0.02  # free space between neighbouring items on a surface (m)
YAW_JITTER = 0.2  # round items stand with a random yaw in +-YAW_JITTER (rad), long ones less


def group_classes(
    classes: Sequence[ItemClass], capacities: Sequence[int], rng: np.random.Generator
) -> list[list[int]]:
    """Split classes into buildings by coarse category, balanced greedily.

    Coarse groups go, largest first, to the building with the fewest classes so far that still
    has room for the whole group (ties broken by a seeded building order); a group that fits
    nowhere whole is split over the emptiest buildings. Returns fine ids per building.
    """
    groups: dict[int, list[int]] = {}
    for c in classes:
        groups.setdefault(c.coarse_id, []).append(c.fine_id)
    order = sorted(groups, key=lambda g: (-len(groups[g]), g))
    priority = rng.permutation(len(capacities))
    rank = {int(b): i for i, b in enumerate(priority)}
    out: list[list[int]] = [[] for _ in capacities]
    for g in order:
        members = groups[g]
        fitting = [b for b in range(len(capacities)) if len(out[b]) + len(members) <= capacities[b]]
        if fitting:
            best = min(fitting, key=lambda b: (len(out[b]), rank[b]))
            out[best] += members
            continue
        for fid in members:
            room = [b for b in range(len(capacities)) if len(out[b]) < capacities[b]]
            best = min(room, key=lambda b: (len(out[b]), rank[b]))
            out[best].append(fid)
    return out


def store_assignment(catalog: Catalog, plan: FloorPlan, seed: int) -> list[int]:
    """Fine id per store container: each class of a building once, the rest drawn at random."""
    per_building = [
        [i for i, p in enumerate(plan.places) if p.group == b] for b in range(N_BUILDINGS)
    ]
    rng = derive_rng(seed, "world", "assignment")
    groups = group_classes(catalog.classes, [len(p) for p in per_building], rng)
    assignment = [-1] * len(plan.places)
    for b, places in enumerate(per_building):
        if not places:
            continue
        members = groups[b]
        if not members:
            members = [int(rng.choice([c.fine_id for c in catalog.classes]))]
        extra: np.ndarray | list[int] = (
            rng.choice(members, size=len(places) - len(members), replace=True)
            if len(places) > len(members)
            else []
        )
        labels = list(members) + [int(x) for x in extra]
        for place, fid in zip(rng.permutation(places), rng.permutation(labels), strict=True):
            assignment[int(place)] = int(fid)
    return assignment


def footprint(cls: ItemClass, jitter: float) -> tuple[float, float]:
    """Cell size (x, y) one item of ``cls`` needs on a surface, gap included."""
    ext = item_template(cls.shape).extent() * cls.scale * (1.0 + jitter)
    return float(ext[0]) + ITEM_GAP, float(ext[1]) + ITEM_GAP


def grid(
    n: int, half: tuple[float, float], cell: tuple[float, float], what: str
) -> tuple[list[tuple[float, float]], bool]:
    """``n`` cell centres spread evenly over a surface of half size ``half`` (front rows first).

    Items are turned by 90 degrees (second value True) when more of them fit that way.
    """

    def capacity(cx: float, cy: float) -> tuple[int, int]:
        return int((2 * half[0]) // cx), int((2 * half[1]) // cy)

    straight, turned = capacity(*cell), capacity(cell[1], cell[0])
    rotated = turned[0] * turned[1] > straight[0] * straight[1] and straight[0] * straight[1] < n
    cols, rows = turned if rotated else straight
    if cols * rows < n:
        raise ConfigError(
            f"world.items_per_container: {n} items of {what} do not fit on a "
            f"{2 * half[0]:.2f} m x {2 * half[1]:.2f} m surface (at most {max(cols * rows, 0)})"
        )
    rows_used = math.ceil(n / cols)
    cols_used = math.ceil(n / rows_used)
    sx, sy = 2 * half[0] / cols_used, 2 * half[1] / rows_used
    cells = []
    for k in range(n):
        r, c = divmod(k, cols_used)
        in_row = min(cols_used, n - r * cols_used)
        offset = (cols_used - in_row) * sx / 2
        cells.append((-half[0] + offset + (c + 0.5) * sx, -half[1] + (r + 0.5) * sy))
    return cells, rotated


def lab_rows(n: int) -> int:
    """Items of a lab patch per row (front row; the back row takes the rest)."""
    return math.ceil(n / 2)


def lab_cell(cell: tuple[float, float], half_y: float) -> tuple[tuple[float, float], bool]:
    """Long items lie across the table (turned 90 degrees) when two rows of them fit its depth."""
    if cell[0] > cell[1] and 2 * cell[0] <= 2 * half_y:
        return (cell[1], cell[0]), True
    return cell, False


def lab_patch_width(n: int, cell: tuple[float, float], half_y: float) -> float:
    """Length of table a lab patch of ``n`` items needs: two staggered rows."""
    cell, _ = lab_cell(cell, half_y)
    return cell[0] if n == 1 else (lab_rows(n) + 0.5) * cell[0]


def lab_grid(
    n: int, half: tuple[float, float], cell: tuple[float, float]
) -> tuple[list[tuple[float, float]], bool]:
    """Cell centres of a lab patch: a front row at the table's room-side edge and a back row,
    shifted by half a cell, at its far edge, so that from the room the back items show
    between and above the front ones (items one behind the other would hide each other)."""
    cell, turned = lab_cell(cell, half[1])
    if n == 1:
        return [(0.0, -half[1] + cell[1] / 2)], turned
    per_row = lab_rows(n)
    pitch = 2 * half[0] / (per_row + 0.5)
    cells = []
    for k in range(n):
        row, col = divmod(k, per_row)
        x = -half[0] + (col + 0.5 + 0.5 * row) * pitch
        y = -half[1] + cell[1] / 2 if row == 0 else half[1] - cell[1] / 2
        cells.append((x, y))
    return cells, turned


def _pack(
    widths: Sequence[float], n_tables: int, length: float, target: float | None
) -> list[int] | None:
    """Table index per block, in order; a table is closed when full (or past ``target``)."""
    table, used, out = 0, 0.0, []
    for w in widths:
        if used > 0 and (
            used + w > length + 1e-9 or (target is not None and used >= target - 1e-9)
        ):
            table, used = table + 1, 0.0
        if table >= n_tables or w > length + 1e-9:
            return None
        out.append(table)
        used += w
    return out


def lab_places(
    catalog: Catalog, plan: FloorPlan, counts: dict[int, int], cloth: bool, jitter: float
) -> tuple[list[Place], list[int]]:
    """One patch per class along the tables, classes ordered by coarse label (then fine id).

    Patches are spread evenly over the tables (each table takes about its share of the total
    length, centred on it); when that does not fit, tables are filled one after the other.
    """
    height, (hx, hy) = table_surface(cloth)
    cloth_half_y = hy + 0.02
    ordered = sorted(catalog.classes, key=lambda c: (c.coarse_id, c.fine_id))
    widths = []
    for cls in ordered:
        cell = footprint(cls, jitter)
        widths.append(lab_patch_width(counts[cls.fine_id], cell, hy))
        if widths[-1] > 2 * hx or 2 * cell[1] > 2 * hy:
            raise ConfigError(
                f"world.items_per_container: {counts[cls.fine_id]} items of {cls.name} "
                "do not fit on a lab table"
            )
    n_tables = len(plan.tables)
    tables = _pack(widths, n_tables, 2 * hx, sum(widths) / n_tables) or _pack(
        widths, n_tables, 2 * hx, None
    )
    if tables is None:
        raise ConfigError(
            f"world.n_tables: {len(catalog)} classes with up to {max(counts.values())} "
            "items each do not fit "
            f"on {n_tables} tables; raise n_tables (max 8) or lower items_per_container"
        )
    used = [sum(w for w, t in zip(widths, tables, strict=True) if t == k) for k in range(n_tables)]
    cursor = [-u / 2 for u in used]
    places, labels = [], []
    for cls, width, table in zip(ordered, widths, tables, strict=True):
        (tx, ty), yaw = plan.tables[table]
        c, s = math.cos(yaw), math.sin(yaw)
        lx = cursor[table] + width / 2
        center = (tx + c * lx, ty + s * lx, height)
        ay = -cloth_half_y - APPROACH_CLEARANCE
        approach = (tx + c * lx - s * ay, ty + s * lx + c * ay, wrap_angle(yaw + math.pi / 2))
        places.append(Place(center, wrap_angle(yaw), (width / 2, hy), approach, table))
        labels.append(cls.fine_id)
        cursor[table] += width
    return places, labels
