"""``potential_field``: the reactive ACS field, exploring when nothing attracts the robot."""

from __future__ import annotations

from fiasco_sim.navigation.command import CommandState, NavCommand, Observation, Target
from fiasco_sim.navigation.context import FIELD_SATURATION, NavigationMode
from fiasco_sim.navigation.registry import register_mode


@register_mode("potential_field")
class FieldMode(NavigationMode):
    """Item forces + obstacle repulsion every step (DESIGN.md §3.5).

    Each step, in order of precedence: a running local-minimum escape drives its leg
    (``escape``); an attracting item in view drives the field (``field``); otherwise, with
    ``navigation.explore``, the explorer drives towards the least-visited reachable place
    (``explore``) — the robot never idles waiting for the escape timer.
    """

    def step(self, obs: Observation, target: Target | None) -> NavCommand:
        ctx = self.ctx
        ctx.memory.remember(obs)
        f_items, f_obs = ctx.field_forces(obs)
        chosen = ctx.target_or_choice(obs, target)
        direction = ctx.escape_direction(obs)
        path = None
        if direction is not None:
            state, force = CommandState.ESCAPE, FIELD_SATURATION * direction + f_obs
            path = ctx.escape.path
            ctx.exploring.stop()
        elif chosen is not None or not self.config.explore:
            state, force = CommandState.FIELD, f_items + f_obs
            ctx.exploring.stop()
        else:
            heading = ctx.explore_direction(obs)
            if heading is None:
                state, force = CommandState.FIELD, f_items + f_obs
            else:
                state, force = CommandState.EXPLORE, FIELD_SATURATION * heading + f_obs
                path = ctx.exploring.path
        vx, vy, wz = ctx.drive(force, obs.pose[2])
        return NavCommand(
            vx,
            vy,
            wz,
            state,
            None if chosen is None else chosen[0],
            None if chosen is None else chosen[1],
            ctx.arrived(obs, chosen),
            f_items,
            f_obs,
            path,
            ctx.escape.phase,
        )
