"""Turning a world path into holonomic base velocity commands, plus a stuck detector and the
scan turn in place (:class:`ScanTurn`).

Pure-pursuit-like: the robot heads for the point ``lookahead`` metres further along the path
than its own projection on it (progress never goes backwards), slows down linearly within
``slow_radius`` of the final point, and turns to face its direction of travel (or a given
heading at the end). Commands are in the robot frame (vx forward, vy left, wz yaw rate).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.navigation.kernels import project_on_path_kernel


def world_to_robot(v_world: np.ndarray, yaw: float) -> tuple[float, float]:
    """Rotate a world-frame planar velocity into the robot frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return float(c * v_world[0] + s * v_world[1]), float(-s * v_world[0] + c * v_world[1])


def heading_rate(desired: float, yaw: float, max_rate: float, gain: float = 2.0) -> float:
    """Proportional yaw-rate command towards ``desired``, clipped to ±max_rate."""
    return float(
        min(max(gain * wrap_angle(desired - yaw), -max_rate), max_rate)
    )  # np.clip, without its overhead


@dataclass
class FollowCommand:
    vx: float
    vy: float
    wz: float
    arrived: bool
    progress: float  # arc length (m) of the robot's projection on the path
    lookahead_point: np.ndarray


class PathFollower:
    """Follows one polyline path (n, 2) to its end."""

    def __init__(
        self,
        path: np.ndarray,
        max_speed: float,
        max_angular_speed: float,
        lookahead: float,
        arrival_tolerance: float,
        slow_radius: float = 0.5,
        final_heading: float | None = None,
    ) -> None:
        pts = np.asarray(path, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[0] < 1 or pts.shape[1] < 2 or not np.isfinite(pts).all():
            raise FiascoError(
                f"a path is a finite (n, 2) array of world points, got shape {pts.shape}"
            )
        pts = pts[:, :2]
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        self.path = pts[keep]
        seg = np.diff(self.path, axis=0)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1]) if len(seg) else np.zeros(0)
        self.cum = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self.length = float(self.cum[-1])
        self.max_speed = float(max_speed)
        self.max_angular_speed = float(max_angular_speed)
        self.lookahead = float(lookahead)
        self.tolerance = float(arrival_tolerance)
        self.slow_radius = float(slow_radius)
        self.final_heading = final_heading
        self.progress = 0.0

    def point_at(self, s: float) -> np.ndarray:
        """The path point at arc length ``s`` (clamped to the path)."""
        if self.length == 0.0:
            return self.path[-1].copy()
        s = min(max(s, 0.0), self.length)
        k = min(max(int(np.searchsorted(self.cum, s, side="right")) - 1, 0), len(self.seg_len) - 1)
        t = (s - self.cum[k]) / self.seg_len[k]
        return self.path[k] + t * (self.path[k + 1] - self.path[k])

    def _project(self, p: np.ndarray) -> float:
        """Arc length of the closest path point at or after the current progress."""
        if self.length == 0.0:
            return 0.0
        # only look forward, within a window, so a path doubling back is not skipped
        lo, hi = self.progress - 1e-9, self.progress + 2.0 * self.lookahead + 1.0
        # a segment's projections lie in [cum[k], cum[k + 1]]: only segments overlapping the
        # window can hold one (the rest would be masked out below; skipping them is exact)
        k0 = int(np.searchsorted(self.cum[1:], lo, side="left"))
        k1 = int(np.searchsorted(self.cum[:-1], hi, side="right"))
        if k1 <= k0:
            return self.progress
        s = project_on_path_kernel(
            float(p[0]), float(p[1]), self.path, self.cum, self.seg_len, k0, k1, lo, hi
        )
        if math.isnan(s):  # no segment's closest point lies in the window
            return self.progress
        return max(self.progress, s)

    def command(self, pose: Vector) -> FollowCommand:
        """Velocity command for the robot at ``pose`` = (x, y, yaw) (odometry)."""
        x, y, yaw = (float(v) for v in pose[:3])
        p = np.array([x, y])
        self.progress = self._project(p)
        goal = self.path[-1]
        to_goal = goal - p
        dist_goal = float(np.hypot(*to_goal))
        target = self.point_at(self.progress + self.lookahead)
        if dist_goal <= self.tolerance:
            wz = (
                0.0
                if self.final_heading is None
                else heading_rate(self.final_heading, yaw, self.max_angular_speed)
            )
            return FollowCommand(0.0, 0.0, wz, True, self.progress, goal.copy())
        if self.length - self.progress <= self.lookahead:
            target = goal
        direction = target - p
        norm = float(np.hypot(*direction))
        speed = (
            self.max_speed * min(1.0, dist_goal / self.slow_radius)
            if self.slow_radius > 0
            else self.max_speed
        )
        speed = max(speed, min(self.max_speed, 0.05))
        v_world = direction / norm * speed if norm > 1e-9 else np.zeros(2)
        vx, vy = world_to_robot(v_world, yaw)
        if dist_goal < self.slow_radius and self.final_heading is not None:
            desired = self.final_heading
        else:
            desired = math.atan2(direction[1], direction[0]) if norm > 1e-9 else yaw
        wz = heading_rate(desired, yaw, self.max_angular_speed)
        return FollowCommand(vx, vy, wz, False, self.progress, target)


