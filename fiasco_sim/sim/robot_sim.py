"""``RobotSim``: the robot in a MuJoCo scene — physics stepping, sensors and cameras.

The robot is ``models/robot/robot.xml`` (its header documents the joint, actuator, site and
camera names); in a composed scene its names carry a prefix such as ``robot/``, which is
found automatically. Conventions:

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
from typing import Any, Literal

import mujoco
import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.seeding import derive_rng
from fiasco_sim.sim.config import SimConfig
from fiasco_sim.sim.items import SimItem, geom_lookup, resolve_items
from fiasco_sim.sim.odometry import Odometry
from fiasco_sim.sim.portals import PortalCuller, rooms_from_scene
from fiasco_sim.sim.rendering import RendererPool, scene_option

RenderKind = Literal["rgb", "depth", "segmentation"]
ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "elbow")
N_RANGE_BEAMS = 60
TOP_VIEW_AMBIENT = 0.45  # headlight of the top-down map view (see render_top)
TOP_VIEW_DIFFUSE = 0.15
CULLED_GROUP = 5  # a geom group no view shows; geoms outside the head camera's frustum go here

_LIVE_SIMS: weakref.WeakSet[RobotSim] = weakref.WeakSet()


@atexit.register
def _close_live_sims() -> None:
    # Free GL contexts before the interpreter tears down EGL (no tracebacks at exit).
    for sim in list(_LIVE_SIMS):
        sim.close()


def _compile_fused(scene: Any) -> mujoco.MjModel:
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


def _unpack_scene(scene: Any, fuse_static: bool) -> tuple[mujoco.MjModel, Any, list[Any], Any, Any, list[Any]]:
    """``(model, keep_alive, item records, layout bounds, start pose, buildings)`` of a scene.

    ``scene`` is a compiled ``mujoco.MjModel`` or a world scene with ``compile()`` (returning
    an ``MjModel`` or a ``dm_control.mjcf.Physics``; a scene with ``to_xml()`` and
    ``assets()`` is compiled here, with static bodies fused when ``fuse_static``) and metadata
    attributes ``items``, ``bounds``, ``start_pose`` and ``buildings`` (rooms with doorways,
    used to skip geoms hidden behind walls when rendering).
    """
    if isinstance(scene, mujoco.MjModel):
        return scene, None, [], None, None, []
    compile_fn = getattr(scene, "compile", None)
    if not callable(compile_fn):
        raise FiascoError(f"RobotSim needs a mujoco.MjModel or a scene with compile(), got {type(scene).__name__}")
    if fuse_static and callable(getattr(scene, "to_xml", None)) and callable(getattr(scene, "assets", None)):
        compiled = _compile_fused(scene)
    else:
        compiled = compile_fn()
    keep = compiled
    if isinstance(compiled, mujoco.MjModel):
        model = compiled
    elif hasattr(compiled, "model") and hasattr(compiled.model, "ptr"):
        model = compiled.model.ptr
    else:
        raise FiascoError(f"scene.compile() returned {type(compiled).__name__}, not a MuJoCo model")
    records = list(getattr(scene, "items", None) or [])
    bounds = getattr(scene, "bounds", None)
    if bounds is None:
        bounds = getattr(scene, "layout_bounds", None)
    start = getattr(scene, "start_pose", None)
    return model, keep, records, bounds, start, list(getattr(scene, "buildings", None) or [])


def _as_pose(pose: Any) -> tuple[float, float, float] | None:
    if pose is None:
        return None
    values = [pose[k] for k in ("x", "y", "yaw")] if isinstance(pose, dict) else list(np.asarray(pose, float).ravel())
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

    def __init__(self, scene: Any, config: SimConfig | None = None, seed: int = 0,
                 items: Iterable[Any] | None = None) -> None:
        self._closed = True  # until the renderers exist: close() / __del__ have nothing to free
        self._pool: RendererPool | None = None
        self.config = config if config is not None else SimConfig()
        self.config.validate("sim")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise FiascoError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        self.model, self._keep_alive, records, bounds, start, buildings = _unpack_scene(scene, self.config.fuse_static)
        self._rooms = rooms_from_scene(buildings)
        self._portals: PortalCuller | None = None
        if items is not None:
            records = list(items)
        model = self.model
        model.opt.timestep = self.config.timestep
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        # MuJoCo's sensor stage (60 rangefinder rays against every geom) never runs:
        # range_scan casts the same rays itself when asked.
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.data = mujoco.MjData(model)
        self._resolve_robot()
        self._camera_id = self._id(mujoco.mjtObj.mjOBJ_CAMERA, "head_camera")
        model.cam_fovy[self._camera_id] = self.config.head_fovy
        extent = max(float(model.stat.extent), 1e-6)
        model.vis.map.znear = self.config.znear / extent
        self.items: list[SimItem] = resolve_items(model, records)
        self._item_of_geom, self._class_of_geom = geom_lookup(model.ngeom, self.items)
        self._obstacle_geom &= self._item_of_geom[:-1] < 0  # bumping an item is not a collision
        self._item_index = {item.id: i for i, item in enumerate(self.items)}
        self._item_geom = np.array([item.geom_ids[0] for item in self.items], dtype=np.int64)
        self._bounds = self._layout_bounds(bounds)
        self._start = _as_pose(start)
        self._pool = RendererPool(model, video_offsamples=self.config.video_offsamples,
                                  video_shadows=self.config.video_shadows,
                                  video_reflections=self.config.video_reflections)
        self._closed = False
        self._top_camera = mujoco.MjvCamera()
        self.frustum_culling = True
        """Skip geoms outside the head camera's view when rendering it (same pixels, faster)."""
        # Sensor rays and other debug drawings stay out of every image.
        self._scene_option = scene_option(mjVIS_RANGEFINDER=0)
        _LIVE_SIMS.add(self)
        self.reset()

    @classmethod
    def from_task(cls, task: Any, seed: int | None = None) -> RobotSim:
        """Build the task's scene (``fiasco_sim.world.build_scene``) and a sim on it.

        ``seed`` (default: the world's seed) seeds both the layout and the sim's noise streams.
        """
        from fiasco_sim.world import build_scene

        scene = build_scene(task.world, seed=seed)
        sim_config = getattr(task, "sim", None) or SimConfig()
        return cls(scene, sim_config, seed=int(scene.seed if seed is None else seed))

    # ------------------------------------------------------------------ model lookups
    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        index = mujoco.mj_name2id(self.model, kind, self._prefix + name)
        if index < 0:
            raise FiascoError(f"the scene has no robot {kind.name[6:].lower()} named {self._prefix + name!r}")
        return index

    def _resolve_robot(self) -> None:
        model = self.model
        joint_names = [model.joint(i).name for i in range(model.njnt)]
        prefixes = [n[: -len("base_x")] for n in joint_names if n.endswith("base_x")]
        if len(prefixes) != 1:
            raise FiascoError("the scene must contain exactly one robot (a joint named '<prefix>base_x')")
        self._prefix = prefixes[0]
        J, A = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
        base_joints = [self._id(J, n) for n in ("base_x", "base_y", "base_yaw")]
        self._base_qpos = [int(model.jnt_qposadr[j]) for j in base_joints]
        self._base_dof = [int(model.jnt_dofadr[j]) for j in base_joints]
        self._base_act = [self._id(A, n) for n in ("base_vx", "base_vy", "base_wz")]
        self._joint_qpos: dict[str, int] = {}
        self._joint_dof: dict[str, int] = {}
        self._act: dict[str, int] = {}
        names = ["head_pan", "head_tilt"] + [f"{side}_{j}" for side in ("left", "right") for j in ARM_JOINTS]
        for name in names:
            joint = self._id(J, name)
            self._joint_qpos[name] = int(model.jnt_qposadr[joint])
            self._joint_dof[name] = int(model.jnt_dofadr[joint])
            self._act[name] = self._id(A, name)
        self._base_body = self._id(mujoco.mjtObj.mjOBJ_BODY, "base")
        # Bodies of the robot: the base's subtree.
        in_robot = np.zeros(model.nbody, dtype=bool)
        in_robot[self._base_body] = True
        for b in range(self._base_body + 1, model.nbody):
            in_robot[b] = in_robot[model.body_parentid[b]]
        self._robot_bodies = in_robot
        self._robot_geom = in_robot[model.geom_bodyid] & ((model.geom_contype != 0) | (model.geom_conaffinity != 0))
        static = model.body_weldid[model.geom_bodyid] == 0
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self._obstacle_geom = static & collides & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
        self._cullable = (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE) & (model.geom_rbound > 0)
        # Range sensors: the rangefinders on the robot's range_NN sites.
        S = mujoco.mjtObj.mjOBJ_SENSOR
        sensors = [self._id(S, f"range_{i:02d}") for i in range(N_RANGE_BEAMS)]
        if any(model.sensor_type[s] != mujoco.mjtSensor.mjSENS_RANGEFINDER for s in sensors):
            raise FiascoError("robot sensors range_00..range_59 must be rangefinders")
        angles = []
        for s in sensors:
            site = model.sensor_objid[s]
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, model.site_quat[site])
            zaxis = mat.reshape(3, 3)[:, 2]
            angles.append(math.atan2(zaxis[1], zaxis[0]))
        self._range_angles = np.array(angles)
        # The scan is cast with one mj_multiRay from the shared beam origin, with geoms beyond
        # range_max culled: the rangefinders' readings (same exclusions: the site's body) at a
        # fraction of their cost in a large scene (they test every geom, one ray at a time).
        self._range_sites = np.array([model.sensor_objid[s] for s in sensors])
        bodies = set(model.site_bodyid[self._range_sites].tolist())
        if len(bodies) != 1 or np.ptp(model.site_pos[self._range_sites], axis=0).max() > 1e-9:
            raise FiascoError("robot range sites range_00..range_59 must share one body and one origin")
        self._range_body = bodies.pop()
        self._ray_geomid = np.zeros(N_RANGE_BEAMS, dtype=np.int32)
        self._ray_dist = np.zeros(N_RANGE_BEAMS)
        # World pose of the base frame when its planar joints are zero.
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = model.qpos0
        scratch.qpos[self._base_qpos] = 0.0
        mujoco.mj_kinematics(model, scratch)
        xmat = scratch.xmat[self._base_body].reshape(3, 3)
        self._frame_xy = scratch.xpos[self._base_body][:2].copy()
        self._frame_yaw = math.atan2(xmat[1, 0], xmat[0, 0])
        self._shoulder_offset = {
            side: model.body_pos[self._id(mujoco.mjtObj.mjOBJ_BODY, f"{side}_upper_arm")].copy()
            for side in ("left", "right")
        }
        base_z = scratch.xpos[self._base_body][2]
        self._shoulder_height = {s: base_z + off[2] for s, off in self._shoulder_offset.items()}

    def _layout_bounds(self, bounds: Any) -> np.ndarray:
        """``[xmin, ymin, xmax, ymax]`` of the layout (metadata, else static geoms' extent)."""
        if bounds is not None:
            b = np.asarray(bounds, dtype=float).ravel()
            if b.size == 4 and np.all(np.isfinite(b)) and b[2] > b[0] and b[3] > b[1]:
                return b
            raise FiascoError(f"scene layout bounds must be [xmin, ymin, xmax, ymax], got {bounds!r}")
        model, data = self.model, mujoco.MjData(self.model)
        mujoco.mj_kinematics(model, data)
        solid = np.nonzero(model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)[0]
        if solid.size == 0:
            return np.array([-5.0, -5.0, 5.0, 5.0])
        centers = data.geom_xpos[solid, :2]
        radius = model.geom_rbound[solid][:, None]
        lo, hi = (centers - radius).min(0), (centers + radius).max(0)
        return np.array([lo[0], lo[1], hi[0], hi[1]])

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
        self._odometry = Odometry(cfg.odometry_translation_noise, cfg.odometry_heading_noise,
                                  cfg.odometry_rotation_noise, derive_rng(self.seed, "sim", "odometry"))
        self._range_rng = derive_rng(self.seed, "sim", "range")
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
        c, s = math.cos(self._frame_yaw), math.sin(self._frame_yaw)
        dx, dy = x - self._frame_xy[0], y - self._frame_xy[1]
        data.qpos[self._base_qpos[0]] = c * dx + s * dy
        data.qpos[self._base_qpos[1]] = -s * dx + c * dy
        data.qpos[self._base_qpos[2]] = wrap_angle(yaw - self._frame_yaw)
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
        c, s = math.cos(self._frame_yaw), math.sin(self._frame_yaw)
        return (self._frame_xy[0] + c * qx - s * qy, self._frame_xy[1] + s * qx + c * qy,
                wrap_angle(self._frame_yaw + qyaw))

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
        q = self.data.qpos
        return np.array([q[self._joint_qpos["head_pan"]], q[self._joint_qpos["head_tilt"]]])

    def _set_joints(self, targets: dict[str, float], instant: bool) -> None:
        self._check_open()
        model, data = self.model, self.data
        for name, value in targets.items():
            act = self._act[name]
            lo, hi = model.actuator_ctrlrange[act]
            value = min(max(value, lo), hi)
            data.ctrl[act] = value
            if instant:
                data.qpos[self._joint_qpos[name]] = value
                data.qvel[self._joint_dof[name]] = 0.0
        if instant:
            mujoco.mj_forward(model, data)
            self._kinematics_time = data.time

    def point_at(self, xyz: Sequence[float], arm: Literal["auto", "left", "right"] = "auto",
                 instant: bool = False) -> str:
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
        offset = self._shoulder_offset[side]
        d = np.array([local[0] - offset[0], local[1] - offset[1], target[2] - self._shoulder_height[side]])
        norm = np.linalg.norm(d)
        if norm < 1e-9:
            raise FiascoError("point_at: the target is at the shoulder")
        d /= norm
        # Arm direction with pitch p (about -y) then roll r (about x): (sin p cos r, sin r, -cos p cos r).
        roll = math.asin(max(-1.0, min(1.0, d[1])))
        pitch = math.atan2(d[0], -d[2])
        self._set_joints({f"{side}_shoulder_pitch": pitch, f"{side}_shoulder_roll": roll,
                          f"{side}_elbow": 0.0}, instant)
        return side

    def hand_position(self, side: Literal["left", "right"]) -> np.ndarray:
        """World position of a hand's finger tip."""
        if side not in ("left", "right"):
            raise FiascoError(f"hand_position: side must be 'left' or 'right', got {side!r}")
        self._refresh_kinematics()
        return self.data.site_xpos[self._id(mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand")].copy()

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
        rmax = self.config.range_max
        origin = self.data.site_xpos[self._range_sites[0]].copy()
        beams = self.data.site_xmat[self._range_sites][:, 2::3].ravel()  # each site's z axis
        mujoco.mj_multiRay(self.model, self.data, origin, beams, None, 1, self._range_body,
                           self._ray_geomid, self._ray_dist, None, N_RANGE_BEAMS, rmax)
        raw = self._ray_dist.copy()
        hit = raw >= 0
        distances = np.where(hit, raw, rmax)
        if self.config.range_noise > 0:
            noise = self._range_rng.standard_normal(distances.size) * self.config.range_noise
            distances = np.where(hit & (raw < rmax), distances + noise, distances)
        return np.clip(distances, 0.0, rmax), self._range_angles.copy()

    def item_poses(self) -> np.ndarray:
        """``(n_items, 7)``: centre and orientation quaternion (w, x, y, z) of each item's
        main (first) geom, in ``items`` order."""
        self._check_open()
        self._refresh_kinematics()
        out = np.zeros((len(self.items), 7))
        out[:, :3] = self.data.geom_xpos[self._item_geom]
        for row, geom in zip(out, self._item_geom, strict=True):
            mujoco.mju_mat2Quat(row[3:], self.data.geom_xmat[geom])
        return out

    def item_positions(self) -> np.ndarray:
        """``(n_items, 3)``: centre of each item's main (first) geom, in ``items`` order."""
        self._check_open()
        self._refresh_kinematics()
        return self.data.geom_xpos[self._item_geom].copy()

    # ------------------------------------------------------------------ rendering
    def _size(self, width: int | None, height: int | None, default: tuple[int, int]) -> tuple[int, int]:
        w = default[0] if width is None else width
        h = default[1] if height is None else height
        for name, v in (("width", w), ("height", h)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 4096:
                raise FiascoError(f"render {name} must be an integer between 8 and 4096, got {v!r}")
        return int(w), int(h)

    def render_head(self, width: int | None = None, height: int | None = None,
                    kind: RenderKind = "rgb", quality: Literal["fast", "video"] = "fast") -> np.ndarray:
        """The head camera's view: ``rgb`` uint8 (h, w, 3), ``depth`` float32 metres (h, w),
        or ``segmentation`` int32 geom ids (h, w), -1 where no geom is seen."""
        self._check_open()
        w, h = self._size(width, height, (self.config.camera_width, self.config.camera_height))
        if kind not in ("rgb", "depth", "segmentation"):
            raise FiascoError(f"render kind must be 'rgb', 'depth' or 'segmentation', got {kind!r}")
        self._refresh_kinematics()
        renderer = self._pool.get(w, h, quality)
        model = self.model
        groups = model.geom_group
        saved = groups.copy()
        if self.frustum_culling:
            groups[self._outside_head_view(w, h)] = CULLED_GROUP
        try:
            renderer.update_scene(self.data, camera=self._camera_id, scene_option=self._scene_option)
        finally:
            groups[:] = saved
        return self._render(renderer, kind)

    def _outside_head_view(self, width: int, height: int) -> np.ndarray:
        """Geoms whose bounding sphere lies wholly outside the head camera's view frustum, or
        inside a room the camera sees only through its doorway and outside that view
        (:mod:`fiasco_sim.sim.portals`).

        Software GL pays for every geom drawn, seen or not; skipping these (by moving them to a
        hidden geom group for one update) makes head views several times faster and changes
        no pixel: the tests are conservative (bounding spheres, planes never skipped).
        """
        model, data = self.model, self.data
        cam = self._camera_id
        local = (data.geom_xpos - data.cam_xpos[cam]) @ data.cam_xmat[cam].reshape(3, 3)
        forward = -local[:, 2]
        radius = model.geom_rbound
        half_v = math.radians(float(model.cam_fovy[cam])) / 2
        half_h = math.atan(math.tan(half_v) * width / height)
        outside = (forward < -radius) | (
            np.abs(local[:, 0]) * math.cos(half_h) - forward * math.sin(half_h) > radius) | (
            np.abs(local[:, 1]) * math.cos(half_v) - forward * math.sin(half_v) > radius)
        if self._rooms:
            if self._portals is None:
                static = (model.body_weldid[model.geom_bodyid] == 0) & self._cullable
                self._portals = PortalCuller(self._rooms, data.geom_xpos, radius, static)
            outside |= self._portals.hidden(data.cam_xpos[cam], model.ngeom)
        outside &= self._cullable
        return outside

    @staticmethod
    def _render(renderer: mujoco.Renderer, kind: str) -> np.ndarray:
        if kind == "rgb":
            return renderer.render()
        if kind == "depth":
            renderer.enable_depth_rendering()
            try:
                return renderer.render().astype(np.float32, copy=False)
            finally:
                renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        try:
            seg = renderer.render()
        finally:
            renderer.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def render_top(self, width: int | None = None, height: int | None = None,
                   kind: RenderKind = "rgb", quality: Literal["fast", "video"] = "fast",
                   margin: float = 0.5) -> np.ndarray:
        """Orthographic top-down view of the whole layout (image up = +y, right = +x).

        :meth:`top_view_transform` maps world (x, y) to pixels of this view.
        """
        self._check_open()
        side = self.config.top_size
        w, h = self._size(width, height, (side, side))
        self._refresh_kinematics()
        renderer = self._pool.get(w, h, quality)
        center, span = self._top_frame(w, h, margin)
        cam = self._top_camera
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.orthographic = 1
        cam.lookat[:] = (center[0], center[1], 0.0)
        cam.distance = 30.0
        cam.elevation = -90.0
        cam.azimuth = 90.0
        glob, headlight = self.model.vis.global_, self.model.vis.headlight
        saved = (float(glob.fovy), int(headlight.active), headlight.ambient.copy(),
                 headlight.diffuse.copy(), headlight.specular.copy())
        glob.fovy = span  # an orthographic free camera's fovy is the view height in metres
        # A headlight straight overhead adds to the scene's lights on every horizontal
        # surface: light the map mostly by flat ambient light so it neither washes out nor darkens.
        headlight.active = 1
        headlight.ambient[:] = TOP_VIEW_AMBIENT
        headlight.diffuse[:] = TOP_VIEW_DIFFUSE
        headlight.specular[:] = 0.0
        try:
            renderer.update_scene(self.data, camera=cam, scene_option=self._scene_option)
        finally:
            glob.fovy, headlight.active = saved[0], saved[1]
            headlight.ambient[:], headlight.diffuse[:], headlight.specular[:] = saved[2:]
        return self._render(renderer, kind)

    def _top_frame(self, w: int, h: int, margin: float) -> tuple[np.ndarray, float]:
        xmin, ymin, xmax, ymax = self._bounds
        center = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
        span = max(ymax - ymin, (xmax - xmin) * h / w) + 2 * margin
        return center, float(span)

    def top_view_transform(self, width: int | None = None, height: int | None = None,
                           margin: float = 0.5) -> tuple[np.ndarray, float]:
        """``(origin_xy, pixels_per_metre)`` of :meth:`render_top`: pixel ``(u, v)`` of world
        ``(x, y)`` is ``(u0 + s * x, v0 - s * y)`` with ``origin_xy = (u0, v0)``."""
        side = self.config.top_size
        w, h = self._size(width, height, (side, side))
        center, span = self._top_frame(w, h, margin)
        scale = h / span
        return np.array([w / 2 - scale * center[0], h / 2 + scale * center[1]]), scale

    # ------------------------------------------------------------------ segmentation
    def item_mask(self, seg: np.ndarray) -> np.ndarray:
        """Item ids (int64, -1 for no item) of a segmentation render."""
        seg = self._check_seg(seg)
        return self._item_of_geom[np.where(seg < 0, self.model.ngeom, seg)]

    def class_mask(self, seg: np.ndarray) -> np.ndarray:
        """Class ids (int64, -1 for no item) of a segmentation render."""
        seg = self._check_seg(seg)
        return self._class_of_geom[np.where(seg < 0, self.model.ngeom, seg)]

    def item_at_pixel(self, seg: np.ndarray, u: int, v: int) -> tuple[int, int] | None:
        """``(item id, class id)`` seen at column ``u``, row ``v`` of a segmentation, or None."""
        seg = self._check_seg(seg)
        h, w = seg.shape
        if not (0 <= int(u) < w and 0 <= int(v) < h):
            raise FiascoError(f"pixel ({u}, {v}) is outside the {w}x{h} image")
        geom = int(seg[int(v), int(u)])
        if geom < 0:
            return None
        item = int(self._item_of_geom[geom])
        return None if item < 0 else (item, int(self._class_of_geom[geom]))

    def visible_items(self, seg: np.ndarray, min_pixels: int = 1) -> dict[int, int]:
        """``{item id: pixel count}`` of items with at least ``min_pixels`` pixels in ``seg``."""
        ids = self.item_mask(seg)
        values, counts = np.unique(ids[ids >= 0], return_counts=True)
        return {int(i): int(c) for i, c in zip(values, counts, strict=True) if c >= min_pixels}

    def item(self, item_id: int) -> SimItem:
        """The item with id ``item_id``."""
        try:
            return self.items[self._item_index[int(item_id)]]
        except KeyError as exc:
            raise FiascoError(f"no item with id {item_id} in the scene") from exc

    def _check_seg(self, seg: np.ndarray) -> np.ndarray:
        seg = np.asarray(seg)
        if seg.ndim != 2 or not np.issubdtype(seg.dtype, np.integer):
            raise FiascoError(f"expected a (h, w) integer segmentation render, got {seg.dtype} {seg.shape}")
        if seg.size and seg.max() >= self.model.ngeom:
            raise FiascoError("segmentation holds geom ids this scene does not have")
        return seg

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
