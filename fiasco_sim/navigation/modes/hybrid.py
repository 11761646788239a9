"""``hybrid``: the field, switching to a planned path when stuck or when the target is hidden."""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.navigation.modes.field import FieldNavigator
from fiasco_sim.navigation.navigator import CommandState, NavCommand, Observation, Target
from fiasco_sim.navigation.potential_field import EscapePhase
from fiasco_sim.navigation.registry import register_mode


@register_mode("hybrid")
class HybridNavigator(FieldNavigator):
    """Reactive like :class:`FieldNavigator`, but when the chosen target stays out of reach —
    the robot sits in a local minimum, or the range beam towards the target hits something
    well short of it — it plans (``hybrid_planner``) on a grid of its recent scans (and the
    prior map) and follows that path (``hybrid_follow``), then returns to the field."""

    @property
    def uses_ompl(self) -> bool:
        return self.config.hybrid_planner == "ompl"

    def _reset_mode(self) -> None:
        self._following = False
        self._follower = None
        self._target = None
        self._cooldown_until = -math.inf

    def _target_blocked(self, obs: Observation, target: Target | None) -> bool:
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

    def _end_following(self, obs: Observation) -> None:
        self._following = False
        self._cooldown_until = obs.time + self.config.stuck_window
        self.escape.reset(self.escape.start, obs.time)
        self.escape.state.anchor = obs.pose[:2].copy()

    def _step(self, obs: Observation, target: Target | None) -> NavCommand:
        cfg = self.config
        if self._following:
            self._remember(obs)
            cmd, ended = self._follow(obs, CommandState.HYBRID_FOLLOW)
            if ended:
                self._end_following(obs)
            return cmd
        chosen = self._target_or_choice(obs, target)
        st = self.escape.state
        in_minimum = st.phase == EscapePhase.IDLE and st.anchor is not None and \
            float(np.hypot(*(obs.pose[:2] - st.anchor))) <= cfg.escape_radius and \
            obs.time - st.anchor_time >= cfg.escape_time
        trigger = chosen is not None and not self._arrived(obs, chosen) and obs.time >= self._cooldown_until and (
            in_minimum or self._target_blocked(obs, chosen))
        if trigger and chosen is not None:  # (a trigger needs a chosen target)
            self._remember(obs)
            grid = self._grid_from(list(self._memory), obs.pose[:2])
            self.grid = grid
            goal = self._goal_near(grid, chosen[1], obs.pose[:2])
            path = None if goal is None else self._plan(grid, obs.pose[:2], goal, cfg.hybrid_planner)
            if path is not None:
                self._start_following(path, chosen, obs.time)
                self._following = True
                cmd, ended = self._follow(obs, CommandState.HYBRID_FOLLOW)
                if ended:
                    self._following = False
                return cmd
            self._cooldown_until = obs.time + cfg.stuck_window
            self._memory.pop()  # the field step below remembers this observation itself
        return self._field_command(obs, target)