class StuckDetector:
    """Stuck = moved less than ``min_distance`` over the last ``window`` seconds of driving.

    Only samples taken while a motion was commanded count, so standing still on purpose
    (scanning, arrived) is not "stuck". ``reset()`` after a re-plan.
    """

    def __init__(self, window: float, min_distance: float) -> None:
        self.window = float(window)
        self.min_distance = float(min_distance)
        self._hist: deque[tuple[float, float, float]] = deque()

    def reset(self) -> None:
        self._hist.clear()

    def update(self, time: float, position: Vector, commanded: bool) -> bool:
        """Record a sample; True if the robot is stuck now."""
        if not commanded:
            self._hist.clear()
            return False
        self._hist.append((float(time), float(position[0]), float(position[1])))
        # keep exactly one sample at least ``window`` old
        while len(self._hist) > 1 and time - self._hist[1][0] >= self.window:
            self._hist.popleft()
        if time - self._hist[0][0] < self.window:
            return False
        pts = np.array([[h[1], h[2]] for h in self._hist])
        moved = float(np.max(np.hypot(*(pts - pts[-1]).T)))
        return moved < self.min_distance


class ScanTurn:
    """One full turn in place, recording every range scan with its odometry pose.

    The caller turns the base at ``speed`` (rad/s) and adds one scan per control step; the
    turn is :attr:`done` once the odometry yaw has swept 2π. ``time_limit`` (simulated
    seconds: 2.5 turns' worth) bounds a turn that cannot complete (e.g. the base is pinned).
    The planned modes scan like this before every plan; the request protocol before every
    relocation. :attr:`scans` feeds :meth:`OccupancyGrid.from_scans`.
    """

    def __init__(self, speed: float) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise FiascoError(f"scan turn speed must be > 0 rad/s, got {speed!r}")
        self.speed = float(speed)
        self.scans: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.turned = 0.0
        self._last_yaw: float | None = None

    @property
    def time_limit(self) -> float:
        """Seconds after which a turn is given up (2.5 full turns at ``speed``)."""
        return 2.5 * 2.0 * math.pi / self.speed

    @property
    def done(self) -> bool:
        return self.turned >= 2.0 * math.pi

    def add(self, pose: Vector, distances: np.ndarray, angles: np.ndarray) -> None:
        """Record one scan (copies) taken at odometry ``pose`` and count the yaw swept since the
        last."""
        pose = np.array(pose, dtype=np.float64)
        self.scans.append(
            (pose, np.array(distances, dtype=np.float64), np.array(angles, dtype=np.float64))
        )
        if self._last_yaw is not None:
            self.turned += abs(math.remainder(pose[2] - self._last_yaw, 2.0 * math.pi))
        self._last_yaw = float(pose[2])
