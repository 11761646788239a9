"""Named handles into the robot's part of a compiled scene (robosuite's ``_setup_references``).

:class:`RobotReferences` finds the robot's name prefix (``robot/`` in a composed scene) and
resolves, once, the ids and addresses every component needs: the planar base's joints and
actuators, the head and arm joints, the base body and the bodies below it, which geoms are
the robot's and which are obstacles. Components take names *without* the prefix and ask
:meth:`RobotReferences.id` (or the named readers) for ids, so nothing outside this module
spells the prefix.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from fiasco_sim.errors import FiascoError

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "elbow")
ARM_SIDES = ("left", "right")
ACTUATED_JOINTS = ("head_pan", "head_tilt") + tuple(
    f"{side}_{j}" for side in ARM_SIDES for j in ARM_JOINTS
)


def find_prefix(model: mujoco.MjModel) -> str:
    """The name prefix of the scene's one robot (the joint ``<prefix>base_x``)."""
    joint_names = [model.joint(i).name for i in range(model.njnt)]
    prefixes = [n[: -len("base_x")] for n in joint_names if n.endswith("base_x")]
    if len(prefixes) != 1:
        raise FiascoError(
            "the scene must contain exactly one robot (a joint named '<prefix>base_x')"
        )
    return prefixes[0]


@dataclass(frozen=True, eq=False)
class RobotReferences:
    """Ids and addresses of the robot in one model. Build with :meth:`resolve`.

    ``base_qpos`` / ``base_dof`` / ``base_act``: the planar base joints' qpos and dof
    addresses and velocity actuators, in (x, y, yaw) order; ``joint_qpos`` / ``joint_dof`` /
    ``actuator``: per actuated joint (:data:`ACTUATED_JOINTS`); ``robot_geom``: geoms of the
    base's subtree that collide; ``obstacle_geom``: colliding geoms of static bodies except
    planes (items are taken out by the simulator); ``frame_xy`` / ``frame_yaw``: world pose
    of the base frame when the planar joints are zero.
    """

    model: mujoco.MjModel
    prefix: str
    base_qpos: tuple[int, int, int]
    base_dof: tuple[int, int, int]
    base_act: tuple[int, int, int]
    joint_qpos: dict[str, int]
    joint_dof: dict[str, int]
    actuator: dict[str, int]
    base_body: int
    robot_bodies: np.ndarray
    robot_geom: np.ndarray
    obstacle_geom: np.ndarray
    frame_xy: np.ndarray
    frame_yaw: float
    shoulder_offset: dict[str, np.ndarray]
    shoulder_height: dict[str, float]

    @classmethod
    def resolve(cls, model: mujoco.MjModel) -> RobotReferences:
        """Find the robot in ``model``; a missing part is a one-line error naming it."""
        prefix = find_prefix(model)

        def id_of(kind: mujoco.mjtObj, name: str) -> int:
            return _lookup(model, prefix, kind, name)

        J, A, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_BODY
        base_joints = [id_of(J, n) for n in ("base_x", "base_y", "base_yaw")]
        base_act = tuple(id_of(A, n) for n in ("base_vx", "base_vy", "base_wz"))
        joint_qpos: dict[str, int] = {}
        joint_dof: dict[str, int] = {}
        actuator: dict[str, int] = {}
        for name in ACTUATED_JOINTS:
            joint = id_of(J, name)
            joint_qpos[name] = int(model.jnt_qposadr[joint])
            joint_dof[name] = int(model.jnt_dofadr[joint])
            actuator[name] = id_of(A, name)
        base_body = id_of(B, "base")
        in_robot = np.zeros(model.nbody, dtype=bool)  # the base's subtree
        in_robot[base_body] = True
        for b in range(base_body + 1, model.nbody):
            in_robot[b] = in_robot[model.body_parentid[b]]
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        static = model.body_weldid[model.geom_bodyid] == 0
        base_qpos = tuple(int(model.jnt_qposadr[j]) for j in base_joints)
        # World pose of the base frame when its planar joints are zero.
        scratch = mujoco.MjData(model)
        scratch.qpos[:] = model.qpos0
        scratch.qpos[list(base_qpos)] = 0.0
        mujoco.mj_kinematics(model, scratch)
        xmat = scratch.xmat[base_body].reshape(3, 3)
        offsets = {side: model.body_pos[id_of(B, f"{side}_upper_arm")].copy() for side in ARM_SIDES}
        base_z = scratch.xpos[base_body][2]
        return cls(
            model=model,
            prefix=prefix,
            base_qpos=base_qpos,  # type: ignore[arg-type]
            base_dof=tuple(int(model.jnt_dofadr[j]) for j in base_joints),  # type: ignore[arg-type]
            base_act=base_act,  # type: ignore[arg-type]
            joint_qpos=joint_qpos,
            joint_dof=joint_dof,
            actuator=actuator,
            base_body=base_body,
            robot_bodies=in_robot,
            robot_geom=in_robot[model.geom_bodyid] & collides,
            obstacle_geom=static & collides & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE),
            frame_xy=scratch.xpos[base_body][:2].copy(),
            frame_yaw=math.atan2(xmat[1, 0], xmat[0, 0]),
            shoulder_offset=offsets,
            shoulder_height={s: base_z + off[2] for s, off in offsets.items()},
        )

    # ------------------------------------------------------------------ named readers
    def id(self, kind: mujoco.mjtObj, name: str) -> int:
        """Id of the robot's object ``name`` (without the prefix) of ``kind``."""
        return _lookup(self.model, self.prefix, kind, name)

    def body_id(self, name: str) -> int:
        """Id of the robot body ``name`` (e.g. ``"head"``, ``"base"``)."""
        return self.id(mujoco.mjtObj.mjOBJ_BODY, name)

    def site_id(self, name: str) -> int:
        """Id of the robot site ``name`` (e.g. ``"left_hand"``)."""
        return self.id(mujoco.mjtObj.mjOBJ_SITE, name)

    def camera_id(self, name: str) -> int:
        """Id of the robot camera ``name`` (e.g. ``"head_camera"``)."""
        return self.id(mujoco.mjtObj.mjOBJ_CAMERA, name)

    def sensor_id(self, name: str) -> int:
        """Id of the robot sensor ``name`` (e.g. ``"range_00"``)."""
        return self.id(mujoco.mjtObj.mjOBJ_SENSOR, name)


def _lookup(model: mujoco.MjModel, prefix: str, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, prefix + name)
    if index < 0:
        raise FiascoError(f"the scene has no robot {kind.name[6:].lower()} named {prefix + name!r}")
    return index
