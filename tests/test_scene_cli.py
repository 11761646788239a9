"""``fiasco-sim scene render|export`` and ``fiasco-sim info`` through the CLI entry point."""

from __future__ import annotations

import json

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from fiasco_sim.cli import main


def test_render_head_and_top_png(tmp_path, capsys) -> None:
    out = tmp_path / "head.png"
    assert (
        main(
            [
                "scene",
                "render",
                "lab_procedural",
                "--size",
                "160x120",
                "--out",
                str(out),
                "--container",
                "3",
                "--quality",
                "fast",
            ]
        )
        == 0
    )
    image = iio.imread(out)
    assert image.shape == (120, 160, 3) and image.std() > 10
    top = tmp_path / "top.png"
    assert (
        main(
            [
                "scene",
                "render",
                "lab_procedural",
                "--view",
                "top",
                "--size",
                "100x80",
                "--out",
                str(top),
            ]
        )
        == 0
    )
    assert iio.imread(top).shape == (80, 100, 3)
    seg = tmp_path / "seg.png"
    assert (
        main(
            [
                "scene",
                "render",
                "lab_procedural",
                "--kind",
                "segmentation",
                "--size",
                "64x48",
                "--out",
                str(seg),
                "--head",
                "0,0.3",
            ]
        )
        == 0
    )
    assert len(np.unique(iio.imread(seg).reshape(-1, 3), axis=0)) > 3
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--size", "big"], "--size must be WIDTHxHEIGHT"),
        (["--size", "4x4"], "between 8 and 4096"),
        (["--pose", "1,2"], "--pose expects 3"),
        (["--container", "9999"], "--container must be in"),
        (["--view", "top", "--head", "0,0"], "head view only"),
        (["--set", "world.layout=mall"], "world.layout"),
    ],
)
def test_render_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, message) -> None:
    out = tmp_path / "x.png"
    assert main(["scene", "render", "lab_procedural", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_unknown_task_and_bad_out(tmp_path, capsys) -> None:
    assert main(["scene", "render", "no_such_task", "--out", str(tmp_path / "a.png")]) == 2
    assert "unknown task" in capsys.readouterr().err
    assert main(["scene", "render", "lab_procedural", "--out", str(tmp_path / "a.jpg")]) == 2
    assert ".png" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_export_loads_with_plain_mujoco_and_renders(tmp_path, capsys) -> None:
    out = tmp_path / "lab"
    assert main(["scene", "export", "lab_procedural", str(out)]) == 0
    assert "scene.xml" in capsys.readouterr().out
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    model.vis.quality.offsamples = 0
    renderer = mujoco.Renderer(model, 60, 80)
    try:
        renderer.update_scene(data, camera="robot/head_camera")
        assert renderer.render().std() > 5
    finally:
        renderer.close()


def test_export_into_a_file_path_fails(tmp_path, capsys) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["scene", "export", "lab_procedural", str(target)]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_info_reports_versions_and_gl(capsys) -> None:
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["versions"]["mujoco"] == mujoco.__version__
    assert info["gl"]["backend"] in ("egl", "osmesa", "glfw")
    assert info["gl"]["renderer"]  # a real context answered
    assert info["threads"]["cpu_count"] >= 1
    assert main(["info"]) == 0
    assert "GL renderer" in capsys.readouterr().out
