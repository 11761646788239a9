"""Bad input a new user would try: caught before any work, one line, exit status 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fiasco_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "file.txt"
    path.write_text("keep me")
    return path


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the expensive step of every command fail loudly: a bad output location must be
    refused before it is reached."""
    import fiasco_sim.commands.scene as scene_command
    import fiasco_sim.experiment.fscil as fscil
    import fiasco_sim.experiment.runner as runner
    import fiasco_sim.experiment.sweep as sweep

    def work(*_args, **_kwargs):
        raise AssertionError("the command started its work before checking its output location")

    monkeypatch.setattr(runner, "run_episode", work)
    monkeypatch.setattr(sweep, "run_sweep", work)
    monkeypatch.setattr(fscil, "run_benchmark", work)
    monkeypatch.setattr(scene_command, "_build", work)


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("fiasco-sim: error: ") and "\n" not in err, err
    return err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "lab_procedural", "--quiet", "--out", "{file}/x"],
        ["run", "lab_procedural", "--quiet", "--out", "{file}/x/y"],
        ["run", "lab_procedural", "--quiet", "--out", "{file}"],
        ["run", "lab_procedural", "--quiet", "--video", "{file}/v.mp4"],
        ["sweep", "lab_procedural", "--quiet", "--seeds", "1", "--out", "{file}/x"],
        ["fscil", "--out", "{file}/x"],
        ["report", "{file}/x"],
        ["scene", "render", "lab_procedural", "--out", "{file}/x.png"],
        ["scene", "export", "lab_procedural", "{file}/x"],
        ["detector", "train", "--out", "{file}/weights.pt"],
        ["detector", "eval", "--detector", "oracle", "--json", "{file}/m.json"],
    ],
)
def test_output_under_a_file_is_refused_before_any_work(a_file, no_work, capsys, argv) -> None:
    rc = main([a.replace("{file}", str(a_file)) for a in argv])
    err = _one_line_error(capsys)
    assert rc == 2
    assert f"'{a_file}' exists and is not a directory" in err
    assert a_file.read_text() == "keep me" and [p.name for p in a_file.parent.iterdir()] == [
        "file.txt"
    ]


def test_run_output_directory_is_checked_with_the_default_name_too(
    tmp_path, no_work, capsys, monkeypatch
) -> None:
    (tmp_path / "runs").write_text("not a directory")
    monkeypatch.chdir(tmp_path)
    assert main(["run", "lab_procedural", "--quiet"]) == 2
    assert "'runs' exists and is not a directory" in _one_line_error(capsys)


def _cli(*argv: str, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.run(
        [sys.executable, "-m", "fiasco_sim.cli", *argv],
        capture_output=True,
        text=True,
        env=environ,
        timeout=300,
    )


def test_unknown_mujoco_gl_is_one_line_naming_the_allowed_values(tmp_path) -> None:
    out = tmp_path / "x.png"
    done = _cli("scene", "render", "lab_procedural", "--out", str(out), MUJOCO_GL="nonsense")
    err = done.stderr.strip()
    assert done.returncode == 2, done.stderr
    assert err.startswith("fiasco-sim: error: MUJOCO_GL='nonsense'") and "\n" not in err, err
    assert all(name in err for name in ("egl", "osmesa", "glfw"))
    assert not out.exists()


@pytest.mark.parametrize("text", ["", 'name = "mine"\n[world]\n'])
def test_task_file_that_sets_nothing_exits_2(tmp_path, no_work, capsys, text) -> None:
    task = tmp_path / "empty.toml"
    task.write_text(text)
    assert main(["run", str(task), "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = _one_line_error(capsys)
    assert "empty.toml sets nothing" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "setting",
    [
        "camera.crop_width=16",
        "camera.crop_height=0",
        "camera.crop_padding=-0.1",
        "camera.zoom=2",
        'camera.inference="jit"',
    ],
)
def test_bad_camera_setting_is_one_line_naming_it(tmp_path, capsys, setting) -> None:
    out = tmp_path / "out"
    rc = main(
        ["run", "lab_procedural", "--source", "camera", "--out", str(out), "--quiet"]
        + ["--set", setting]
    )
    assert rc == 2 and setting.split("=")[0] in _one_line_error(capsys)
    assert not out.exists()
