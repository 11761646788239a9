"""The robot MJCF loads on its own, has the documented interface and steps stably."""

from __future__ import annotations

import mujoco  # conftest imported fiasco_sim.gl first, so MUJOCO_GL is set
import numpy as np
import pytest

from fiasco_sim.settings import MODELS_DIR

ROBOT_XML = MODELS_DIR / "robot" / "robot.xml"


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT_XML))


def test_interface_names(model: mujoco.MjModel) -> None:
    joints = {model.joint(i).name for i in range(model.njnt)}
    assert {
        "base_x",
        "base_y",
        "base_yaw",
        "head_pan",
        "head_tilt",
        "left_shoulder_pitch",
        "left_shoulder_roll",
        "right_shoulder_pitch",
        "right_shoulder_roll",
    } <= joints
    actuators = {model.actuator(i).name for i in range(model.nu)}
    assert {"base_vx", "base_vy", "base_wz", "head_pan", "head_tilt"} <= actuators
    assert model.camera("head_camera").fovy[0] == pytest.approx(60.0)
    rangefinders = [
        i
        for i in range(model.nsensor)
        if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_RANGEFINDER
    ]
    assert len(rangefinders) == 60
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    base = model.geom("base_collision")
    assert base.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and base.size[0] == pytest.approx(0.25)


def test_height_camera_and_beams(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = max(data.geom_xpos[g][2] + model.geom_rbound[g] for g in range(model.ngeom))
    assert 1.1 < top < 1.35
    assert data.cam_xpos[0][2] == pytest.approx(1.15, abs=0.03)
    # Beams: horizontal, 0.3 m high, evenly fanned over 360 degrees.
    sites = [model.sensor_objid[i] for i in range(model.nsensor)]
    z_axes = np.array([data.site_xmat[s].reshape(3, 3)[:, 2] for s in sites])
    assert np.allclose(z_axes[:, 2], 0, atol=1e-9)
    angles = np.unwrap(np.arctan2(z_axes[:, 1], z_axes[:, 0]))
    assert np.allclose(np.diff(angles), 2 * np.pi / 60, atol=1e-6)
    assert np.allclose(data.site_xpos[sites][:, 2], 0.3)


def test_steps_stably_and_tracks_commands(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.ctrl[model.actuator("base_vx").id] = 0.5
    data.ctrl[model.actuator("base_wz").id] = 0.5
    data.ctrl[model.actuator("head_pan").id] = 0.4
    data.ctrl[model.actuator("left_shoulder_pitch").id] = 1.2
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert data.qvel[model.joint("base_x").dofadr[0]] == pytest.approx(0.5, rel=0.02)
    assert data.qvel[model.joint("base_yaw").dofadr[0]] == pytest.approx(0.5, rel=0.02)
    assert data.qpos[model.joint("head_pan").qposadr[0]] == pytest.approx(0.4, abs=0.02)
    assert data.qpos[model.joint("left_shoulder_pitch").qposadr[0]] == pytest.approx(1.2, abs=0.03)
    # The base never touches the floor level: it stays where its planar joints put it.
    assert data.xpos[model.body("base").id][2] == pytest.approx(0.0)


def test_no_self_collision(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qpos[model.joint("left_shoulder_roll").qposadr[0]] = -0.5
    data.qpos[model.joint("right_shoulder_roll").qposadr[0]] = 0.5
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
