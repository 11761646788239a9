"""scripts/where_it_went.py: tracing where the robot drove leaves the episode as it was, and
its path, collections and map say what the record says (a small procedural store, 2 intervals)."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")

from fiasco_sim.experiment.record import without_timings  # noqa: E402
from fiasco_sim.experiment.runner import resolve, run_episode  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = Path(os.environ.get("WHERE_IT_WENT", ROOT / "scripts" / "where_it_went.py"))
SMALL = [
    "world.n_classes=6",
    "world.n_containers=8",
    "protocol.procedural_train_per_class=6",
    "protocol.procedural_test_per_class=2",
    "protocol.procedural_image_size=64",
    "sim.timestep=0.02",
    "sim.control_period=0.1",
    "protocol.initial_classes=3",
    "navigation.d_far=12.0",
    "protocol.n_intervals=2",
    "protocol.interval_s=20.0",
]


def _script():
    spec = importlib.util.spec_from_file_location("where_it_went", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up by name
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_trace_leaves_the_episode_as_it_was_and_writes_what_the_record_says(tmp_path) -> None:
    module = _script()
    resolved = resolve("store_procedural", SMALL)
    got = module.trace(resolved)
    plain = run_episode(resolve("store_procedural", SMALL))
    assert without_timings(got.record) == without_timings(plain)
    from fiasco_sim.experiment.interval import IntervalRun

    assert IntervalRun.advance.__name__ == "advance"  # the wrapper is taken off again
    ts = [float(p["t"]) for p in got.path]
    assert ts[0] <= 1.0 and ts[-1] == pytest.approx(40.0, abs=1.0)
    assert all(b - a >= 1.0 - 1e-6 for a, b in zip(ts[:-1], ts[1:], strict=True))
    assert {p["interval"] for p in got.path} == {0, 1}
    classes = {c["class"] for c in got.collections}
    assert len(classes) == got.record["extra"]["classes_collected"] > 0
    assert len(got.collections) == got.record["extra"]["container_collections"]
    title = module.write(resolved, got, tmp_path)
    assert f"{len(classes)} classes collected" in title
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for b in got.scene.buildings:
        assert module.room_of(got.scene, *b.center) == f"room {b.id}"
    assert module.room_of(got.scene, 1e3, 1e3) == "hall"
    shares = module.room_shares(got.scene, got.path)
    for k in (0, 1):
        assert sum(r["share"] for r in shares if r["interval"] == k) == pytest.approx(1.0)
    assert (tmp_path / "rooms.csv").read_text().startswith("interval,room,share\n")
    rows = (tmp_path / "path.csv").read_text().splitlines()
    assert rows[0] == ",".join(module.PATH_COLUMNS) and len(rows) == len(got.path) + 1
    assert rows[0].startswith("t,x,y,interval,state,target,")
    # the oracle field reads every target's true class; the field drives to wanted classes only
    targeted = [p for p in got.path if p["target"] != ""]
    assert targeted and {p["state"] for p in got.path} <= {"field", "explore", "escape"}
    assert all(p["read_right"] == 1 and p["read_quartile"] in (1, 2) for p in targeted)
    truth = {int(c["container"]): c["class"] for c in got.collections}  # what was collected
    both = [p for p in targeted if int(p["target"]) in truth]
    assert both and all(p["read_class"] == truth[int(p["target"])] for p in both)
    assert all(str(p["target_room"]).startswith(("room ", "hall")) for p in targeted)
    # the field drives to a source that pulls, so the target's room is among the pulling ones
    assert all(f"{p['target_room']}:" in str(p["pulls"]) for p in targeted if p["state"] == "field")


def test_a_bad_setting_is_one_line_and_writes_nothing(tmp_path, capsys) -> None:
    module = _script()
    assert module.run("store_procedural", ["protocol.n_intervals=-1"], tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert err.startswith("where_it_went: error:") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()
