"""Portal culling: geoms inside a closed room can only be seen through its doorway.

Software GL pays for every geom it draws, seen or not. From the store's plaza the head
camera's frustum holds a whole building, though its walls hide everything but what shows
through the doorway. For a camera outside a room, a geom inside the room is drawn only if
its bounding sphere reaches into the pyramid from the camera through the doorway's opening
(taken in the wall's mid-plane, which every sight line through the opening crosses). The
test is conservative — walls are opaque, rooms have no windows, the camera is below the wall
tops and so are the geoms culled — so it changes no pixel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from fiasco_sim.world.layouts import Building


@dataclass(frozen=True)
class Room:
    """A walled room with one doorway: interior box and the opening's rectangle (world frame)."""

    center: np.ndarray  # (2,)
    axes: np.ndarray  # (2, 2): rows are the room's local x and y axes in the world
    half: tuple[float, float]  # interior half size along the local axes
    door_center: np.ndarray  # (2,) doorway centre in the wall's mid-plane
    door_normal: np.ndarray  # (2,) outward normal of the door wall
    door_half_width: float
    door_height: float
    wall_height: float
    wall_half_thickness: float


class PortalCuller:
    """Which static geoms a camera cannot see because they sit in a room it is not in."""

    def __init__(
        self,
        rooms: Sequence[Room],
        geom_xpos: np.ndarray,
        geom_rbound: np.ndarray,
        static: np.ndarray,
    ) -> None:
        self.rooms = list(rooms)
        self._members: list[np.ndarray] = []
        for room in self.rooms:
            rel = geom_xpos[:, :2] - room.center
            local = rel @ room.axes.T
            inside = (
                static
                & (np.abs(local[:, 0]) + geom_rbound < room.half[0])
                & (np.abs(local[:, 1]) + geom_rbound < room.half[1])
                & (geom_xpos[:, 2] + geom_rbound < room.wall_height)
            )
            self._members.append(np.nonzero(inside)[0])
        self._pos = geom_xpos.copy()
        self._radius = geom_rbound.copy()
        self._openings = [_opening(room) for room in self.rooms]

    def hidden(self, camera: np.ndarray, n_geoms: int) -> np.ndarray:
        """Boolean mask over geoms: True where walls hide the geom from ``camera`` (x, y, z)."""
        out = np.zeros(n_geoms, dtype=bool)
        for room, members, opening in zip(self.rooms, self._members, self._openings, strict=True):
            if members.size == 0 or camera[2] >= room.wall_height:
                continue
            local = (camera[:2] - room.center) @ room.axes.T
            if abs(local[0]) < room.half[0] and abs(local[1]) < room.half[1]:
                continue  # inside this room: its walls hide nothing in it
            side = float((camera[:2] - room.door_center) @ room.door_normal)
            if abs(side) <= room.wall_half_thickness + 1e-3:
                continue  # standing in the doorway: no safe pyramid
            if side < 0:
                out[members] = True  # behind the door wall's plane: only walls face this camera
                continue
            out[members] = self._outside_pyramid(opening, camera, members)
        return out

    def _outside_pyramid(
        self, opening: tuple[np.ndarray, np.ndarray], camera: np.ndarray, members: np.ndarray
    ) -> np.ndarray:
        corners, middle = opening
        rays = corners - camera
        # the pyramid's four side planes, one through the camera and each edge of the opening
        normals = np.cross(rays, np.roll(rays, -1, axis=0))
        norms = np.linalg.norm(normals, axis=1)
        if (norms < 1e-12).any():
            return np.zeros(members.size, dtype=bool)
        normals /= norms[:, None]
        normals[normals @ (middle - camera) < 0] *= -1.0  # each normal points into the pyramid
        rel = self._pos[members] - camera
        return (rel @ normals.T < -self._radius[members][:, None]).any(axis=1)


def _opening(room: Room) -> tuple[np.ndarray, np.ndarray]:
    """A doorway's four corners (x, y, z; in the wall's mid-plane) and their centre."""
    tangent = np.array([-room.door_normal[1], room.door_normal[0]])
    c2, w = room.door_center, room.door_half_width
    corners = np.array(
        [
            [*(c2 + w * tangent), 0.0],
            [*(c2 + w * tangent), room.door_height],
            [*(c2 - w * tangent), room.door_height],
            [*(c2 - w * tangent), 0.0],
        ]
    )
    return corners, corners.mean(axis=0)


def rooms_from_scene(buildings: Sequence[Building]) -> list[Room]:
    """Rooms of the world's building metadata (``Building`` with a doorway); [] if none."""
    with_doors = [b for b in buildings if b.door is not None]
    if not with_doors:
        return []
    from fiasco_sim.world.templates import wall_dims

    dims = wall_dims()
    rooms = []
    for b in with_doors:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        axes = np.array([[c, s], [-s, c]])
        center = np.asarray(b.center, dtype=float)
        door = np.asarray(b.door, dtype=float)
        normal = door - center
        normal /= np.linalg.norm(normal)
        rooms.append(
            Room(
                center=center,
                axes=axes,
                half=(float(b.half[0]), float(b.half[1])),
                door_center=door,
                door_normal=normal,
                door_half_width=dims.door_width / 2,
                door_height=dims.lintel_bottom,
                wall_height=dims.height,
                wall_half_thickness=dims.thickness / 2,
            )
        )
    return rooms
