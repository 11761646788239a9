"""``RobotSim``: the robot in a MuJoCo scene — physics stepping, actuation and odometry.

The robot is ``models/robot/robot.xml`` (its header documents the joint, actuator, site and
camera names); in a composed scene its names carry a prefix such as ``robot/``, which is
found automatically (:class:`~fiasco_sim.sim.references.RobotReferences`). ``RobotSim``
steps the physics, drives the base, head and arms and integrates odometry; its sensors are
components with public handles, each built from the references once:

- :attr:`RobotSim.range_scanner` (:class:`~fiasco_sim.sim.range_scanner.RangeScanner`),
- :attr:`RobotSim.head_camera` (:class:`~fiasco_sim.sim.head_camera.HeadCamera`, frustum
  and doorway culling),
- :attr:`RobotSim.segmentation` (:class:`~fiasco_sim.sim.segmentation.SegmentationIndex`),
- :attr:`RobotSim.top_view` (:class:`~fiasco_sim.sim.top_view.TopView`).

``RobotSim``'s own sensing and rendering methods keep the state current (kinematics after a
step) and delegate to them. Conventions:

- poses are ``(x, y, yaw)`` in the world frame, yaw counter-clockwise from +x;
- base velocity commands ``(vx, vy, wz)`` are in the robot frame (vx forward, vy left);
- range scans are distances from the base axis at 0.30 m height with the beam angles in
  the robot frame;
- a segmentation render is a ``(h, w)`` int32 array of MuJoCo geom ids (-1: background);
  :meth:`RobotSim.item_at_pixel` / :meth:`RobotSim.item_mask` map it to items and classes;
- :meth:`RobotSim.collision_count` counts collision *events*: a (robot geom, obstacle geom)
  pair that touches in a physics step after not touching in the previous one. Obstacles are
  the geoms of static bodies (furniture, walls) except planes (the floor). Steps spent in
  contact are :attr:`RobotSim.contact_steps`.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import atexit
import math
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

import mujoco
import numpy as np
from fiasco_sim.arrays import Vector

from fiasco_sim.errors import FiascoError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.seeding import derive_rng
from fiasco_sim.sim.config import SimConfig
from fiasco_sim.sim.head_camera import HeadCamera
from fiasco_sim.sim.items import SimItem
from fiasco_sim.sim.odometry import Odometry
from fiasco_sim.sim.portals import rooms_from_scene
from fiasco_sim.sim.range_scanner import OFF_SCAN_GROUP, RangeScanner
from fiasco_sim.sim.references import RobotReferences
from fiasco_sim.sim.rendering import RendererPool, read_pixels, read_rgb_depth, scene_option
from fiasco_sim.sim.segmentation import SegmentationIndex
from fiasco_sim.sim.top_view import TopView, layout_bounds

if TYPE_CHECKING:
    from fiasco_sim.world.config import WorldConfig
    from fiasco_sim.world.layouts import Building

RenderKind = Literal["rgb", "depth", "segmentation"]

_LIVE_SIMS: weakref.WeakSet[RobotSim] = weakref.WeakSet()


@atexit.register
def _close_live_sims() -> None:
    # Free GL contexts before the interpreter tears down EGL (no tracebacks at exit).
    for sim in list(_LIVE_SIMS):
        sim.close()


def _compile_fused(scene: SimScene) -> mujoco.MjModel:
    """Compile a scene's MJCF with static bodies fused into the world body.

    The world's items and furniture are bodies without joints; fused, MuJoCo's collision
    broadphase has a handful of bodies instead of hundreds (about 6x more physics steps per
    second in the store). Geom names survive fusion, so items are still found by their geoms.
    """
    try:
        spec = mujoco.MjSpec.from_string(scene.to_xml(), assets=scene.assets())
        spec.compiler.fusestatic = True
        return spec.compile()
    except ValueError as exc:
        raise FiascoError(f"scene does not compile: {exc}") from exc


def _static_geoms_once(model: mujoco.MjModel) -> None:
    """Let MuJoCo compute the poses of static geoms once instead of at every step.

    Walls, furniture and items are welded to the world (no joints): their poses never
    change, yet ``mj_kinematics`` recomputes all of them at every step (in the store ~930
    item geoms, about half the physics time). With MuJoCo's sleeping enabled the static
    world counts as asleep and is skipped. No moving body may sleep, so every kinematic tree
    (the robot, a calibration scene's free items) gets the ``never`` policy: the dynamics are
    the same, bit for bit, as without sleeping.
    """
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    model.tree_sleep_policy[:] = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)


@runtime_checkable
class SimScene(Protocol):
    """What :class:`RobotSim` reads of a scene (``world.Scene``, ``sim.CalibrationScene``): its
    MJCF (``to_xml`` / ``assets``, compiled with static bodies fused, or ``compile()``) and its
    metadata: ``items`` (item records for the segmentation index), ``bounds`` (xmin, ymin, xmax,
    ymax of the layout, for the top view), ``start_pose`` and ``buildings`` (rooms with doorways,
    used to skip geoms hidden behind walls when rendering)."""

    @property
    def items(self) -> Sequence[object]: ...

    @property
    def bounds(self) -> tuple[float, float, float, float] | None: ...

    @property
    def start_pose(self) -> tuple[float, float, float] | None: ...

    @property
    def buildings(self) -> Sequence[Building]: ...

    def to_xml(self) -> str: ...

    def assets(self) -> dict[str, bytes]: ...

    def compile(self) -> mujoco.MjModel: ...


class SimTask(Protocol):
    """What :meth:`RobotSim.from_task` reads of a task (``experiment.task.Task``, whose every
    section is always set): its ``world`` and ``sim`` sections."""

    @property
    def world(self) -> WorldConfig: ...

    @property
    def sim(self) -> SimConfig | None: ...


@dataclass(frozen=True)
class _SceneParts:
    """A scene as :class:`RobotSim` uses it: the compiled model and the metadata it reads."""

    model: mujoco.MjModel
    items: list[object]
    bounds: tuple[float, float, float, float] | None
    start_pose: tuple[float, float, float] | None
    buildings: list[Building]


def _unpack_scene(scene: mujoco.MjModel | SimScene, fuse_static: bool) -> _SceneParts:
    """The model and metadata of ``scene``: a compiled ``mujoco.MjModel`` (no metadata) or a
    :class:`SimScene` (compiled here, with static bodies fused when ``fuse_static``)."""
    if isinstance(scene, mujoco.MjModel):
        return _SceneParts(scene, [], None, None, [])
    if not isinstance(scene, SimScene):
        raise FiascoError(
            f"RobotSim needs a mujoco.MjModel or a scene with compile(), got {type(scene).__name__}"
        )
    model = _compile_fused(scene) if fuse_static else scene.compile()
    if not isinstance(model, mujoco.MjModel):
        raise FiascoError(f"scene.compile() returned {type(model).__name__}, not a MuJoCo model")
    return _SceneParts(
        model, list(scene.items or []), scene.bounds, scene.start_pose, list(scene.buildings or [])
    )


def _as_pose(pose: object) -> tuple[float, float, float] | None:
    if pose is None:
        return None
    values = (
        [pose[k] for k in ("x", "y", "yaw")]
        if isinstance(pose, dict)
        else list(np.asarray(pose, float).ravel())
    )
    if len(values) == 2:
        values.append(0.0)
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise FiascoError(f"start pose must be (x, y, yaw), got {pose!r}")
    return float(values[0]), float(values[1]), float(values[2])


def _finite(name: str, *values: float) -> list[float]:
    out = []
    for v in values:
        try:
            f = float(v)
        except (TypeError, ValueError) as exc:
            raise FiascoError(f"{name}: expected numbers, got {v!r}") from exc
        if not math.isfinite(f):
            raise FiascoError(f"{name}: expected finite numbers, got {v!r}")
        out.append(f)
    return out


class RobotSim:
    """The robot in a scene: ``reset``, drive, step, sense, render. Close it (or use ``with``)."""

    def __init__(
        self,
        scene: mujoco.MjModel | SimScene,
        config: SimConfig | None = None,
        seed: int = 0,
        items: Iterable[object] | None = None,
    ) -> None:
        self._closed = True  # until the renderers exist: close() / __del__ have nothing to free
        self._pool: RendererPool | None = None
        self.config = config if config is not None else SimConfig()
        self.config.validate("sim")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise FiascoError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        parts = _unpack_scene(scene, self.config.fuse_static)
        self.model = parts.model
        records = parts.items if items is None else list(items)
        model = self.model
        model.opt.timestep = self.config.timestep
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        # MuJoCo's sensor stage (60 rangefinder rays against every geom) never runs:
        # the range scanner casts the same rays itself when asked.
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        _static_geoms_once(model)
        self.data = mujoco.MjData(model)
        self._setup_references()
        self._setup_components(records, parts.bounds, parts.buildings)
        self._start = _as_pose(parts.start_pose)
        self._pool = RendererPool(
            model,
            video_offsamples=self.config.video_offsamples,
            video_shadows=self.config.video_shadows,
            video_reflections=self.config.video_reflections,
        )
        self._closed = False
        # Sensor rays and other debug drawings stay out of every image.
        # Groups 0-2 as MuJoCo shows them, and the static geoms the range scanner set apart.
        shown = [1, 1, 1, 0, 0, 0]
        shown[OFF_SCAN_GROUP] = 1
        self._scene_option = scene_option(mjVIS_RANGEFINDER=0, geomgroup=shown)
        _LIVE_SIMS.add(self)
        self.reset()

    def _setup_references(self) -> None:
        """Resolve the robot's ids once (:class:`RobotReferences`); the hot loops read copies."""
        refs = RobotReferences.resolve(self.model)
        self.references = refs
        """Ids and addresses of the robot's joints, actuators, bodies and geoms (named readers)."""
        self._base_qpos = list(refs.base_qpos)
        self._base_dof = list(refs.base_dof)
        self._base_act = list(refs.base_act)
        self._robot_geom = refs.robot_geom

    def _setup_components(
        self,
        records: list[object],
        bounds: tuple[float, float, float, float] | None,
        buildings: list[Building],
    ) -> None:
        """Build the sensors from the references: range scanner, head camera, segmentation
        index (items), top view."""
        refs, model = self.references, self.model
        self.range_scanner = RangeScanner(refs, self.config)
        """The 60-beam range scanner (:meth:`range_scan` reads it with current kinematics)."""
        self.head_camera = HeadCamera(refs, self.config, rooms_from_scene(buildings))
        """The head camera with frustum / doorway culling (:meth:`render_head` renders it)."""
        self.segmentation = SegmentationIndex(model, records)
        """Items and the geom -> item / class tables that decode segmentation renders."""
        self.top_view = TopView(model, layout_bounds(model, bounds))
        """The orthographic map view of the layout (:meth:`render_top` renders it)."""
        self._obstacle_geom = (
            refs.obstacle_geom & ~self.segmentation.item_geom
        )  # bumping an item is not a collision

    @classmethod
    def from_task(cls, task: SimTask, seed: int | None = None) -> RobotSim:
        """Build the task's scene (``fiasco_sim.world.build_scene``) and a sim on it.

        ``seed`` (default: the world's seed) seeds both the layout and the sim's noise streams.
        """
        from fiasco_sim.world import build_scene

        scene = build_scene(task.world, seed=seed)
        sim_config = task.sim or SimConfig()
        return cls(scene, sim_config, seed=int(scene.seed if seed is None else seed))

    # ------------------------------------------------------------------ handles
    @property
    def prefix(self) -> str:
        """The robot's name prefix in the model (``robot/`` in a composed scene)."""
        return self.references.prefix

    @property
    def items(self) -> list[SimItem]:
        """The scene's items (id, class, container, body and geoms), in metadata order."""
        return self.segmentation.items

    @property
    def frustum_culling(self) -> bool:
        """Skip geoms outside the head camera's view when rendering it (same pixels, faster)."""
        return self.head_camera.frustum_culling

    @frustum_culling.setter
    def frustum_culling(self, value: bool) -> None:
        self.head_camera.frustum_culling = bool(value)

    def body_position(self, name: str) -> np.ndarray:
        """World position of the robot body ``name`` (without the prefix, e.g. ``"head"``)."""
        self._check_open()
        self._refresh_kinematics()
        return self.data.xpos[self.references.body_id(name)].copy()

    # ------------------------------------------------------------------ state
    def reset(self, seed: int | None = None) -> None:
        """Back to the scene's initial state with the robot at its start pose; odometry,
        collision counters and noise streams restart (from ``seed`` if given)."""
        self._check_open()
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise FiascoError(f"seed must be a non-negative integer, got {seed!r}")
            self.seed = int(seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        self._command = (0.0, 0.0, 0.0)
        cfg = self.config
        self._odometry = Odometry(
            cfg.odometry_translation_noise,
            cfg.odometry_heading_noise,
            cfg.odometry_rotation_noise,
            derive_rng(self.seed, "sim", "odometry"),
        )
        self.range_scanner.reseed(derive_rng(self.seed, "sim", "range"))
        self._contacts: set[tuple[int, int]] = set()
        self.collision_events = 0
        self.contact_steps = 0
        self.max_penetration = 0.0
        start = self._start if self._start is not None else self._pose_from_qpos()
        self.set_pose(*start)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport the robot (standing still) to ``(x, y, yaw)``; odometry restarts there."""
        self._check_open()
        x, y, yaw = _finite("set_pose", x, y, yaw)
        data = self.data
        c, s = math.cos(self.references.frame_yaw), math.sin(self.references.frame_yaw)
        dx, dy = x - self.references.frame_xy[0], y - self.references.frame_xy[1]
        data.qpos[self._base_qpos[0]] = c * dx + s * dy
        data.qpos[self._base_qpos[1]] = -s * dx + c * dy
        data.qpos[self._base_qpos[2]] = wrap_angle(yaw - self.references.frame_yaw)
        data.qvel[self._base_dof] = 0.0
        data.ctrl[self._base_act] = 0.0
        mujoco.mj_forward(self.model, data)
        self._odometry.reset(*self.true_pose())
        self._contacts = set()
        self._kinematics_time = data.time

    @property
    def time(self) -> float:
        """Simulated seconds since :meth:`reset`."""
        return float(self.data.time)

    def _pose_from_qpos(self) -> tuple[float, float, float]:
        q = self.data.qpos
        qx, qy, qyaw = q[self._base_qpos[0]], q[self._base_qpos[1]], q[self._base_qpos[2]]
        c, s = math.cos(self.references.frame_yaw), math.sin(self.references.frame_yaw)
        return (
            self.references.frame_xy[0] + c * qx - s * qy,
            self.references.frame_xy[1] + s * qx + c * qy,
            wrap_angle(self.references.frame_yaw + qyaw),
        )

    def true_pose(self) -> np.ndarray:
        """The robot's true ``np.array([x, y, yaw])`` (for scoring; navigation gets odometry)."""
        return np.array(self._pose_from_qpos())

    def odometry_pose(self) -> np.ndarray:
        """Dead-reckoned ``np.array([x, y, yaw])`` from the base's velocity, with drift noise."""
        return self._odometry.pose()

    def base_velocity(self) -> np.ndarray:
        """Measured ``(vx, vy, wz)`` of the base in the robot frame."""
        v = self.data.qvel
        wx, wy = v[self._base_dof[0]], v[self._base_dof[1]]
        qyaw = self.data.qpos[self._base_qpos[2]]
        c, s = math.cos(qyaw), math.sin(qyaw)
        return np.array([c * wx + s * wy, -s * wx + c * wy, v[self._base_dof[2]]])

    # ------------------------------------------------------------------ actuation
    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Command the base velocity in the robot frame (m/s forward, m/s left, rad/s).

        Clipped to ``max_linear_speed`` (on the norm of ``(vx, vy)``) and ``max_angular_speed``.
        """
        vx, vy, wz = _finite("set_base_velocity", vx, vy, wz)
        speed = math.hypot(vx, vy)
        limit = self.config.max_linear_speed
        if speed > limit:
            vx, vy = vx * limit / speed, vy * limit / speed
        w_limit = self.config.max_angular_speed
        self._command = (vx, vy, min(max(wz, -w_limit), w_limit))

    def set_head(self, pan: float, tilt: float, instant: bool = False) -> None:
        """Aim the head (radians; pan + turns left, tilt + looks down), clipped to its range.

        The position actuators move it during the next steps; ``instant`` puts it there now.
        """
        pan, tilt = _finite("set_head", pan, tilt)
        self._set_joints({"head_pan": pan, "head_tilt": tilt}, instant)

    def head(self) -> np.ndarray:
        """Current ``(pan, tilt)`` of the head."""
        q, qpos = self.data.qpos, self.references.joint_qpos
        return np.array([q[qpos["head_pan"]], q[qpos["head_tilt"]]])

    def _set_joints(self, targets: dict[str, float], instant: bool) -> None:
        self._check_open()
        model, data, refs = self.model, self.data, self.references
        for name, value in targets.items():
            act = refs.actuator[name]
            lo, hi = model.actuator_ctrlrange[act]
            value = min(max(value, lo), hi)
            data.ctrl[act] = value
            if instant:
                data.qpos[refs.joint_qpos[name]] = value
                data.qvel[refs.joint_dof[name]] = 0.0
        if instant:
            mujoco.mj_forward(model, data)
            self._kinematics_time = data.time

    def point_at(
        self, xyz: Vector, arm: Literal["auto", "left", "right"] = "auto", instant: bool = False
    ) -> Literal["left", "right"]:
        """Point an arm (straight, elbow at zero) at the world point ``xyz``; returns the arm.

        ``auto`` uses the arm on the target's side. Directions outside the shoulder's range
        are clipped, so the arm points as near the target as it can.
        """
        target = np.array(_finite("point_at", *np.asarray(xyz, dtype=object).ravel()))
        if target.size != 3:
            raise FiascoError(f"point_at: expected a 3-d point, got {xyz!r}")
        if arm not in ("auto", "left", "right"):
            raise FiascoError(f"point_at: arm must be 'auto', 'left' or 'right', got {arm!r}")
        x, y, yaw = self._pose_from_qpos()
        c, s = math.cos(yaw), math.sin(yaw)
        rel = target[:2] - (x, y)
        local = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
        side = arm if arm != "auto" else ("left" if local[1] >= 0 else "right")
        offset = self.references.shoulder_offset[side]
        d = np.array(
            [
                local[0] - offset[0],
                local[1] - offset[1],
                target[2] - self.references.shoulder_height[side],
            ]
        )
        norm = np.linalg.norm(d)
        if norm < 1e-9:
            raise FiascoError("point_at: the target is at the shoulder")
        d /= norm
        # Arm direction with pitch p (about -y) then roll r (about x):
        # (sin p cos r, sin r, -cos p cos r).
        roll = math.asin(max(-1.0, min(1.0, d[1])))
        pitch = math.atan2(d[0], -d[2])
        self._set_joints(
            {f"{side}_shoulder_pitch": pitch, f"{side}_shoulder_roll": roll, f"{side}_elbow": 0.0},
            instant,
        )
        return side

    def hand_position(self, side: Literal["left", "right"]) -> np.ndarray:
        """World position of a hand's finger tip."""
        if side not in ("left", "right"):
            raise FiascoError(f"hand_position: side must be 'left' or 'right', got {side!r}")
        self._refresh_kinematics()
        return self.data.site_xpos[self.references.site_id(f"{side}_hand")].copy()

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, holding the commanded base velocity.

        Afterwards ``data``'s positions (bodies, geoms, cameras, sites) are those of the new
        state; sensors are evaluated when read.
        """
        self._check_open()
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise FiascoError(f"step: n must be a non-negative integer, got {n!r}")
        model, data = self.model, self.data
        qa, da, act = self._base_qpos, self._base_dof, self._base_act
        vx, vy, wz = self._command
        dt = model.opt.timestep
        odometry = self._odometry
        for _ in range(int(n)):
            qyaw = data.qpos[qa[2]]
            c, s = math.cos(qyaw), math.sin(qyaw)
            data.ctrl[act[0]] = c * vx - s * vy
            data.ctrl[act[1]] = s * vx + c * vy
            data.ctrl[act[2]] = wz
            mujoco.mj_step(model, data)
            # Wheel odometry: the base's new velocity, measured in the robot frame of the step.
            wx, wy = data.qvel[da[0]], data.qvel[da[1]]
            odometry.update(c * wx + s * wy, -s * wx + c * wy, data.qvel[da[2]], dt)
            self._count_contacts()
        # Positions in data (xpos, geom_xpos, cam_xpos ...) describe the state after the step.
        self._refresh_kinematics()

    def step_control(self) -> None:
        """Advance one control period (``sim.control_period`` seconds)."""
        self.step(self.config.steps_per_control)

    def advance(self, seconds: float) -> None:
        """Advance ``seconds`` of simulated time (rounded to whole physics steps)."""
        (seconds,) = _finite("advance", seconds)
        if seconds < 0:
            raise FiascoError(f"advance: seconds must be >= 0, got {seconds}")
        self.step(int(round(seconds / self.model.opt.timestep)))

    def _count_contacts(self) -> None:
        data = self.data
        if data.ncon == 0:
            if self._contacts:
                self._contacts = set()
            return
        geom = data.contact.geom
        robot, obstacle = self._robot_geom, self._obstacle_geom
        g1, g2 = geom[:, 0], geom[:, 1]
        hit = ((robot[g1] & obstacle[g2]) | (robot[g2] & obstacle[g1])) & (data.contact.dist <= 0)
        if not hit.any():
            if self._contacts:
                self._contacts = set()
            return
        pairs = {(int(a), int(b)) for a, b in geom[hit]}
        self.collision_events += len(pairs - self._contacts)
        self._contacts = pairs
        self.contact_steps += 1
        self.max_penetration = max(self.max_penetration, float(-data.contact.dist[hit].min()))

    def collision_count(self) -> int:
        """Collision events since reset: robot-obstacle geom pairs that came into contact."""
        return self.collision_events

    def in_collision(self) -> bool:
        """True while some robot geom touches furniture or a wall."""
        return bool(self._contacts)

    # ------------------------------------------------------------------ sensors
    def _refresh_kinematics(self) -> None:
        # mj_step leaves positions of the step's start in data; bring them up to date.
        if self._kinematics_time != self.data.time:
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_comPos(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)
            self._kinematics_time = self.data.time

    def range_scan(self) -> tuple[np.ndarray, np.ndarray]:
        """``(distances, angles)``: 60 beams over 360 deg, distances from the base axis.

        No hit (or farther than ``range_max``) reads ``range_max``; ``range_noise`` adds
        Gaussian noise from the sim's seeded stream; readings stay in ``[0, range_max]``.
        """
        self._check_open()
        self._refresh_kinematics()
        return self.range_scanner.scan(self.data)

    def item_poses(self) -> np.ndarray:
        """``(n_items, 7)``: centre and orientation quaternion (w, x, y, z) of each item's
        main (first) geom, in ``items`` order."""
        self._check_open()
        self._refresh_kinematics()
        out = np.zeros((len(self.items), 7))
        out[:, :3] = self.data.geom_xpos[self.segmentation.main_geoms]
        for row, geom in zip(out, self.segmentation.main_geoms, strict=True):
            mujoco.mju_mat2Quat(row[3:], self.data.geom_xmat[geom])
        return out

    def item_positions(self) -> np.ndarray:
        """``(n_items, 3)``: centre of each item's main (first) geom, in ``items`` order."""
        self._check_open()
        self._refresh_kinematics()
        return self.data.geom_xpos[self.segmentation.main_geoms].copy()

    # ------------------------------------------------------------------ rendering
    def _size(
        self, width: int | None, height: int | None, default: tuple[int, int]
    ) -> tuple[int, int]:
        w = default[0] if width is None else width
        h = default[1] if height is None else height
        for name, v in (("width", w), ("height", h)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 4096:
                raise FiascoError(f"render {name} must be an integer between 8 and 4096, got {v!r}")
        return int(w), int(h)

    def render_head(
        self,
        width: int | None = None,
        height: int | None = None,
        kind: RenderKind = "rgb",
        quality: Literal["fast", "video"] = "fast",
    ) -> np.ndarray:
        """The head camera's view: ``rgb`` uint8 (h, w, 3), ``depth`` float32 metres (h, w),
        or ``segmentation`` int32 geom ids (h, w), -1 where no geom is seen."""
        if kind not in ("rgb", "depth", "segmentation"):
            raise FiascoError(f"render kind must be 'rgb', 'depth' or 'segmentation', got {kind!r}")
        return read_pixels(self._head_scene(width, height, quality), kind)

    def render_head_rgb_depth(
        self, width: int | None = None, height: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The head camera's ``rgb`` and ``depth`` views from one render (each equal to
        :meth:`render_head`'s, at half the cost: the perceived field needs both every look)."""
        return read_rgb_depth(self._head_scene(width, height, "fast"))

    def _head_scene(
        self, width: int | None, height: int | None, quality: Literal["fast", "video"]
    ) -> mujoco.Renderer:
        """A renderer of the size asked for, its scene updated from the head camera."""
        self._check_open()
        w, h = self._size(width, height, (self.config.camera_width, self.config.camera_height))
        self._refresh_kinematics()
        assert self._pool is not None  # made in __init__
        renderer = self._pool.get(w, h, quality)
        self.head_camera.update_scene(renderer, self.data, w, h, self._scene_option)
        return renderer

    def render_top(
        self,
        width: int | None = None,
        height: int | None = None,
        kind: RenderKind = "rgb",
        quality: Literal["fast", "video"] = "fast",
        margin: float = 0.5,
    ) -> np.ndarray:
        """Orthographic top-down view of the whole layout (image up = +y, right = +x).

        :meth:`top_view_transform` maps world (x, y) to pixels of this view.
        """
        self._check_open()
        side = self.config.top_size
        w, h = self._size(width, height, (side, side))
        self._refresh_kinematics()
        assert self._pool is not None  # made in __init__
        renderer = self._pool.get(w, h, quality)
        self.top_view.update_scene(renderer, self.data, w, h, margin, self._scene_option)
        return read_pixels(renderer, kind)

    def top_view_transform(
        self, width: int | None = None, height: int | None = None, margin: float = 0.5
    ) -> tuple[np.ndarray, float]:
        """``(origin_xy, pixels_per_metre)`` of :meth:`render_top`: pixel ``(u, v)`` of world
        ``(x, y)`` is ``(u0 + s * x, v0 - s * y)`` with ``origin_xy = (u0, v0)``."""
        side = self.config.top_size
        w, h = self._size(width, height, (side, side))
        return self.top_view.transform(w, h, margin)

    # ------------------------------------------------------------------ segmentation
    def item_mask(self, seg: np.ndarray) -> np.ndarray:
        """Item ids (int64, -1 for no item) of a segmentation render."""
        return self.segmentation.item_mask(seg)

    def class_mask(self, seg: np.ndarray) -> np.ndarray:
        """Class ids (int64, -1 for no item) of a segmentation render."""
        return self.segmentation.class_mask(seg)

    def item_at_pixel(self, seg: np.ndarray, u: int, v: int) -> tuple[int, int] | None:
        """``(item id, class id)`` seen at column ``u``, row ``v`` of a segmentation, or None."""
        return self.segmentation.item_at_pixel(seg, u, v)

    def visible_items(self, seg: np.ndarray, min_pixels: int = 1) -> dict[int, int]:
        """``{item id: pixel count}`` of items with at least ``min_pixels`` pixels in ``seg``."""
        return self.segmentation.visible_items(seg, min_pixels)

    def item(self, item_id: int) -> SimItem:
        """The item with id ``item_id``."""
        return self.segmentation.item(item_id)

    # ------------------------------------------------------------------ lifetime
    def _check_open(self) -> None:
        if self._closed:
            raise FiascoError("this RobotSim is closed")

    def close(self) -> None:
        """Free the renderers' GL contexts (safe to call twice; also done at exit)."""
        if self._closed:
            return
        self._closed = True
        if self._pool is not None:
            self._pool.close()
        _LIVE_SIMS.discard(self)

    def __enter__(self) -> RobotSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
