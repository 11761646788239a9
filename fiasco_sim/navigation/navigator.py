"""The navigator: observations in, a base velocity command (robot frame) out, every step.

One :class:`Navigator` class; what differs between modes is its strategy, a
:class:`~fiasco_sim.navigation.context.NavigationMode` registered by name in
:data:`fiasco_sim.navigation.registry.MODES` (``NavigationConfig.mode``; nothing else changes
between modes, so they can be ablated); :func:`~fiasco_sim.navigation.registry.make_navigator`
builds the navigator with the configured one:

- ``potential_field`` (:class:`~fiasco_sim.navigation.modes.field.FieldMode`) —
  reactive: item forces (ACS quartile table) + obstacle repulsion, recomputed every control
  step from the newest observation; exploration when nothing attracts; local-minimum escape.
- ``astar`` / ``ompl`` (:class:`~fiasco_sim.navigation.modes.planned.PlannedMode`) —
  deliberative: turn once in place to scan, build the inflated occupancy grid, choose a
  target (or an exploration goal), plan to a free point within reach of it and follow the
  path; new observations are ignored until arrival (a stuck detector forces a re-scan).
- ``hybrid`` (:class:`~fiasco_sim.navigation.modes.hybrid.HybridMode`) — the field (a
  ``FieldMode`` it holds), but when the robot is stuck in a local minimum or the chosen target
  is behind an obstacle it plans (``hybrid_planner``) on a grid from its recent scans and
  follows that path.

The mode is handed a :class:`~fiasco_sim.navigation.context.ModeContext`, the parts every
mode shares (forces and target choice, the planners and map, the path follower, the
local-minimum escape, the :class:`~fiasco_sim.navigation.exploration.Explorer`, the
counters), and uses them through its methods. The navigator itself only checks the
observation, merges the prior map's virtual scan, starts legs and accounts the time per
command state (``time_in_state``: simulated seconds in each :class:`CommandState`, e.g.
``escape`` and ``explore``).

Only odometry reaches the navigator: the pose, and item positions expressed in the odometry
frame (see :func:`items_in_odometry_frame`). The true pose only scores it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.navigation.command import (
    CommandState,
    NavCommand,
    Observation,
    Target,
    items_in_odometry_frame,
)
from fiasco_sim.navigation.config import NavigationConfig
from fiasco_sim.navigation.context import FIELD_SATURATION, ModeContext, NavigationMode
from fiasco_sim.navigation.exploration import Explorer
from fiasco_sim.navigation.occupancy import OccupancyGrid
from fiasco_sim.navigation.potential_field import LocalMinimumEscape, quartile_forces
from fiasco_sim.navigation.prior_map import PriorMap, merge_scans

__all__ = [
    "FIELD_SATURATION",
    "CommandState",
    "NavCommand",
    "Navigator",
    "Observation",
    "Target",
    "items_in_odometry_frame",
]


class Navigator:
    """A navigation mode (``mode``, a :class:`NavigationMode` class) with its context; what
    every mode shares (module docstring). Build it with
    :func:`~fiasco_sim.navigation.registry.make_navigator`."""

    def __init__(
        self,
        config: NavigationConfig,
        rng: np.random.Generator,
        mode: type[NavigationMode],
        forces: Mapping[int, float] | None = None,
        prior_map: PriorMap | None = None,
    ) -> None:
        if not isinstance(config, NavigationConfig):
            raise FiascoError(f"Navigator needs a NavigationConfig, got {type(config).__name__}")
        config.validate("navigation")
        self.config = config
        self.context = ModeContext(config, rng, forces, prior_map)
        self.mode = mode(self.context)
        #: simulated seconds spent in each command state (``field``, ``explore``, ``escape``, ...)
        self.time_in_state: dict[str, float] = {}
        self._started = False
        self._last_step: tuple[float, CommandState] | None = None
        if self.mode.uses_ompl:
            from fiasco_sim.navigation.ompl_planner import seed_ompl

            # effective only if OMPL has not drawn a random number yet in this process
            seed_ompl(int(rng.integers(2**31 - 1)))

    # ----------------------------------------------------------------- what the records read
    @property
    def counters(self) -> dict[str, int]:
        """Counts the records report (``escapes``, ``plans``, ``arrivals``, ...)."""
        return self.context.counters

    @property
    def prior_map(self) -> PriorMap | None:
        """The known furniture (None without one, or with ``use_prior_map = false``)."""
        return self.context.prior_map

    @property
    def escape(self) -> LocalMinimumEscape:
        """The local-minimum escape (read its ``state`` for diagnostics)."""
        return self.context.escape

    @property
    def explorer(self) -> Explorer | None:
        """The exploration visit map and goal (built at the first :meth:`reset`)."""
        return self.context.explorer

    @property
    def grid(self) -> OccupancyGrid | None:
        """The last planning grid (diagnostics), None since the last :meth:`reset`."""
        return self.context.grid

    # ----------------------------------------------------------------- setup
    @property
    def forces(self) -> Mapping[int, float]:
        """Force value per class id (read-only view; assign a new mapping to change it)."""
        return self.context.forces

    @forces.setter
    def forces(self, forces: Mapping[int, float]) -> None:
        self.context.forces = forces

    def set_ordering(
        self, ordering: Sequence[int] | np.ndarray, table: str | None = None
    ) -> dict[int, float]:
        """Set the class forces from an ACS ordering (most wanted first) and a named table."""
        self.forces = quartile_forces(ordering, table or self.config.force_table)
        return dict(self.forces)

    def reset(self, pose: Vector, time: float = 0.0) -> None:
        """Start a leg or an episode at ``pose`` (odometry): the escape's start point, no plan.

        What the robot has learnt of the world stays: the exploration visit map (built at the
        first reset), the counters and the time per state."""
        xy = np.asarray(pose, dtype=np.float64)[:2]
        self.context.begin(xy, time)
        self._last_step = None
        self.mode.reset()
        self._started = True

    # ----------------------------------------------------------------- step
    def step(self, obs: Observation, target: tuple[int | None, Vector] | None = None) -> NavCommand:
        """One control step. ``target`` = (item id, position) overrides the navigator's choice."""
        obs = obs.checked()
        prior = self.context.prior_map
        if prior is not None and len(prior):
            virtual = prior.virtual_scan(obs.pose, obs.scan_angles, self.config.scan_max_range)
            obs.scan_distances = merge_scans(obs.scan_distances, virtual)
        if not self._started:
            self.reset(obs.pose, obs.time)
        chosen: Target | None = None
        if target is not None:
            chosen = (
                None if target[0] is None else int(target[0]),
                np.asarray(target[1], dtype=np.float64)[:2],
            )
        if self._last_step is not None:
            # the previous command ran from its step until now
            dt = obs.time - self._last_step[0]
            if dt > 0:
                state = self._last_step[1]
                self.time_in_state[state] = self.time_in_state.get(state, 0.0) + dt
                self.context.exploring.record(obs.pose[:2], dt)
        cmd = self.mode.step(obs, chosen)
        self._last_step = (obs.time, cmd.state)
        return cmd
