"""World: model files, scene builder (store/lab layouts), determinism, export, grocery textures."""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import fiasco_sim.gl  # noqa: F401  (before mujoco)
import mujoco

from fiasco_sim.errors import ConfigError
from fiasco_sim.settings import GROCERY_ENV, MODELS_DIR
from fiasco_sim.task import load_task
from fiasco_sim.world import WorldConfig, build_scene
from fiasco_sim.world.catalog import ItemClass
from fiasco_sim.world.placement import group_classes
from fiasco_sim.world.templates import ITEM_SHAPES, item_template, load_template, wall_dims

MODEL_FILES = sorted(MODELS_DIR.rglob("*.xml"))


@pytest.fixture(scope="module")
def store():
    return build_scene(load_task("store_procedural").world)


@pytest.fixture(scope="module")
def lab():
    return build_scene(load_task("lab_procedural").world)


# ---------------------------------------------------------------- model files


def test_model_files_exist():
    names = {p.relative_to(MODELS_DIR).as_posix() for p in MODEL_FILES}
    for shape in ITEM_SHAPES:
        assert f"items/{shape}.xml" in names
    for furniture in ("table", "shelf", "wall"):
        assert f"furniture/{furniture}.xml" in names


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.relative_to(MODELS_DIR).as_posix())
def test_model_file_loads_and_steps(path: Path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 200)
    assert np.all(np.isfinite(data.qpos))
    if path.parent.name == "items":
        # The item falls 1 mm onto the floor and rests there: its bottom is at its origin.
        z = data.body("item").xpos[2]
        assert -0.005 < z < 0.002, z


@pytest.mark.parametrize("shape", ITEM_SHAPES)
def test_item_templates_match_their_files(shape: str):
    """The builder's geometry is read from the files: sizes agree with what MuJoCo compiles."""
    template = item_template(shape)
    model = mujoco.MjModel.from_xml_path(str(template.path))
    for spec in template.geoms:
        compiled = model.geom(spec.name).size
        assert np.allclose(compiled[: len(spec.size)], spec.size)
    lo, hi = template.bounds()
    assert lo[2] == pytest.approx(0.0, abs=1e-9)  # origin at the bottom


def test_item_sizes_are_realistic():
    assert np.allclose(item_template("box").extent(), [0.07, 0.07, 0.20])
    can = item_template("can").extent()
    assert np.allclose(can, [0.066, 0.066, 0.12])
    assert item_template("fruit_sphere").extent()[0] == pytest.approx(0.08)
    assert 0.2 <= item_template("bottle").extent()[2] <= 0.3
    dims = wall_dims()
    assert dims.door_width == pytest.approx(2.0) and dims.height == pytest.approx(2.5)
    table = load_template("furniture", "table", "table")
    assert table.bounds(("cloth",))[1][2] == pytest.approx(0.75)


# ---------------------------------------------------------------- store


def test_store_has_four_buildings_of_thirty_containers(store):
    assert len(store.buildings) == 4
    per = Counter(c.building for c in store.containers)
    assert sorted(per.values()) == [30, 30, 30, 30]
    assert {c.fine_id for c in store.containers} == {c.fine_id for c in store.classes}
    assert len(store.classes) == 81


def test_store_groups_coarse_categories_into_buildings(store):
    buildings_of = {}
    for c in store.containers:
        buildings_of.setdefault(c.coarse_id, set()).add(c.building)
    assert all(len(b) == 1 for b in buildings_of.values()), buildings_of
    classes_per_building = Counter()
    seen = set()
    for c in store.containers:
        if c.fine_id not in seen:
            seen.add(c.fine_id)
            classes_per_building[c.building] += 1
    biggest_group = max(Counter(c.coarse_id for c in store.classes).values())
    assert max(classes_per_building.values()) - min(classes_per_building.values()) <= biggest_group


