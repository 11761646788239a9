"""Offscreen renderers: fast ones for the robot's own views, nicer ones for videos.

A :class:`RendererPool` keeps one ``mujoco.Renderer`` per (quality, width, height), because
creating a GL context costs far more than a frame. Fast renderers have no multisampling
(``model.vis.quality.offsamples = 0`` is set before the context is made), one quad per box
face, no shadows, reflections or skybox, and (in :class:`~fiasco_sim.sim.RobotSim`) geoms
outside the camera's view frustum skipped: tens to 100+ fps at 320x240 on two cores of
llvmpipe, against ~5 fps with MuJoCo's defaults. Video renderers use the configured
multisampling and shadows.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

Quality = Literal["fast", "video"]


class RendererPool:
    """Renderers for one model, cached per quality and size; :meth:`close` frees them all."""

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        video_offsamples: int = 4,
        video_shadows: bool = True,
        video_reflections: bool = False,
    ) -> None:
        self.model = model
        self.video_offsamples = int(video_offsamples)
        self.video_shadows = bool(video_shadows)
        self.video_reflections = bool(video_reflections)
        self._renderers: dict[tuple[str, int, int], mujoco.Renderer] = {}

    def get(self, width: int, height: int, quality: Quality = "fast") -> mujoco.Renderer:
        """The renderer for ``width`` x ``height`` pixels at ``quality`` (made on first use)."""
        key = (quality, int(width), int(height))
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = self._make(int(width), int(height), quality)
            self._renderers[key] = renderer
        return renderer

    def _make(self, width: int, height: int, quality: Quality) -> mujoco.Renderer:
        model = self.model
        glob = model.vis.global_
        glob.offwidth = max(int(glob.offwidth), width)
        glob.offheight = max(int(glob.offheight), height)
        fast = quality == "fast"
        vq = model.vis.quality
        saved = (int(vq.offsamples), int(vq.numquads))
        vq.offsamples = 0 if fast else self.video_offsamples
        if fast:
            # One quad per box face: lighting is directional, so subdividing faces changes
            # almost nothing on screen but costs vertices on every box.
            vq.numquads = 1
        try:
            renderer = mujoco.Renderer(
                model, height=height, width=width, max_geom=max(10000, 2 * int(model.ngeom) + 1000)
            )
        finally:
            vq.offsamples, vq.numquads = saved
        flags = renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0 if fast else int(self.video_shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0 if fast else int(self.video_reflections)
        if fast:
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        return renderer

    def close(self) -> None:
        """Free every GL context now (safe to call twice)."""
        renderers, self._renderers = self._renderers, {}
        for renderer in renderers.values():
            try:
                renderer.close()
            except Exception:  # a context already torn down at exit: nothing left to free
                pass

    def __len__(self) -> int:
        return len(self._renderers)


def scene_option(
    *,
    geomgroup: Sequence[int] | None = None,
    sitegroup: Sequence[int] | None = None,
    **vis_flags: int,
) -> mujoco.MjvOption:
    """An ``MjvOption`` with MuJoCo's defaults and the named ``mjVIS_*`` / geom-group changes."""
    option = mujoco.MjvOption()
    if geomgroup is not None:
        option.geomgroup[:] = geomgroup
    if sitegroup is not None:
        option.sitegroup[:] = sitegroup
    for name, value in vis_flags.items():
        # the flag named by the keyword (mjVIS_RANGEFINDER, ...): MuJoCo's enum member by name
        option.flags[getattr(mujoco.mjtVisFlag, name)] = int(value)
    return option


def read_rgb_depth(renderer: mujoco.Renderer) -> tuple[np.ndarray, np.ndarray]:
    """Render the scene last updated into ``renderer`` once and read both buffers: ``rgb`` uint8
    (h, w, 3) and ``depth`` float32 metres (h, w), each equal to :func:`read_pixels`' (which
    renders twice, the depth in segmentation mode; the z-buffer is the same). MuJoCo's
    ``Renderer.render`` reads one buffer per render, so this does its steps for both: its
    depth linearisation (reversed Z, float32 coefficients) and the vertical flip."""
    ctx = renderer._mjr_context
    if ctx is None:
        raise RuntimeError("render cannot be called after close.")
    if renderer._gl_context:
        renderer._gl_context.make_current()
    h, w = renderer.height, renderer.width
    rgb = np.empty((h, w, 3), dtype=np.uint8)
    z = np.empty((h, w), dtype=np.float32)
    mujoco.mjr_render(renderer._rect, renderer.scene, ctx)
    mujoco.mjr_readPixels(rgb, z, renderer._rect, ctx)
    model = renderer.model
    extent = model.stat.extent
    zfar = np.float32(model.vis.map.zfar * extent)
    znear = np.float32(model.vis.map.znear * extent)
    z64 = z.astype(np.float64)
    if renderer.scene.camera[0].orthographic:
        depth = zfar - z64 * (zfar - znear)
    else:
        c = np.float32(-0.5) * (-(zfar + znear) / (zfar - znear)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * zfar * znear) / (zfar - znear))
        depth = d / (z64 + c)
    depth32 = depth.astype(np.float32)
    if renderer._gl_context:  # EGL and OSMesa images come bottom row first
        return np.flipud(rgb).copy(), np.flipud(depth32).copy()
    return rgb, depth32


def read_pixels(renderer: mujoco.Renderer, kind: str) -> np.ndarray:
    """Render the scene last updated into ``renderer``: ``rgb`` uint8 (h, w, 3), ``depth``
    float32 metres (h, w), or ``segmentation`` int32 geom ids (h, w), -1 where no geom is seen."""
    if kind == "rgb":
        return renderer.render()
    if kind == "depth":
        renderer.enable_depth_rendering()
        try:
            return renderer.render().astype(np.float32, copy=False)
        finally:
            renderer.disable_depth_rendering()
    return read_segmentation(renderer)


def read_segmentation(renderer: mujoco.Renderer) -> np.ndarray:
    """Render the scene last updated into ``renderer`` in segmentation mode: int32 geom ids
    (h, w), -1 where no geom is seen. The ids of MuJoCo's ``Renderer.render`` in segmentation
    mode (its object id where the object is a geom), without its (h, w, 2) id/type image: the
    segment colour is decoded straight to the geom id through one table of the scene's geoms."""
    ctx = renderer._mjr_context
    if ctx is None:
        raise RuntimeError("render cannot be called after close.")
    if renderer._gl_context:
        renderer._gl_context.make_current()
    scene = renderer.scene
    h, w = renderer.height, renderer.width
    rgb = np.empty((h, w, 3), dtype=np.uint8)
    saved = scene.flags.copy()
    try:
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(renderer._rect, scene, ctx)
        mujoco.mjr_readPixels(rgb, None, renderer._rect, ctx)
    finally:
        np.copyto(scene.flags, saved)
    n = scene.ngeom
    table = np.full(n + 1, -1, dtype=np.int32)  # segment id + 1 -> geom id (0: background)
    geom = int(mujoco.mjtObj.mjOBJ_GEOM)
    for g in scene.geoms[:n]:
        if g.segid != -1 and g.objtype == geom:
            table[g.segid + 1] = g.objid
    segment = rgb[..., 0].astype(np.int32)
    segment |= rgb[..., 1].astype(np.int32) << 8
    segment |= rgb[..., 2].astype(np.int32) << 16
    ids = table[segment]
    if renderer._gl_context:  # EGL and OSMesa images come bottom row first
        return np.flipud(ids).copy()
    return ids
