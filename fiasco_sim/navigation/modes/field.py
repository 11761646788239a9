"""``potential_field``: the reactive ACS field, exploring when nothing attracts the robot."""

from __future__ import annotations

from fiasco_sim.navigation.navigator import (
    FIELD_SATURATION,
    CommandState,
    NavCommand,
    Navigator,
    Observation,
    Target,
)
from fiasco_sim.navigation.registry import register_mode


@register_mode("potential_field")
class FieldNavigator(Navigator):
    """Item forces + obstacle repulsion every step (DESIGN.md §3.5).

    Each step, in order of precedence: a running local-minimum escape drives its leg
    (``escape``); an attracting item in view drives the field (``field``); otherwise, with
    ``navigation.explore``, the explorer drives towards the least-visited reachable place
    (``explore``) — the robot never idles waiting for the escape timer.
    """

    def _field_command(self, obs: Observation, target: Target | None) -> NavCommand:
        cfg = self.config
        self._remember(obs)
        f_items, f_obs = self._field_forces(obs)
        chosen = self._target_or_choice(obs, target)
        direction = self.escape.update(obs.pose[:2], obs.time)
        self.counters["escapes"] = max(self.counters["escapes"], self.escape.state.count)
        path = None
        assert self.explorer is not None
        if direction is not None:
            state, force, path = CommandState.ESCAPE, FIELD_SATURATION * direction + f_obs, self.escape.path
            self.explorer.stop()
        elif chosen is not None or not cfg.explore:
            state, force = CommandState.FIELD, f_items + f_obs
            self.explorer.stop()
        else:
            had_goal = self.explorer.goal is not None
            heading = self.explorer.direction(obs.pose[:2], obs.time)
            if self.explorer.goal is not None and not had_goal:
                self.counters["explore_goals"] += 1
            if heading is None:
                state, force = CommandState.FIELD, f_items + f_obs
            else:
                state, force, path = CommandState.EXPLORE, FIELD_SATURATION * heading + f_obs, self.explorer.path
        vx, vy, wz = self._drive(force, obs.pose[2])
        return NavCommand(vx, vy, wz, state, None if chosen is None else chosen[0],
                          None if chosen is None else chosen[1], self._arrived(obs, chosen), f_items, f_obs,
                          path, self.escape.state.phase)

    def _step(self, obs: Observation, target: Target | None) -> NavCommand:
        return self._field_command(obs, target)

