"""What the navigation modes share, handed to each mode as one :class:`ModeContext`, and the
:class:`NavigationMode` strategy every mode implements.

A mode (``navigation/modes/``) decides, each control step, what drives the robot; the
context holds the parts that decide nothing on their own and that the modes use only through
methods: the ACS field (:meth:`ModeContext.field_forces`, :meth:`~ModeContext.choose_target`,
:meth:`~ModeContext.drive`), the map (:meth:`~ModeContext.grid_from`, :meth:`~ModeContext.plan`,
:meth:`~ModeContext.plan_on_map`, :meth:`~ModeContext.goal_near`), the recent scans
(:class:`ScanMemory`), the path being followed (:meth:`~ModeContext.start_leg`,
:meth:`~ModeContext.follow_leg`; one :class:`PathLeg`), the local-minimum escape
(:class:`~fiasco_sim.navigation.potential_field.LocalMinimumEscape`), the
:class:`~fiasco_sim.navigation.exploration.Explorer` and the counters the records report.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from fiasco_sim.navigation.astar import plan_astar
from fiasco_sim.navigation.command import CommandState, NavCommand, Observation, Target
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.exploration import Explorer
from fiasco_sim.navigation.geodesic import GeodesicField
from fiasco_sim.navigation.kernels import (
    best_target_kernel,
    geodesic_pull_kernel,
    split_sources_kernel,
)
from fiasco_sim.navigation.occupancy import OccupancyGrid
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
)
from fiasco_sim.navigation.prior_map import PriorMap

#: Force magnitude (|fᵢ|/dᵢ units) at which the field command reaches full speed.
FIELD_SATURATION = 1.0

#: One recorded scan: (odometry pose, distances, angles).
Scan = tuple[np.ndarray, np.ndarray, np.ndarray]


class ScanMemory:
    """The last ``size`` scans with their odometry poses (the hybrid mode's planning grid and
    the escape's and explorer's map plans use them)."""

    def __init__(self, size: int = 40) -> None:
        self._scans: deque[Scan] = deque(maxlen=size)

    def remember(self, obs: Observation) -> None:
        """Keep a copy of this observation's scan."""
        self._scans.append((obs.pose.copy(), obs.scan_distances.copy(), obs.scan_angles.copy()))

    def scans(self) -> list[Scan]:
        """The remembered scans, oldest first."""
        return list(self._scans)

    def scans_with(self, obs: Observation) -> list[Scan]:
        """The scans as they would be after :meth:`remember` of ``obs``, without remembering it."""
        scans = self.scans() + [(obs.pose, obs.scan_distances, obs.scan_angles)]
        size = self._scans.maxlen
        return scans if size is None else scans[-size:]

    def clear(self) -> None:
        self._scans.clear()


@dataclass
class PathLeg:
    """A planned path being followed to a target, with its follower and deadline."""

    follower: PathFollower
    target: Target
    deadline: float


