"""The navigator: observations in, a base velocity command (robot frame) out, every step.

One class per mode, registered by name in :data:`fiasco_sim.navigation.registry.MODES`
(``NavigationConfig.mode``; nothing else changes between modes, so they can be ablated);
:func:`~fiasco_sim.navigation.registry.make_navigator` builds the configured one:

- ``potential_field`` (:class:`~fiasco_sim.navigation.modes.field.FieldNavigator`) —
  reactive: item forces (ACS quartile table) + obstacle repulsion, recomputed every control
  step from the newest observation; exploration when nothing attracts; local-minimum escape.
- ``astar`` / ``ompl`` (:class:`~fiasco_sim.navigation.modes.planned.PlannedNavigator`) —
  deliberative: turn once in place to scan, build the inflated occupancy grid, choose a
  target (or an exploration goal), plan to a free point within reach of it and follow the
  path; new observations are ignored until arrival (a stuck detector forces a re-scan).
- ``hybrid`` (:class:`~fiasco_sim.navigation.modes.hybrid.HybridNavigator`) — the field, but
  when the robot is stuck in a local minimum or the chosen target is behind an obstacle it
  plans (``hybrid_planner``) on a grid from its recent scans and follows that path.

The base class :class:`Navigator` holds what the modes share: forces, target choice, the
planners, the path follower, the local-minimum escape, the :class:`~fiasco_sim.navigation.
exploration.Explorer` and the per-state time accounting (``time_in_state``: seconds of
simulated time spent in each command state, e.g. ``escape`` and ``explore``).

Only odometry reaches the navigator: the pose, and item positions expressed in the odometry
frame (see :func:`items_in_odometry_frame`). The true pose only scores it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.astar import plan_astar
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.exploration import Explorer
from fiasco_sim.navigation.geodesic import GeodesicField
from fiasco_sim.navigation.occupancy import OccupancyGrid
from fiasco_sim.navigation.path_following import (
    PathFollower,
    StuckDetector,
    heading_rate,
    world_to_robot,
)
from fiasco_sim.navigation.potential_field import (
    EPS_DISTANCE,
    EscapePhase,
    ForceLookup,
    LocalMinimumEscape,
    item_force,
    obstacle_force,
    quartile_forces,
)
from fiasco_sim.navigation.prior_map import PriorMap, merge_scans

#: Force magnitude (|fᵢ|/dᵢ units) at which the field command reaches full speed.
FIELD_SATURATION = 1.0


def items_in_odometry_frame(true_pose: Vector, odom_pose: Vector, world_points: np.ndarray) -> np.ndarray:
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


class Navigator:
    """What every mode shares; a mode implements :meth:`_step` (module docstring)."""

    # the path being followed and its target (the planning modes set them in _reset_mode)
    _follower: PathFollower | None
    _target: tuple[int | None, np.ndarray] | None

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
            planner=self.plan_on_map if config.escape_planned else None,
            out_distance=config.escape_out_distance or (
                config.d_far if config.escape_retreat == 0 else config.explore_radius),
            speed=config.max_linear_speed, lookahead=config.lookahead, retreat=config.escape_retreat,
        )
        self.stuck = StuckDetector(config.stuck_window, config.stuck_distance)
        self.counters = {"escapes": 0, "escape_plans": 0, "escape_plan_failures": 0,
                         "plans": 0, "plan_failures": 0, "replans_stuck": 0,
                         "safety_stops": 0, "arrivals": 0, "explore_goals": 0}
        #: simulated seconds spent in each command state (``field``, ``explore``, ``escape``, ...)
        self.time_in_state: dict[str, float] = {}
        self.explorer: Explorer | None = None
        self.geodesic: GeodesicField | None = None
        self._started = False
        self._last_step: tuple[float, CommandState] | None = None
        self._memory: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=40)
        self.grid: OccupancyGrid | None = None
        self._last_reached: int | None = None
        if self.uses_ompl:
            from fiasco_sim.navigation.ompl_planner import seed_ompl

            # effective only if OMPL has not drawn a random number yet in this process
            seed_ompl(int(rng.integers(2**31 - 1)))

    #: whether this mode plans with OMPL (so OMPL is seeded from the navigator's stream)
    @property
    def uses_ompl(self) -> bool:
        return False

    # ----------------------------------------------------------------- setup
    @property
    def forces(self) -> Mapping[int, float]:
        """Force value per class id (read-only view; assign a new mapping to change it)."""
        return MappingProxyType(self._forces)

    @forces.setter
    def forces(self, forces: Mapping[int, float]) -> None:
        self._forces = {int(c): float(v) for c, v in forces.items()}
        self._force_values = ForceLookup(self._forces)
        self._values_of: Observation | None = None  # the observation _values belongs to
        self._values = np.zeros(0)

    def _item_values(self, obs: Observation) -> np.ndarray:
        """Force value of each observed item (looked up once per observation)."""
        if self._values_of is not obs:
            self._values_of, self._values = obs, self._force_values(obs.item_classes)
        return self._values

    def set_ordering(self, ordering: Sequence[int] | np.ndarray, table: str | None = None) -> dict[int, float]:
        """Set the class forces from an ACS ordering (most wanted first) and a named table."""
        self.forces = quartile_forces(ordering, table or self.config.force_table)
        return dict(self._forces)

    def reset(self, pose: Vector, time: float = 0.0) -> None:
        """Start a leg or an episode at ``pose`` (odometry): the escape's start point, no plan.

        What the robot has learnt of the world stays: the exploration visit map (built at the
        first reset), the counters and the time per state."""
        xy = np.asarray(pose, dtype=np.float64)[:2]
        self.escape.reset(xy, time)
        self.stuck.reset()
        self._memory.clear()
        self._last_reached = None
        self._last_step = None
        self.grid = None
        if self.explorer is None:
            self.explorer = self._make_explorer(xy)
            self.geodesic = self._make_geodesic()
        self.explorer.stop()
        self._reset_mode()
        self._started = True

    def _reset_mode(self) -> None:
        """Clear the mode's own plan state (override)."""

    def _make_explorer(self, start: np.ndarray) -> Explorer:
        """The explorer over the prior map's area (goals by path distance on its free space), or
        without a map over a square around the start, driving straight."""
        cfg = self.config
        kw = dict(speed=cfg.max_linear_speed, lookahead=cfg.lookahead, arrival=cfg.d_close)
        if self.prior_map is not None and self.prior_map.bounds is not None:
            fine = self.prior_map.grid(max(cfg.cell_size, 0.1), cfg.robot_radius + cfg.planning_margin)
            return Explorer.over_area(fine.is_free_world, fine.extent, cfg.explore_cell, cfg.explore_radius,
                                      self.rng, cfg.explore_distance_cost, planner=self.plan_on_map, **kw)
        half = 2.0 * cfg.d_far
        bounds = (start[0] - half, start[1] - half, start[0] + half, start[1] + half)
        return Explorer.over_area(lambda p: np.ones(len(p), dtype=bool), bounds, cfg.explore_cell,
                                  cfg.explore_radius, self.rng, cfg.explore_distance_cost, **kw)

    def _make_geodesic(self) -> GeodesicField | None:
        """Path distances for the field's sources (``field_distance = "geodesic"`` and a prior
        map with bounds), else None (straight-line field)."""
        cfg = self.config
        if cfg.field_distance != "geodesic" or self.prior_map is None or self.prior_map.bounds is None:
            return None
        fine = self.prior_map.grid(max(cfg.cell_size, 0.1), cfg.robot_radius + cfg.planning_margin)
        return GeodesicField.over_area(fine.is_free_world, fine.extent, cfg.field_cell, cfg.d_close)

    # ----------------------------------------------------------------- shared helpers
    def choose_target(self, obs: Observation) -> tuple[int, np.ndarray] | None:
        """The observed item that pulls hardest (largest −fᵢ/dᵢ with fᵢ < 0, within d_far)."""
        if obs.item_positions.shape[0] == 0:
            return None
        values = self._item_values(obs)
        dist = np.hypot(*(obs.item_positions - obs.pose[:2]).T)
        score = np.where((values < 0) & (dist <= self.config.d_far), -values / np.maximum(dist, EPS_DISTANCE), -np.inf)
        if self._last_reached is not None:
            score = np.where(obs.item_ids == self._last_reached, -np.inf, score)
        k = int(np.argmax(score))
        if not np.isfinite(score[k]):
            return None
        assert obs.item_ids is not None  # Observation.checked() fills them in
        return int(obs.item_ids[k]), obs.item_positions[k].copy()

    def _target_or_choice(self, obs: Observation, target: Target | None) -> Target | None:
        return target if target is not None else self.choose_target(obs)

    def _arrived(self, obs: Observation, target: Target | None) -> bool:
        return target is not None and float(np.hypot(*(target[1] - obs.pose[:2]))) <= self.config.d_close

    def _remember(self, obs: Observation) -> None:
        self._memory.append((obs.pose.copy(), obs.scan_distances.copy(), obs.scan_angles.copy()))

    def _field_forces(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        values = self._item_values(obs)
        if self.geodesic is None:
            f_items = item_force(obs.pose, obs.item_positions, values, cfg.d_far)
        else:
            f_items = self._geodesic_item_force(obs, values)
        f_obs = obstacle_force(obs.pose[2], obs.scan_distances, obs.scan_angles,
                               cfg.repulsion_gain, cfg.repulsion_range, offset=cfg.robot_radius)
        return f_items, f_obs

    def _geodesic_item_force(self, obs: Observation, values: np.ndarray) -> np.ndarray:
        """Attractive sources (fᵢ < 0) pull |fᵢ|/pathᵢ along their first path step (only the
        strongest of them with ``field_attraction = "strongest"``); repulsive
        ones push along the straight line as in the paper (away from the item: backwards along
        a path would push into the walls behind the robot). Sources beyond d_far (straight
        line: the observation radius) or unreachable add nothing.

        Following only the strongest source changes the pull's direction, not the balance of
        the table: the repulsion is weighed against the summed attraction Σ|fᵢ|/pathᵢ (scaled by
        the pull's magnitude over that sum), as in the paper's summed field. Otherwise a few
        repelling containers near a doorway outweigh the one followed source and hold the robot
        in front of a building full of wanted ones (``mod1`` in the store)."""
        assert self.geodesic is not None
        cfg = self.config
        pull = values < 0.0
        force = item_force(obs.pose, obs.item_positions[~pull], values[~pull], cfg.d_far)
        euclid = np.hypot(*(obs.item_positions - obs.pose[:2]).T) if len(values) else np.zeros(0)
        use = np.flatnonzero(pull & (euclid <= cfg.d_far))
        if use.size == 0:
            return force
        assert self.geodesic is not None and obs.item_ids is not None
        unit, dist = self.geodesic.directions(obs.pose[:2], obs.item_ids[use], obs.item_positions[use])
        ok = np.isfinite(dist)
        strength = -values[use][ok] / np.maximum(dist[ok], EPS_DISTANCE)
        if strength.size and cfg.field_attraction == "strongest":
            k = int(np.argmax(strength))
            pull = strength[k] * unit[ok][k]
        else:
            pull = strength @ unit[ok]
        # the path direction is known to be free: a weak (far) pull still drives at full
        # speed, so the scan's repulsion near a corner cannot balance it into a standstill
        norm = float(np.hypot(*pull))
        if 1e-9 < norm < FIELD_SATURATION:
            pull *= FIELD_SATURATION / norm
        if cfg.field_attraction == "strongest" and strength.size and np.any(force):
            force = force * (max(norm, FIELD_SATURATION) / float(strength.sum()))
        return force + pull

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

    def plan_on_map(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """A* path for an escape or exploration leg on the prior map's grid (or the recent
        scans' grid) plus the recent scans, at ≥ 0.1 m cells; the goal snaps to the nearest
        free cell."""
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
        # nearest_free_cell searches a window around the target and answers only within
        # ``reach``, where the window holds every closer cell: growing the reach until it
        # answers gives the nearest free cell of the whole grid (first in cell order on ties)
        xmin, ymin, xmax, ymax = grid.extent
        tx, ty = float(target[0]), float(target[1])
        whole = math.hypot(max(abs(tx - xmin), abs(tx - xmax)), max(abs(ty - ymin), abs(ty - ymax))) + grid.cell_size
        reach = 1.0
        while True:
            cell = grid.nearest_free_cell(target, min(reach, whole))
            if cell is not None or reach >= whole:
                break
            reach *= 2.0
        if cell is None:
            return None
        goal = grid.cell_to_world(cell)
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

    def _follow(self, obs: Observation, state: CommandState) -> tuple[NavCommand, bool]:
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

    def _explore_goal(self, position: np.ndarray) -> tuple[None, np.ndarray] | None:
        """An exploration goal from the visit map as a (no item, position) target, or None."""
        assert self.explorer is not None
        goal = self.explorer.choose_goal(position)
        if goal is None:
            return None
        self.counters["explore_goals"] += 1
        return None, goal

    # ----------------------------------------------------------------- step
    def step(self, obs: Observation, target: tuple[int | None, Vector] | None = None) -> NavCommand:
        """One control step. ``target`` = (item id, position) overrides the navigator's choice."""
        obs = obs.checked()
        if self.prior_map is not None and len(self.prior_map):
            virtual = self.prior_map.virtual_scan(obs.pose, obs.scan_angles, self.config.scan_max_range)
            obs.scan_distances = merge_scans(obs.scan_distances, virtual)
        if not self._started:
            self.reset(obs.pose, obs.time)
        if target is not None:
            target = (None if target[0] is None else int(target[0]), np.asarray(target[1], dtype=np.float64)[:2])
        if self._last_step is not None:
            # the previous command ran from its step until now
            dt = obs.time - self._last_step[0]
            if dt > 0:
                state = self._last_step[1]
                self.time_in_state[state] = self.time_in_state.get(state, 0.0) + dt
                assert self.explorer is not None
                self.explorer.record(obs.pose[:2], dt)
        cmd = self._step(obs, target)
        self._last_step = (obs.time, cmd.state)
        return cmd

    def _step(self, obs: Observation, target: tuple[int | None, np.ndarray] | None) -> NavCommand:
        raise NotImplementedError
