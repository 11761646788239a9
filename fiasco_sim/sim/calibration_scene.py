"""A tiny scene of known geometry for checking the simulator: a walled square room with a
table carrying a few items.

The room is ``2 * ROOM_HALF`` metres square, centred at the origin, so from the origin
every wall face is ``ROOM_HALF`` metres away along the axes. The table stands at
``TABLE_CENTER`` (top at ``TABLE_HEIGHT``); items are boxes on it. The robot starts at the
origin facing +x. Composed with ``dm_control.mjcf`` like the world's scenes, with the robot
attached under the ``robot/`` prefix.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from fiasco_sim.settings import MODELS_DIR

if TYPE_CHECKING:
    from dm_control import mjcf

    from fiasco_sim.world.layouts import Building

ROOM_HALF = 4.0
WALL_THICKNESS = 0.1
WALL_HEIGHT = 1.5
TABLE_CENTER = (-2.0, 0.0)
TABLE_HALF = (0.4, 0.6)
TABLE_HEIGHT = 0.74
ITEM_HALF = 0.05
ITEM_COLOURS = ((0.9, 0.2, 0.1), (0.1, 0.7, 0.2), (0.1, 0.3, 0.9), (0.9, 0.8, 0.1))


@dataclass
class CalibrationScene:
    """Compiled model plus the metadata :class:`~fiasco_sim.sim.RobotSim` reads."""

    mjcf_model: mjcf.RootElement
    items: list[dict[str, object]] = field(default_factory=list)
    bounds: tuple[float, float, float, float] = (
        -ROOM_HALF - WALL_THICKNESS,
        -ROOM_HALF - WALL_THICKNESS,
        ROOM_HALF + WALL_THICKNESS,
        ROOM_HALF + WALL_THICKNESS,
    )
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    buildings: tuple[Building, ...] = ()  # one room, no doorways to cull behind

    def to_xml(self) -> str:
        """The scene's MJCF text."""
        return self.mjcf_model.to_xml_string()

    def assets(self) -> dict[str, bytes]:
        """Asset files by the names the XML uses."""
        return self.mjcf_model.get_assets()

    def compile(self) -> mujoco.MjModel:
        """The scene as a ``mujoco.MjModel`` (via its XML and assets)."""
        return mujoco.MjModel.from_xml_string(self.to_xml(), self.assets())


def calibration_scene(n_items: int = 4) -> CalibrationScene:
    """Build the calibration room with ``n_items`` (1-4) boxes in a row on the table."""
    from dm_control import mjcf

    arena = mjcf.RootElement(model="calibration")
    arena.visual.headlight.ambient = (0.3, 0.3, 0.3)
    arena.visual.headlight.diffuse = (0.4, 0.4, 0.4)
    arena.worldbody.add(
        "light",
        name="sun",
        pos=(0, 0, 4),
        dir=(0, 0, -1),
        directional=True,
        diffuse=(0.6, 0.6, 0.6),
    )
    arena.worldbody.add(
        "geom",
        name="floor",
        type="plane",
        size=(ROOM_HALF + 1, ROOM_HALF + 1, 0.1),
        rgba=(0.55, 0.55, 0.5, 1),
    )
    h, t = ROOM_HALF, WALL_THICKNESS
    walls = {
        "wall_east": ((h + t, 0, WALL_HEIGHT / 2), (t, h + 2 * t, WALL_HEIGHT / 2)),
        "wall_west": ((-h - t, 0, WALL_HEIGHT / 2), (t, h + 2 * t, WALL_HEIGHT / 2)),
        "wall_north": ((0, h + t, WALL_HEIGHT / 2), (h + 2 * t, t, WALL_HEIGHT / 2)),
        "wall_south": ((0, -h - t, WALL_HEIGHT / 2), (h + 2 * t, t, WALL_HEIGHT / 2)),
    }
    for name, (pos, size) in walls.items():
        arena.worldbody.add(
            "geom", name=name, type="box", pos=pos, size=size, rgba=(0.8, 0.78, 0.72, 1)
        )
    table = arena.worldbody.add("body", name="table", pos=(*TABLE_CENTER, 0))
    top_half = 0.02
    table.add(
        "geom",
        name="table_top",
        type="box",
        size=(*TABLE_HALF, top_half),
        pos=(0, 0, TABLE_HEIGHT - top_half),
        rgba=(0.45, 0.3, 0.2, 1),
    )
    leg_h = (TABLE_HEIGHT - 2 * top_half) / 2
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        table.add(
            "geom",
            name=f"table_leg_{i}",
            type="box",
            size=(0.03, 0.03, leg_h),
            pos=(sx * (TABLE_HALF[0] - 0.05), sy * (TABLE_HALF[1] - 0.05), leg_h),
            rgba=(0.3, 0.2, 0.15, 1),
        )
    items = []
    n_items = int(np.clip(n_items, 1, len(ITEM_COLOURS)))
    ys = np.linspace(-0.4, 0.4, n_items)
    for i in range(n_items):
        body = arena.worldbody.add(
            "body",
            name=f"item_{i}",
            pos=(TABLE_CENTER[0] + 0.2, TABLE_CENTER[1] + ys[i], TABLE_HEIGHT + ITEM_HALF + 0.001),
        )
        body.add("freejoint", name=f"item_{i}_free")
        body.add(
            "geom",
            name=f"item_{i}_geom",
            type="box",
            size=(ITEM_HALF, ITEM_HALF, ITEM_HALF),
            mass=0.2,
            rgba=(*ITEM_COLOURS[i], 1),
        )
        items.append(
            {
                "id": i,
                "class_id": 10 + (i % 2),
                "class_name": f"class_{10 + (i % 2)}",
                "container": "table",
                "geom_names": [f"item_{i}_geom"],
                "body_name": f"item_{i}",
            }
        )
    robot = mjcf.from_path(str(MODELS_DIR / "robot" / "robot.xml"))
    arena.attach(robot)
    return CalibrationScene(mjcf_model=arena, items=items)
