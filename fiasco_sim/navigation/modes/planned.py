"""``astar`` / ``ompl``: scan once in place, plan to the chosen item (or explore), follow."""

from __future__ import annotations

from fiasco_sim.navigation.command import CommandState, NavCommand, Observation, Target
from fiasco_sim.navigation.context import NavigationMode
from fiasco_sim.navigation.path_following import ScanTurn
from fiasco_sim.navigation.registry import register_mode


@register_mode("astar", "ompl")
class PlannedMode(NavigationMode):
    """Deliberative navigation like the real-robot run (DESIGN.md §3.5).

    A leg: turn once in place recording scans (``scan``), build the occupancy grid, plan to a
    free point within reach of the chosen item — or, with nothing attractive in view, to the
    explorer's least-visited place — and follow the path (``follow`` / ``explore``) without
    looking at new observations until it ends (arrival, stuck, timeout or safety stop).
    """

    @property
    def uses_ompl(self) -> bool:
        return self.config.mode == "ompl"

    def reset(self) -> None:
        self._turn = ScanTurn(self.config.scan_turn_speed)

    def step(self, obs: Observation, target: Target | None) -> NavCommand:
        ctx, cfg = self.ctx, self.config
        if ctx.leg is not None:
            state = CommandState.FOLLOW if ctx.leg.target[0] is not None else CommandState.EXPLORE
            cmd, ended = ctx.follow_leg(obs, state)
            if ended:
                self.reset()  # the next leg starts with a new scan
                if cmd.arrived:
                    cmd.stop()
            return cmd
        if not self._turn.scans:
            # a new leg: already there?
            here = ctx.target_or_choice(obs, target)
            if here is not None and ctx.arrived(obs, here):
                ctx.reached(here[0])
                return NavCommand(0.0, 0.0, 0.0, CommandState.ARRIVED, here[0], here[1], True)
        # scanning: turn once in place, recording every scan with its odometry pose
        self._turn.add(obs.pose, obs.scan_distances, obs.scan_angles)
        if not self._turn.done:
            return NavCommand(0.0, 0.0, self._turn.speed, CommandState.SCAN)
        grid = ctx.grid_from(self._turn.scans, obs.pose[:2])
        self.reset()
        chosen = ctx.target_or_choice(obs, target)
        path = None
        if chosen is not None:
            goal = ctx.goal_near(grid, chosen[1], obs.pose[:2])
            if goal is not None:
                path = ctx.plan(grid, obs.pose[:2], goal, cfg.mode)
        if path is None and cfg.explore:
            chosen = ctx.explore_goal(obs.pose[:2])
            if chosen is not None:
                path = ctx.plan(grid, obs.pose[:2], chosen[1], cfg.mode)
        if path is None:
            return NavCommand(0.0, 0.0, cfg.scan_turn_speed, CommandState.NO_PATH)
        assert chosen is not None  # a path is planned only to a target or an exploration goal
        ctx.start_leg(path, chosen, obs.time)
        return self.step(obs, target)
