"""``fiasco-sim run --video``: an mp4 of head view + map is written completely, or not at all."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from fiasco_sim.cli import main  # noqa: E402
from fiasco_sim.experiment.record import read_record  # noqa: E402

SETTINGS = [
    "world.n_classes=6",
    "protocol.procedural_train_per_class=6",
    "protocol.procedural_test_per_class=2",
    "protocol.procedural_image_size=64",
    "sim.timestep=0.02",
    "sim.control_period=0.1",
    "sim.video_fps=2",
    "protocol.n_intervals=1",
    "protocol.interval_s=10",
]


@pytest.mark.slow
def test_video_of_a_short_episode(tmp_path) -> None:
    import imageio.v2 as imageio

    out, video = tmp_path / "run", tmp_path / "videos" / "episode.mp4"
    args = ["run", "lab_procedural", "--out", str(out), "--video", str(video), "--quiet"]
    for item in SETTINGS:
        args += ["--set", item]
    assert main(args) == 0
    record = read_record(out)
    assert record is not None and record["extra"]["video"] == str(video)
    reader = imageio.get_reader(video)
    n = reader.count_frames()
    frame = reader.get_data(n - 1)
    reader.close()
    # the start frame, then one at each grid time 0.5, 1.0, ... 10 s (2 per simulated second)
    assert n == record["extra"]["video_frames"] == 1 + 10 * 2
    assert frame.shape == (480, 800, 3)
    head, top = frame[:240, :320], frame[:, 320:]
    assert head.std() > 5 and top.std() > 5  # both panels show something
    assert [p.name for p in video.parent.iterdir()] == ["episode.mp4"]  # no temporary file left


def test_video_needs_mp4(tmp_path, capsys) -> None:
    assert (
        main(
            [
                "run",
                "lab_procedural",
                "--out",
                str(tmp_path / "o"),
                "--video",
                str(tmp_path / "v.avi"),
            ]
        )
        == 2
    )
    assert "mp4" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "v.avi").exists()


@pytest.mark.parametrize("n_classes", [6, 10, 14, 3, 41])
def test_video_colours_the_navigators_quartiles(n_classes: int) -> None:
    import numpy as np

    from fiasco_sim.experiment.video import _quartiles
    from fiasco_sim.navigation.potential_field import quartile_of_rank

    ordering = np.random.default_rng(n_classes).permutation(n_classes)
    by_rank = quartile_of_rank(n_classes)
    assert _quartiles(ordering) == {int(c): int(by_rank[i]) for i, c in enumerate(ordering)}


def test_video_map_draws_the_detected_fields_belief() -> None:
    """With a belief shown, a container is drawn by its believed class's quartile: a ring while
    never classified, a white cross where the belief is wrong, the true class nowhere."""
    import types

    import numpy as np

    from fiasco_sim.experiment.video import QUARTILE_COLOURS, UNKNOWN_COLOUR, FrameComposer

    positions = np.array([[1.0, 1.0], [3.0, 1.0], [5.0, 1.0]])
    true = np.array([0, 1, 2])
    env = types.SimpleNamespace(
        container_positions=lambda: positions, container_classes=lambda: true
    )
    believed = np.array([0, 3, -1])  # right, wrong (class 3), never classified
    field = types.SimpleNamespace(
        field_classes=lambda: believed,
        belief=types.SimpleNamespace(known=believed >= 0),
        right=lambda c: believed[c] == true[c],
    )
    composer = FrameComposer.__new__(FrameComposer)
    composer.env = env  # type: ignore[assignment]
    composer._origin, composer._scale = np.array([0.0, 20.0]), 10.0
    composer.clear()
    composer.show_beliefs(field)  # type: ignore[arg-type]
    ordering = np.array([0, 1, 2, 3])  # one class per quartile: 0 in Q1 ... 3 in Q4
    top = np.zeros((40, 80, 3), np.uint8)
    known, wrong = composer._draw_containers(top, ordering)
    assert known.tolist() == [True, True, False] and wrong.tolist() == [False, True, False]
    centre = [tuple(top[composer._px(p)[1], composer._px(p)[0]]) for p in positions]
    assert centre[0] == QUARTILE_COLOURS[0]  # believed right: its quartile
    assert centre[1] == (255, 255, 255)  # believed wrong: the cross over it
    assert tuple(top[10, 31]) == QUARTILE_COLOURS[3]  # ... drawn in the believed class's Q4
    assert centre[2] == (0, 0, 0) and tuple(top[10, 54]) == UNKNOWN_COLOUR  # a ring, hollow
    composer.show_beliefs(None)  # type: ignore[arg-type]
    plain = np.zeros_like(top)
    composer._draw_containers(plain, ordering)
    assert tuple(plain[10, 30]) == QUARTILE_COLOURS[1]  # without a belief: the true class


def test_search_frame_boxes_are_scaled_to_the_head_view() -> None:
    from fiasco_sim.experiment.video import HEAD_SIZE, head_box

    w, h = HEAD_SIZE
    assert head_box((0, 0, w, h), (w, h)) == (0, 0, w, h)  # the sim camera's size: as is
    # the camera source renders its search frames at 640 x 480: half size in the head view
    assert head_box((320.0, 240.0, 640.0, 480.0), (640, 480)) == (w // 2, h // 2, w, h)
    assert head_box((96, 72, 192, 144), (960, 720)) == (32, 24, 64, 48)
