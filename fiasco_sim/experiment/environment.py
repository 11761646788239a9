"""The episode's view of the simulated world: ``RobotSim`` plus the scene's containers.

A *container* here is one patch of same-class items: a store container, or a class patch on
a lab table (items grouped by their scene container and class). Its position is the mean
position of its items. The protocols collect examples per container; the navigator sees
container positions in its odometry frame (what the robot believes, drift included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    from fiasco_sim.navigation.prior_map import PriorMap
    from fiasco_sim.sim import RobotSim
    from fiasco_sim.world.scene import Scene
    from fiasco_sim.world.sight import WallOcclusion


@dataclass
class Frame:
    """One head-camera look: RGB (``None`` unless asked for) and the item-id map."""

    rgb: np.ndarray | None
    item_map: np.ndarray


@dataclass
class HeadView:
    """One head-camera look for the perceived field: RGB and the item-id map when asked for,
    the depth image (z-depth, metres), and the camera's world pose and vertical field of view
    (the columns of ``rotation`` are the camera's axes)."""

    rgb: np.ndarray | None
    item_map: np.ndarray | None
    depth: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    fovy: float


class SimEnvironment:
    """Wraps a :class:`~fiasco_sim.sim.RobotSim` for the protocols (drive, sense, containers).

    Its robot part is the :class:`~fiasco_sim.contracts.Robot` the navigation legs drive (each
    call passed on to the ``RobotSim``); :meth:`act` adds holding a command for a duration."""

    def __init__(self, sim: RobotSim, scene: Scene | None = None) -> None:
        """``scene`` (the world scene ``sim`` was built from) gives the navigator its prior
        map of walls and furniture; without it the navigator has only its range scans."""
        self.sim = sim
        self.scene = scene
        if not sim.items:
            raise FiascoError("the scene has no items: an episode needs containers to visit")
        positions3 = sim.item_positions()
        positions = positions3[:, :2]
        groups: dict[tuple[str, int], list[int]] = {}
        for k, item in enumerate(sim.items):
            key = (
                str(item.container if item.container is not None else f"item{item.id}"),
                int(item.class_id),
            )
            groups.setdefault(key, []).append(k)
        keys = sorted(groups)
        self.container_names = [f"{name}:{cls}" for name, cls in keys]
        self.container_item_ids = [[int(sim.items[k].id) for k in groups[key]] for key in keys]
        self._positions = np.array(
            [positions[groups[key]].mean(axis=0) for key in keys], dtype=np.float64
        )
        self._classes = np.array([cls for _, cls in keys], dtype=np.int64)
        self._points = np.array(
            [positions3[groups[key]].mean(axis=0) for key in keys], dtype=np.float64
        )
        #: per container the index of the scene container its items stand in (a mixed or
        #: misplaced-into container holds several; items of no container are their own)
        names = [name for name, _ in keys]
        self._scene_container = np.unique(names, return_inverse=True)[1].astype(np.int64)
        self._container_of_item = {
            iid: c for c, ids in enumerate(self.container_item_ids) for iid in ids
        }
        self.control_dt = float(sim.config.control_period)
        self._timestep = float(sim.model.opt.timestep)
        self._occlusion: WallOcclusion | None = None

    def prior_map(self) -> PriorMap | None:
        """The scene's walls and furniture as a navigation ``PriorMap`` (None without a scene)."""
        if self.scene is None:
            return None
        from fiasco_sim.navigation.prior_map import PriorMap

        return PriorMap(
            list(self.scene.walls) + list(self.scene.furniture), bounds=self.scene.bounds
        )

    # ---------------------------------------------------------------- containers
    def container_positions(self) -> np.ndarray:
        """World (x, y) of every container, shape (n, 2)."""
        return self._positions.copy()

    def container_classes(self) -> np.ndarray:
        """Fine class id of every container."""
        return self._classes.copy()

    def scene_containers(self) -> np.ndarray:
        """Per container the index of the scene container (cabinet, lab patch) it stands in:
        containers of one scene container share an index (``protocol.stock_split``)."""
        return self._scene_container.copy()

    def container_item_counts(self) -> np.ndarray:
        """Items per container."""
        return np.array([len(ids) for ids in self.container_item_ids], dtype=np.int64)

    def container_point(self, container: int) -> np.ndarray:
        """World (x, y, z) of a container's items (where the robot points)."""
        return self._points[int(container)].copy()

    def container_of_item(self, item_id: int) -> int | None:
        """The container an item belongs to (``None`` for an unknown id)."""
        return self._container_of_item.get(int(item_id))

    def look(self, need_rgb: bool = False, size: tuple[int, int] | None = None) -> Frame:
        """Render the head camera: the item-id map always, the RGB frame when ``need_rgb``, at
        ``size`` (width, height; default the sim's camera size)."""
        w, h = size if size is not None else (None, None)
        seg = self.sim.render_head(w, h, kind="segmentation")
        rgb = self.sim.render_head(w, h, kind="rgb") if need_rgb else None
        return Frame(rgb, self.sim.item_mask(seg))

    def head_view(
        self, need_rgb: bool, need_item_map: bool, size: tuple[int, int] | None = None
    ) -> HeadView:
        """Render the head camera for the perceived field: depth always, RGB (from the same
        render) and the item-id map when asked for, at ``size`` (width, height; default the
        sim's camera size), with the camera pose the renders were made from."""
        sim = self.sim
        w, h = size if size is not None else (None, None)
        if need_rgb:
            rgb, depth = sim.render_head_rgb_depth(w, h)
        else:
            rgb, depth = None, sim.render_head(w, h, kind="depth")
        item_map = (
            sim.item_mask(sim.render_head(w, h, kind="segmentation")) if need_item_map else None
        )
        cam = sim.head_camera.camera_id
        return HeadView(
            rgb,
            item_map,
            np.asarray(depth),
            sim.data.cam_xpos[cam].copy(),
            sim.data.cam_xmat[cam].reshape(3, 3).copy(),
            float(sim.model.cam_fovy[cam]),
        )

    def item_slots(self) -> tuple[np.ndarray, np.ndarray]:
        """The map's item places: world (x, y, z) of every item and the container it belongs to."""
        points = self.sim.item_positions()
        owner = np.array(
            [self._container_of_item[int(item.id)] for item in self.sim.items], dtype=np.int64
        )
        return points, owner

    def in_sight(self, index: np.ndarray, true_pose: np.ndarray | None = None) -> np.ndarray:
        """For containers ``index``: whether the robot (true position; ``true_pose`` if the
        caller has read it this step) sees them past the walls (:mod:`fiasco_sim.world.sight`);
        all True without a scene."""
        index = np.asarray(index, dtype=np.int64)
        if self.scene is None:
            return np.ones(index.shape, dtype=bool)
        if self._occlusion is None:
            from fiasco_sim.world.sight import WallOcclusion

            self._occlusion = WallOcclusion(self.scene.walls)
        origin = (self.true_pose() if true_pose is None else true_pose)[:2]
        return self._occlusion.visible(origin, self._positions[index])

    def observed_positions(
        self,
        index: np.ndarray,
        true_pose: np.ndarray | None = None,
        odometry_pose: np.ndarray | None = None,
    ) -> np.ndarray:
        """Positions of containers ``index`` as the robot believes them (odometry frame); the
        poses default to reading them now (pass them if the caller has this step)."""
        from fiasco_sim.navigation.navigator import items_in_odometry_frame

        if len(index) == 0:
            return np.zeros((0, 2))
        return items_in_odometry_frame(
            self.true_pose() if true_pose is None else true_pose,
            self.odometry_pose() if odometry_pose is None else odometry_pose,
            self._positions[index],
        )

    # ---------------------------------------------------------------- robot
    @property
    def time(self) -> float:
        return float(self.sim.time)

    def reset(self) -> None:
        self.sim.reset()

    def true_pose(self) -> np.ndarray:
        return self.sim.true_pose()

    def odometry_pose(self) -> np.ndarray:
        return self.sim.odometry_pose()

    def range_scan(self) -> tuple[np.ndarray, np.ndarray]:
        return self.sim.range_scan()

    def collision_count(self) -> int:
        return int(self.sim.collision_count())

    def act(self, command: tuple[float, float, float], duration: float) -> float:
        """Hold ``command`` (robot frame) for ``duration`` seconds; returns the true distance
        moved."""
        before = self.sim.true_pose()
        self.sim.set_base_velocity(*command)
        n = max(1, int(round(duration / self._timestep)))
        self.sim.step(n)
        after = self.sim.true_pose()
        return float(math.hypot(after[0] - before[0], after[1] - before[1]))

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Command the base (robot frame); held until changed
        (:class:`~fiasco_sim.contracts.Robot`)."""
        self.sim.set_base_velocity(vx, vy, wz)

    def step_control(self) -> None:
        """Advance one control period (:class:`~fiasco_sim.contracts.Robot`)."""
        self.sim.step_control()

    def stop(self) -> None:
        self.sim.set_base_velocity(0.0, 0.0, 0.0)

    def close(self) -> None:
        self.sim.close()
