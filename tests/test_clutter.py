"""``[world.clutter]``: misplaced items, mixed containers, shelf occluders; seeded and validated."""

from __future__ import annotations

import numpy as np
import pytest

from fiasco_sim.cli import main
from fiasco_sim.seeding import derive_rng
from fiasco_sim.task import load_task
from fiasco_sim.world.clutter import plan_clutter
from fiasco_sim.world.config import ClutterConfig

CLUTTER = ["world.clutter.misplaced=0.1", "world.clutter.mixed=0.25", "world.clutter.occluders=0.5"]


def test_plan_misplaces_mixes_and_occludes_the_asked_shares() -> None:
    labels = [0, 1, 2, 3, 4, 5, 6, 7]
    counts = [5, 6, 7, 8, 9, 5, 6, 7]
    cfg = ClutterConfig(misplaced=0.1, mixed=0.25, mixed_classes=(2, 3), occluders=0.5)
    plan = plan_clutter(cfg, labels, counts, derive_rng(0, "world", "clutter"))
    assert [len(c) for c in plan.item_classes] == counts
    assert len(plan.mixed) == 2 and plan.misplaced == round(0.1 * sum(counts))
    mixed_only = plan_clutter(
        ClutterConfig(mixed=0.25), labels, counts, derive_rng(0, "world", "clutter")
    )
    assert len(mixed_only.mixed) == 2
    for c in range(8):
        kinds = set(mixed_only.item_classes[c])
        assert labels[c] in kinds and len(kinds) == (1 if c not in mixed_only.mixed else len(kinds))
        if c in mixed_only.mixed:
            assert 2 <= len(kinds) <= 3
            values, n = np.unique(mixed_only.item_classes[c], return_counts=True)
            assert n.max() - n.min() <= 1  # split as evenly as the count allows
    misplaced_only = plan_clutter(
        ClutterConfig(misplaced=0.1), labels, counts, derive_rng(0, "world", "clutter")
    )
    foreign = sum(f != labels[c] for c in range(8) for f in misplaced_only.item_classes[c])
    assert foreign == misplaced_only.misplaced == round(0.1 * sum(counts))
    assert sum(o is not None for o in plan.occluders) == 4
    for o in plan.occluders:
        if o is not None:
            assert 0.4 <= o.half_length <= 0.8 and abs(o.offset) + o.half_length <= 1 + 1e-12
    again = plan_clutter(cfg, labels, counts, derive_rng(0, "world", "clutter"))
    assert again.item_classes == plan.item_classes and again.occluders == plan.occluders
    other = plan_clutter(cfg, labels, counts, derive_rng(1, "world", "clutter"))
    assert other.item_classes != plan.item_classes
    none = plan_clutter(ClutterConfig(), labels, counts, derive_rng(0, "world", "clutter"))
    assert none.item_classes == [[lab] * n for lab, n in zip(labels, counts, strict=True)]


