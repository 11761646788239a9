"""``astar`` / ``ompl``: scan once in place, plan to the chosen item (or explore), follow."""

from __future__ import annotations

from fiasco_sim.navigation.navigator import CommandState, NavCommand, Navigator, Observation, Target
from fiasco_sim.navigation.path_following import ScanTurn
from fiasco_sim.navigation.registry import register_mode


@register_mode("astar", "ompl")
class PlannedNavigator(Navigator):
    """Deliberative navigation like the real-robot run (DESIGN.md §3.5).

    A leg: turn once in place recording scans (``scan``), build the occupancy grid, plan to a
    free point within reach of the chosen item — or, with nothing attractive in view, to the
    explorer's least-visited place — and follow the path (``follow`` / ``explore``) without
    looking at new observations until it ends (arrival, stuck, timeout or safety stop).
    """

    @property
    def uses_ompl(self) -> bool:
        return self.config.mode == "ompl"

    def _reset_mode(self) -> None:
        self._following = False
        self._turn = ScanTurn(self.config.scan_turn_speed)
        self._follower = None
        self._target = None

    def _step(self, obs: Observation, target: Target | None) -> NavCommand:
        cfg = self.config
        if self._following:
            state = (CommandState.FOLLOW if self._target is not None and self._target[0] is not None
                     else CommandState.EXPLORE)
            cmd, ended = self._follow(obs, state)
            if ended:
                self._reset_mode()
                if cmd.arrived:
                    cmd.vx = cmd.vy = cmd.wz = 0.0
            return cmd
        if not self._turn.scans:
            # a new leg: already there?
            here = self._target_or_choice(obs, target)
            if here is not None and self._arrived(obs, here):
                self._last_reached = here[0]
                return NavCommand(0.0, 0.0, 0.0, CommandState.ARRIVED, here[0], here[1], True)
        # scanning: turn once in place, recording every scan with its odometry pose
        self._turn.add(obs.pose, obs.scan_distances, obs.scan_angles)
        if not self._turn.done:
            return NavCommand(0.0, 0.0, self._turn.speed, CommandState.SCAN)
        grid = self._grid_from(self._turn.scans, obs.pose[:2])
        self._reset_mode()
        self.grid = grid
        chosen = self._target_or_choice(obs, target)
        path = None
        if chosen is not None:
            goal = self._goal_near(grid, chosen[1], obs.pose[:2])
            if goal is not None:
                path = self._plan(grid, obs.pose[:2], goal, cfg.mode)
        if path is None and cfg.explore:
            chosen = self._explore_goal(obs.pose[:2])
            if chosen is not None:
                path = self._plan(grid, obs.pose[:2], chosen[1], cfg.mode)
        if path is None:
            return NavCommand(0.0, 0.0, cfg.scan_turn_speed, CommandState.NO_PATH)
        assert chosen is not None  # a path is planned only to a target or an exploration goal
        self._start_following(path, chosen, obs.time)
        self._following = True
        return self._step(obs, target)
