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