def test_group_classes_splits_groups_only_when_needed():
    classes = [ItemClass(i, f"c{i}", i // 5, f"g{i // 5}", "box", 1.0, False) for i in range(20)]
    rng = np.random.default_rng(0)
    groups = group_classes(classes, [5, 5, 5, 5], rng)
    assert sorted(len(g) for g in groups) == [5, 5, 5, 5]
    assert all(len({i // 5 for i in g}) == 1 for g in groups)
    tight = group_classes(classes, [6, 6, 4, 4], rng)
    assert sorted(sum(tight, [])) == list(range(20))
    assert all(len(g) <= cap for g, cap in zip(tight, [6, 6, 4, 4], strict=True))


def test_store_items_stand_on_their_containers(store):
    lo, hi = store.config.items_per_container
    by_id = {c.id: c for c in store.containers}
    for c in store.containers:
        assert lo <= len(c.items) <= hi
    for item in store.items:
        c = by_id[item.container]
        assert item.fine_id == c.fine_id
        assert item.position[2] == pytest.approx(c.position[2], abs=1e-3)
        d = math.hypot(item.position[0] - c.position[0], item.position[1] - c.position[1])
        assert d < 0.56  # within the 1.0 m x 0.5 m top
    tests = sum(i.test for i in store.items)
    assert 0.1 < tests / len(store.items) < 0.3


def test_store_approach_points_face_their_container_in_free_space(store):
    for c in store.containers:
        ax, ay, ayaw = c.approach
        to_c = math.atan2(c.position[1] - ay, c.position[0] - ax)
        assert abs(math.remainder(to_c - ayaw, 2 * math.pi)) < 1e-6
        assert 0.8 < math.hypot(c.position[0] - ax, c.position[1] - ay) < 0.9
        for box in store.furniture:
            local = np.array([ax, ay]) - np.array(box.center[:2])
            cz, sz = math.cos(-box.yaw), math.sin(-box.yaw)
            lx, ly = cz * local[0] - sz * local[1], sz * local[0] + cz * local[1]
            assert abs(lx) > box.half[0] + 0.25 or abs(ly) > box.half[1] + 0.25


def test_store_compiles_steps_and_maps_geoms(store):
    model = store.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    mujoco.mj_step(model, data, 100)
    assert np.all(np.isfinite(data.qpos))
    item_of_geom = store.item_of_geom(model)
    for item in store.items[::50]:
        gid = model.geom(item.geom_names[0]).id
        assert item_of_geom[gid] == item.id
    assert (item_of_geom >= 0).sum() == sum(len(i.geom_names) for i in store.items)
    b = store.bounds
    assert b[0] < 0 < b[2] and b[1] < 0 < b[3]
    assert len(store.walls) == 4 * 6 + 4  # 6 per building, 4 plaza corners


def test_store_plaza_is_closed_and_every_container_reachable(store):
    """With the robot's own radius, the start's free region holds every approach point and
    none of the open ground behind the buildings (the corner gaps used to lead there)."""
    from scipy import ndimage

    from fiasco_sim.navigation.prior_map import PriorMap
    from fiasco_sim.world.layouts import store_plan

    grid = PriorMap(list(store.walls) + list(store.furniture), bounds=store.bounds).grid(0.1, 0.3)
    regions, _ = ndimage.label(~grid.blocked)

    def region(points):
        cells = grid.world_to_cell(np.asarray(points, dtype=float))
        return regions[cells[:, 0], cells[:, 1]]

    start = region([[0.0, 0.0]])[0]
    assert start > 0
    approaches = [place.approach[:2] for place in store_plan(len(store.containers)).places]
    assert np.all(region(approaches) == start)
    behind = [[sx * 16.0, sy * 16.0] for sx in (-1, 1) for sy in (-1, 1)]
    assert not np.any(region(behind) == start)


def test_same_seed_same_xml_other_seed_other_assignment():
    config = WorldConfig(n_classes=30, n_containers=40, seed=5)
    first, again = build_scene(config), build_scene(config)
    assert again.to_xml() == first.to_xml()
    assert again.assets() == first.assets()
    other = build_scene(config, seed=6)
    assert [c.fine_id for c in other.containers] != [c.fine_id for c in first.containers]
    assert other.to_xml() != first.to_xml()


def test_export_loads_with_plain_mujoco(store, tmp_path: Path):
    path = store.export(tmp_path / "scene")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.ngeom == store.compile().ngeom
    assert model.ntex == len([f for f in (tmp_path / "scene").iterdir() if f.suffix == ".png"]) + 2
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 10)


# ---------------------------------------------------------------- lab


def test_lab_groups_items_by_coarse_label(lab):
    assert len(lab.classes) == 41
    assert all(c.produce for c in lab.classes)
    coarse_sequence = [c.coarse_id for c in lab.containers]
    assert coarse_sequence == sorted(coarse_sequence)
    # a coarse group spans consecutive tables only; every table is used
    tables = {}
    for c in lab.containers:
        tables.setdefault(c.coarse_id, []).append(c.building)
    for t in tables.values():
        assert set(t) == set(range(min(t), max(t) + 1))
    assert {c.building for c in lab.containers} == set(range(lab.config.n_tables))
    height = load_template("furniture", "table", "table").bounds()[1][2]
    assert all(i.position[2] == pytest.approx(height, abs=1e-3) for i in lab.items)
    model = lab.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 50)
    assert model.ngeom < 400


def test_lab_without_cloth_is_lower(lab):
    bare = build_scene(lab.config.__class__(**{**lab.config.__dict__, "cloth": False}))
    assert bare.items[0].position[2] == pytest.approx(0.7505, abs=1e-3)
    assert "cloth" not in bare.to_xml()


def test_lab_too_few_tables_is_a_config_error():
    with pytest.raises(ConfigError, match="world.n_tables"):
        build_scene(
            WorldConfig(layout="lab", class_subset="produce", n_classes=41, n_tables=1, robot=False)
        )


def test_too_many_items_is_a_config_error():
    from fiasco_sim.datasets.procedural import ProceduralGrocery

    names = ProceduralGrocery(81, 0).class_names
    melon = next(n for n in names if n.startswith("Melon/"))
    with pytest.raises(ConfigError, match="items_per_container"):
        build_scene(
            WorldConfig(
                classes=(melon, names[0]), n_containers=4, items_per_container=(12, 12), robot=False
            )
        )


# ---------------------------------------------------------------- grocery textures


def _split_lists(root: Path) -> dict[str, set[str]]:
    out = {}
    for split in ("train", "test"):
        lines = (root / "dataset" / f"{split}.txt").read_text().splitlines()
        out[split] = {ln.split(",")[0].strip() for ln in lines if ln.strip()}
    return out


@pytest.mark.grocery
@pytest.mark.parametrize("task", ["store_grocery", "lab_grocery"])
def test_grocery_scene_uses_split_photos(
    task: str, grocery_path: Path, monkeypatch: pytest.MonkeyPatch
):
    monkeypatch.setenv(GROCERY_ENV, str(grocery_path))
    scene = build_scene(load_task(task).world)
    lists = _split_lists(grocery_path)
    test_items = [i for i in scene.items if i.test]
    train_items = [i for i in scene.items if not i.test]
    assert test_items and train_items
    for item in test_items:
        assert item.texture.startswith("test/") and item.texture in lists["test"], item.texture
    for item in train_items:
        assert item.texture.startswith("train/") and item.texture in lists["train"], item.texture
    classes_of_photo = {
        ln.split(",")[0].strip(): int(ln.split(",")[1])
        for ln in (grocery_path / "dataset" / "test.txt").read_text().splitlines()
        if ln.strip()
    }
    assert all(classes_of_photo[i.texture] == i.fine_id for i in test_items)
    model = scene.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 20)
    if task == "store_grocery":
        assert len(scene.containers) == 120 and len(scene.classes) == 81
    else:
        assert len(scene.classes) == 41 and all(c.produce for c in scene.classes)


def test_metadata_is_json_and_start_pose_is_the_keyframe(tmp_path: Path):
    import json

    scene = build_scene(
        WorldConfig(layout="lab", class_subset="produce", n_classes=8, start=(1.0, -0.5, 0.3))
    )
    data = json.loads(json.dumps(scene.metadata()))
    assert len(data["items"]) == len(scene.items) and data["start_pose"] == [1.0, -0.5, 0.3]
    assert data["procedural"]["families"] == ["fruit", "vegetable"]
    model = scene.compile()
    qpos = model.key("start").qpos
    for joint, value in zip(("base_x", "base_y", "base_yaw"), (1.0, -0.5, 0.3), strict=True):
        assert qpos[model.jnt_qposadr[model.joint(scene.robot_prefix + joint).id]] == pytest.approx(
            value
        )
    assert (
        build_scene(WorldConfig(layout="lab", class_subset="produce", n_classes=8, robot=False))
        .compile()
        .nq
        == 0
    )


@pytest.mark.parametrize("which", ["store", "lab"])
def test_items_of_a_container_do_not_overlap(which: str, store, lab):
    scene = store if which == "store" else lab
    for c in scene.containers:
        pos = np.array([scene.items[i].position[:2] for i in c.items])
        item = scene.items[c.items[0]]
        cls = next(k for k in scene.classes if k.fine_id == item.fine_id)
        ext = item_template(cls.shape).extent() * cls.scale * (1 - scene.config.size_jitter)
        gaps = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(len(pos)) * 9
        assert gaps.min() >= min(ext[0], ext[1]) - 1e-6, (c.id, gaps.min())
