"""The orthographic top-down map view of a whole layout (image up = +y, right = +x)."""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from fiasco_sim.errors import FiascoError

TOP_VIEW_AMBIENT = 0.45  # headlight of the top-down map view (see TopView.update_scene)
TOP_VIEW_DIFFUSE = 0.15


def layout_bounds(model: mujoco.MjModel, bounds: ArrayLike | None = None) -> np.ndarray:
    """``[xmin, ymin, xmax, ymax]`` of the layout: ``bounds`` (scene metadata) when given,
    else the extent of the model's non-plane geoms."""
    if bounds is not None:
        b = np.asarray(bounds, dtype=float).ravel()
        if b.size == 4 and np.all(np.isfinite(b)) and b[2] > b[0] and b[3] > b[1]:
            return b
        raise FiascoError(f"scene layout bounds must be [xmin, ymin, xmax, ymax], got {bounds!r}")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    solid = np.nonzero(model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)[0]
    if solid.size == 0:
        return np.array([-5.0, -5.0, 5.0, 5.0])
    centers = data.geom_xpos[solid, :2]
    radius = model.geom_rbound[solid][:, None]
    lo, hi = (centers - radius).min(0), (centers + radius).max(0)
    return np.array([lo[0], lo[1], hi[0], hi[1]])


class TopView:
    """A free orthographic camera framing :attr:`bounds` (plus a margin) from straight above."""

    def __init__(self, model: mujoco.MjModel, bounds: np.ndarray) -> None:
        self.model = model
        self._bounds = np.array(bounds, dtype=float)
        self._bounds.flags.writeable = False
        self.camera = mujoco.MjvCamera()

    @property
    def bounds(self) -> np.ndarray:
        """``[xmin, ymin, xmax, ymax]`` the view frames (read-only)."""
        return self._bounds

    def frame(self, width: int, height: int, margin: float) -> tuple[np.ndarray, float]:
        """``(centre_xy, span)``: the view's centre and its height in metres."""
        xmin, ymin, xmax, ymax = self._bounds
        center = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
        span = max(ymax - ymin, (xmax - xmin) * height / width) + 2 * margin
        return center, float(span)

    def transform(self, width: int, height: int, margin: float) -> tuple[np.ndarray, float]:
        """``(origin_xy, pixels_per_metre)``: pixel ``(u, v)`` of world ``(x, y)`` is
        ``(u0 + s * x, v0 - s * y)`` with ``origin_xy = (u0, v0)``."""
        center, span = self.frame(width, height, margin)
        scale = height / span
        return np.array([width / 2 - scale * center[0], height / 2 + scale * center[1]]), scale

    def update_scene(
        self,
        renderer: mujoco.Renderer,
        data: mujoco.MjData,
        width: int,
        height: int,
        margin: float,
        scene_option: mujoco.MjvOption,
    ) -> None:
        """Fill ``renderer``'s scene with the top view (the model's lights are restored after)."""
        center, span = self.frame(width, height, margin)
        cam = self.camera
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.orthographic = 1
        cam.lookat[:] = (center[0], center[1], 0.0)
        cam.distance = 30.0
        cam.elevation = -90.0
        cam.azimuth = 90.0
        glob, headlight = self.model.vis.global_, self.model.vis.headlight
        saved = (
            float(glob.fovy),
            int(headlight.active),
            headlight.ambient.copy(),
            headlight.diffuse.copy(),
            headlight.specular.copy(),
        )
        glob.fovy = span  # an orthographic free camera's fovy is the view height in metres
        # A headlight straight overhead adds to the scene's lights on every horizontal
        # surface: light the map mostly by flat ambient light so it neither washes out nor darkens.
        headlight.active = 1
        headlight.ambient[:] = TOP_VIEW_AMBIENT
        headlight.diffuse[:] = TOP_VIEW_DIFFUSE
        headlight.specular[:] = 0.0
        try:
            renderer.update_scene(data, camera=cam, scene_option=scene_option)
        finally:
            glob.fovy, headlight.active = saved[0], saved[1]
            headlight.ambient[:], headlight.diffuse[:], headlight.specular[:] = saved[2:]
