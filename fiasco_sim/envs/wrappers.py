"""Wrappers for simple agents: a discrete set of base velocity commands."""

from __future__ import annotations

from typing import SupportsInt

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fiasco_sim.errors import ConfigError

#: The discrete actions, as fractions of the robot's (linear, linear, angular) speed limits.
DISCRETE_ACTIONS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("stop", (0.0, 0.0, 0.0)),
    ("forward", (1.0, 0.0, 0.0)),
    ("backward", (-1.0, 0.0, 0.0)),
    ("left", (0.0, 1.0, 0.0)),
    ("right", (0.0, -1.0, 0.0)),
    ("turn_left", (0.0, 0.0, 1.0)),
    ("turn_right", (0.0, 0.0, -1.0)),
)


class DiscreteActions(gym.ActionWrapper):
    """``Discrete(7)``: stop, forward, backward, strafe left, strafe right, turn left, turn right,
    each at ``speed`` (a fraction of the action space's limits, default 0.5)."""

    def __init__(self, env: gym.Env, speed: float = 0.5) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, spaces.Box) or env.action_space.shape != (3,):
            raise ConfigError(
                f"DiscreteActions wraps a Box(3) velocity action space, got {env.action_space}"
            )
        if not 0.0 < float(speed) <= 1.0:
            raise ConfigError(f"DiscreteActions speed must be in (0, 1], got {speed!r}")
        self.speed = float(speed)
        self.names = [name for name, _ in DISCRETE_ACTIONS]
        high = env.action_space.high.astype(np.float64)
        self._commands = (
            np.array([f for _, f in DISCRETE_ACTIONS], dtype=np.float64) * high * self.speed
        )
        self.action_space = spaces.Discrete(len(DISCRETE_ACTIONS))

    def action(self, action: SupportsInt) -> np.ndarray:
        k = int(action)
        if not 0 <= k < len(self._commands):
            raise ConfigError(
                f"discrete action must be 0..{len(self._commands) - 1}, got {action!r}"
            )
        return self._commands[k].astype(np.float32)
