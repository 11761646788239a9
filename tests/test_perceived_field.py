"""The detected field (``protocol.perception = "detected"``) against the oracle field, in the lab.

The lab is one room whose items are all in view from the start point, so a head sweep there
fills the belief of every container. With the oracle detector (segmentation boxes) and an
exact classifier the belief is exact only if placement (depth + camera pose) and association
(item places) put every detection on its own container: then the detected field equals the
oracle field at that pose. A classifier wrong on purpose makes the robot drive to what it
believes.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from fiasco_sim.cli import main  # noqa: E402

SMALL = [
    "world.n_classes=8",
    "protocol.procedural_train_per_class=6",
    "protocol.procedural_test_per_class=2",
    "protocol.procedural_image_size=64",
    "protocol.initial_classes=3",
    "navigation.d_far=12.0",
]


@pytest.fixture()
def lab_run():
    """A begun detected-mode interval run of a small lab (dataset source: the oracle detector)."""
    from fiasco_sim.experiment.interval import IntervalRun
    from fiasco_sim.experiment.runner import build_episode, build_world, resolve
    from fiasco_sim.sim import RobotSim

    # 640 x 480: the lab's small fruit 2.4-3.7 m away cover too few pixels at 320 x 240 for the
    # oracle detector's 50-pixel minimum
    run = resolve(
        "lab_procedural",
        [
            *SMALL,
            'protocol.perception="detected"',
            "protocol.interval_s=30",
            "protocol.n_intervals=1",
            "sim.camera_width=640",
            "sim.camera_height=480",
        ],
    )
    world = build_world(run)
    sim = RobotSim(world.scene, run.task.sim, seed=run.seed)
    parts = build_episode(run, world, sim)
    interval = IntervalRun(parts.ep)
    interval.begin()
    yield interval, parts
    sim.close()


def _exact_classifier(instances):
    """The true class of a dataset-source detection feature (a train-split row of its class)."""
    X, y = instances.training_pool()
    table = {row.tobytes(): int(c) for row, c in zip(np.asarray(X, np.float32), y, strict=True)}
    return lambda F: np.array([table[np.asarray(f, np.float32).tobytes()] for f in F])


def _never_novel(F):
    """A novelty test that finds nothing novel (the belief is the classifier's alone)."""
    return np.zeros(len(F), dtype=bool)


def _drive_to_field_targets(interval, parts, steps: int = 150) -> set[int]:
    """Drive up to ``steps`` control steps with the episode's navigator; the containers the
    field targeted on the way."""
    targets: set[int] = set()
    for _ in range(steps):
        view = interval.observe()
        command, diag = parts.ep.navigate(
            view.time, view.pose, view.scan, view.positions, view.classes, view.visible
        )
        if diag.state == "field" and diag.target_id is not None:
            targets.add(int(diag.target_id))
        interval.advance(command, diag)
        if interval.done:
            break
    return targets


def _sweep(interval) -> None:
    """Look around from where the robot stands (no time passes)."""
    for tilt in (0.15, 0.35):
        for pan in np.linspace(-2.0, 2.0, 17):
            interval.perception.look(
                interval.stock, interval.ep.env.time, pan=float(pan), tilt=tilt
            )


def _oracle_view(interval):
    """What the oracle field sees at the current pose (the protocol's oracle rule)."""
    env = interval.ep.env
    true = env.true_pose()
    distance = np.hypot(*(interval.positions - true[:2]).T)
    visible = np.flatnonzero((distance <= interval.d_far) & (interval.stock > 0))
    visible = visible[env.in_sight(visible, true)]
    return (
        visible,
        env.observed_positions(visible, true, env.odometry_pose()),
        interval.classes[visible],
    )


@pytest.mark.slow
def test_detected_field_with_oracle_boxes_and_exact_classes_equals_the_oracle_field(
    lab_run,
) -> None:
    interval, parts = lab_run
    perception = interval.perception
    assert perception is not None and parts.ep.detector.name == "oracle"
    perception.classifier = _exact_classifier(parts.instances)
    perception.novelty_test = _never_novel  # the exact classes, learned or not
    _sweep(interval)
    belief = perception.belief
    # every container seen, each believed as what it is (placement and association are right)
    assert belief.known.all()
    assert (belief.believed == interval.classes).all()
    view = interval.observe()
    visible, positions, classes = _oracle_view(interval)
    assert view.visible.tolist() == visible.tolist() and len(visible) > 0
    assert np.array_equal(view.positions, positions)
    assert view.classes.tolist() == classes.tolist()
    # the same input, so the same field: the same command from two fresh navigators
    from fiasco_sim.navigation.registry import make_navigator
    from fiasco_sim.seeding import derive_rng

    commands = []
    for classes_ in (view.classes, classes):
        nav = make_navigator(
            parts.ep.navigation, derive_rng(0, "t"), prior_map=parts.ep.env.prior_map()
        )
        nav.reset(view.pose, view.time)
        nav.set_ordering([int(c) for c in interval.ordering])
        from fiasco_sim.navigation.navigator import Observation

        cmd = nav.step(
            Observation(
                view.time, view.pose, view.scan[0], view.scan[1], positions, classes_, visible
            )
        )
        commands.append((cmd.vx, cmd.vy, cmd.wz, cmd.target_id))
    assert commands[0] == commands[1]
    # a container the robot has emptied is believed empty; restocked, it stays so until seen again
    c = int(visible[0])
    interval.stock[c] = 0
    perception.collected(c)
    assert c not in interval.observe().visible.tolist()
    interval.stock[c] = 5
    assert c not in interval.observe().visible.tolist()
    _sweep(interval)
    assert c in interval.observe().visible.tolist()


@pytest.mark.slow
def test_a_wrong_classifier_makes_the_robot_drive_to_the_believed_class(lab_run) -> None:
    interval, parts = lab_run
    perception = interval.perception
    exact = _exact_classifier(parts.instances)
    ordering = [int(c) for c in interval.ordering]
    least, most = ordering[-1], ordering[0]
    # everything looks like the least wanted class, except one far container: the most wanted
    env = parts.ep.env
    distance = np.hypot(*(interval.positions - env.true_pose()[:2]).T)
    decoy = int(np.argmax(np.where(interval.classes != most, distance, -1)))
    decoy_class = int(interval.classes[decoy])
    assert decoy_class != most
    perception.classifier = lambda F: np.where(exact(F) == decoy_class, most, least)
    perception.novelty_test = _never_novel
    _sweep(interval)
    assert perception.belief.believed[decoy] == most
    targets = _drive_to_field_targets(interval, parts)
    # the field pulls to the containers believed to be the most wanted class (every one of
    # them truly decoy_class, which is not that class), and the robot drove there and collected it
    assert targets == {decoy}
    assert decoy in interval.visited
    assert perception._row["wrong_target_s"] > 0
    assert not perception.belief.stocked[decoy]  # it knows it emptied it


@pytest.mark.slow
def test_a_novel_container_is_believed_unseen_and_pulls_under_unseen_first(lab_run) -> None:
    """Open set: the views of one far container of a class the learner has not learned are
    novel; it is believed unseen, reads as the most wanted unseen class (under unseen="first"
    the ordering's first class), the field targets it and the robot collects it."""
    from fiasco_sim.perception.belief import UNSEEN

    interval, parts = lab_run
    perception = interval.perception
    assert parts.ep.learner_config.unseen == "first"
    exact = _exact_classifier(parts.instances)
    ordering = [int(c) for c in interval.ordering]
    learned = set(perception.learned.tolist())
    assert (
        ordering[0] not in learned and ordering[-1] in learned
    )  # unseen classes lead the ordering
    env = parts.ep.env
    distance = np.hypot(*(interval.positions - env.true_pose()[:2]).T)
    unseen_far = np.where(~np.isin(interval.classes, sorted(learned)), distance, -1)
    decoy = int(np.argmax(unseen_far))
    decoy_class = int(interval.classes[decoy])
    assert decoy_class not in learned and (interval.classes == decoy_class).sum() == 1
    # every view reads as the least wanted (learned) class; only the decoy's views are novel
    perception.classifier = lambda F: np.full(len(F), ordering[-1])
    perception.novelty_test = lambda F: exact(F) == decoy_class
    _sweep(interval)
    assert perception.belief.believed[decoy] == UNSEEN
    assert perception.belief.unseen.sum() == 1
    assert perception.stand_in == ordering[0]
    view = interval.observe()
    assert decoy in view.visible.tolist()
    assert view.classes[view.visible.tolist().index(decoy)] == ordering[0]
    targets = _drive_to_field_targets(interval, parts)
    assert targets == {decoy}
    assert decoy in interval.visited
    row = perception._row
    assert row["wrong_target_s"] == 0  # believed unseen, and truly a class not learned: right
    assert row["unseen_sources"] > 0 and row["unseen_sources_right"] == row["unseen_sources"]
    assert row["novel_views"] > 0 and row["novel_views_right"] == row["novel_views"]


@pytest.mark.slow
def test_the_distance_test_finds_learned_centroids_known_and_far_features_novel(lab_run) -> None:
    """The real test on the fitted learner's cluster space (D = its distance_threshold)."""
    from fiasco_sim.experiment.perceived import cluster_space

    interval, parts = lab_run
    perception = interval.perception
    space = cluster_space(parts.ep.learner)
    centroids = np.concatenate([space.clusters_of(c)[0] for c in space.classes])
    D = space.distance_threshold
    assert perception.novelty == "distance" and perception._D == D
    assert not perception.novel(centroids).any()  # what it learned is not novel
    assert not perception.novel(centroids + 0.9 * D / np.sqrt(centroids.shape[1])).any()  # within D
    far = centroids[:3] + 1000.0 * D
    assert perception.novel(far).all()
    # a known-class view in the belief is believed its predicted class, not unseen
    perception.belief.add_view(
        0, centroids[0], np.zeros(2), 7, bool(perception.novel(centroids[:1])[0])
    )
    assert perception.belief.believed[0] == 7
    perception.novelty = "none"
    assert not perception.novel(far).any()


@pytest.mark.parametrize(
    "flags",
    [
        ["--set", 'protocol.novelty="maybe"'],
        ["--set", "protocol.novelty_scale=0"],
        ["--set", "protocol.novelty_scale=-1.5"],
    ],
)
def test_bad_novelty_settings_are_one_line_errors_and_write_nothing(
    tmp_path, capsys, flags
) -> None:
    out = tmp_path / "out"
    rc = main(["run", "lab_procedural", "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("fiasco-sim: error:"), err
    assert "protocol.novelty" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_distance_novelty_with_a_learner_without_clusters_is_a_one_line_error(
    tmp_path, capsys
) -> None:
    out = tmp_path / "out"
    args = ["run", "lab_procedural", "--out", str(out), "--quiet"]
    for item in [
        *SMALL,
        'protocol.perception="detected"',
        "protocol.interval_s=5",
        "protocol.n_intervals=1",
        'learner.learner="slda"',
        'learner.acs="uniform"',
    ]:
        args += ["--set", item]
    rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("fiasco-sim: error: protocol.novelty"), err
    assert not out.exists()


@pytest.mark.parametrize(
    "flags",
    [
        ["--set", 'protocol.perception="telepathy"'],
        ["--set", "protocol.perception_hz=0"],
        ["--set", "protocol.perception_hz=-2"],
        ["--set", 'protocol.perception="detected"', "--set", 'protocol.protocol="request"'],
    ],
)
def test_bad_perception_settings_are_one_line_errors_and_write_nothing(
    tmp_path, capsys, flags
) -> None:
    out = tmp_path / "out"
    rc = main(["run", "lab_procedural", "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("fiasco-sim: error:"), err
    assert "protocol.perception" in err[0]
    assert not out.exists()


@pytest.mark.slow
def test_camera_source_detected_field_classifies_crops_of_the_grid_detectors_boxes(
    tmp_path, monkeypatch
) -> None:
    """Camera source: the grid detector's boxes on the RGB frame, their crops through the backbone
    in one batch per look, the learner's labels into the belief; the looks render at the
    ``[camera]`` size the learner's crops come from, not at the sim camera's."""
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.record import read_record

    sizes = []
    head_view = SimEnvironment.head_view

    def spy(self, need_rgb, need_item_map, size=None):
        sizes.append(size)
        return head_view(self, need_rgb, need_item_map, size)

    monkeypatch.setattr(SimEnvironment, "head_view", spy)
    out = tmp_path / "cam"
    args = ["run", "lab_procedural", "--source", "camera", "--out", str(out), "--quiet"]
    for item in [
        *SMALL,
        'protocol.perception="detected"',
        'protocol.detector="grid"',
        "protocol.interval_s=20",
        "protocol.n_intervals=1",
        "sim.timestep=0.02",
        "sim.control_period=0.1",
        "camera.crop_width=480",
        "camera.crop_height=360",
    ]:
        args += ["--set", item]
    assert main(args) == 0
    assert len(sizes) == 20 and set(sizes) == {(480, 360)}
    record = read_record(out)
    total = record["extra"]["perception"]["total"]
    assert record["extra"]["perception"]["detector"] == "grid"
    assert record["extra"]["perception"]["novelty_scale"] == 1.75  # the camera source's own
    assert total["frames"] == 20  # 1 look per simulated second (the default) for 20 s
    assert total["detections"] >= total["associated"] > 0
    assert 0 < total["classified"] <= total["associated"]


def test_unset_novelty_scale_is_the_sources_own() -> None:
    from fiasco_sim.experiment.config import NOVELTY_SCALES, ProtocolConfig

    assert ProtocolConfig().novelty_scale_used == NOVELTY_SCALES["dataset"] == 1.5
    assert ProtocolConfig(source="camera").novelty_scale_used == NOVELTY_SCALES["camera"]
    assert NOVELTY_SCALES["camera"] != NOVELTY_SCALES["dataset"]
    assert ProtocolConfig(source="camera", novelty_scale=1.2).novelty_scale_used == 1.2


@pytest.mark.slow
def test_camera_source_detected_field_same_seed_same_record(tmp_path) -> None:
    """The camera source's detected field (renders, grid detector, crops, belief) twice with one
    seed: the same record."""
    from fiasco_sim.experiment.record import read_record, without_timings

    records = []
    for name in ("a", "b"):
        args = ["run", "lab_procedural", "--source", "camera", "--out", str(tmp_path / name)]
        for item in [
            *SMALL,
            'protocol.perception="detected"',
            "protocol.interval_s=15",
            "protocol.n_intervals=1",
            "sim.timestep=0.02",
            "sim.control_period=0.1",
        ]:
            args += ["--set", item]
        assert main([*args, "--quiet"]) == 0
        records.append(read_record(tmp_path / name))
    a, b = records
    assert a["extra"]["perception"]["total"]["classified"] > 0
    assert without_timings(a) == without_timings(b)


@pytest.mark.slow
def test_request_search_frames_render_at_the_camera_sources_size(tmp_path, monkeypatch) -> None:
    """The request protocol's search frames come from the camera the learner's crops come from
    (``Episode.frame_size``), as the detected field's looks do; the dataset source keeps the sim
    camera's size (it reads no pixels)."""
    from fiasco_sim.experiment.environment import SimEnvironment
    from fiasco_sim.experiment.record import read_record

    sizes: list[tuple[str, object]] = []
    look = SimEnvironment.look

    def spy(self, need_rgb=False, size=None):
        sizes.append((str(need_rgb), size))
        return look(self, need_rgb, size)

    monkeypatch.setattr(SimEnvironment, "look", spy)
    request = [
        'protocol.protocol="request"',
        "protocol.n_requests=1",
        "protocol.eval_every=1",
        "protocol.request_timeout_s=20",
        "sim.timestep=0.02",
        "sim.control_period=0.1",
        "camera.crop_width=480",
        "camera.crop_height=360",
    ]
    for source, expected in (("camera", ("True", (480, 360))), ("dataset", ("False", None))):
        sizes.clear()
        out = tmp_path / source
        args = ["run", "lab_procedural", "--source", source, "--out", str(out), "--quiet"]
        for item in [*SMALL, *request]:
            args += ["--set", item]
        assert main(args) == 0 and read_record(out) is not None
        assert sizes and set(sizes) == {expected}, source


@pytest.mark.parametrize("hz", [0.5, 1.0, 2.0, 3.0, 4.0])
def test_looks_follow_the_rate_grid_on_a_drifting_clock(hz) -> None:
    """Look k happens at the first control step at or after k / hz s, once, over a 30-interval
    clock summed from 0.02-s physics steps (its drift once made 2-Hz looks fall due twice)."""
    from fiasco_sim.experiment.perceived import PerceivedField

    field = object.__new__(PerceivedField)
    field.period, field._looks = 1.0 / hz, 0
    times: list[float] = []
    field.look = lambda stock, now: times.append(now)  # type: ignore[method-assign]
    t, control_dt = 0.0, 0.1
    for _ in range(36000):  # 30 intervals of 120 s
        field.maybe_look(np.zeros(0), t)
        for _ in range(5):  # MuJoCo's clock: the sum of its steps
            t += 0.02
    assert len(times) == round(3600 * hz)
    grid = np.arange(len(times)) / hz
    assert np.all(np.asarray(times) >= grid - 1e-6)
    assert np.all(np.asarray(times) < grid + control_dt)
