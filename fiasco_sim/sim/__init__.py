"""Simulation: the MuJoCo robot API (physics, sensors, rendering).

``SimConfig`` imports without MuJoCo; ``RobotSim`` is loaded on first use (it imports
:mod:`fiasco_sim.gl` before MuJoCo, so the GL backend is chosen first).
"""

from __future__ import annotations

from typing import Any

from fiasco_sim.sim.config import SimConfig

__all__ = ["RobotSim", "SimConfig"]


# untyped on purpose: code that imports RobotSim from here (envs, commands) does not pass mypy
# against the real class yet (issue 22); import it from fiasco_sim.sim.robot_sim for the type
def __getattr__(name: str) -> Any:
    if name == "RobotSim":
        from fiasco_sim.sim.robot_sim import RobotSim

        return RobotSim
    raise AttributeError(f"module 'fiasco_sim.sim' has no attribute {name!r}")