@pytest.mark.parametrize(
    "flags",
    [
        ["--set", "world.clutter.misplaced=1.5"],
        ["--set", "world.clutter.mixed=-0.1"],
        ["--set", "world.clutter.occluders=2"],
        ["--set", "world.clutter.mixed_classes=[1, 3]"],
        ["--set", "world.clutter.nonsense=1"],
    ],
)
def test_bad_clutter_is_a_one_line_error_and_nothing_is_written(tmp_path, capsys, flags) -> None:
    out = tmp_path / "out"
    rc = main(["run", "lab_procedural", "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("fiasco-sim: error: "), err
    assert "world.clutter" in err[0]
    assert not out.exists()


def test_cluttered_scene_is_seeded_and_the_oracle_knows_every_class_of_a_mixed_container() -> None:
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.sim import RobotSim
    from fiasco_sim.world import build_scene

    task = load_task("lab_procedural", ["world.n_classes=8", *CLUTTER])
    a, b = build_scene(task.world), build_scene(task.world)
    assert a.to_xml() == b.to_xml()
    assert build_scene(task.world, seed=1).to_xml() != a.to_xml()
    assert (
        a.clutter is not None and a.clutter["occluders"] == 4 and a.clutter["mixed_containers"] == 2
    )
    plain = build_scene(load_task("lab_procedural", ["world.n_classes=8"]).world)
    assert plain.clutter is None and "occluder_" not in plain.to_xml() and "occluder_" in a.to_xml()
    by_container: dict[int, set[int]] = {}
    for item in a.items:
        by_container.setdefault(item.container, set()).add(item.fine_id)
    assert any(len(v) > 1 for v in by_container.values())
    with RobotSim(a, task.sim) as sim:
        env = SimEnvironment(sim, a)
        # each (container, class) is a place of its own with its true class: the oracle field
        # knows all the classes a mixed container holds
        groups = {
            (
                int(name.split(":")[0].split("_")[-1]) if "_" in name else int(name.split(":")[0]),
                int(cls),
            )
            for name, cls in zip(env.container_names, env.container_classes(), strict=True)
        }
        assert groups == {(c, f) for c, fs in by_container.items() for f in fs}
        assert len(env.container_classes()) > len(by_container)
        assert np.isfinite(env.container_positions()).all()


def test_split_by_items_shares_each_total_by_items() -> None:
    from fiasco_sim.errors import FiascoError
    from fiasco_sim.experiment.stock import split_by_items

    unit = np.array([0, 0, 1, 2, 2, 2])
    share = split_by_items(np.array([7, 7, 9]), unit, np.array([5, 1, 6, 2, 2, 2]))
    # 7 * 5/6 = 5.83 and 7 * 1/6 = 1.17: the larger remainder takes the leftover; equal
    # remainders (9 over three equal patches leaves none; 7 would leave one) go to the earlier
    assert share.tolist() == [6, 1, 7, 3, 3, 3]
    assert split_by_items(np.array([7]), np.zeros(3, int), np.ones(3, int)).tolist() == [3, 2, 2]
    rng = np.random.default_rng(0)
    unit = np.sort(rng.integers(0, 20, 100))
    totals = rng.integers(0, 10, 20)
    share = split_by_items(totals, unit, rng.integers(1, 6, 100))
    assert (np.bincount(unit, weights=share, minlength=20) == totals).all() and (share >= 0).all()
    with pytest.raises(FiascoError, match="item counts"):
        split_by_items(np.array([5]), np.array([0]), np.array([0]))
    with pytest.raises(FiascoError, match="outside totals"):
        split_by_items(np.array([5]), np.array([1]), np.array([1]))


def _stocks(overrides: list[str], intervals: int = 3) -> tuple[list[np.ndarray], object]:
    """The stock of every container in each of ``intervals`` restocks of a lab interval run, and
    its environment."""
    from fiasco_sim.experiment.interval import IntervalRun
    from fiasco_sim.experiment.runner import build_episode, build_world, resolve
    from fiasco_sim.sim import RobotSim

    run = resolve(
        "lab_procedural",
        [
            "world.n_classes=8",
            "protocol.procedural_train_per_class=4",
            "protocol.procedural_test_per_class=1",
            "protocol.procedural_image_size=32",
            *overrides,
        ],
    )
    world = build_world(run)
    with RobotSim(world.scene, run.task.sim, seed=run.seed) as sim:
        parts = build_episode(run, world, sim)
        interval = IntervalRun(parts.ep)
        stocks = [interval._draw_stock() for _ in range(intervals)]
        return stocks, parts.ep.env


def test_stock_split_by_items_keeps_a_cluttered_world_to_one_count_per_scene_container() -> None:
    # without clutter every scene container holds one patch: the same draws as "none"
    clean_none, _ = _stocks([])
    clean_split, _ = _stocks(['protocol.stock_split="by_items"'])
    assert all((a == b).all() for a, b in zip(clean_none, clean_split, strict=True))
    cluttered, env = _stocks([*CLUTTER, 'protocol.stock_split="by_items"'])
    unit = env.scene_containers()
    assert len(unit) > unit.max() + 1  # some scene container holds several patches
    for stock in cluttered:
        per_unit = np.bincount(unit, weights=stock)
        assert ((per_unit >= 5) & (per_unit <= 9)).all()  # one 5-9 count per scene container
    own, _ = _stocks(CLUTTER)
    # "none": every patch draws its own count, so the cluttered world offers more
    assert sum(s.sum() for s in own) > sum(s.sum() for s in cluttered)
    assert all(((s >= 5) & (s <= 9)).all() for s in own)


def test_stock_split_is_validated_and_left_out_of_the_config_at_its_default(tmp_path, capsys):
    from fiasco_sim.config import to_dict
    from fiasco_sim.experiment.config import ProtocolConfig

    assert "stock_split" not in to_dict(ProtocolConfig())
    assert to_dict(ProtocolConfig(stock_split="by_items"))["stock_split"] == "by_items"
    out = tmp_path / "out"
    rc = main(["run", "lab_procedural", "--out", str(out), "--quiet", "--set",
               'protocol.stock_split="half"'])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("fiasco-sim: error: protocol.stock_split")
    assert not out.exists()


def test_parts_on_names_the_asked_parts_in_order_and_active_follows_them() -> None:
    assert ClutterConfig().parts_on() == {}
    assert not ClutterConfig().active
    on = ClutterConfig(occluders=0.5, misplaced=0.1).parts_on()
    assert list(on.items()) == [("misplaced", 0.1), ("occluders", 0.5)]
    assert ClutterConfig(mixed=0.25).active
