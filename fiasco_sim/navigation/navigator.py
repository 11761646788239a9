"""The navigator: observations in, a base velocity command (robot frame) out, every step.

Modes (``NavigationConfig.mode``; nothing else changes between them, so they can be ablated):

- ``potential_field`` — reactive: item forces (ACS quartile table) + obstacle repulsion,
  recomputed every control step from the newest observation; local-minimum escape.
- ``astar`` / ``ompl`` — deliberative: turn once in place to scan, build the inflated
  occupancy grid, choose a target, plan to a free point within reach of it and follow the
  path; new observations are ignored until arrival (a stuck detector forces a re-scan).
- ``hybrid`` — reactive, but when the robot is stuck in a local minimum or the chosen target
  is behind an obstacle it plans (``hybrid_planner``) on a grid from its recent scans and
  follows that path, then returns to the field.

Only odometry reaches the navigator: the pose, and item positions expressed in the odometry
frame (see :func:`items_in_odometry_frame`). The true pose only scores it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.astar import plan_astar
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.occupancy import FREE, OccupancyGrid
from fiasco_sim.navigation.path_following import (
    PathFollower,
    StuckDetector,
    heading_rate,
    world_to_robot,
)
from fiasco_sim.navigation.potential_field import (
    EPS_DISTANCE,
    ForceLookup,
    LocalMinimumEscape,
    item_force,
    obstacle_force,
    quartile_forces,
)
from fiasco_sim.navigation.prior_map import PriorMap, merge_scans

#: Force magnitude (|fᵢ|/dᵢ units) at which the field command reaches full speed.
FIELD_SATURATION = 1.0


def items_in_odometry_frame(true_pose: Sequence[float], odom_pose: Sequence[float], world_points: np.ndarray) -> np.ndarray:
    """Where the robot believes items are: sensed relative to its true pose, placed by odometry.

    The sensors measure items relative to the robot (true geometry); the robot can only
    place that measurement in its odometry frame, so drift shifts what it believes.
    """
    tx, ty, tyaw = (float(v) for v in true_pose[:3])
    ox, oy, oyaw = (float(v) for v in odom_pose[:3])
    pts = np.asarray(world_points, dtype=np.float64).reshape(-1, 2)
    rel = pts - [tx, ty]
    c, s = math.cos(-tyaw), math.sin(-tyaw)
    local = rel @ np.array([[c, s], [-s, c]])
    c, s = math.cos(oyaw), math.sin(oyaw)
    return local @ np.array([[c, s], [-s, c]]) + [ox, oy]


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
        pose = np.asarray(self.pose, dtype=np.float64).ravel()
        if pose.size < 3 or not np.isfinite(pose[:3]).all():
            raise FiascoError(f"observation pose must be a finite (x, y, yaw), got {self.pose!r}")
        pos = np.asarray(self.item_positions, dtype=np.float64).reshape(-1, 2) if np.size(self.item_positions) else np.zeros((0, 2))
        classes = np.asarray(self.item_classes).ravel()
        if classes.size != pos.shape[0]:
            raise FiascoError(f"observation has {pos.shape[0]} item positions but {classes.size} classes")
        ids = np.arange(pos.shape[0]) if self.item_ids is None else np.asarray(self.item_ids).ravel()
        if ids.size != pos.shape[0]:
            raise FiascoError(f"observation has {pos.shape[0]} item positions but {ids.size} ids")
        d = np.asarray(self.scan_distances, dtype=np.float64).ravel()
        a = np.asarray(self.scan_angles, dtype=np.float64).ravel()
        if d.shape != a.shape:
            raise FiascoError(f"range scan has {d.size} distances but {a.size} angles")
        return Observation(float(self.time), pose[:3], d, a, pos, classes, ids)


@dataclass
class NavCommand:
    """A base velocity command (robot frame) plus diagnostics for videos and records."""

    vx: float
    vy: float
    wz: float
    state: str
    target_id: int | None = None
    target_position: np.ndarray | None = None
    arrived: bool = False
    item_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    obstacle_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    path: np.ndarray | None = None
    escape_phase: str = "idle"


class Navigator:
    """Turns observations into base velocity commands in one of four modes (module docstring)."""

    def __init__(
        self,
        config: NavigationConfig,
        rng: np.random.Generator,
        forces: Mapping[int, float] | None = None,
        prior_map: PriorMap | None = None,
    ) -> None:
        if not isinstance(config, NavigationConfig):
            raise FiascoError(f"Navigator needs a NavigationConfig, got {type(config).__name__}")
        config.validate("navigation")
        self.config = config
        self.rng = rng
        self.forces = forces or {}
        self.prior_map = prior_map if config.use_prior_map else None
        self.escape = LocalMinimumEscape(
            config.escape_radius, config.escape_time, config.escape_out_time,
            math.radians(config.escape_exclusion_deg), rng,
            planner=self._escape_plan if config.escape_planned else None,
            out_distance=config.escape_out_distance or config.d_far,
            speed=config.max_linear_speed, lookahead=config.lookahead,
        )
        self.stuck = StuckDetector(config.stuck_window, config.stuck_distance)
        self.counters = {"escapes": 0, "escape_plans": 0, "escape_plan_failures": 0,
                         "plans": 0, "plan_failures": 0, "replans_stuck": 0,
                         "safety_stops": 0, "arrivals": 0}
        self._started = False
        if config.mode == "ompl" or (config.mode == "hybrid" and config.hybrid_planner == "ompl"):
            from fiasco_sim.navigation.ompl_planner import seed_ompl

            # effective only if OMPL has not drawn a random number yet in this process
            seed_ompl(int(rng.integers(2**31 - 1)))
        self._reset_plan_state()

    # ----------------------------------------------------------------- setup
    @property
    def forces(self) -> Mapping[int, float]:
        """Force value per class id (read-only view; assign a new mapping to change it)."""
        return MappingProxyType(self._forces)

    @forces.setter
    def forces(self, forces: Mapping[int, float]) -> None:
        self._forces = {int(c): float(v) for c, v in forces.items()}
        self._force_values = ForceLookup(self._forces)

    def set_ordering(self, ordering: Sequence[int] | np.ndarray, table: str | None = None) -> dict[int, float]:
        """Set the class forces from an ACS ordering (most wanted first) and a named table."""
        self.forces = quartile_forces(ordering, table or self.config.force_table)
        return dict(self._forces)

    def reset(self, pose: Sequence[float], time: float = 0.0) -> None:
        """Start an episode at ``pose`` (odometry): the escape's start point, empty memory."""
        self.escape.reset(np.asarray(pose, dtype=np.float64)[:2], time)
        self.stuck.reset()
        self._reset_plan_state()
        self._started = True

    def _reset_plan_state(self) -> None:
        self.phase = "scan" if self.config.mode in ("astar", "ompl") else "field"
        self._scans: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._turned = 0.0
        self._last_yaw: float | None = None
        self._follower: PathFollower | None = None
        self._target: tuple[int | None, np.ndarray] | None = None
        self._last_reached: int | None = None
        self._follow_deadline = math.inf
        self._cooldown_until = -math.inf
        self._memory: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=40)
        self.grid: OccupancyGrid | None = None

    # ----------------------------------------------------------------- helpers
    def choose_target(self, obs: Observation) -> tuple[int, np.ndarray] | None:
        """The observed item that pulls hardest (largest −fᵢ/dᵢ with fᵢ < 0, within d_far)."""
        if obs.item_positions.shape[0] == 0:
            return None
        values = self._force_values(obs.item_classes)
        dist = np.hypot(*(obs.item_positions - obs.pose[:2]).T)
        score = np.where((values < 0) & (dist <= self.config.d_far), -values / np.maximum(dist, EPS_DISTANCE), -np.inf)
        if self._last_reached is not None:
            score = np.where(obs.item_ids == self._last_reached, -np.inf, score)
        k = int(np.argmax(score))
        if not np.isfinite(score[k]):
            return None
        return int(obs.item_ids[k]), obs.item_positions[k].copy()

    def _field_forces(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        values = self._force_values(obs.item_classes)
        f_items = item_force(obs.pose, obs.item_positions, values, cfg.d_far)
        f_obs = obstacle_force(obs.pose[2], obs.scan_distances, obs.scan_angles,
                               cfg.repulsion_gain, cfg.repulsion_range, offset=cfg.robot_radius)
        return f_items, f_obs

    def _drive(self, force_world: np.ndarray, yaw: float) -> tuple[float, float, float]:
        cfg = self.config
        norm = float(np.hypot(*force_world))
        if norm < 1e-9:
            return 0.0, 0.0, 0.0
        v = force_world * (cfg.max_linear_speed / max(norm, FIELD_SATURATION))
        vx, vy = world_to_robot(v, yaw)
        wz = heading_rate(math.atan2(v[1], v[0]), yaw, cfg.max_angular_speed) if norm > 0.05 else 0.0
        return vx, vy, wz

    def _grid_from(self, scans: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], center: np.ndarray) -> OccupancyGrid:
        """The planning grid: the prior map's area when one with bounds is given (so planners
        may route through mapped but unseen space), else a square around the robot; then the
        scans (placed by odometry) are ray-marked into it."""
        cfg = self.config
        radius = cfg.robot_radius + cfg.planning_margin
        if self.prior_map is not None and self.prior_map.bounds is not None:
            grid = self.prior_map.grid(cfg.cell_size, radius)
            for pose, d, a in scans:
                grid.integrate_scan(pose, d, a, cfg.scan_max_range)
            return grid
        return OccupancyGrid.from_scans(
            scans, cfg.cell_size, radius, cfg.scan_max_range, center=center,
            half_extent=max(cfg.d_far, cfg.scan_max_range) + 1.0, unknown_is_free=cfg.unknown_is_free,
        )

    def _plan(self, grid: OccupancyGrid, start: np.ndarray, goal: np.ndarray, planner: str) -> np.ndarray | None:
        cfg = self.config
        self.counters["plans"] += 1
        snapped = grid.nearest_free_cell(start, 4.0 * cfg.robot_radius + cfg.cell_size)
        if snapped is None:
            self.counters["plan_failures"] += 1
            return None
        s = start if grid.is_free_world(start[None, :])[0] else grid.cell_to_world(snapped)
        if planner == "astar":
            path = plan_astar(grid, s, goal)
        else:
            from fiasco_sim.navigation.ompl_planner import OMPLPlanner

            res = OMPLPlanner(grid, cfg.planner, cfg.planner_time).plan(s, goal)
            path = None if res is None else res.path
        if path is None:
            self.counters["plan_failures"] += 1
            return None
        if not np.allclose(s, start):
            path = np.vstack([start[None, :], path])
        return path

    def _escape_plan(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A* path for an escape leg on the prior map's grid (or the recent scans' grid) plus
        the recent scans, at ≥ 0.1 m cells; the goal snaps to the nearest free cell."""
        cfg = self.config
        cell = max(cfg.cell_size, 0.1)
        radius = cfg.robot_radius + cfg.planning_margin
        scans = list(self._memory)
        if self.prior_map is not None and self.prior_map.bounds is not None:
            grid = self.prior_map.grid(cell, radius)
            for pose, d, a in scans[-10:]:
                grid.integrate_scan(pose, d, a, cfg.scan_max_range)
        elif scans:
            grid = OccupancyGrid.from_scans(
                scans, cell, radius, cfg.scan_max_range, center=start,
                half_extent=max(cfg.d_far, cfg.scan_max_range) + 1.0, unknown_is_free=cfg.unknown_is_free)
        else:
            return None
        self.counters["escape_plans"] += 1
        xmin, ymin, xmax, ymax = grid.extent
        goal = np.clip(np.asarray(goal, dtype=np.float64)[:2], [xmin + cell, ymin + cell], [xmax - cell, ymax - cell])
        g = grid.nearest_free_cell(goal, max(cfg.d_far, 2.0))
        s = grid.nearest_free_cell(start, 4.0 * cfg.robot_radius + cell)
        path = None
        if g is not None and s is not None:
            s_world = grid.cell_to_world(s)
            path = plan_astar(grid, s_world, grid.cell_to_world(g))
            if path is not None and not np.allclose(s_world, start):
                path = np.vstack([np.asarray(start, dtype=np.float64)[None, :2], path])
        if path is None:
            self.counters["escape_plan_failures"] += 1
        return path

    def _goal_near(self, grid: OccupancyGrid, target: np.ndarray, robot: np.ndarray) -> np.ndarray | None:
        """Where to plan to for ``target``: the free cell nearest to it.

        When that cell is within reach (arriving there is within d_close) this is the final
        goal; otherwise (the target lies in unobserved space) it is an intermediate goal from
        which the robot scans again. None when that would not bring it closer.
        """
        cx, cy = grid.cell_centers()
        dist = np.hypot(cx - target[0], cy - target[1]).ravel()
        idx = np.flatnonzero(~grid.blocked.ravel())
        if idx.size == 0:
            return None
        k = idx[int(np.argmin(dist[idx]))]
        goal = np.array([cx.ravel()[k], cy.ravel()[k]])
        if np.hypot(*(goal - robot)) < 2.0 * self.config.arrival_tolerance:
            return None
        return goal

    def _start_following(self, path: np.ndarray, target: tuple[int | None, np.ndarray], now: float) -> None:
        cfg = self.config
        to = target[1] - path[-1]
        heading = math.atan2(to[1], to[0]) if np.hypot(*to) > 1e-6 else None
        self._follower = PathFollower(path, cfg.max_linear_speed, cfg.max_angular_speed, cfg.lookahead,
                                      cfg.arrival_tolerance, final_heading=heading)
        self._target = target
        length = self._follower.length
        self._follow_deadline = now + 3.0 * length / cfg.max_linear_speed + 10.0
        self.stuck.reset()

    def _explore_target(self, grid: OccupancyGrid, pose: np.ndarray) -> tuple[None, np.ndarray] | None:
        """A random known-free, reachable-looking point 2–5 m away (no attractive item in view)."""
        cx, cy = grid.cell_centers()
        known_free = (grid.state == FREE) & ~grid.blocked
        dist = np.hypot(cx - pose[0], cy - pose[1])
        cand = np.flatnonzero(known_free & (dist >= 2.0) & (dist <= 5.0))
        if cand.size == 0:
            cand = np.flatnonzero(known_free & (dist >= 0.5))
        if cand.size == 0:
            return None
        k = int(self.rng.choice(cand))
        return None, np.array([cx.ravel()[k], cy.ravel()[k]])

    # ----------------------------------------------------------------- step
    def step(self, obs: Observation, target: tuple[int | None, Sequence[float]] | None = None) -> NavCommand:
        """One control step. ``target`` = (item id, position) overrides the navigator's choice."""
        obs = obs.checked()
        if self.prior_map is not None and len(self.prior_map):
            virtual = self.prior_map.virtual_scan(obs.pose, obs.scan_angles, self.config.scan_max_range)
            obs.scan_distances = merge_scans(obs.scan_distances, virtual)
        if not self._started:
            self.reset(obs.pose, obs.time)
        if target is not None:
            target = (None if target[0] is None else int(target[0]), np.asarray(target[1], dtype=np.float64)[:2])
        mode = self.config.mode
        if mode == "potential_field":
            return self._step_field(obs, target)
        if mode == "hybrid":
            return self._step_hybrid(obs, target)
        return self._step_planned(obs, target, mode)

    def _target_or_choice(self, obs: Observation, target):
        return target if target is not None else self.choose_target(obs)

    def _arrived(self, obs: Observation, target) -> bool:
        return target is not None and float(np.hypot(*(target[1] - obs.pose[:2]))) <= self.config.d_close

    def _step_field(self, obs: Observation, target) -> NavCommand:
        if self.config.mode == "potential_field":
            self._memory.append((obs.pose.copy(), obs.scan_distances.copy(), obs.scan_angles.copy()))
        f_items, f_obs = self._field_forces(obs)
        chosen = self._target_or_choice(obs, target)
        direction = self.escape.update(obs.pose[:2], obs.time)
        if self.escape.state.count > self.counters["escapes"]:
            self.counters["escapes"] = self.escape.state.count
        if direction is not None:
            force = FIELD_SATURATION * direction + f_obs
        else:
            force = f_items + f_obs
        vx, vy, wz = self._drive(force, obs.pose[2])
        return NavCommand(vx, vy, wz, "escape" if direction is not None else "field",
                          None if chosen is None else chosen[0], None if chosen is None else chosen[1],
                          self._arrived(obs, chosen), f_items, f_obs,
                          self.escape.path if direction is not None else None, self.escape.state.phase)

    def _follow(self, obs: Observation, state: str) -> tuple[NavCommand, bool]:
        """Follow the current path; returns the command and whether following has ended."""
        assert self._follower is not None and self._target is not None
        fc = self._follower.command(obs.pose)
        stuck = self.stuck.update(obs.time, obs.pose[:2], not fc.arrived)
        tid, tpos = self._target
        cmd = NavCommand(fc.vx, fc.vy, fc.wz, state, tid, tpos, False, path=self._follower.path,
                         escape_phase=self.escape.state.phase)
        if fc.arrived:
            cmd.arrived = tid is not None and self._arrived(obs, self._target)
            if cmd.arrived:
                self.counters["arrivals"] += 1
                self._last_reached = tid
            return cmd, True
        if stuck or obs.time > self._follow_deadline:
            self.counters["replans_stuck"] += 1
            return cmd, True
        if self._blocked_ahead(obs, fc.vx, fc.vy):
            # the plan ran into something the scan did not show: stop and re-plan
            self.counters["safety_stops"] += 1
            cmd.vx = cmd.vy = cmd.wz = 0.0
            return cmd, True
        return cmd, False

    def _blocked_ahead(self, obs: Observation, vx: float, vy: float) -> bool:
        """True if a beam within ±50° of the commanded motion sees an obstacle too close."""
        speed = math.hypot(vx, vy)
        if speed < 1e-6 or obs.scan_distances.size == 0:
            return False
        heading = math.atan2(vy, vx)
        diff = np.abs(np.remainder(obs.scan_angles - heading + math.pi, 2.0 * math.pi) - math.pi)
        ahead = diff <= math.radians(50.0)
        d = obs.scan_distances[ahead]
        clearance = d[np.isfinite(d) & (d > 0)] - self.config.robot_radius
        return bool(clearance.size and clearance.min() < self.config.safety_distance)

    def _step_planned(self, obs: Observation, target, planner: str) -> NavCommand:
        cfg = self.config
        if self.phase == "follow":
            cmd, ended = self._follow(obs, "follow")
            if ended:
                self.phase = "scan"
                self._scans, self._turned, self._last_yaw = [], 0.0, None
                if cmd.arrived:
                    cmd.vx = cmd.vy = cmd.wz = 0.0
            return cmd
        if not self._scans:
            # a new leg: already there?
            here = self._target_or_choice(obs, target)
            if self._arrived(obs, here):
                self._last_reached = here[0]
                return NavCommand(0.0, 0.0, 0.0, "arrived", here[0], here[1], True, escape_phase="idle")
        # scanning: turn once in place, recording every scan with its odometry pose
        self._scans.append((obs.pose.copy(), obs.scan_distances.copy(), obs.scan_angles.copy()))
        if self._last_yaw is not None:
            self._turned += abs(math.remainder(obs.pose[2] - self._last_yaw, 2.0 * math.pi))
        self._last_yaw = float(obs.pose[2])
        if self._turned < 2.0 * math.pi:
            return NavCommand(0.0, 0.0, cfg.scan_turn_speed, "scan", escape_phase="idle")
        grid = self._grid_from(self._scans, obs.pose[:2])
        self.grid = grid
        self._scans, self._turned, self._last_yaw = [], 0.0, None
        chosen = self._target_or_choice(obs, target)
        candidates = [chosen] if chosen is not None else []
        path = None
        for cand in candidates:
            goal = self._goal_near(grid, cand[1], obs.pose[:2])
            if goal is not None:
                path = self._plan(grid, obs.pose[:2], goal, planner)
            if path is not None:
                chosen = cand
                break
        if path is None:
            chosen = self._explore_target(grid, obs.pose)
            if chosen is not None:
                path = self._plan(grid, obs.pose[:2], chosen[1], planner)
        if path is None:
            return NavCommand(0.0, 0.0, cfg.scan_turn_speed, "no_path", escape_phase="idle")
        self._start_following(path, chosen, obs.time)
        self.phase = "follow"
        cmd, ended = self._follow(obs, "follow")
        if ended:
            self.phase = "scan"
        return cmd

    def _target_blocked(self, obs: Observation, target) -> bool:
        """True if the range beam towards the target hits something well short of it."""
        if target is None or obs.scan_distances.size == 0:
            return False
        rel = target[1] - obs.pose[:2]
        dist = float(np.hypot(*rel))
        if dist <= self.config.d_close:
            return False
        bearing = math.atan2(rel[1], rel[0]) - obs.pose[2]
        diff = np.abs(np.remainder(obs.scan_angles - bearing + math.pi, 2.0 * math.pi) - math.pi)
        k = int(np.argmin(diff))
        spacing = 2.0 * math.pi / obs.scan_angles.size
        if diff[k] > 2.0 * spacing:
            return False  # no beam points that way
        beam = obs.scan_distances[k]
        return bool(np.isfinite(beam) and 0 < beam < dist - self.config.d_close)

    def _step_hybrid(self, obs: Observation, target) -> NavCommand:
        cfg = self.config
        self._memory.append((obs.pose.copy(), obs.scan_distances.copy(), obs.scan_angles.copy()))
        if self.phase == "follow":
            cmd, ended = self._follow(obs, "hybrid_follow")
            if ended:
                self.phase = "field"
                self._cooldown_until = obs.time + cfg.stuck_window
                self.escape.reset(self.escape.start, obs.time)
                self.escape.state.anchor = obs.pose[:2].copy()
            return cmd
        chosen = self._target_or_choice(obs, target)
        st = self.escape.state
        in_minimum = st.phase == "idle" and st.anchor is not None and \
            float(np.hypot(*(obs.pose[:2] - st.anchor))) <= cfg.escape_radius and \
            obs.time - st.anchor_time >= cfg.escape_time
        trigger = chosen is not None and not self._arrived(obs, chosen) and obs.time >= self._cooldown_until and (
            in_minimum or self._target_blocked(obs, chosen))
        if trigger:
            grid = self._grid_from(list(self._memory), obs.pose[:2])
            self.grid = grid
            goal = self._goal_near(grid, chosen[1], obs.pose[:2])
            path = None if goal is None else self._plan(grid, obs.pose[:2], goal, cfg.hybrid_planner)
            if path is not None:
                self._start_following(path, chosen, obs.time)
                self.phase = "follow"
                cmd, ended = self._follow(obs, "hybrid_follow")
                if ended:
                    self.phase = "field"
                return cmd
            self._cooldown_until = obs.time + cfg.stuck_window
        return self._step_field(obs, target)
