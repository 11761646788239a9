"""What goes into and out of a navigator each control step: :class:`Observation` in,
:class:`NavCommand` out (its :class:`CommandState` says what the command does), plus
:func:`items_in_odometry_frame`, how the robot places what it senses.

Its own module so the navigator, the shared mode context and the modes all import it and
none of them imports another's module for these types (no import circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.kernels import odometry_frame_kernel
from fiasco_sim.navigation.potential_field import EscapePhase


def items_in_odometry_frame(
    true_pose: Vector, odom_pose: Vector, world_points: np.ndarray
) -> np.ndarray:
    """Where the robot believes items are: sensed relative to its true pose, placed by odometry.

    The sensors measure items relative to the robot (true geometry); the robot can only
    place that measurement in its odometry frame, so drift shifts what it believes.
    """
    tx, ty, tyaw = (float(v) for v in true_pose[:3])
    ox, oy, oyaw = (float(v) for v in odom_pose[:3])
    pts = np.ascontiguousarray(np.asarray(world_points, dtype=np.float64).reshape(-1, 2))
    # rotate by −tyaw about the true pose, then by oyaw about the odometry pose
    return odometry_frame_kernel(tx, ty, tyaw, ox, oy, oyaw, pts)


@dataclass
class Observation:
    """What the robot knows at one control step (odometry frame).

    ``item_ids`` identify items across steps (e.g. container ids); they default to indices.
    List only items still worth visiting (the protocol drops emptied containers).
    """

    time: float
    pose: np.ndarray
    scan_distances: np.ndarray
    scan_angles: np.ndarray
    item_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    item_classes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    item_ids: np.ndarray | None = None

    def checked(self) -> Observation:
        """A copy with float arrays of consistent sizes and ids filled in; a bad pose or
        mismatched sizes are a one-line :class:`FiascoError`."""
        pose = np.asarray(self.pose, dtype=np.float64).ravel()
        if pose.size < 3 or not np.isfinite(pose[:3]).all():
            raise FiascoError(f"observation pose must be a finite (x, y, yaw), got {self.pose!r}")
        pos = (
            np.asarray(self.item_positions, dtype=np.float64).reshape(-1, 2)
            if np.size(self.item_positions)
            else np.zeros((0, 2))
        )
        classes = np.asarray(self.item_classes).ravel()
        if classes.size != pos.shape[0]:
            raise FiascoError(
                f"observation has {pos.shape[0]} item positions but {classes.size} classes"
            )
        ids = (
            np.arange(pos.shape[0]) if self.item_ids is None else np.asarray(self.item_ids).ravel()
        )
        if ids.size != pos.shape[0]:
            raise FiascoError(f"observation has {pos.shape[0]} item positions but {ids.size} ids")
        d = np.asarray(self.scan_distances, dtype=np.float64).ravel()
        a = np.asarray(self.scan_angles, dtype=np.float64).ravel()
        if d.shape != a.shape:
            raise FiascoError(f"range scan has {d.size} distances but {a.size} angles")
        return Observation(float(self.time), pose[:3], d, a, pos, classes, ids)


#: A navigation target: (item id, or None for a place such as an exploration goal; (x, y)).
Target = tuple[int | None, np.ndarray]


class CommandState(StrEnum):
    """What a command does (``NavCommand.state``; the keys of ``time_in_state``). A ``str``, so
    records and videos show its value (``CommandState.ESCAPE == "escape"``)."""

    FIELD = "field"  # the potential field drives
    EXPLORE = "explore"  # towards the explorer's least-visited place
    ESCAPE = "escape"  # a local-minimum escape leg
    SCAN = "scan"  # the planned modes' turn in place
    FOLLOW = "follow"  # a planned path to an item
    HYBRID_FOLLOW = "hybrid_follow"  # the hybrid mode's planned path
    ARRIVED = "arrived"  # already within reach of the target
    NO_PATH = "no_path"  # the planner found no path: keep turning


@dataclass
class NavCommand:
    """A base velocity command (robot frame) plus diagnostics for videos and records."""

    vx: float
    vy: float
    wz: float
    state: CommandState
    target_id: int | None = None
    target_position: np.ndarray | None = None
    arrived: bool = False
    item_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    obstacle_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    path: np.ndarray | None = None
    escape_phase: EscapePhase = EscapePhase.IDLE

    def stop(self) -> NavCommand:
        """Zero the velocities (the diagnostics stay); returns the command."""
        self.vx = self.vy = self.wz = 0.0
        return self
