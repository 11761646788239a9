"""Task files: loading by name or path, overrides, and clear errors naming the bad key."""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import pytest

from fiasco_sim import task as task_module
from fiasco_sim.errors import ConfigError, FiascoError
from fiasco_sim.settings import GROCERY_ENV, TASKS_DIR
from fiasco_sim.sim.config import SimConfig
from fiasco_sim.task import SECTIONS, Task, load_task, task_from_mapping
from fiasco_sim.world import WorldConfig

TASKS = ["store_procedural", "store_grocery", "lab_procedural", "lab_grocery"]


@pytest.fixture
def with_grocery(grocery_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(GROCERY_ENV, str(grocery_path))
    return grocery_path


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "task.toml"
    path.write_text(text)
    return path


def test_task_files_exist():
    assert {p.stem for p in TASKS_DIR.glob("*.toml")} >= set(
        TASKS
    )  # a superset: more tasks may exist


@pytest.mark.parametrize("name", ["store_procedural", "lab_procedural"])
def test_procedural_tasks_load(name: str):
    task = load_task(name)
    assert isinstance(task, Task) and task.name == name
    assert isinstance(task.world, WorldConfig) and isinstance(task.sim, SimConfig)
    assert task.world.texture_source == "procedural"
    assert task.world.layout == name.split("_")[0]
    assert task.path == TASKS_DIR / f"{name}.toml"


@pytest.mark.grocery
@pytest.mark.parametrize("name", ["store_grocery", "lab_grocery"])
def test_grocery_tasks_load(name: str, with_grocery: Path):
    task = load_task(name)
    assert task.world.texture_source == "grocery"


def test_load_by_path_and_overrides(tmp_path: Path):
    path = _write(tmp_path, '[world]\nlayout = "lab"\nclass_subset = "produce"\nn_classes = 10\n')
    task = load_task(str(path), ["world.seed=7", "sim.range_noise=0.01"])
    assert task.world.seed == 7 and task.sim.range_noise == pytest.approx(0.01)
    assert task.world.n_classes == 10 and task.name == "task"


def test_absent_sections_take_defaults(tmp_path: Path):
    task = load_task(str(_write(tmp_path, '[world]\nlayout = "store"\n')))
    assert task.world == WorldConfig() and task.sim == SimConfig()


@pytest.mark.parametrize(
    "text",
    [
        "",
        "\n# nothing yet\n",
        'name = "x"\ndescription = "y"\n',
        "[world]\n[sim]\n",
        'name = "x"\n[protocol]\n',
    ],
)
def test_task_file_that_sets_nothing_is_an_error(tmp_path: Path, text: str):
    with pytest.raises(ConfigError, match="sets nothing") as info:
        load_task(str(_write(tmp_path, text)), ["world.seed=3"])
    assert "\n" not in str(info.value) and "task.toml" in str(info.value)


def test_to_dict_round_trips_and_pickles():
    task = load_task("lab_procedural")
    data = task.to_dict()
    assert data["world"]["layout"] == "lab" and data["name"] == "lab_procedural"
    again = task_from_mapping({k: v for k, v in data.items()}, name=task.name)
    assert again.world == task.world and again.sim == task.sim
    assert pickle.loads(pickle.dumps(task)).world == task.world
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.name = "x"  # type: ignore[misc]


def test_registry_takes_new_sections(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    @dataclasses.dataclass(frozen=True)
    class Demo:
        mode: str = "a"

    monkeypatch.setitem(SECTIONS, "demo", Demo)
    task = load_task(str(_write(tmp_path, '[demo]\nmode = "b"\n')))
    assert task.demo == Demo("b") and task.section("demo").mode == "b"
    assert load_task(str(_write(tmp_path, "[sim]\nrange_noise = 0.01\n"))).demo == Demo()


@pytest.mark.parametrize(
    "text, key",
    [
        ('[world]\nlayout = "mall"\n', "world.layout"),
        ("[world]\nn_classes = 200\nn_containers = 120\n", "world.n_classes"),
        ('[world]\nn_containers = "many"\n', "world.n_containers"),
        ("[world]\nitems_per_container = [9, 5]\n", "world.items_per_container"),
        ("[world]\nitems_per_container = 5\n", "world.items_per_container"),
        ("[world]\ncloth = 1\n", "world.cloth"),
        ("[world]\nn_colours = 3\n", "world.n_colours"),
        ("[sim]\ntimestep = -1\n", "sim.timestep"),
        ("[camera]\ncrop_width = 16\n", "camera.crop_width"),
        ("[camera]\ncrop_height = 640.5\n", "camera.crop_height"),
        ("[camera]\ncrop_padding = 2.5\n", "camera.crop_padding"),
        ('[camera]\ninference = "onnx"\n', "camera.inference"),
        ("[wrold]\nlayout = 'lab'\n", "wrold"),
        ("speed = 3\n", "speed"),
        ('[world]\nclasses = ["Not-A-Class", "Other"]\n', "world.classes"),
        (
            '[world]\nlayout = "lab"\nn_classes = 60\nclass_subset = "produce"\nn_tables = 2\n',
            "world.n_tables",
        ),
        ("[world]\nitems_per_container = [12, 12]\n", "world.items_per_container"),
    ],
)
def test_bad_task_files_name_the_key(tmp_path: Path, text: str, key: str):
    with pytest.raises(ConfigError) as info:
        load_task(str(_write(tmp_path, text)))
    message = str(info.value)
    assert key in message and "\n" not in message


def test_missing_grocery_directory_names_the_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv(GROCERY_ENV, str(tmp_path / "absent"))
    with pytest.raises(ConfigError, match=r"world\.grocery_root: .*not found"):
        load_task("store_grocery")
    monkeypatch.delenv(GROCERY_ENV)
    with pytest.raises(ConfigError, match=r"world\.grocery_root: .*not set"):
        load_task("lab_grocery")
    path = _write(
        tmp_path, f'[world]\ntexture_source = "grocery"\ngrocery_root = "{tmp_path / "nope"}"\n'
    )
    with pytest.raises(ConfigError, match="world.grocery_root"):
        load_task(str(path))


def test_unknown_task_name_and_bad_files(tmp_path: Path):
    with pytest.raises(ConfigError, match="unknown task 'no_such_task'"):
        load_task("no_such_task")
    with pytest.raises(FiascoError, match="not found"):
        load_task(str(tmp_path / "missing.toml"))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_task(str(_write(tmp_path, "[world\n")))
    with pytest.raises(ConfigError, match="--set"):
        load_task("lab_procedural", ["world.seed"])


def test_task_module_has_no_mujoco_import():
    """Validating a task must not pay for MuJoCo (nor torch): the scene builder is imported lazily.
    A fresh interpreter loads and validates the main job's task, resources included."""
    import subprocess
    import sys

    code = (
        "import sys; from fiasco_sim.task import load_task; load_task('store_procedural'); "
        "print([m for m in ('mujoco', 'dm_control', 'torch') if m in sys.modules])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout.strip() == "[]"
    assert task_module.load_task is load_task  # fiasco_sim.task re-exports experiment/task.py


def test_overrides_are_data_parsed_once_and_rendered_once() -> None:
    """--set text is parsed at the edge (Override.parse); values from code become the same data
    and the same record text (Override.of, the one toml_value)."""
    import numpy as np

    from fiasco_sim.config import Override, apply_overrides, as_overrides, toml_value

    parsed = Override.parse("navigation.mode=astar")  # a bare word is a string
    assert (parsed.path, parsed.value, parsed.text) == (
        ("navigation", "mode"),
        "astar",
        "navigation.mode=astar",
    )
    for text, value in (
        ("protocol.n_intervals=2", np.int64(2)),
        ("sim.timestep=0.02", np.float64(0.02)),
        ("protocol.line_of_sight=false", np.bool_(False)),
        ("world.start=[1, 2.5, 0]", (1, 2.5, 0)),
        ('learner.acs="uniform"', "uniform"),
    ):
        made = Override.of(text.split("=")[0], value)
        assert made.text == text and made.value == Override.parse(text).value, text
        assert type(made.value) is type(Override.parse(text).value)
    assert toml_value('say "hi"') == '"say \\"hi\\""'
    assert as_overrides(["a.b=1", parsed]) == (Override(("a", "b"), 1, "a.b=1"), parsed)
    assert apply_overrides({"a": {"c": 0}}, as_overrides(["a.b=1"])) == {"a": {"c": 0, "b": 1}}
    with pytest.raises(ConfigError, match="cannot be None"):
        Override.of("a.b", None)
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        as_overrides(["a.b"])
    with pytest.raises(ConfigError, match="a is not a table"):
        apply_overrides({"a": 3}, as_overrides(["a.b=1"]))


def test_camera_pixel_thresholds_scale_with_the_render_area():
    """Thresholds are stated at 640 x 480: a quarter of the pixels at 320 x 240, so both
    resolutions crop an item from the same poses."""
    from fiasco_sim.perception.config import CameraConfig

    assert CameraConfig().scaled_pixels(240) == 240
    assert CameraConfig(crop_width=320, crop_height=240).scaled_pixels(240) == 60
    assert CameraConfig(crop_width=960, crop_height=720).scaled_pixels(200) == 450
    assert CameraConfig(crop_width=32, crop_height=32).scaled_pixels(1) == 1
