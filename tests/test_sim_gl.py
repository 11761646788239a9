"""``fiasco_sim.gl``: the GL backend is chosen before MuJoCo is imported, and reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = (
    "import json, os, warnings\n"
    "warnings.simplefilter('error')\n"
    "import fiasco_sim.gl as gl\n"
    "print(json.dumps({k: os.environ.get(k) for k in "
    "('MUJOCO_GL', 'PYOPENGL_PLATFORM', 'LP_NUM_THREADS')}"
    " | {'backend': gl.BACKEND, 'renderer': gl.gl_info()['renderer']}))\n"
)


def _run(code: str, **env: str | None) -> subprocess.CompletedProcess[str]:
    environ = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "LP_NUM_THREADS")
    }
    environ.update({k: v for k, v in env.items() if v is not None})
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=120
    )


def test_default_backend_is_chosen_and_consistent() -> None:
    out = _run(PROBE, FIASCO_THREADS="1")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["MUJOCO_GL"] in ("egl", "osmesa") and info["backend"] == info["MUJOCO_GL"]
    assert info["PYOPENGL_PLATFORM"] == info["MUJOCO_GL"]
    assert info["LP_NUM_THREADS"] == "1"
    assert info["renderer"]  # a context was really made and answered glGetString
    assert out.stderr == ""


def test_user_choice_is_respected() -> None:
    out = _run(PROBE, MUJOCO_GL="osmesa", LP_NUM_THREADS="2")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["MUJOCO_GL"] == info["PYOPENGL_PLATFORM"] == info["backend"] == "osmesa"
    assert info["LP_NUM_THREADS"] == "2"
    assert info["renderer"]


def test_importing_mujoco_first_warns() -> None:
    out = _run("import mujoco\nimport fiasco_sim.gl\n")
    assert out.returncode == 0
    assert "imported before fiasco_sim.gl" in out.stderr


def test_exit_with_open_renderers_is_clean() -> None:
    code = (
        "from fiasco_sim.sim import RobotSim\n"
        "from fiasco_sim.sim.calibration_scene import calibration_scene\n"
        "kept = RobotSim(calibration_scene(n_items=1))\n"
        "kept.render_head(32, 24); kept.render_top(32, 32, quality='video')\n"
        "dropped = RobotSim(calibration_scene(n_items=1)); "
        "dropped.render_head(32, 24); del dropped\n"
        "print('done')\n"
    )
    out = _run(code, FIASCO_THREADS="1")
    assert out.returncode == 0 and out.stdout.strip() == "done"
    assert out.stderr == ""


def test_missing_egl_library_falls_back_to_osmesa(monkeypatch) -> None:
    import ctypes

    import fiasco_sim.gl as gl

    def no_library(*args, **kwargs):
        raise OSError("libEGL.so.1: cannot open shared object file")

    monkeypatch.setattr(ctypes, "CDLL", no_library)
    assert gl._egl_context_works() is False
    code = (
        "import os, fiasco_sim.gl as gl\n"
        "print(gl.BACKEND, os.environ['MUJOCO_GL'], os.environ['PYOPENGL_PLATFORM'])\n"
    )
    out = _run(code, FIASCO_EGL_LIBRARY="libEGL_does_not_exist.so")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["osmesa", "osmesa", "osmesa"]


def test_torchvision_after_rendering_does_not_crash() -> None:
    """Mesa's LLVM loaded before triton's made ``import torchvision`` segfault (exit -11)."""
    code = (
        "import fiasco_sim.gl\n"
        "import mujoco\n"
        "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
        "r = mujoco.Renderer(m, 8, 8)\n"
        "import torchvision\n"
        "r.close()\n"
        "print('ok')\n"
    )
    out = _run(code, FIASCO_THREADS="1")
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-300:]}"
    assert out.stdout.strip() == "ok"
