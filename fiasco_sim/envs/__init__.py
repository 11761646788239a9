"""Gymnasium environments of the study (``docs/gym.md``); importing this registers them.

``gymnasium.make("fiasco/StoreProcedural-v0", **{"protocol.n_intervals": 2})`` builds the
interval protocol of ``tasks/store_procedural.toml`` with the agent as the navigator; the ids
``fiasco/StoreGrocery-v0`` and ``fiasco/LabGrocery-v0`` use ``store_grocery`` and
``lab_grocery`` (the Grocery Store dataset, ``FIASCO_GROCERY_ROOT``). Without importing this
package first, name it in the id: ``gymnasium.make("fiasco_sim.envs:fiasco/StoreProcedural-v0")``.
"""

from __future__ import annotations

import gymnasium as gym

from fiasco_sim.envs.fiasco_env import AgentNavigator, FiascoEnv, override_strings, task_overrides
from fiasco_sim.envs.wrappers import DISCRETE_ACTIONS, DiscreteActions

#: Registered id -> task file (``tasks/<name>.toml``).
ENV_TASKS = {
    "fiasco/StoreProcedural-v0": "store_procedural",
    "fiasco/StoreGrocery-v0": "store_grocery",
    "fiasco/LabGrocery-v0": "lab_grocery",
}

for _id, _task in ENV_TASKS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="fiasco_sim.envs.fiasco_env:FiascoEnv",
            kwargs={"task": _task},
            disable_env_checker=False,
        )

__all__ = [
    "AgentNavigator",
    "DISCRETE_ACTIONS",
    "DiscreteActions",
    "ENV_TASKS",
    "FiascoEnv",
    "override_strings",
    "task_overrides",
]
