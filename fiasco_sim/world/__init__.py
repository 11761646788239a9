"""World: MJCF models, procedural/grocery textures, scene builder for store and lab layouts.

``WorldConfig`` imports without MuJoCo; ``build_scene`` / ``Scene`` load the builder (and
MuJoCo) on first use, so validating a task file stays fast.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fiasco_sim.world.config import WorldConfig

if TYPE_CHECKING:
    from fiasco_sim.world.scene import ContainerInfo, ItemInfo, Scene, build_scene

__all__ = ["WorldConfig", "build_scene", "Scene", "ItemInfo", "ContainerInfo"]


def __getattr__(name: str) -> object:
    if name in ("build_scene", "Scene", "ItemInfo", "ContainerInfo"):
        from fiasco_sim.world import scene

        lazy: dict[str, object] = {
            "build_scene": scene.build_scene,
            "Scene": scene.Scene,
            "ItemInfo": scene.ItemInfo,
            "ContainerInfo": scene.ContainerInfo,
        }
        return lazy[name]
    raise AttributeError(f"module 'fiasco_sim.world' has no attribute {name!r}")
