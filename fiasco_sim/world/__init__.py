"""World: MJCF models, procedural/grocery textures, scene builder for store and lab layouts.

``WorldConfig`` imports without MuJoCo; ``build_scene`` / ``Scene`` load the builder (and
MuJoCo) on first use, so validating a task file stays fast.
"""

from __future__ import annotations

from typing import Any

from fiasco_sim.world.config import WorldConfig

__all__ = ["WorldConfig", "build_scene", "Scene", "ItemInfo", "ContainerInfo"]


def __getattr__(name: str) -> Any:
    if name in ("build_scene", "Scene", "ItemInfo", "ContainerInfo"):
        from fiasco_sim.world import scene

        return getattr(scene, name)
    raise AttributeError(f"module 'fiasco_sim.world' has no attribute {name!r}")