class ModeContext:
    """The navigator's shared parts (module docstring); one per navigator, handed to its mode.

    ``counters`` are the records' counts (``escapes``, ``plans``, ...); ``grid`` is the last
    planning grid (diagnostics); ``leg`` the path being followed, or None.
    """

    def __init__(
        self,
        config: NavigationConfig,
        rng: np.random.Generator,
        forces: Mapping[int, float] | None = None,
        prior_map: PriorMap | None = None,
    ) -> None:
        self.config = config
        self.rng = rng
        self.forces = forces or {}
        self.prior_map = prior_map if config.use_prior_map else None
        self.escape = LocalMinimumEscape(
            config.escape_radius,
            config.escape_time,
            config.escape_out_time,
            math.radians(config.escape_exclusion_deg),
            rng,
            planner=self.plan_on_map if config.escape_planned else None,
            out_distance=config.escape_out_distance
            or (config.d_far if config.escape_retreat == 0 else config.explore_radius),
            speed=config.max_linear_speed,
            lookahead=config.lookahead,
            retreat=config.escape_retreat,
        )
        self.stuck = StuckDetector(config.stuck_window, config.stuck_distance)
        self.counters = {
            "escapes": 0,
            "escape_plans": 0,
            "escape_plan_failures": 0,
            "plans": 0,
            "plan_failures": 0,
            "replans_stuck": 0,
            "safety_stops": 0,
            "arrivals": 0,
            "explore_goals": 0,
        }
        self.explorer: Explorer | None = None
        self.geodesic: GeodesicField | None = None
        self.memory = ScanMemory(40)
        self.grid: OccupancyGrid | None = None
        self.leg: PathLeg | None = None
        self._last_reached: int | None = None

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

    def begin(self, xy: np.ndarray, time: float) -> None:
        """A new leg or episode at ``xy``: the escape's start point, no plan, no path, no
        remembered scans. The visit map (built at the first call), the counters stay."""
        self.escape.reset(xy, time)
        self.stuck.reset()
        self.memory.clear()
        self._last_reached = None
        self.grid = None
        self.leg = None
        if self.explorer is None:
            self.explorer = self._make_explorer(xy)
            self.geodesic = self._make_geodesic()
        self.explorer.stop()

    def _make_explorer(self, start: np.ndarray) -> Explorer:
        """The explorer over the prior map's area (goals by path distance on its free space), or
        without a map over a square around the start, driving straight."""
        cfg = self.config
        if self.prior_map is not None and self.prior_map.bounds is not None:
            fine = self.prior_map.grid(
                max(cfg.cell_size, 0.1), cfg.robot_radius + cfg.planning_margin
            )
            return Explorer.over_area(
                fine.is_free_world,
                fine.extent,
                cfg.explore_cell,
                cfg.explore_radius,
                self.rng,
                cfg.explore_distance_cost,
                planner=self.plan_on_map,
                speed=cfg.max_linear_speed,
                lookahead=cfg.lookahead,
                arrival=cfg.d_close,
            )
        half = 2.0 * cfg.d_far
        bounds = (start[0] - half, start[1] - half, start[0] + half, start[1] + half)
        return Explorer.over_area(
            lambda p: np.ones(len(p), dtype=bool),
            bounds,
            cfg.explore_cell,
            cfg.explore_radius,
            self.rng,
            cfg.explore_distance_cost,
            speed=cfg.max_linear_speed,
            lookahead=cfg.lookahead,
            arrival=cfg.d_close,
        )

    def _make_geodesic(self) -> GeodesicField | None:
        """Path distances for the field's sources (``field_distance = "geodesic"`` and a prior
        map with bounds), else None (straight-line field)."""
        cfg = self.config
        if (
            cfg.field_distance != "geodesic"
            or self.prior_map is None
            or self.prior_map.bounds is None
        ):
            return None
        fine = self.prior_map.grid(max(cfg.cell_size, 0.1), cfg.robot_radius + cfg.planning_margin)
        return GeodesicField.over_area(fine.is_free_world, fine.extent, cfg.field_cell, cfg.d_close)

    @property
    def exploring(self) -> Explorer:
        """The explorer (built by :meth:`begin`, which the navigator calls before any step)."""
        assert self.explorer is not None, "the context is used before begin()"
        return self.explorer

    # ----------------------------------------------------------------- the field
    def _item_values(self, obs: Observation) -> np.ndarray:
        """Force value of each observed item (looked up once per observation)."""
        if self._values_of is not obs:
            self._values_of, self._values = obs, self._force_values(obs.item_classes)
        return self._values

    def choose_target(self, obs: Observation) -> tuple[int, np.ndarray] | None:
        """The observed item that pulls hardest (largest −fᵢ/dᵢ with fᵢ < 0, within d_far),
        never the item just reached."""
        if obs.item_positions.shape[0] == 0:
            return None
        values = self._item_values(obs)
        assert obs.item_ids is not None  # Observation.checked() fills them in
        skip = self._last_reached
        k = best_target_kernel(
            float(obs.pose[0]),
            float(obs.pose[1]),
            np.ascontiguousarray(obs.item_positions, dtype=np.float64),
            np.ascontiguousarray(values, dtype=np.float64),
            np.ascontiguousarray(obs.item_ids, dtype=np.int64),
            float(self.config.d_far),
            EPS_DISTANCE,
            0 if skip is None else int(skip),
            skip is not None,
        )
        if k < 0:
            return None
        return int(obs.item_ids[k]), obs.item_positions[k].copy()

    def target_or_choice(self, obs: Observation, target: Target | None) -> Target | None:
        """The explicit target if one is given, else :meth:`choose_target`."""
        return target if target is not None else self.choose_target(obs)

    def arrived(self, obs: Observation, target: Target | None) -> bool:
        """True if the robot is within d_close of ``target``."""
        return (
            target is not None
            and float(np.hypot(*(target[1] - obs.pose[:2]))) <= self.config.d_close
        )

    def reached(self, item: int | None) -> None:
        """The robot is at ``item``: :meth:`choose_target` skips it until the next leg."""
        self._last_reached = item

    def field_forces(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """The items' force and the obstacles' repulsion (world frame) at this observation."""
        cfg = self.config
        values = self._item_values(obs)
        if self.geodesic is None:
            f_items = item_force(obs.pose, obs.item_positions, values, cfg.d_far)
        else:
            f_items = self._geodesic_item_force(obs, values)
        f_obs = obstacle_force(
            obs.pose[2],
            obs.scan_distances,
            obs.scan_angles,
            cfg.repulsion_gain,
            cfg.repulsion_range,
            offset=cfg.robot_radius,
        )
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
        assert self.geodesic is not None and obs.item_ids is not None
        cfg = self.config
        px, py = float(obs.pose[0]), float(obs.pose[1])
        positions = np.ascontiguousarray(obs.item_positions, dtype=np.float64)
        values = np.ascontiguousarray(values, dtype=np.float64)
        # the repelling sources' straight-line force; the attracting ones within d_far
        force, use = split_sources_kernel(px, py, positions, values, float(cfg.d_far), EPS_DISTANCE)
        if use.size == 0:
            return force
        unit, dist = self.geodesic.directions(obs.pose[:2], obs.item_ids[use], positions[use])
        # the path direction is known to be free: a weak (far) pull still drives at full
        # speed, so the scan's repulsion near a corner cannot balance it into a standstill
        return geodesic_pull_kernel(
            force,
            values[use],
            unit,
            dist,
            cfg.field_attraction == "strongest",
            FIELD_SATURATION,
            EPS_DISTANCE,
        )

    def drive(self, force_world: np.ndarray, yaw: float) -> tuple[float, float, float]:
        """The robot-frame velocity for a world-frame force (full speed at FIELD_SATURATION)."""
        cfg = self.config
        norm = float(np.hypot(*force_world))
        if norm < 1e-9:
            return 0.0, 0.0, 0.0
        v = force_world * (cfg.max_linear_speed / max(norm, FIELD_SATURATION))
        vx, vy = world_to_robot(v, yaw)
        wz = (
            heading_rate(math.atan2(v[1], v[0]), yaw, cfg.max_angular_speed) if norm > 0.05 else 0.0
        )
        return vx, vy, wz

    # ----------------------------------------------------------------- escape and exploration
    def escape_direction(self, obs: Observation) -> np.ndarray | None:
        """Advance the local-minimum escape; its unit direction while it drives, else None."""
        direction = self.escape.update(obs.pose[:2], obs.time)
        self.counters["escapes"] = max(self.counters["escapes"], self.escape.count)
        return direction

    def explore_direction(self, obs: Observation) -> np.ndarray | None:
        """The explorer's unit direction towards its goal (choosing one, counted, when it has
        none), or None if no place is worth exploring."""
        explorer = self.exploring
        had_goal = explorer.goal is not None
        heading = explorer.direction(obs.pose[:2], obs.time)
        if explorer.goal is not None and not had_goal:
            self.counters["explore_goals"] += 1
        return heading

    def explore_goal(self, position: np.ndarray) -> tuple[None, np.ndarray] | None:
        """An exploration goal from the visit map as a (no item, position) target, or None."""
        goal = self.exploring.choose_goal(position)
        if goal is None:
            return None
        self.counters["explore_goals"] += 1
        return None, goal

    # ----------------------------------------------------------------- the map
    def grid_from(self, scans: Sequence[Scan], center: np.ndarray) -> OccupancyGrid:
        """The planning grid: the prior map's area when one with bounds is given (so planners
        may route through mapped but unseen space), else a square around the robot; then the
        scans (placed by odometry) are ray-marked into it. Kept as :attr:`grid`."""
        cfg = self.config
        radius = cfg.robot_radius + cfg.planning_margin
        if self.prior_map is not None and self.prior_map.bounds is not None:
            grid = self.prior_map.grid(cfg.cell_size, radius)
            for pose, d, a in scans:
                grid.integrate_scan(pose, d, a, cfg.scan_max_range)
        else:
            grid = OccupancyGrid.from_scans(
                scans,
                cfg.cell_size,
                radius,
                cfg.scan_max_range,
                center=center,
                half_extent=max(cfg.d_far, cfg.scan_max_range) + 1.0,
                unknown_is_free=cfg.unknown_is_free,
            )
        self.grid = grid
        return grid

    def plan(
        self, grid: OccupancyGrid, start: np.ndarray, goal: np.ndarray, planner: str
    ) -> np.ndarray | None:
        """A path start → goal on ``grid`` with ``planner`` (``astar``, else OMPL), the start
        snapped to a free cell nearby; None (counted) if there is none."""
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
        scans = self.memory.scans()
        if self.prior_map is not None and self.prior_map.bounds is not None:
            grid = self.prior_map.grid(cell, radius)
            for pose, d, a in scans[-10:]:
                grid.integrate_scan(pose, d, a, cfg.scan_max_range)
        elif scans:
            grid = OccupancyGrid.from_scans(
                scans,
                cell,
                radius,
                cfg.scan_max_range,
                center=start,
                half_extent=max(cfg.d_far, cfg.scan_max_range) + 1.0,
                unknown_is_free=cfg.unknown_is_free,
            )
        else:
            return None
        self.counters["escape_plans"] += 1
        xmin, ymin, xmax, ymax = grid.extent
        goal = np.clip(
            np.asarray(goal, dtype=np.float64)[:2],
            [xmin + cell, ymin + cell],
            [xmax - cell, ymax - cell],
        )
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

    def goal_near(
        self, grid: OccupancyGrid, target: np.ndarray, robot: np.ndarray
    ) -> np.ndarray | None:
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
        whole = (
            math.hypot(max(abs(tx - xmin), abs(tx - xmax)), max(abs(ty - ymin), abs(ty - ymax)))
            + grid.cell_size
        )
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

    # ----------------------------------------------------------------- following a path
    def start_leg(self, path: np.ndarray, target: Target, now: float) -> None:
        """Follow ``path`` to ``target`` from now on (a deadline from its length; the stuck
        detector restarts)."""
        cfg = self.config
        to = target[1] - path[-1]
        heading = math.atan2(to[1], to[0]) if np.hypot(*to) > 1e-6 else None
        follower = PathFollower(
            path,
            cfg.max_linear_speed,
            cfg.max_angular_speed,
            cfg.lookahead,
            cfg.arrival_tolerance,
            final_heading=heading,
        )
        self.leg = PathLeg(
            follower, target, now + 3.0 * follower.length / cfg.max_linear_speed + 10.0
        )
        self.stuck.reset()

    def follow_leg(self, obs: Observation, state: CommandState) -> tuple[NavCommand, bool]:
        """Follow the current leg's path; the command and whether the leg has ended (arrived,
        stuck, past its deadline or stopped for safety: then :attr:`leg` is None)."""
        assert self.leg is not None, "follow_leg without a leg (start_leg first)"
        leg = self.leg
        fc = leg.follower.command(obs.pose)
        stuck = self.stuck.update(obs.time, obs.pose[:2], not fc.arrived)
        tid, tpos = leg.target
        cmd = NavCommand(
            fc.vx,
            fc.vy,
            fc.wz,
            state,
            tid,
            tpos,
            False,
            path=leg.follower.path,
            escape_phase=self.escape.phase,
        )
        ended = True
        if fc.arrived:
            cmd.arrived = tid is not None and self.arrived(obs, leg.target)
            if cmd.arrived:
                self.counters["arrivals"] += 1
                self._last_reached = tid
        elif stuck or obs.time > leg.deadline:
            self.counters["replans_stuck"] += 1
        elif self._blocked_ahead(obs, fc.vx, fc.vy):
            # the plan ran into something the scan did not show: stop and re-plan
            self.counters["safety_stops"] += 1
            cmd.stop()
        else:
            ended = False
        if ended:
            self.leg = None
        return cmd, ended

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


class NavigationMode(ABC):
    """A navigation mode as a strategy: built with the navigator's :class:`ModeContext`, it
    decides each control step what drives the robot, through the context's methods.

    Register an implementation with ``@register_mode("name")``
    (:mod:`fiasco_sim.navigation.registry`).
    """

    def __init__(self, ctx: ModeContext) -> None:
        self.ctx = ctx
        self.config = ctx.config

    @property
    def uses_ompl(self) -> bool:
        """Whether this mode plans with OMPL (so OMPL is seeded from the navigator's stream)."""
        return False

    def reset(self) -> None:  # noqa: B027  (an optional hook: the field keeps no plan state)
        """Forget the mode's own plan state (a new leg; the context has just begun it)."""

    @abstractmethod
    def step(self, obs: Observation, target: Target | None) -> NavCommand:
        """The command for this (checked) observation; ``target`` overrides the choice."""
