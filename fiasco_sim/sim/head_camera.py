"""The robot's head camera, with frustum and doorway culling of what it cannot see.

Software GL pays for every geom drawn, seen or not. :class:`HeadCamera` moves the geoms
that cannot appear in the head camera's image to a geom group no view shows, for one scene
update: those whose bounding sphere lies wholly outside the view frustum, and those inside
a room the camera sees only through its doorway and outside that view
(:mod:`fiasco_sim.sim.portals`). Both tests are conservative (bounding spheres; planes are
never skipped), so the pixels are those of an unculled render, several times faster.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from fiasco_sim.sim.config import SimConfig
from fiasco_sim.sim.portals import PortalCuller, Room
from fiasco_sim.sim.references import RobotReferences

CULLED_GROUP = 5  # a geom group no view shows; geoms outside the head camera's view go here


class HeadCamera:
    """The ``head_camera`` of the robot: field of view from the config, culled scene updates.

    Public handles: ``camera_id``, :attr:`rooms` (walled rooms with one doorway, for portal
    culling) and ``frustum_culling`` (False renders every geom: same pixels, slower).
    Setting it up writes the config's ``head_fovy`` and ``znear`` into the model.
    """

    def __init__(
        self, refs: RobotReferences, config: SimConfig, rooms: Sequence[Room] = ()
    ) -> None:
        model = refs.model
        self.model = model
        self.camera_id = refs.camera_id("head_camera")
        model.cam_fovy[self.camera_id] = config.head_fovy
        extent = max(float(model.stat.extent), 1e-6)
        model.vis.map.znear = config.znear / extent
        self._rooms = list(rooms)
        self._cullable = (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE) & (model.geom_rbound > 0)
        self._portals: PortalCuller | None = None
        self.frustum_culling = True
        """Skip geoms outside the head camera's view when rendering it (same pixels, faster)."""

    @property
    def rooms(self) -> list[Room]:
        """The rooms whose walls hide what is inside from a camera outside them."""
        return list(self._rooms)

    def hidden_geoms(self, data: mujoco.MjData, width: int, height: int) -> np.ndarray:
        """Boolean mask over geoms: True where the geom cannot appear in a ``width`` x
        ``height`` head image for the camera pose in ``data`` (kinematics must be current)."""
        model = self.model
        cam = self.camera_id
        local = (data.geom_xpos - data.cam_xpos[cam]) @ data.cam_xmat[cam].reshape(3, 3)
        forward = -local[:, 2]
        radius = model.geom_rbound
        half_v = math.radians(float(model.cam_fovy[cam])) / 2
        half_h = math.atan(math.tan(half_v) * width / height)
        outside = (
            (forward < -radius)
            | (np.abs(local[:, 0]) * math.cos(half_h) - forward * math.sin(half_h) > radius)
            | (np.abs(local[:, 1]) * math.cos(half_v) - forward * math.sin(half_v) > radius)
        )
        if self._rooms:
            if self._portals is None:
                static = (model.body_weldid[model.geom_bodyid] == 0) & self._cullable
                self._portals = PortalCuller(self._rooms, data.geom_xpos, radius, static)
            outside |= self._portals.hidden(data.cam_xpos[cam], model.ngeom)
        outside &= self._cullable
        return outside

    def update_scene(
        self,
        renderer: mujoco.Renderer,
        data: mujoco.MjData,
        width: int,
        height: int,
        scene_option: mujoco.MjvOption,
    ) -> None:
        """Fill ``renderer``'s (``width`` x ``height``) scene from the head camera, culled
        when ``frustum_culling``."""
        groups = self.model.geom_group
        saved = groups.copy()
        if self.frustum_culling:
            groups[self.hidden_geoms(data, width, height)] = CULLED_GROUP
        try:
            renderer.update_scene(data, camera=self.camera_id, scene_option=scene_option)
        finally:
            groups[:] = saved
