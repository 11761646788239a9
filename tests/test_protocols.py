"""End-to-end episodes: short interval and request runs on both procedural layouts.

Kept short with ``--set`` (few classes, tens of simulated seconds, coarse physics step);
features come from the real MobileNetV2 backbone and are cached for the session.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from fiasco_sim.cli import main  # noqa: E402
from fiasco_sim.experiment.record import check_record, read_record, without_timings  # noqa: E402

SMALL = [
    "world.n_classes=6",
    "protocol.procedural_train_per_class=6",
    "protocol.procedural_test_per_class=2",
    "protocol.procedural_image_size=64",
    "sim.timestep=0.02",
    "sim.control_period=0.1",
    "protocol.initial_classes=3",
    "navigation.d_far=12.0",
]
STORE = ["world.n_containers=8"]
INTERVAL = ["protocol.interval_s=40", "protocol.n_intervals=2"]
REQUEST = [
    'protocol.protocol="request"',
    "protocol.n_requests=2",
    "protocol.eval_every=1",
    "protocol.request_timeout_s=40",
]


def run_cli(
    tmp_path, task: str, extra: list[str], name: str, *flags: str, store: list[str] = STORE
) -> tuple[int, dict | None]:
    out = tmp_path / name
    args = ["run", task, "--out", str(out), "--quiet", *flags]
    for item in SMALL + (store if task.startswith("store") else []) + extra:
        args += ["--set", item]
    rc = main(args)
    return rc, read_record(out) if rc == 0 else None


@pytest.mark.slow
@pytest.mark.parametrize("task", ["store_procedural", "lab_procedural"])
@pytest.mark.parametrize("protocol", ["interval", "request"])
def test_short_episode_writes_valid_record(tmp_path, task: str, protocol: str) -> None:
    rc, record = run_cli(tmp_path, task, INTERVAL if protocol == "interval" else REQUEST, "run")
    assert rc == 0 and record is not None
    assert check_record(record) == []
    assert record["labels"]["protocol"] == protocol
    assert record["task"] == task
    assert record["config"]["world"]["n_classes"] == 6
    if protocol == "interval":
        assert record["curve"]["x"] == pytest.approx([0.0, 40.0, 80.0])
        assert record["sim_time_s"] == pytest.approx(80.0)
    else:
        assert record["curve"]["x"] == [0, 1, 2]
        fetched = sum(u["n_new"] for u in record["updates"][1:])
        assert fetched == 10 * (
            2 - record["extra"]["requests_given_up"] - record["extra"]["targets_not_reached"]
        )
    # the initial set: 3 classes with 1..5 examples each
    assert record["updates"][0]["n_classes"] == 3
    assert sum(record["examples_per_class"].values()) == record["updates"][-1]["n_total"]
    assert record["distance_driven_m"] > 0.5


@pytest.mark.slow
def test_store_run_counts_its_time_escaping_and_keeps_it_short(tmp_path) -> None:
    # the whole store (120 containers), 10 simulated minutes: the navigator's time per state
    # covers the episode, the record's escaping and exploring times are its states', and the
    # default (geodesic, strongest-source) field escapes at most 10 % of the time (issue 11)
    rc, record = run_cli(
        tmp_path, "store_procedural", ["protocol.n_intervals=5"], "store", store=[]
    )
    assert rc == 0 and record is not None
    states = record["extra"]["navigation_time_in_state_s"]
    assert sum(states.values()) == pytest.approx(record["sim_time_s"], abs=0.5)
    assert record["time_escaping_s"] == pytest.approx(states.get("escape", 0.0), abs=1e-6)
    assert record["time_exploring_s"] == pytest.approx(states.get("explore", 0.0), abs=1e-6)
    assert record["time_exploring_s"] > 0.0
    assert record["sim_time_s"] == pytest.approx(600.0)
    assert record["time_escaping_s"] <= 0.10 * record["sim_time_s"]
    assert record["extra"]["container_collections"] >= 30


@pytest.mark.slow
@pytest.mark.parametrize("perception", ["oracle", "detected"])
def test_same_seed_same_record(tmp_path, perception: str) -> None:
    extra = [*INTERVAL, f'protocol.perception="{perception}"']
    rc1, a = run_cli(tmp_path, "lab_procedural", extra, "a", "--seed", "3", "--acs", "uniform")
    rc2, b = run_cli(tmp_path, "lab_procedural", extra, "b", "--seed", "3", "--acs", "uniform")
    rc3, c = run_cli(tmp_path, "lab_procedural", extra, "c", "--seed", "4", "--acs", "uniform")
    assert rc1 == rc2 == rc3 == 0
    assert a["timings"]["wall_time_s"] != b["timings"]["wall_time_s"]
    assert without_timings(a) == without_timings(b)
    assert without_timings(a) != without_timings(c)
    # the detected field records what it perceived; the oracle adds nothing to the record
    assert ("perception" in a["extra"]) == (perception == "detected")
    if perception == "detected":
        assert a["extra"]["perception"]["total"]["frames"] > 0
        # the open-set belief is on by default, and its counts and scan are in the record
        assert a["extra"]["perception"]["novelty"] == "distance"
        scan = a["extra"]["perception"]["novelty_scan"]
        assert (
            scan["known_class_views"] + scan["unseen_class_views"]
            == a["extra"]["perception"]["total"]["classified"]
        )


@pytest.mark.slow
@pytest.mark.parametrize(
    "acs, protocol",
    [
        *[
            (name, "interval")
            for name in (
                "high_prequential_error",
                "high_confusion",
                "learning_progress",
                "low_margin",
                "combined",
                "bandit",
                "oracle_gain",
            )
        ],
        ("bandit", "request"),
    ],
)
def test_same_seed_same_record_for_the_strategies_beyond_the_paper(
    tmp_path, acs: str, protocol: str
) -> None:
    extra = INTERVAL if protocol == "interval" else REQUEST
    rc1, a = run_cli(tmp_path, "lab_procedural", extra, "a", "--seed", "3", "--acs", acs)
    rc2, b = run_cli(tmp_path, "lab_procedural", extra, "b", "--seed", "3", "--acs", acs)
    assert rc1 == rc2 == 0
    assert without_timings(a) == without_timings(b)
    prequential = a["extra"].get("prequential")
    if acs in ("low_margin", "oracle_gain"):  # they read no feedback: nothing is predicted ahead
        assert prequential is None
    else:  # one prequential entry per update after the initial set
        assert prequential is not None and len(prequential["n"]) == len(a["updates"]) - 1
        assert prequential["n"] == [u["n_new"] for u in a["updates"][1:]]
    choices = a["extra"].get("strategy_choices")
    if acs == "bandit":  # the member followed at every ranking, with the feedback it had seen
        assert choices is not None and len(choices["member"]) == len(choices["feedback_seen"]) >= 2
        assert set(choices["member"]) <= set(choices["members"])
        assert choices["feedback_seen"] == sorted(choices["feedback_seen"])
    else:
        assert choices is None


@pytest.mark.parametrize(
    "flags",
    [
        ["--set", "protocol.no_such_key=1"],
        ["--set", 'protocol.n_intervals="many"'],
        ["--set", "protocol.n_intervals=0"],
        ["--set", "navigation.mode=teleport"],
        ["--acs", "bogus"],
        ["--acs", "redistrict", "--learner", "fiasco"],
        ["--nav", "teleport"],
        ["--source", "telepathy"],
        ["--seed", "-1"],
        ["--video", "out.gif"],
        ["--set", "nonsense"],
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, flags: list[str]) -> None:
    out = tmp_path / "out"
    rc = main(["run", "lab_procedural", "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("fiasco-sim: error:"), err
    assert not out.exists()


def test_unreadable_task_file(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[world\nlayout = 'store'")
    for task in (str(bad), str(tmp_path / "missing.toml"), "no_such_task"):
        rc = main(["run", task, "--out", str(tmp_path / "out"), "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1, err
    assert not (tmp_path / "out").exists()


def test_record_is_plain_json(tmp_path) -> None:
    """A record written by the CLI reads back with the stdlib json module alone."""
    from fiasco_sim.experiment.record import EpisodeLog, environment_info, write_record

    log = EpisodeLog(x_unit="requests")
    log.add_point(0, 0.25)
    rec = log.to_record(
        task="t", seed=0, labels={}, config={}, environment=environment_info(), wall_time_s=0.1
    )
    path = write_record(tmp_path, rec)
    assert json.loads(path.read_text())["curve"]["x_unit"] == "requests"


@pytest.mark.slow
def test_camera_mode_episode(tmp_path) -> None:
    """Camera source: examples and test set are crops of rendered views (oracle boxes)."""
    rc, record = run_cli(
        tmp_path,
        "lab_procedural",
        INTERVAL + ['protocol.detector="oracle"'],
        "cam",
        "--source",
        "camera",
    )
    assert rc == 0 and check_record(record) == []
    assert record["labels"]["source"] == "camera"
    assert record["extra"]["n_test"] > 0
    assert sum(record["examples_per_class"].values()) > 0
    # the dataset's test photos of the scene's classes go through the same learner, named apart
    extra = record["extra"]
    assert extra["curve_name"] == "rendered_views"
    photos = extra["test_curves"]["dataset_photos"]
    assert photos["x"] == record["curve"]["x"] and len(photos["accuracy"]) == len(photos["x"])
    assert photos["n_test"] > 0 and all(0.0 <= a <= 1.0 for a in photos["accuracy"])
    assert photos["average_incremental_accuracy"] == pytest.approx(
        float(np.mean(photos["accuracy"]))
    )
    assert photos["accuracy"] != record["curve"]["accuracy"]  # another test set, not a copy


@pytest.mark.slow
def test_interval_learns_what_the_source_returns_when_it_sees_fewer_examples(
    tmp_path, monkeypatch
) -> None:
    """A source may return fewer examples than a container's stock (camera mode: an item out
    of view); labels, counts and the learner must follow what was returned."""
    from fiasco_sim.experiment.instances import FeatureInstances

    full = FeatureInstances.examples
    monkeypatch.setattr(
        FeatureInstances, "examples", lambda self, env, c, cls, n: full(self, env, c, cls, n)[:-1]
    )
    rc, record = run_cli(tmp_path, "store_procedural", INTERVAL, "fewer")
    assert rc == 0 and check_record(record) == []
    received = sum(u["n_new"] for u in record["updates"][1:])
    assert (
        received
        == record["extra"]["examples_offered"] - record["extra"]["container_collections"]
        > 0
    )
    assert sum(record["examples_per_class"].values()) == record["updates"][-1]["n_total"]


def test_camera_cache_key_follows_the_scene_geometry_and_the_camera() -> None:
    """The camera crop cache must not serve views of an older layout or another camera."""
    from dataclasses import replace
    from types import SimpleNamespace

    from fiasco_sim.experiment.camera import scene_key
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    task = load_task("lab_procedural")
    scene = build_scene(task.world)
    key = scene_key("lab_procedural", scene, task.sim)
    assert key == scene_key("lab_procedural", build_scene(task.world), task.sim)
    moved = SimpleNamespace(
        config=scene.config,
        to_xml=lambda: scene.to_xml().replace("</worldbody>", "<!-- moved -->\n</worldbody>"),
    )
    assert scene_key("lab_procedural", moved, task.sim) != key
    assert (
        scene_key("lab_procedural", scene, replace(task.sim, head_fovy=task.sim.head_fovy + 5))
        != key
    )
