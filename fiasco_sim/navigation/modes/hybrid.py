"""``hybrid``: the field, switching to a planned path when stuck or when the target is hidden."""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.navigation.command import CommandState, NavCommand, Observation, Target
from fiasco_sim.navigation.context import ModeContext, NavigationMode
from fiasco_sim.navigation.modes.field import FieldMode
from fiasco_sim.navigation.registry import register_mode


@register_mode("hybrid")
class HybridMode(NavigationMode):
    """Reactive like :class:`FieldMode` (which it drives with), but when the chosen target stays
    out of reach — the robot sits in a local minimum, or the range beam towards the target hits
    something well short of it — it plans (``hybrid_planner``) on a grid of its recent scans
    (and the prior map) and follows that path (``hybrid_follow``), then returns to the field."""

    def __init__(self, ctx: ModeContext) -> None:
        super().__init__(ctx)
        self.field = FieldMode(ctx)
        self._cooldown_until = -math.inf

    @property
    def uses_ompl(self) -> bool:
        return self.config.hybrid_planner == "ompl"

    def reset(self) -> None:
        self.field.reset()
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

    def _follow(self, obs: Observation) -> NavCommand:
        """Follow the planned path; back to the field (after a cool-down, the escape's minimum
        timer restarted where the path ended) once it ends."""
        cmd, ended = self.ctx.follow_leg(obs, CommandState.HYBRID_FOLLOW)
        if ended:
            self._cooldown_until = obs.time + self.config.stuck_window
            self.ctx.escape.restart(obs.pose[:2], obs.time)
        return cmd

    def step(self, obs: Observation, target: Target | None) -> NavCommand:
        ctx, cfg = self.ctx, self.config
        if ctx.leg is not None:
            ctx.memory.remember(obs)
            return self._follow(obs)
        chosen = ctx.target_or_choice(obs, target)
        trigger = (
            chosen is not None
            and not ctx.arrived(obs, chosen)
            and obs.time >= self._cooldown_until
            and (ctx.escape.in_minimum(obs.pose[:2], obs.time) or self._target_blocked(obs, chosen))
        )
        if trigger and chosen is not None:  # (a trigger needs a chosen target)
            grid = ctx.grid_from(ctx.memory.scans_with(obs), obs.pose[:2])
            goal = ctx.goal_near(grid, chosen[1], obs.pose[:2])
            path = None if goal is None else ctx.plan(grid, obs.pose[:2], goal, cfg.hybrid_planner)
            if path is not None:
                ctx.memory.remember(obs)
                ctx.start_leg(path, chosen, obs.time)
                cmd, _ = ctx.follow_leg(obs, CommandState.HYBRID_FOLLOW)
                return cmd
            self._cooldown_until = obs.time + cfg.stuck_window
        return self.field.step(obs, target)
